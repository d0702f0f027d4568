//! Fuzz the station's command body: any bytes must be read or refused
//! with a sentence, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = guard_station::command::parse_body(data);
});
