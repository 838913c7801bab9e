//! From the vision side to the outputs. [`EventTx::send`] never blocks (a full inbox
//! drops and counts); the dispatcher runs on a plain thread of its own and, per
//! delivery, asks each output's gate, records the decisions and hands the activation
//! over — MQTT publishes and command spawns both return at once.

use std::collections::BTreeMap;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::mode::Mode;
use dgui_rt::time::Instant;

use super::command::CommandOutput;
use super::config::{EventsConfig, OutputKind};
use super::counters::EventCounters;
use super::gate::{Decision, Gate};
use super::mqtt::MqttOutput;
use super::record::{Line, Recorder};
use super::EventActivation;

/// One activation as the vision side hands it over; `confirmed` marks the second copy,
/// sent when the confirm switch released it (for the outputs that wait for it).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Delivery {
    pub ev: EventActivation,
    pub confirmed: bool,
}

/// The vision side's end: cloneable, never blocks.
#[derive(Clone)]
pub struct EventTx {
    tx: SyncSender<Delivery>,
}

impl EventTx {
    /// False when the dispatcher's inbox is full (the caller counts the drop); a
    /// dispatcher that is gone (no outputs, service stopping) takes it silently.
    pub fn send(&self, ev: EventActivation, confirmed: bool) -> bool {
        match self.tx.try_send(Delivery { ev, confirmed }) {
            Ok(()) | Err(TrySendError::Disconnected(_)) => true,
            Err(TrySendError::Full(_)) => false,
        }
    }
}

pub type EventRx = Receiver<Delivery>;

/// Deliveries the vision side may have outstanding: a human's looks are far slower
/// than one dispatcher turn, so a full inbox means the dispatcher is stuck.
pub const INBOX: usize = 64;

pub fn channel(depth: usize) -> (EventTx, EventRx) {
    let (tx, rx) = sync_channel(depth.max(1));
    (EventTx { tx }, rx)
}

pub enum Output {
    Mqtt(MqttOutput),
    Command(CommandOutput),
}

pub struct Dispatcher {
    outputs: Vec<(String, Gate, Output)>,
    record: Option<Recorder>,
    counters: Arc<EventCounters>,
}

impl Dispatcher {
    /// Starts the outputs `cfg` names (MQTT tasks on `rt`). `known`: the event names the
    /// layout defines, announced to Home Assistant at connect.
    pub fn start(
        cfg: &EventsConfig,
        known: &[String],
        counters: Arc<EventCounters>,
        shutdown: tokio::sync::watch::Receiver<bool>,
        rt: &tokio::runtime::Handle,
    ) -> anyhow::Result<(Dispatcher, Vec<tokio::task::JoinHandle<()>>)> {
        let mut outputs = Vec::new();
        let mut tasks = Vec::new();
        for o in &cfg.outputs {
            let out = match &o.kind {
                OutputKind::Mqtt(m) => {
                    let mut names: Vec<String> = if o.events.is_empty() {
                        known.to_vec()
                    } else {
                        o.events.clone()
                    };
                    names.dedup();
                    let (out, t) = MqttOutput::spawn(
                        m,
                        &names,
                        cfg.queue,
                        counters.clone(),
                        shutdown.clone(),
                        rt,
                    );
                    tasks.push(t);
                    Output::Mqtt(out)
                }
                OutputKind::Command(c) => Output::Command(CommandOutput::new(c)),
            };
            outputs.push((o.name.clone(), Gate::new(o), out));
        }
        let record = match &cfg.record {
            Some(p) => Some(Recorder::create(p)?),
            None => None,
        };
        Ok((
            Dispatcher {
                outputs,
                record,
                counters,
            },
            tasks,
        ))
    }

    /// One delivery in `mode` at `now` (the command runner's clock; the gates use the
    /// activation's own stamp).
    pub fn handle(&mut self, d: &Delivery, mode: Mode, now: Instant) {
        let c = &*self.counters;
        let mut decisions = BTreeMap::new();
        for (name, gate, out) in &mut self.outputs {
            let dec = gate.decide(&d.ev, mode, d.confirmed);
            let mut word = dec.name().to_string();
            match dec {
                Decision::Send => {
                    let ok = match out {
                        Output::Mqtt(m) => m.publish(&d.ev.event).is_ok(),
                        Output::Command(cmd) => {
                            cmd.fire(&d.ev, now, c);
                            true
                        }
                    };
                    if ok {
                        EventCounters::add(&c.sent, 1);
                    } else {
                        EventCounters::add(&c.dropped_full, 1);
                        word.push_str("-dropped");
                    }
                }
                Decision::RateLimited => EventCounters::add(&c.rate_limited, 1),
                Decision::Disarmed | Decision::EStop => EventCounters::add(&c.mode_refused, 1),
                Decision::NotListed | Decision::NotThisPass => {}
            }
            decisions.insert(name.clone(), word);
        }
        let line = Line {
            at_ns: d.ev.at_ns,
            event: d.ev.event.clone(),
            button: d.ev.button_id.clone(),
            label: d.ev.label.clone(),
            confirmed: d.confirmed,
            mode: mode.code(),
            outputs: decisions,
        };
        tracing::info!(
            "event {} (button {}{}) in {}: {}",
            line.event,
            line.button,
            if d.confirmed { ", confirmed" } else { "" },
            mode.name(),
            line.outputs
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(r) = &mut self.record {
            r.write(&line);
        }
    }

    /// Reaps command runs; call every loop turn.
    pub fn poll(&mut self, now: Instant) {
        for (_, _, out) in &mut self.outputs {
            if let Output::Command(c) = out {
                c.poll(now, &self.counters);
            }
        }
    }

    pub fn outputs(&self) -> impl Iterator<Item = (&str, &Output)> {
        self.outputs.iter().map(|(n, _, o)| (n.as_str(), o))
    }

    /// Drains `rx` until `stop()` says so or every sender is gone. `mode` and `now` are
    /// read per delivery.
    pub fn run(
        &mut self,
        rx: &EventRx,
        mode: &dyn Fn() -> Mode,
        now: &dyn Fn() -> Instant,
        stop: &dyn Fn() -> bool,
    ) {
        while !stop() {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(d) => self.handle(&d, mode(), now()),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            self.poll(now());
        }
    }
}
