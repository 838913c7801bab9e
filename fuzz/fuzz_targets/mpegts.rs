//! Fuzz the MPEG-TS demuxer: the input is split into datagrams at arbitrary points (the
//! first byte picks the datagram size), no panic, bounded output.
#![no_main]

use dgui_wire::mpegts;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else {
        return;
    };
    let size = 188 * (1 + usize::from(k % 7));
    let mut d = mpegts::TsDemuxer::new();
    let mut out = Vec::new();
    for dgram in rest.chunks(size) {
        d.push(dgram, &mut out);
        out.clear();
    }
    d.finish(&mut out);
    assert!(d.counters.access_units <= d.counters.packets + 1);
});
