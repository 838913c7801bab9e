//! Drains the RT thread's telemetry ring on a normal thread: logs mode changes (the RT
//! thread never formats a log line), a periodic timing-health line, and counts what the
//! ring overwrote.

use std::time::Duration;

use dgui_rt::mode::Mode;
use dgui_rt::queue::RingRx;
use dgui_rt::runner::Telemetry;
use tokio::task::JoinHandle;

use crate::contract::service_hook::{HookContext, ServiceHook};

/// Robot milliseconds between two timing-health lines in the session log.
const TIMING_LINE_MS: u64 = 10_000;

/// Timing health over one log period, from the telemetry entries seen.
#[derive(Debug, Default, PartialEq)]
pub struct TimingWindow {
    pub since_ms: Option<u64>,
    pub states: u64,
    pub lost_cycles: u64,
    pub late_commands: u64,
    pub min_success_rate: Option<f64>,
    pub last_success_rate: f64,
}

impl TimingWindow {
    /// Adds one tick; returns the finished period's line once it spans [`TIMING_LINE_MS`].
    pub fn add(&mut self, t: &Telemetry) -> Option<String> {
        let since = *self.since_ms.get_or_insert(t.message_id);
        self.states += 1;
        self.lost_cycles += t.lost_cycles as u64;
        self.late_commands += t.late as u64;
        self.last_success_rate = t.success_rate;
        self.min_success_rate = Some(
            self.min_success_rate
                .map_or(t.success_rate, |m| m.min(t.success_rate)),
        );
        if t.message_id.saturating_sub(since) < TIMING_LINE_MS {
            return None;
        }
        let line = format!(
            "timing: {} states in {} robot ms, {} lost cycles, {} late commands, robot success \
             rate {:.3} (lowest {:.3})",
            self.states,
            t.message_id - since,
            self.lost_cycles,
            self.late_commands,
            self.last_success_rate,
            self.min_success_rate.unwrap_or(0.0)
        );
        *self = TimingWindow {
            since_ms: Some(t.message_id),
            ..TimingWindow::default()
        };
        Some(line)
    }
}

pub struct TelemetryHook {
    pub rx: RingRx<Telemetry, 1024>,
}

impl ServiceHook for TelemetryHook {
    fn name(&self) -> &'static str {
        "telemetry"
    }

    fn spawn(self: Box<Self>, ctx: HookContext) -> JoinHandle<anyhow::Result<()>> {
        let mut rx = self.rx;
        tokio::task::spawn_blocking(move || {
            let mut timing = TimingWindow::default();
            while !*ctx.shutdown.borrow() {
                while let Some(t) = rx.pop() {
                    if let Some(line) = timing.add(&t) {
                        tracing::info!("{line}");
                    }
                    if let Some(from) = t.mode_changed_from {
                        let name = |c: u8| {
                            Mode::from_code(c)
                                .map(|m| format!("{m:?}"))
                                .unwrap_or_else(|| format!("{c:#x}"))
                        };
                        tracing::info!(
                            "mode {} → {} (robot ms {}, force {:.1} N)",
                            name(from),
                            name(t.mode),
                            t.message_id,
                            t.force_n
                        );
                    }
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            if rx.missed() > 0 {
                tracing::debug!(
                    "telemetry: {} entries overwritten before they were read",
                    rx.missed()
                );
            }
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timing_line_counts_lost_cycles_late_commands_and_the_lowest_rate() {
        let mut w = TimingWindow::default();
        let mut line = None;
        for k in 0..=10_000u64 {
            let t = Telemetry {
                message_id: 1000 + k,
                lost_cycles: (k == 500) as u32 * 3,
                late: k % 1000 == 1,
                success_rate: if k == 700 { 0.91 } else { 0.99 },
                ..Telemetry::default()
            };
            if let Some(l) = w.add(&t) {
                line = Some(l);
            }
        }
        let line = line.expect("a line after 10 s of robot time");
        assert!(line.contains("3 lost cycles"), "{line}");
        assert!(line.contains("10 late commands"), "{line}");
        assert!(line.contains("rate 0.990 (lowest 0.910)"), "{line}");
    }
}
