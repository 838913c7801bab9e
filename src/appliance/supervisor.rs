//! The supervisor task (tokio, normal priority): tells systemd READY=1 once the RT loop
//! runs, feeds the watchdog only while `WatchdogGate` says both loops are alive, and keeps
//! STATUS= current. Everything it knows comes from the two health structs' atomics.

use std::sync::Arc;
use std::time::Duration;

use dgui_rt::health::Health;
use tokio::sync::watch;

use super::notify::Notifier;
use super::snapshot::{status_line, Snapshot};
use super::watchdog_gate::{GateSettings, Observation, Verdict, WatchdogGate};
use crate::contract::vision_health::VisionHealth;

pub struct Supervisor {
    pub notifier: Option<Arc<Notifier>>,
    pub health: Arc<Health>,
    pub vision: Arc<VisionHealth>,
    pub gate: GateSettings,
    /// The RT heartbeat must start moving within this time, or start-up failed.
    pub startup_timeout: Duration,
    /// STATUS= is refreshed at most this often unless the verdict or mode changes.
    pub status_every: Duration,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum SupervisorExit {
    /// Shutdown was requested.
    Shutdown,
    /// The RT heartbeat never moved within the start-up timeout.
    StartupTimeout,
    /// The RT thread left its loop on its own.
    RtStopped,
}

impl Supervisor {
    fn tick(&self) -> Duration {
        let p = self
            .gate
            .ping_period
            .map_or(Duration::from_millis(100), |p| {
                Duration::from_micros(p.as_micros()) / 4
            });
        p.clamp(Duration::from_millis(5), Duration::from_millis(100))
    }

    fn send(&self, what: &str, warned: &mut bool) {
        if let Some(n) = &self.notifier {
            if let Err(e) = n.send(what) {
                if !*warned {
                    tracing::warn!("sd_notify to {} failed: {e}", n.target());
                    *warned = true;
                }
            }
        }
    }

    /// Runs until shutdown or a fatal condition.
    pub async fn run(self, mut shutdown: watch::Receiver<bool>) -> SupervisorExit {
        let start = tokio::time::Instant::now();
        let now_rt = || dgui_rt::time::Instant::from_micros(start.elapsed().as_micros() as u64);
        let mut gate = WatchdogGate::new(self.gate, now_rt());
        let mut ready_sent = false;
        let mut interval = tokio::time::interval(self.tick());
        interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut last_verdict = None;
        let mut last_line = String::new();
        let mut last_status_at: Option<tokio::time::Instant> = None;
        let mut last_mode = None;
        let mut warned = false;
        loop {
            tokio::select! {
                _ = interval.tick() => {}
                r = shutdown.changed() => {
                    if r.is_err() || *shutdown.borrow() {
                        return SupervisorExit::Shutdown;
                    }
                    continue;
                }
            }
            let snap = Snapshot::read(&self.health, &self.vision);
            let out = gate.step(
                Observation {
                    rt_heartbeat: snap.heartbeat,
                    rt_stopped: snap.rt_stopped,
                    vision_heartbeat: snap.vision_heartbeat,
                    vision_idle: snap.vision_idle,
                },
                now_rt(),
            );
            if last_verdict != Some(out.verdict) {
                log_verdict(out.verdict, &snap);
            }
            if !ready_sent && out.verdict != Verdict::Starting && out.verdict != Verdict::RtStopped
            {
                let line = status_line(&snap, out.verdict);
                self.send(
                    &format!("READY=1\n{}", super::notify::status_assignment(&line)),
                    &mut warned,
                );
                if !snap.fifo {
                    tracing::warn!(
                        "RT loop is on SCHED_OTHER (no FIFO): its timing is not guaranteed"
                    );
                }
                tracing::info!("ready: {line}");
                ready_sent = true;
                last_line = line;
                last_status_at = Some(tokio::time::Instant::now());
            }
            if out.ping {
                self.send("WATCHDOG=1", &mut warned);
            }
            let line = status_line(&snap, out.verdict);
            let important = last_verdict != Some(out.verdict) || last_mode != Some(snap.mode);
            let stale = last_status_at.is_none_or(|t| t.elapsed() >= self.status_every);
            if line != last_line && (important || stale) {
                self.send(&super::notify::status_assignment(&line), &mut warned);
                last_line = line;
                last_status_at = Some(tokio::time::Instant::now());
            }
            if last_mode.is_some() && last_mode != Some(snap.mode) {
                tracing::info!("mode {}", snap.mode.name());
            }
            last_mode = Some(snap.mode);
            last_verdict = Some(out.verdict);
            match out.verdict {
                Verdict::RtStopped => return SupervisorExit::RtStopped,
                Verdict::Starting if start.elapsed() > self.startup_timeout => {
                    return SupervisorExit::StartupTimeout
                }
                _ => {}
            }
        }
    }
}

fn log_verdict(v: Verdict, s: &Snapshot) {
    match v {
        Verdict::Starting => tracing::info!("waiting for the RT loop to run"),
        Verdict::Healthy => tracing::info!("RT loop and vision alive (heartbeat {})", s.heartbeat),
        Verdict::RtStalled => {
            tracing::error!(
                "RT loop stalled at heartbeat {}: watchdog pings stopped",
                s.heartbeat
            )
        }
        Verdict::RtStopped => tracing::error!("RT loop stopped"),
        Verdict::VisionStalled => tracing::error!(
            "vision pipeline stalled at heartbeat {}: watchdog pings stopped",
            s.vision_heartbeat
        ),
    }
}
