//! One consistent-enough read of everything the service reports: the systemd STATUS= line
//! and the control socket's `status` reply are both built from it.

use std::sync::atomic::Ordering;

use dgui_rt::health::Health;
use dgui_rt::mode::Mode;
use serde::Serialize;

use super::watchdog_gate::Verdict;
use crate::contract::drift_health::DriftReply;
use crate::contract::gate3d_health::Gate3dReply;
use crate::contract::vision_health::VisionHealth;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub mode: Mode,
    pub heartbeat: u64,
    pub robot_link: bool,
    pub fifo: bool,
    pub mlocked: bool,
    pub overruns: u64,
    pub intents_dropped: u64,
    pub max_late_us: u32,
    /// Robot cycles the controller never saw a state for (message_id gaps).
    pub lost_cycles: u64,
    /// Commands that left too late for the robot's 1 ms window.
    pub late_commands: u64,
    /// The robot's `control_command_success_rate` in the last state.
    pub success_rate: f64,
    pub rt_stopped: bool,
    pub vision_heartbeat: u64,
    pub vision_idle: bool,
    pub glasses_link: bool,
    pub markers_in_view: u32,
    /// Scene frames processed, gaze samples taken, and the latest frame's capture-to-
    /// detection latency (µs).
    pub frames: u64,
    pub gaze_samples: u64,
    pub vision_latency_us: u64,
    pub gaze_drops: GazeDropsReply,
    pub gripper_drops: GripperDropsReply,
    pub speed: dgui_rt::settings::SpeedMode,
    pub auto: dgui_rt::goto::AutoStatus,
    pub tcp: [f64; 3],
    pub events: EventsReply,
    pub gaze_drift: DriftReply,
    pub gaze_gate3d: Gate3dReply,
}

/// The environment buttons' outputs: activations and what became of them; the MQTT
/// broker's reachability (`mqtt_outputs` 0 ⇒ none configured).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct EventsReply {
    pub activations: u64,
    pub sent: u64,
    pub acked: u64,
    pub dropped_full: u64,
    pub rate_limited: u64,
    pub mode_refused: u64,
    pub command_failed: u64,
    pub mqtt_outputs: u64,
    pub mqtt_connected: u64,
    pub mqtt_failures: u64,
    pub mqtt_connects: u64,
}

impl EventsReply {
    pub fn read(c: &crate::events::counters::EventCounters) -> Self {
        let g = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
        EventsReply {
            activations: g(&c.activations),
            sent: g(&c.sent),
            acked: g(&c.acked),
            dropped_full: g(&c.dropped_full),
            rate_limited: g(&c.rate_limited),
            mode_refused: g(&c.mode_refused),
            command_failed: g(&c.command_failed),
            mqtt_outputs: g(&c.mqtt_outputs),
            mqtt_connected: g(&c.mqtt_connected),
            mqtt_failures: g(&c.mqtt_failures),
            mqtt_connects: g(&c.mqtt_connects),
        }
    }

    pub fn mqtt_down(&self) -> bool {
        self.mqtt_connected < self.mqtt_outputs
    }
}

/// Glasses input dropped as untrustworthy (malformed includes bad TS packets).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct GazeDropsReply {
    pub malformed: u64,
    pub foreign: u64,
    pub stale: u64,
    pub clock_outliers: u64,
}

/// Gripper requests the gripper task did not run (too old or made while the gripper was
/// unreachable; made before a mode change) and the Stops it sent on an e-stop or pause.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct GripperDropsReply {
    pub stale: u64,
    pub mode_changed: u64,
    pub stops: u64,
}

impl Snapshot {
    pub fn read(h: &Health, v: &VisionHealth) -> Self {
        Snapshot {
            mode: h.mode(),
            heartbeat: h.heartbeat(),
            robot_link: h.robot_link.load(Ordering::Acquire),
            fifo: h.fifo.load(Ordering::Acquire),
            mlocked: h.mlocked.load(Ordering::Acquire),
            overruns: h.overruns.load(Ordering::Relaxed),
            intents_dropped: h.intents_dropped.load(Ordering::Relaxed),
            max_late_us: h.max_late_us.load(Ordering::Relaxed),
            lost_cycles: h.lost_cycles.load(Ordering::Relaxed),
            late_commands: h.late_commands.load(Ordering::Relaxed),
            success_rate: h.success_rate(),
            rt_stopped: h.stopped.load(Ordering::Acquire),
            vision_heartbeat: v.heartbeat(),
            vision_idle: v.is_idle(),
            glasses_link: v.glasses_link.load(Ordering::Acquire),
            markers_in_view: v.markers_in_view.load(Ordering::Acquire),
            frames: v.frames.load(Ordering::Relaxed),
            gaze_samples: v.gaze_samples.load(Ordering::Relaxed),
            vision_latency_us: v.latency_us.load(Ordering::Relaxed),
            gaze_drops: GazeDropsReply {
                malformed: v.gaze_malformed.load(Ordering::Relaxed),
                foreign: v.gaze_foreign.load(Ordering::Relaxed),
                stale: v.gaze_stale.load(Ordering::Relaxed),
                clock_outliers: v.gaze_clock_outliers.load(Ordering::Relaxed),
            },
            gripper_drops: GripperDropsReply {
                stale: h.gripper_stale.load(Ordering::Relaxed),
                mode_changed: h.gripper_mode_dropped.load(Ordering::Relaxed),
                stops: h.gripper_stops.load(Ordering::Relaxed),
            },
            speed: h.speed(),
            auto: h.auto().0,
            tcp: h.tcp(),
            events: EventsReply::read(&v.events),
            gaze_drift: v.drift.read(),
            gaze_gate3d: v.gate3d.read(),
        }
    }

    pub fn estop_reason(&self) -> Option<&'static str> {
        match self.mode {
            Mode::EStop(r) => Some(r.name()),
            _ => None,
        }
    }

    pub fn sched(&self) -> &'static str {
        if self.fifo {
            "SCHED_FIFO"
        } else {
            "SCHED_OTHER (no FIFO)"
        }
    }
}

fn up(b: bool) -> &'static str {
    if b {
        "up"
    } else {
        "down"
    }
}

/// The systemd STATUS= text (`systemctl status dgui` shows it). Problems come first and
/// in capitals; SCHED_OTHER is always spelled out, never hidden.
pub fn status_line(s: &Snapshot, verdict: Verdict) -> String {
    let mut parts: Vec<String> = Vec::new();
    match verdict {
        Verdict::Starting => parts.push("starting: waiting for the RT loop".into()),
        Verdict::RtStalled => parts.push("RT LOOP STALLED (watchdog pings stopped)".into()),
        Verdict::RtStopped => parts.push("RT LOOP STOPPED".into()),
        Verdict::VisionStalled => {
            parts.push("VISION PIPELINE STALLED (watchdog pings stopped)".into())
        }
        Verdict::Healthy => {}
    }
    match s.estop_reason() {
        Some(r) => parts.push(format!("mode E-STOP ({r})")),
        None => parts.push(format!("mode {}", s.mode.name())),
    }
    parts.push(format!("robot link {}", up(s.robot_link)));
    if s.robot_link {
        parts.push(format!(
            "success rate {:.2}, {} lost cycles, {} late commands",
            s.success_rate, s.lost_cycles, s.late_commands
        ));
    }
    parts.push(format!("glasses {}", up(s.glasses_link)));
    if s.vision_idle {
        parts.push("vision idle".into());
    } else {
        parts.push(format!("{} markers in view", s.markers_in_view));
    }
    parts.push(format!("e-stop: {}", s.estop_reason().unwrap_or("none")));
    parts.push(s.sched().into());
    if !s.mlocked {
        parts.push("memory not locked".into());
    }
    if s.events.mqtt_down() {
        parts.push(format!(
            "MQTT broker unreachable ({} failed attempts)",
            s.events.mqtt_failures
        ));
    }
    parts.join(" | ")
}

/// The control socket's `status` reply.
#[derive(Serialize)]
pub struct StatusReply<'a> {
    pub ok: bool,
    pub mode: &'a str,
    pub estop: Option<&'a str>,
    pub robot_link: bool,
    pub glasses_link: bool,
    pub markers_in_view: u32,
    pub frames: u64,
    pub gaze_samples: u64,
    pub vision_latency_ms: f64,
    pub gaze_drops: GazeDropsReply,
    pub gripper_drops: GripperDropsReply,
    pub vision: &'a str,
    pub sched: &'a str,
    pub fifo: bool,
    pub mlocked: bool,
    pub heartbeat: u64,
    pub overruns: u64,
    pub intents_dropped: u64,
    pub max_late_us: u32,
    /// Timing health: robot cycles we never saw a state for, commands that left too late
    /// for the robot's window, and the robot's own success rate (last 100 commands).
    pub lost_cycles: u64,
    pub late_commands: u64,
    pub success_rate: f64,
    pub rt_stopped: bool,
    pub speed: &'a str,
    /// The last autonomous move (home, macro step): running, arrived, interrupted, …
    pub auto: &'a str,
    pub tcp_m: [f64; 3],
    /// The glasses' REST side: reachable, status, battery, storage, gaze rate, last
    /// calibration (null when the service has no REST client).
    pub glasses_rest: Option<crate::gaze::tobii_rest::monitor::RestReport>,
    pub events: EventsReply,
    /// The gaze drift correction's current estimate (zero and disabled when off).
    pub gaze_drift: DriftReply,
    /// The 3D gaze gate: on or off, and the selections it took away.
    pub gaze_gate3d: Gate3dReply,
}

impl<'a> StatusReply<'a> {
    pub fn new(s: &'a Snapshot) -> Self {
        StatusReply {
            ok: true,
            mode: s.mode.name(),
            estop: s.estop_reason(),
            robot_link: s.robot_link,
            glasses_link: s.glasses_link,
            markers_in_view: s.markers_in_view,
            frames: s.frames,
            gaze_samples: s.gaze_samples,
            vision_latency_ms: s.vision_latency_us as f64 / 1000.0,
            gaze_drops: s.gaze_drops,
            gripper_drops: s.gripper_drops,
            vision: if s.vision_idle { "idle" } else { "running" },
            sched: s.sched(),
            fifo: s.fifo,
            mlocked: s.mlocked,
            heartbeat: s.heartbeat,
            overruns: s.overruns,
            intents_dropped: s.intents_dropped,
            max_late_us: s.max_late_us,
            lost_cycles: s.lost_cycles,
            late_commands: s.late_commands,
            success_rate: s.success_rate,
            rt_stopped: s.rt_stopped,
            speed: s.speed.name(),
            auto: s.auto.name(),
            tcp_m: s.tcp,
            glasses_rest: None,
            events: s.events,
            gaze_drift: s.gaze_drift,
            gaze_gate3d: s.gaze_gate3d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::mode::EStopReason;

    #[test]
    fn status_says_sched_other_loudly_and_names_the_estop_reason() {
        let h = Health::new();
        let v = VisionHealth::new();
        h.set_mode(Mode::EStop(EStopReason::Force));
        v.set_markers_in_view(3);
        let line = status_line(&Snapshot::read(&h, &v), Verdict::Healthy);
        assert!(line.contains("SCHED_OTHER (no FIFO)"), "{line}");
        assert!(line.contains("mode E-STOP (force)"), "{line}");
        assert!(line.contains("e-stop: force"), "{line}");
        assert!(line.contains("3 markers in view"), "{line}");
        assert!(line.contains("robot link down"), "{line}");
        v.gaze_foreign.store(4, Ordering::Relaxed);
        let reply = serde_json::to_value(StatusReply::new(&Snapshot::read(&h, &v))).unwrap();
        assert_eq!(reply["gaze_drops"]["foreign"], 4);
        h.gripper_mode_dropped.store(2, Ordering::Relaxed);
        let reply = serde_json::to_value(StatusReply::new(&Snapshot::read(&h, &v))).unwrap();
        assert_eq!(reply["gripper_drops"]["mode_changed"], 2);
        h.fifo.store(true, Ordering::Release);
        h.mlocked.store(true, Ordering::Release);
        h.set_mode(Mode::Armed);
        let line = status_line(&Snapshot::read(&h, &v), Verdict::RtStalled);
        assert!(line.starts_with("RT LOOP STALLED"), "{line}");
        assert!(
            line.contains("SCHED_FIFO") && !line.contains("no FIFO"),
            "{line}"
        );
        assert!(line.contains("e-stop: none"), "{line}");
    }

    #[test]
    fn status_shows_timing_health() {
        let h = Health::new();
        let v = VisionHealth::new();
        h.robot_link.store(true, Ordering::Release);
        h.lost_cycles.store(12, Ordering::Relaxed);
        h.late_commands.store(3, Ordering::Relaxed);
        h.set_success_rate(0.97);
        h.set_mode(Mode::EStop(EStopReason::LowSuccessRate));
        let s = Snapshot::read(&h, &v);
        let line = status_line(&s, Verdict::Healthy);
        assert!(
            line.contains("success rate 0.97, 12 lost cycles, 3 late commands"),
            "{line}"
        );
        assert!(line.contains("e-stop: low-success-rate"), "{line}");
        let reply = serde_json::to_value(StatusReply::new(&s)).unwrap();
        assert_eq!(reply["lost_cycles"], 12);
        assert_eq!(reply["late_commands"], 3);
        assert_eq!(reply["success_rate"], 0.97);
        assert_eq!(reply["estop"], "low-success-rate");
    }

    #[test]
    fn status_shows_an_unreachable_mqtt_broker_and_the_event_counters() {
        let h = Health::new();
        let v = VisionHealth::new();
        let line = status_line(&Snapshot::read(&h, &v), Verdict::Healthy);
        assert!(!line.contains("MQTT"), "{line}");
        v.events.mqtt_outputs.store(1, Ordering::Relaxed);
        v.events.mqtt_failures.store(5, Ordering::Relaxed);
        v.events.dropped_full.store(2, Ordering::Relaxed);
        let s = Snapshot::read(&h, &v);
        let line = status_line(&s, Verdict::Healthy);
        assert!(
            line.contains("MQTT broker unreachable (5 failed attempts)"),
            "{line}"
        );
        let reply = serde_json::to_value(StatusReply::new(&s)).unwrap();
        assert_eq!(reply["events"]["mqtt_connected"], 0);
        assert_eq!(reply["events"]["mqtt_failures"], 5);
        assert_eq!(reply["events"]["dropped_full"], 2);
        v.events.mqtt_connected.store(1, Ordering::Relaxed);
        let line = status_line(&Snapshot::read(&h, &v), Verdict::Healthy);
        assert!(!line.contains("MQTT"), "{line}");
    }
}

#[cfg(test)]
mod drift_tests {
    use super::*;

    #[test]
    fn status_shows_the_gaze_drift_estimate() {
        let h = Health::new();
        let v = VisionHealth::new();
        let reply = serde_json::to_value(StatusReply::new(&Snapshot::read(&h, &v))).unwrap();
        assert_eq!(reply["gaze_drift"]["enabled"], false);
        v.drift.set(Some([0.6, -0.8]), false, 7, 2);
        let reply = serde_json::to_value(StatusReply::new(&Snapshot::read(&h, &v))).unwrap();
        let d = &reply["gaze_drift"];
        assert_eq!(d["enabled"], true);
        assert_eq!(d["observations"], 7);
        assert_eq!(d["slips"], 2);
        assert!(
            (d["magnitude_deg"].as_f64().unwrap() - 1.0).abs() < 1e-12,
            "{d}"
        );
    }

    #[test]
    fn status_counts_the_samples_the_3d_gate_took_away() {
        let h = Health::new();
        let v = VisionHealth::new();
        let reply = serde_json::to_value(StatusReply::new(&Snapshot::read(&h, &v))).unwrap();
        assert_eq!(reply["gaze_gate3d"]["enabled"], false);
        let c = crate::vision::gate3d::Gate3dCounts {
            gated: 12,
            near: 40,
            unknown: 3,
        };
        v.gate3d.set(true, c);
        let reply = serde_json::to_value(StatusReply::new(&Snapshot::read(&h, &v))).unwrap();
        let g = &reply["gaze_gate3d"];
        assert_eq!(
            (g["enabled"].as_bool(), g["gated"].as_u64()),
            (Some(true), Some(12))
        );
        assert_eq!(
            (g["near"].as_u64(), g["unknown"].as_u64()),
            (Some(40), Some(3))
        );
    }
}
