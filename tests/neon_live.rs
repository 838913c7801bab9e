//! dgui's own Neon client against the simulated Neon (the simulator `dgui sim-glasses
//! --kind neon` runs), in process: REST status, gaze and scene video over RTSP
//! (interleaved RTP), timed by RTCP sender reports, through the same live core as the
//! Tobii client and on into the D-GUI pipeline. The scene is the default layout as the
//! renderer draws it; the simulated eye rests on the "up" arrow.
//! - Worn: the look becomes a motion request, and every decoded frame carries the device
//!   time it was captured at.
//! - Taken off (worn = 0): every sample is invalid, and once the dwell has decayed no
//!   intent asks for motion.

use std::net::IpAddr;
use std::time::{Duration, Instant as WallInstant};

use dgui::gaze::neon::{NeonConfig, NeonGlasses};
use dgui::gaze::{GazeEvent, GazeSource, Next};
use dgui::interface::VisionConfig;
use dgui::sim::glasses::neon::{NeonSim, NeonSimConfig};
use dgui::sim::glasses::producers::{read_index, stamp_index};
use dgui::sim::glasses::{FrameProducer, ScriptedGaze, SimTime};
use dgui::vision::detect::DetectorOptions;
use dgui::vision::pipeline::Vision;
use opencv::core::{Mat, Size};
use opencv::prelude::*;

const ADDR: [u8; 4] = [127, 0, 6, 3];
const W: i32 = 960;
const H: i32 = 540;

struct StillScene(Mat);

impl FrameProducer for StillScene {
    fn render(&mut self, index: u64, _t: SimTime, image: &mut Mat) -> anyhow::Result<()> {
        self.0.copy_to(image)?;
        stamp_index(image, index)
    }
}

fn rendered_layout() -> Mat {
    let out = std::env::temp_dir().join(format!("dgui-neon-live-{}.png", std::process::id()));
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args(["render-test-frame", "--config"])
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/config/layouts/default.toml"
        ))
        .arg("--out")
        .arg(&out)
        .args(["--noise", "0", "--blur", "0"])
        .output()
        .expect("dgui render-test-frame runs");
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let full =
        opencv::imgcodecs::imread(out.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    let _ = std::fs::remove_file(&out);
    let mut small = Mat::default();
    opencv::imgproc::resize(
        &full,
        &mut small,
        Size::new(W, H),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )
    .unwrap();
    small
}

#[test]
fn neon_gaze_drives_the_pipeline_while_worn_and_taken_off_means_invalid_samples_and_no_motion() {
    let mut vc = VisionConfig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/layouts/default.toml"
    )))
    .unwrap();
    vc.camera = vc.camera.scaled_to(W as u32, H as u32);
    let sim = NeonSim::spawn(
        NeonSimConfig {
            listen: IpAddr::from(ADDR),
            width: W,
            height: H,
            fps: 15,
            ..NeonSimConfig::default()
        },
        Box::new(StillScene(rendered_layout())),
        // The "up" arrow, as `dgui render-test-frame` reports its centre.
        Box::new(ScriptedGaze::fixed(0.48, 0.532)),
    )
    .unwrap();
    let mut client = NeonGlasses::connect(&NeonConfig {
        address: IpAddr::from(ADDR),
        width: W,
        height: H,
        scene_width: f64::from(W),
        scene_height: f64::from(H),
        ..NeonConfig::default()
    })
    .unwrap();
    assert_eq!(
        client.device_status().device_name,
        "Neon Companion (simulated)"
    );
    let mut vision = Vision::new(&vc, DetectorOptions::default()).unwrap();

    // Worn: frames timed right, and the look at "up" asks for motion.
    let (mut moved, mut frames_checked, mut worn_samples) = (false, 0, 0);
    let mut worst_sync_us = 0u64;
    let until = WallInstant::now() + Duration::from_secs(40);
    while WallInstant::now() < until && !(moved && frames_checked >= 5) {
        let Next::Event(e) = client.next_event(Duration::from_millis(100)) else {
            continue;
        };
        match e {
            GazeEvent::Frame {
                t,
                device_ts,
                image,
                ..
            } => {
                vision.on_image(t, &image).unwrap();
                let Some(index) = read_index(&image) else {
                    continue;
                };
                let truth = sim.stats().truth.iter().find(|f| f.index == index).copied();
                if let Some(f) = truth {
                    worst_sync_us = worst_sync_us.max(device_ts.abs_diff(f.device_us));
                    frames_checked += 1;
                }
            }
            GazeEvent::Gaze(s) => {
                assert!(s.valid, "a worn, on-scene sample is valid: {s:?}");
                worn_samples += 1;
                let out = vision.on_gaze(s.t, s.gp);
                moved |= out.intent.v != [0.0; 3];
            }
            GazeEvent::Link { .. } => {}
        }
    }
    assert!(
        frames_checked >= 5,
        "only {frames_checked} stamped frames decoded"
    );
    assert!(
        worst_sync_us <= 1000,
        "a frame's device time was {worst_sync_us} µs off its capture"
    );
    assert!(
        moved,
        "{worn_samples} worn samples on the arrow never asked for motion"
    );

    // Taken off.
    sim.set_worn(false);
    let (mut off, mut late_moving) = (0u32, 0u32);
    let mut first_off: Option<dgui_rt::time::Instant> = None;
    let until = WallInstant::now() + Duration::from_secs(20);
    while WallInstant::now() < until && off < 300 {
        let Next::Event(e) = client.next_event(Duration::from_millis(100)) else {
            continue;
        };
        match e {
            GazeEvent::Frame { t, image, .. } => {
                vision.on_image(t, &image).unwrap();
            }
            GazeEvent::Gaze(s) => {
                let out = vision.on_gaze(s.t, if s.valid { s.gp } else { None });
                if s.valid {
                    // Samples taken before the glasses came off, still in flight.
                    assert!(first_off.is_none(), "a valid sample after worn = 0: {s:?}");
                    continue;
                }
                let t0 = *first_off.get_or_insert(s.t);
                off += 1;
                // The continuous dwell decays from 1 to its off threshold in under 400 ms.
                if s.t - t0 > dgui_rt::time::Duration::from_millis(500) && out.intent.v != [0.0; 3]
                {
                    late_moving += 1;
                }
            }
            GazeEvent::Link { .. } => {}
        }
    }
    assert!(off >= 300, "only {off} not-worn samples arrived");
    assert_eq!(
        late_moving, 0,
        "intents still asked for motion after the glasses came off"
    );
    let c = client.counters();
    assert!(c.rtp.gaze_not_worn >= 300);
    assert_eq!(c.rtp.malformed(), 0);
    assert!(c.rtp.rtcp_sender_reports >= 2);
}
