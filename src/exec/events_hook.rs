//! The "events" service hook: the environment buttons' dispatcher on a blocking thread
//! of its own (command spawns, the record file), the MQTT clients as tasks on the
//! runtime. Reads the executive's mode from `Health` per activation; shares its counters
//! through `VisionHealth::events` so `ctl status` shows them.

use dgui_rt::runner::monotonic_now;
use tokio::task::JoinHandle;

use crate::config::Config;
use crate::contract::service_hook::{HookContext, ServiceHook};
use crate::events::dispatch::{channel, Dispatcher, EventRx, EventTx, INBOX};

pub struct EventsHook {
    rx: EventRx,
}

impl EventsHook {
    /// The hook and the vision side's sender.
    pub fn new() -> (EventsHook, EventTx) {
        let (tx, rx) = channel(INBOX);
        (EventsHook { rx }, tx)
    }
}

/// The event names announced to Home Assistant at connect: the layout's event buttons
/// and every output's list (an event met later is announced on its first use).
pub fn known_events(cfg: &Config) -> Vec<String> {
    let mut v: Vec<String> = cfg
        .events
        .outputs
        .iter()
        .flat_map(|o| o.events.iter().cloned())
        .collect();
    // A layout the vision hook cannot load is its error to report, not ours.
    if let Ok(vc) = super::vision_hook::vision_config(cfg) {
        v.extend(layout_events(&vc.interface));
    }
    v.sort();
    v.dedup();
    v
}

impl ServiceHook for EventsHook {
    fn name(&self) -> &'static str {
        "events"
    }

    fn spawn(self: Box<Self>, ctx: HookContext) -> JoinHandle<anyhow::Result<()>> {
        let rt = tokio::runtime::Handle::current();
        let rx = self.rx;
        tokio::spawn(async move {
            if ctx.config.events.outputs.is_empty() {
                return Ok(());
            }
            let counters = ctx.vision.events.clone();
            let (mut d, tasks) = match Dispatcher::start(
                &ctx.config.events,
                &known_events(&ctx.config),
                counters,
                ctx.shutdown.clone(),
                &rt,
            ) {
                Ok(x) => x,
                Err(e) => {
                    // Said now, not only when the service stops and collects its hooks.
                    tracing::error!("events: outputs not started: {e:#}");
                    return Err(e);
                }
            };
            let health = ctx.health.clone();
            let stop = ctx.shutdown.clone();
            let names: Vec<String> = d.outputs().map(|(n, _)| n.to_string()).collect();
            tracing::info!("events: outputs {}", names.join(", "));
            let t = tokio::task::spawn_blocking(move || {
                d.run(&rx, &|| health.mode(), &monotonic_now, &|| *stop.borrow());
            });
            t.await?;
            for t in tasks {
                let _ = t.await;
            }
            Ok(())
        })
    }
}

/// The event names of a layout's event buttons (the button id when it names none).
pub fn layout_events(iface: &crate::interface::Interface) -> Vec<String> {
    iface
        .buttons
        .iter()
        .filter(|b| b.action.is_event())
        .map(|b| b.event.clone().unwrap_or_else(|| b.id.clone()))
        .collect()
}
