//! `dgui sim-glasses`: simulated Tobii Pro Glasses 2 on loopback (see `sim::glasses`).

use std::net::IpAddr;
use std::process::ExitCode;
use std::time::Duration;

use dgui_rt::time::{Clock, MonotonicClock};

use crate::sim::glasses::{ArucoFrames, ScriptedGaze, SimGlasses, SimGlassesConfig, SimVideo};

#[derive(clap::Args, Debug)]
#[command(
    about = "Simulated Tobii Pro Glasses 2: gaze JSON and H.264 MPEG-TS scene video over UDP :49152, REST API on TCP :80"
)]
pub struct Args {
    /// Address to serve on (loopback; use distinct 127.0.0.N for parallel glasses).
    #[arg(long, default_value = "127.0.0.1")]
    listen: IpAddr,
    #[arg(long, default_value_t = crate::gaze::TOBII_PORT)]
    port: u16,
    /// Scene video: none, MPEG-TS over UDP, or that and RTSP on :8554 too.
    #[arg(long, value_enum, default_value = "mpegts")]
    video: VideoArg,
    #[arg(long, default_value_t = 50)]
    gaze_hz: u32,
    #[arg(long, default_value_t = 25)]
    fps: u32,
    #[arg(long, default_value_t = 1920)]
    width: i32,
    #[arg(long, default_value_t = 1080)]
    height: i32,
    /// Send a `pts` sync packet every N frames.
    #[arg(long, default_value_t = 5)]
    sync_every: u32,
    /// Stamp the frame index into each frame (for sync checks).
    #[arg(long)]
    stamp: bool,
    /// Drop off the network every this many seconds…
    #[arg(long)]
    vanish_every: Option<f64>,
    /// …for this many seconds.
    #[arg(long, default_value_t = 5.0)]
    vanish_for: f64,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    duration: Option<f64>,
    /// TCP port of the REST API (status, conf, calibrations).
    #[arg(long, default_value_t = crate::gaze::tobii_rest::REST_PORT)]
    rest_port: u16,
    /// Do not serve the REST API.
    #[arg(long)]
    no_rest: bool,
    /// How long a started calibration stays `calibrating`, ms.
    #[arg(long, default_value_t = 1500)]
    calibration_ms: u64,
    /// End calibrations `failed` (as when the user missed the target).
    #[arg(long)]
    calibration_fails: bool,
    /// Instead of serving, write a recording folder of `duration` seconds and exit.
    #[arg(long)]
    record_to: Option<std::path::PathBuf>,
    /// Which glasses: tobii, or neon (REST :8080, RTSP :8086; the Neon's own 1600x1200@30
    /// and 200 Hz gaze where --width/--height/--fps/--gaze-hz keep the Tobii defaults).
    #[arg(long, value_enum, default_value = "tobii")]
    kind: crate::gaze::kind::GlassesKind,
    /// Neon only: take the glasses off (worn = 0) after this many seconds.
    #[arg(long)]
    take_off_after: Option<f64>,
    /// Tobii: the scripted tour seen through the measured gaze error model (good |
    /// typical | poor: offset, drift, slippage, noise, blinks, lost samples).
    #[arg(long, value_enum)]
    gaze: Option<crate::sim::gaze_model::GazePreset>,
    /// The error model's seed (its offset, slippage times and noise).
    #[arg(long, default_value_t = 1)]
    gaze_seed: u64,
}

/// The gaze the simulated glasses send: the scripted tour, through the error model when
/// `--gaze` names a preset.
fn gaze_producer(a: &Args) -> Box<dyn crate::sim::glasses::producers::GazeProducer> {
    match a.gaze {
        None => Box::new(ScriptedGaze::tour()),
        Some(p) => {
            let cam = crate::interface::CameraModel::tobii_g2_1080p()
                .scaled_to(a.width as u32, a.height as u32);
            Box::new(crate::sim::gaze_model::ModelledGaze::new(
                ScriptedGaze::tour(),
                cam,
                p.model(),
                a.gaze_seed,
            ))
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
enum VideoArg {
    None,
    Mpegts,
    Rtsp,
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    if a.kind == crate::gaze::kind::GlassesKind::Neon {
        return super::sim_neon::main(neon_opts(&a));
    }
    let cfg = SimGlassesConfig {
        listen: a.listen,
        port: a.port,
        video: if a.video == VideoArg::None {
            SimVideo::None
        } else {
            SimVideo::Mpegts
        },
        rtsp: a.video == VideoArg::Rtsp,
        gaze_hz: a.gaze_hz,
        fps: a.fps,
        width: a.width,
        height: a.height,
        sync_every: a.sync_every,
        rest_port: (!a.no_rest).then_some(a.rest_port),
        rest: crate::sim::glasses::rest::RestSettings {
            calibration_ms: a.calibration_ms,
            calibration_fails: a.calibration_fails,
        },
        ..SimGlassesConfig::default()
    };
    let mut frames = ArucoFrames::default_layout(a.width, a.height)?;
    if a.stamp {
        frames = frames.with_stamp();
    }
    if let Some(dir) = a.record_to.clone() {
        let secs = a.duration.unwrap_or(60.0);
        let s = crate::sim::glasses::offline::record_session(
            &cfg,
            &mut frames,
            gaze_producer(&a).as_mut(),
            secs,
            &dir,
        )?;
        println!(
            "{}",
            serde_json::json!({"recorded": dir.display().to_string(), "frames": s.frames.len(), "gaze_samples": s.gaze_samples, "lines": s.lines})
        );
        return Ok(ExitCode::SUCCESS);
    }
    let sim = SimGlasses::spawn(cfg, Box::new(frames), gaze_producer(&a))?;
    eprintln!(
        "sim-glasses: serving on {} (video {:?}, REST {})",
        sim.local_addr(),
        a.video,
        if a.no_rest {
            "off".to_string()
        } else {
            format!("tcp:{}", a.rest_port)
        }
    );
    // The command line is where the one production clock is chosen.
    let clock = MonotonicClock;
    let start = clock.now();
    let mut gone = false;
    let mut last_report = clock.now();
    loop {
        clock.sleep(Duration::from_millis(100).into());
        let t = clock.since(start).as_secs_f64();
        if a.duration.is_some_and(|d| t >= d) {
            break;
        }
        if let Some(every) = a.vanish_every {
            let phase = t % (every + a.vanish_for);
            let should = phase >= every;
            if should != gone {
                gone = should;
                sim.vanish(gone);
                eprintln!("sim-glasses: {}", if gone { "vanished" } else { "back" });
            }
        }
        if clock.since(last_report) >= Duration::from_secs(10).into() {
            last_report = clock.now();
            let s = sim.stats();
            eprintln!(
                "sim-glasses: peers data {} video {}; sent gaze {} sync {} ts-datagrams {}; frames {}",
                s.data_peers, s.video_peers, s.gaze_sent, s.sync_sent, s.ts_datagrams_sent, s.frames_encoded
            );
        }
    }
    sim.shutdown();
    Ok(ExitCode::SUCCESS)
}

fn neon_opts(a: &Args) -> super::sim_neon::Opts {
    let given = |v: i64, tobii_default: i64| (v != tobii_default).then_some(v);
    super::sim_neon::Opts {
        listen: a.listen,
        http_port: (a.port != crate::gaze::TOBII_PORT).then_some(a.port),
        gaze_hz: given(a.gaze_hz.into(), 50).map(|v| v as u32),
        fps: given(a.fps.into(), 25).map(|v| v as u32),
        width: given(a.width.into(), 1920).map(|v| v as i32),
        height: given(a.height.into(), 1080).map(|v| v as i32),
        video: a.video != VideoArg::None,
        stamp: a.stamp,
        duration: a.duration,
        take_off_after: a.take_off_after,
    }
}
