//! Fuzz the dock's line protocol: any bytes, cut anywhere, must come out
//! as reports or errors, never a panic.
#![no_main]

use guard_adapters::dock::DockCodec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let cut = data.first().map_or(1, |b| usize::from(*b).max(1));
    let mut c = DockCodec::new();
    for part in data.chunks(cut) {
        let _ = c.push(part);
    }
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = guard_adapters::dock::parse_line(text);
    }
});
