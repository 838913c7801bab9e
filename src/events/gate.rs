//! Whether one output acts on one activation: a pure function of the output's settings,
//! the executive's mode, whether the switch confirmed it, and what this gate let through
//! before (its rate limit). Time is the activation's own stamp, so replaying a recorded
//! sequence of (activation, mode, confirmed) reproduces every decision.

use std::collections::HashMap;

use dgui_rt::mode::Mode;

use super::config::OutputConfig;
use super::EventActivation;

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Decision {
    Send,
    /// The output does not list this event.
    NotListed,
    /// This output waits for the confirm switch (or does not, and this is the confirmed
    /// copy of an activation it already had).
    NotThisPass,
    Disarmed,
    EStop,
    /// The same event went out less than `min_interval_ms` ago.
    RateLimited,
}

impl Decision {
    pub fn name(self) -> &'static str {
        match self {
            Decision::Send => "send",
            Decision::NotListed => "not-listed",
            Decision::NotThisPass => "not-this-pass",
            Decision::Disarmed => "disarmed",
            Decision::EStop => "estop",
            Decision::RateLimited => "rate-limited",
        }
    }

    pub fn from_name(s: &str) -> Option<Decision> {
        [
            Decision::Send,
            Decision::NotListed,
            Decision::NotThisPass,
            Decision::Disarmed,
            Decision::EStop,
            Decision::RateLimited,
        ]
        .into_iter()
        .find(|d| d.name() == s)
    }

    /// Refusals a caregiver may want to know about (the others are configuration).
    pub fn is_refusal(self) -> bool {
        matches!(
            self,
            Decision::Disarmed | Decision::EStop | Decision::RateLimited
        )
    }
}

#[derive(Clone, Debug)]
pub struct Gate {
    events: Vec<String>,
    min_interval_ns: u64,
    when_disarmed: bool,
    when_estop: bool,
    confirm: bool,
    /// When each event last went out.
    last: HashMap<String, u64>,
}

impl Gate {
    pub fn new(o: &OutputConfig) -> Self {
        Gate {
            events: o.events.clone(),
            min_interval_ns: o.min_interval_ms.saturating_mul(1_000_000),
            when_disarmed: o.when_disarmed,
            when_estop: o.when_estop,
            confirm: o.confirm,
            last: HashMap::new(),
        }
    }

    /// `confirmed`: this is the copy the switch released (sent after the plain one).
    pub fn decide(&mut self, ev: &EventActivation, mode: Mode, confirmed: bool) -> Decision {
        if !(self.events.is_empty() || self.events.contains(&ev.event)) {
            return Decision::NotListed;
        }
        if confirmed != self.confirm {
            return Decision::NotThisPass;
        }
        match mode {
            // Retreat is the tail of a contact e-stop: still not the time for a lamp.
            Mode::EStop(_) | Mode::Retreat(_) if !self.when_estop => return Decision::EStop,
            Mode::Disarmed if !self.when_disarmed => return Decision::Disarmed,
            _ => {}
        }
        if let Some(&t) = self.last.get(&ev.event) {
            // A stamp earlier than the last one (clock handed in out of order) is inside
            // the interval too: never let a reordering bypass the limit.
            if ev.at_ns < t.saturating_add(self.min_interval_ns) {
                return Decision::RateLimited;
            }
        }
        self.last.insert(ev.event.clone(), ev.at_ns);
        Decision::Send
    }
}
