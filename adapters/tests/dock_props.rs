//! Property tests of the dock's line protocol (the fuzz target
//! `fuzz/fuzz_targets/dock_line.rs` explores further by hand): any bytes,
//! cut anywhere, come out as reports or errors and never a panic, and a
//! report the simulated dock formats reads back through any chunking.

use guard_adapters::dock::{DockCodec, format_status, parse_line};
use guard_core::mission::Input;
use proptest::prelude::*;

proptest! {
    #[test]
    fn any_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..3000), chunk in 1usize..200) {
        let mut c = DockCodec::new();
        for part in bytes.chunks(chunk) {
            let _ = c.push(part);
        }
        if let Ok(t) = std::str::from_utf8(&bytes) {
            let _ = parse_line(t);
        }
    }

    #[test]
    fn lines_near_the_protocol_never_panic(
        words in prop::collection::vec("(contacts|mohm|charger|cells|temp_c|fuse|ah|x)=[-0-9.,a-z]{0,12}", 0..10),
    ) {
        let _ = parse_line(&format!("STATUS {}", words.join(" ")));
    }

    #[test]
    fn a_formatted_report_reads_back_at_any_chunking(
        mohm in proptest::option::of(0.0f64..500.0),
        temp in -20.0f64..70.0,
        contacts in any::<bool>(),
        chunk in 1usize..40,
        noise in "[A-Z ]{0,30}",
    ) {
        let line = format!(
            "STATUS contacts={} mohm={} charger=cc cells=4.101,4.099 temp_c={temp:.1} fuse=0 ah=0.250\n",
            u8::from(contacts),
            mohm.map_or("-".to_string(), |m| format!("{m:.1}")),
        );
        let report = parse_line(line.trim_end()).expect("reads");
        let again = format_status(&report);
        let bytes = format!("{noise}\n{again}");
        let mut c = DockCodec::new();
        let mut inputs = Vec::new();
        for part in bytes.as_bytes().chunks(chunk) {
            inputs.extend(c.push(part));
        }
        let got: Vec<_> = inputs.into_iter().filter_map(|r| r.ok()).collect();
        prop_assert_eq!(got.len(), 1);
        prop_assert!(matches!(&got[0], Input::Dock(s) if s.contacts_ok == contacts));
    }
}
