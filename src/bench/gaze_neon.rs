//! `dgui bench gaze`, the Neon half: RTP and gaze-payload parse time, H.264 RTP
//! depacketizing time, and dgui's Neon client against the simulated Neon on loopback —
//! delivery age of gaze and frames, and the frame time error against the simulator's truth
//! (the sender-report sync). Decoding is the same ffmpeg decoder the Tobii half measures.

use std::net::IpAddr;
// Allow-listed in tools/check-time.py with bench/gaze.rs: nanosecond throughput figures.
use std::time::Instant as BenchTimer;

use dgui_wire::rtp;

use super::gaze::{percentiles, watch_live, LiveRun};
use crate::gaze::neon::{NeonConfig, NeonGlasses};
use crate::gaze::GazeSource;
use crate::sim::glasses::neon::{NeonSim, NeonSimConfig};
use crate::sim::glasses::{ArucoFrames, ScriptedGaze};

pub fn run(listen: IpAddr, width: i32, height: i32, seconds: f64) -> anyhow::Result<()> {
    bench_parse();
    bench_live(listen, width, height, seconds)
}

fn bench_parse() {
    let packets: Vec<Vec<u8>> = (0..1000u32)
        .map(|i| {
            let mut b = Vec::new();
            let g = rtp::encode_neon_gaze(800.0 + i as f32, 600.0, i % 10 != 0);
            rtp::encode_rtp(&mut b, 99, true, i as u16, i * 450, 7, &g);
            b
        })
        .collect();
    let t = BenchTimer::now();
    let mut ok = 0u64;
    for _ in 0..50 {
        for p in &packets {
            if let Ok(r) = rtp::parse_rtp(p) {
                ok += u64::from(rtp::parse_neon_gaze(r.payload).is_ok());
            }
        }
    }
    let ns = t.elapsed().as_nanos() as f64 / (50 * packets.len()) as f64;
    // One 40 kB IDR-sized unit in FU-A packets, as the scene stream carries it.
    let nal: Vec<u8> = std::iter::once(0x65)
        .chain((0..40_000u32).map(|i| (i % 251) as u8 + 1))
        .collect();
    let mut au = vec![0, 0, 0, 1];
    au.extend_from_slice(&nal);
    let pk = rtp::packetize_h264(&au, 1400);
    let n = pk.len();
    let mut frames: Vec<Vec<u8>> = Vec::with_capacity(30 * n);
    for k in 0..30u32 {
        for (i, (p, m)) in pk.iter().enumerate() {
            let mut b = Vec::new();
            rtp::encode_rtp(&mut b, 96, *m, (k as usize * n + i) as u16, k * 3000, 7, p);
            frames.push(b);
        }
    }
    let t = BenchTimer::now();
    let mut d = rtp::H264Depacketizer::new();
    let mut out = Vec::new();
    for f in &frames {
        if let Ok(p) = rtp::parse_rtp(f) {
            d.push(&p, &mut out);
        }
    }
    let us_per_unit = t.elapsed().as_nanos() as f64 / 1000.0 / 30.0;
    println!(
        "{}",
        serde_json::json!({"bench": "gaze.neon.parse", "gaze_packets": ok,
            "ns_per_gaze_packet": ns.round(), "h264_units": out.len(),
            "us_per_40kB_unit_depacketized": (us_per_unit * 10.0).round() / 10.0})
    );
}

fn bench_live(listen: IpAddr, width: i32, height: i32, seconds: f64) -> anyhow::Result<()> {
    let frames = ArucoFrames::default_layout(width, height)?.with_stamp();
    let sim = NeonSim::spawn(
        NeonSimConfig {
            listen,
            width,
            height,
            ..NeonSimConfig::default()
        },
        Box::new(frames),
        Box::new(ScriptedGaze::tour()),
    )?;
    let mut client = NeonGlasses::connect(&NeonConfig {
        address: listen,
        width,
        height,
        scene_width: f64::from(width),
        scene_height: f64::from(height),
        ..NeonConfig::default()
    })?;
    let LiveRun {
        gaze_age,
        frame_age,
        stamped,
    } = watch_live(&mut client, seconds);
    let mut sync_err = Vec::new();
    let truth = sim.stats().truth;
    for (i, ts) in stamped {
        if let Some(f) = truth.iter().find(|f| f.index == i) {
            sync_err.push(ts.abs_diff(f.device_us) as f64 / 1000.0);
        }
    }
    let c = client.counters();
    println!(
        "{}",
        serde_json::json!({
            "bench": "gaze.neon.live", "size": format!("{width}x{height}"), "seconds": seconds,
            "gaze_delivery_age_ms": percentiles(gaze_age),
            "frame_capture_to_delivery_ms": percentiles(frame_age),
            "frame_sync_error_ms": percentiles(sync_err),
            "counters": c.to_json(),
        })
    );
    drop(client);
    sim.shutdown();
    Ok(())
}
