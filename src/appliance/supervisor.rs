//! The supervisor task (tokio, normal priority): tells systemd READY=1 once the RT loop
//! runs, feeds the watchdog only while `WatchdogGate` says both loops are alive, and keeps
//! STATUS= current. Everything it knows comes from the two health structs' atomics.

use std::sync::Arc;
use std::time::Duration;

use dgui_rt::health::Health;
use dgui_rt::time::SharedClock;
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
    /// Everything the supervisor times — its tick, the start-up timeout, the gate's
    /// staleness windows, STATUS= refreshes — is read on this clock.
    pub clock: SharedClock,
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
        let clock = self.clock.clone();
        let start = clock.now();
        let tick = self.tick().into();
        let startup_timeout = self.startup_timeout.into();
        let status_every = self.status_every.into();
        let mut gate = WatchdogGate::new(self.gate, start);
        let mut ready_sent = false;
        // The first tick at once, then one `tick` after the previous one was handled (a
        // late tick delays the next, as tokio's `MissedTickBehavior::Delay` did).
        let mut next_tick = start;
        let mut last_verdict = None;
        let mut last_line = String::new();
        let mut last_status_at = None;
        let mut last_mode = None;
        let mut warned = false;
        loop {
            tokio::select! {
                _ = super::clock_wait::sleep_until(&*clock, next_tick) => {
                    next_tick = clock.deadline(tick);
                }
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
                clock.now(),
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
                last_status_at = Some(clock.now());
            }
            if out.ping {
                self.send("WATCHDOG=1", &mut warned);
            }
            let line = status_line(&snap, out.verdict);
            let important = last_verdict != Some(out.verdict) || last_mode != Some(snap.mode);
            let stale = last_status_at.is_none_or(|t| clock.since(t) >= status_every);
            if line != last_line && (important || stale) {
                self.send(&super::notify::status_assignment(&line), &mut warned);
                last_line = line;
                last_status_at = Some(clock.now());
            }
            if last_mode.is_some() && last_mode != Some(snap.mode) {
                tracing::info!("mode {}", snap.mode.name());
            }
            last_mode = Some(snap.mode);
            last_verdict = Some(out.verdict);
            match out.verdict {
                Verdict::RtStopped => return SupervisorExit::RtStopped,
                Verdict::Starting if clock.since(start) > startup_timeout => {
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

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::time::{Duration as RtDuration, SimClock};

    /// The start-up timeout is kept on the supervisor's clock: on a `SimClock` it fires when
    /// simulated time passes it, never on its own, and 15 simulated seconds cost a few
    /// real ticks.
    #[test]
    fn startup_timeout_follows_a_sim_clock() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap();
        let clock = SimClock::new();
        let sup = Supervisor {
            notifier: None,
            health: Arc::new(Health::new()),
            vision: Arc::new(VisionHealth::new()),
            gate: GateSettings::default(),
            startup_timeout: Duration::from_secs(15),
            status_every: Duration::from_secs(1),
            clock: Arc::new(clock.clone()),
        };
        let (_sd_tx, sd_rx) = watch::channel(false);
        rt.block_on(async move {
            let task = tokio::spawn(sup.run(sd_rx));
            let settle = || tokio::time::sleep(super::super::clock_wait::SLICE * 4);
            settle().await;
            assert!(!task.is_finished(), "no simulated time has passed");
            // The RT heartbeat never moves (no engine), but 15 s have not passed yet.
            clock.advance(RtDuration::from_millis(14_900));
            settle().await;
            assert!(
                !task.is_finished(),
                "14.9 simulated s < the 15 s start-up timeout"
            );
            clock.advance(RtDuration::from_millis(200));
            let exit = tokio::time::timeout(std::time::Duration::from_secs(10), task)
                .await
                .expect("the supervisor noticed simulated time passing")
                .unwrap();
            assert_eq!(exit, SupervisorExit::StartupTimeout);
        });
    }
}
