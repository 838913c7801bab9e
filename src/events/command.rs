//! The command output: the integrator's program, run through the same bounded,
//! shell-less runner as the button lights (`feedback::lights`), as
//! `PROGRAM event NAME BUTTON [LABEL]`. Nothing in an event name is ever interpreted.

use std::time::Duration;

use dgui_rt::time::Instant;

use super::config::CommandConfig;
use super::counters::EventCounters;
use super::EventActivation;
use crate::feedback::lights::{LightStats, Lights};

pub fn args(ev: &EventActivation) -> Vec<String> {
    let mut v = vec!["event".into(), ev.event.clone(), ev.button_id.clone()];
    if let Some(l) = &ev.label {
        v.push(l.clone());
    }
    v
}

pub struct CommandOutput {
    runner: Lights,
    /// Failures already added to the shared counters.
    counted: u64,
}

impl CommandOutput {
    pub fn new(c: &CommandConfig) -> Self {
        CommandOutput {
            runner: Lights::new(&c.program, Duration::from_millis(c.timeout_ms)),
            counted: 0,
        }
    }

    pub fn fire(&mut self, ev: &EventActivation, now: Instant, counters: &EventCounters) {
        self.runner.fire_args(&args(ev), now);
        self.update(counters);
    }

    /// Reaps finished runs, kills overdue ones; call every loop turn.
    pub fn poll(&mut self, now: Instant, counters: &EventCounters) {
        self.runner.reap(now);
        self.update(counters);
    }

    fn update(&mut self, counters: &EventCounters) {
        let s = &self.runner.stats;
        let failed = s.exited_failed + s.killed + s.skipped;
        if failed > self.counted {
            EventCounters::add(&counters.command_failed, failed - self.counted);
            self.counted = failed;
        }
    }

    pub fn stats(&self) -> &LightStats {
        &self.runner.stats
    }

    pub fn running(&self) -> usize {
        self.runner.running()
    }
}
