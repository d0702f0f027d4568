//! The command body's reader on any input: it never panics, and every
//! body of the documented shape reads back as sent (the fuzz target
//! `fuzz/fuzz_targets/station_command.rs` explores further by hand).

use guard_station::command::{Request, parse_body};
use proptest::prelude::*;

proptest! {
    #[test]
    fn any_bytes_are_read_or_refused_never_a_panic(bytes in proptest::collection::vec(any::<u8>(), 0..1200)) {
        let _ = parse_body(&bytes);
    }

    #[test]
    fn any_text_near_the_shape_is_read_or_refused(
        drone in any::<i64>(),
        request in "[a-z_]{0,12}",
        nonce in "\\PC{0,70}",
        operator in proptest::option::of("\\PC{0,50}"),
    ) {
        let body = serde_json::json!({ "drone": drone, "request": request, "nonce": nonce, "operator": operator });
        let _ = parse_body(body.to_string().as_bytes());
    }

    #[test]
    fn a_documented_body_reads_back_as_sent(
        drone in 1usize..8,
        k in 0usize..3,
        nonce in "[a-zA-Z0-9-]{8,64}",
        operator in proptest::option::of("[a-z ]{0,40}"),
    ) {
        let request = [Request::ReturnHome, Request::Pause, Request::Resume][k];
        let body = serde_json::json!({ "drone": drone, "request": request, "nonce": nonce, "operator": operator });
        let read = parse_body(body.to_string().as_bytes()).expect("a documented body");
        prop_assert_eq!(read.drone, drone);
        prop_assert_eq!(read.request, request);
        prop_assert_eq!(read.nonce, nonce);
        prop_assert_eq!(read.operator, operator);
    }
}
