//! Drains the RT thread's telemetry ring on a normal thread: logs mode changes (the RT
//! thread never formats a log line) and counts what the ring overwrote.

use std::time::Duration;

use dgui_rt::mode::Mode;
use dgui_rt::queue::RingRx;
use dgui_rt::runner::Telemetry;
use tokio::task::JoinHandle;

use crate::contract::service_hook::{HookContext, ServiceHook};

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
            while !*ctx.shutdown.borrow() {
                while let Some(t) = rx.pop() {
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
