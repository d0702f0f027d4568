//! Fuzz the MAVLink 2 codec: any bytes, cut anywhere, must never panic.
#![no_main]

use guard_adapters::px4::codec::Codec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let cut = data.first().map_or(1, |b| usize::from(*b).max(1));
    let mut c = Codec::new(255, 190, None);
    for part in data.chunks(cut) {
        c.push(part);
        while c.next_frame().is_some() {}
    }
    let mut signed = Codec::new(255, 190, Some([3u8; 32]));
    signed.push(data);
    while signed.next_frame().is_some() {}
});
