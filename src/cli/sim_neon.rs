//! `dgui sim-glasses --kind neon`: a simulated Pupil Labs Neon on loopback (see
//! `sim::glasses::neon`): REST status on :8080, gaze and scene video over RTSP on :8086.

use std::net::IpAddr;
use std::process::ExitCode;
use std::time::Duration;

use dgui_rt::time::{Clock, MonotonicClock};

use crate::sim::glasses::neon::{NeonSim, NeonSimConfig};
use crate::sim::glasses::{ArucoFrames, ScriptedGaze};

/// What `sim-glasses` passes on; `None` takes the Neon's own value.
pub struct Opts {
    pub listen: IpAddr,
    pub http_port: Option<u16>,
    pub gaze_hz: Option<u32>,
    pub fps: Option<u32>,
    pub width: Option<i32>,
    pub height: Option<i32>,
    pub video: bool,
    pub stamp: bool,
    pub duration: Option<f64>,
    /// Take the glasses off (worn = 0) after this many seconds.
    pub take_off_after: Option<f64>,
}

pub fn main(o: Opts) -> anyhow::Result<ExitCode> {
    let d = NeonSimConfig::default();
    let cfg = NeonSimConfig {
        listen: o.listen,
        http_port: o.http_port.unwrap_or(d.http_port),
        gaze_hz: o.gaze_hz.unwrap_or(d.gaze_hz),
        fps: o.fps.unwrap_or(d.fps),
        width: o.width.unwrap_or(d.width),
        height: o.height.unwrap_or(d.height),
        video: o.video,
        ..d
    };
    let mut frames = ArucoFrames::default_layout(cfg.width, cfg.height)?;
    if o.stamp {
        frames = frames.with_stamp();
    }
    let sim = NeonSim::spawn(
        cfg.clone(),
        Box::new(frames),
        Box::new(ScriptedGaze::tour()),
    )?;
    eprintln!(
        "sim-glasses: Neon Companion on http://{} (rtsp://{}/?camera=gaze, ?camera=world), \
         {}x{}@{} gaze {} Hz, device clock from {} µs",
        sim.http_addr(),
        sim.rtsp_addr(),
        cfg.width,
        cfg.height,
        cfg.fps,
        cfg.gaze_hz,
        cfg.device_clock_start_us
    );
    let clock = MonotonicClock;
    let start = clock.now();
    let mut last_report = clock.now();
    let mut off = false;
    loop {
        clock.sleep(Duration::from_millis(100).into());
        let t = clock.since(start).as_secs_f64();
        if o.duration.is_some_and(|d| t >= d) {
            break;
        }
        if !off && o.take_off_after.is_some_and(|a| t >= a) {
            off = true;
            sim.set_worn(false);
            eprintln!("sim-glasses: taken off (worn = 0)");
        }
        if clock.since(last_report) >= Duration::from_secs(10).into() {
            last_report = clock.now();
            let s = sim.stats();
            eprintln!(
                "sim-glasses: status requests {}, RTSP sessions {}, gaze {}, frames {}, RTP {}, SR {}",
                s.status_requests, s.rtsp_sessions, s.gaze_samples, s.frames_encoded, s.rtp_sent, s.sender_reports
            );
        }
    }
    sim.shutdown();
    Ok(ExitCode::SUCCESS)
}
