//! Properties of the Neon parsers over random input (the fuzz target `rtp` runs the same
//! code on nightly): nothing panics, output stays bounded, and a sample from glasses that
//! are not worn, or that looks off the scene, never reaches the pipeline as a valid look.

use dgui::gaze::datagram::Datagram;
use dgui::gaze::neon::gaze_datagram;
use dgui_wire::{rtp, rtsp};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn rtsp_rtp_and_h264_parsers_never_panic_on_bytes(
        data in proptest::collection::vec(any::<u8>(), 0..4096),
        cut in 1usize..300,
    ) {
        let mut il = rtsp::Interleaved::new();
        let mut depack = rtp::H264Depacketizer::new();
        let mut aus = Vec::new();
        for part in data.chunks(cut) {
            il.push(part);
            while let Ok(Some(c)) = il.next_chunk() {
                if let rtsp::Chunk::Frame { data, .. } = c {
                    let _ = rtp::parse_rtcp(&data);
                    if let Ok(p) = rtp::parse_rtp(&data) {
                        let _ = rtp::parse_neon_gaze(p.payload);
                        depack.push(&p, &mut aus);
                    }
                }
            }
        }
        // Direct too: every slice as one RTP packet.
        if let Ok(p) = rtp::parse_rtp(&data) {
            prop_assert!(p.payload.len() <= data.len());
            depack.push(&p, &mut aus);
        }
        let out: usize = aus.iter().map(|a| a.data.len()).sum();
        prop_assert!(out <= 5 * data.len() + 8);
    }

    #[test]
    fn a_neon_sample_not_worn_or_off_the_scene_is_never_a_valid_look(
        x in prop_oneof![any::<f32>(), -2000.0f32..4000.0],
        y in prop_oneof![any::<f32>(), -2000.0f32..4000.0],
        worn_byte in any::<u8>(),
        tail in 0usize..6,
    ) {
        let mut p = rtp::encode_neon_gaze(x, y, true).to_vec();
        p[8] = worn_byte;
        p.resize(rtp::NEON_GAZE_LENGTHS[tail], 0);
        let Ok(g) = rtp::parse_neon_gaze(&p) else {
            prop_assert!(!x.is_finite() || !y.is_finite());
            return Ok(());
        };
        let Datagram::Gaze { gp, valid, .. } = gaze_datagram(1, 0, &g, (1600.0, 1200.0)) else {
            panic!("a gaze datum is a gaze datagram");
        };
        if worn_byte != 255 {
            prop_assert!(!valid && gp.is_none());
        }
        if valid {
            let [u, v] = gp.expect("a valid sample has a point");
            prop_assert!((0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v));
        } else {
            prop_assert!(gp.is_none());
        }
    }
}
