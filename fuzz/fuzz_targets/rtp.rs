//! Fuzz the Neon parsers: the input is an RTSP/TCP byte stream cut at arbitrary points (the
//! first byte picks the cut size); every interleaved frame goes through the RTP, RTCP,
//! gaze and H.264 parsers as the client would. No panic, bounded output.
#![no_main]

use dgui_wire::{rtp, rtsp};

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else {
        return;
    };
    let cut = 1 + usize::from(k);
    let mut il = rtsp::Interleaved::new();
    let mut depack = rtp::H264Depacketizer::new();
    let mut clock = rtp::RtpClock::new(90_000);
    let mut aus = Vec::new();
    let mut bytes_in = 0usize;
    'outer: for part in rest.chunks(cut) {
        il.push(part);
        bytes_in += part.len();
        loop {
            match il.next_chunk() {
                Ok(Some(rtsp::Chunk::Frame { channel, data })) => {
                    if channel % 2 == 1 {
                        if let Ok(Some(sr)) = rtp::parse_rtcp(&data) {
                            clock.on_sender_report(&sr);
                        }
                    } else if let Ok(p) = rtp::parse_rtp(&data) {
                        if let Ok(g) = rtp::parse_neon_gaze(p.payload) {
                            assert!(g.x.is_finite() && g.y.is_finite());
                        }
                        let ext = clock.extend(p.ts);
                        let _ = clock.unix_us(ext);
                        depack.push(&p, &mut aus);
                    }
                }
                Ok(Some(rtsp::Chunk::Response(r))) => {
                    let _ = rtsp::parse_sdp(&String::from_utf8_lossy(&r.body));
                }
                Ok(None) => break,
                Err(_) => break 'outer,
            }
        }
    }
    let total: usize = aus.iter().map(|a| a.data.len()).sum();
    // Annex B adds at most 4 start-code bytes per NAL, and a NAL costs at least 1 byte in.
    assert!(total <= 5 * bytes_in + 8);
});
