//! Which cue is heard next. A burst of cues (a gaze sweeping over several buttons, a mode
//! bouncing) must not become a burst of beeps the user cannot follow: at most `max_per_s`
//! cues start in any one-second window, and what arrives meanwhile coalesces into the
//! latest. The e-stop alarm is never held back and is never replaced by a lesser cue.
//! Sans-IO: time comes in as an argument.

use dgui_rt::time::{Duration, Instant};
use std::collections::VecDeque;

use super::cues::Cue;

const WINDOW: Duration = Duration::from_secs(1);

#[derive(Clone, Debug)]
pub struct Gate {
    max_per_s: usize,
    started: VecDeque<Instant>,
    pending: Option<Cue>,
    /// Cues replaced by a later one before they were heard.
    pub coalesced: u64,
}

impl Gate {
    pub fn new(max_per_s: u32) -> Self {
        Gate {
            max_per_s: (max_per_s as usize).max(1),
            started: VecDeque::new(),
            pending: None,
            coalesced: 0,
        }
    }

    pub fn push(&mut self, cue: Cue) {
        match self.pending {
            // Two e-stops: the latest reason is the one that stands.
            Some(p) if p.is_estop() && !cue.is_estop() => self.coalesced += 1,
            Some(_) => {
                self.coalesced += 1;
                self.pending = Some(cue);
            }
            None => self.pending = Some(cue),
        }
    }

    /// The cue to start now, if any.
    pub fn pop(&mut self, now: Instant) -> Option<Cue> {
        while let Some(t) = self.started.front() {
            if now.saturating_since(*t) >= WINDOW {
                self.started.pop_front();
            } else {
                break;
            }
        }
        let cue = self.pending?;
        if !cue.is_estop() && self.started.len() >= self.max_per_s {
            return None;
        }
        self.pending = None;
        self.started.push_back(now);
        Some(cue)
    }

    pub fn pending(&self) -> Option<Cue> {
        self.pending
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::feedback::cues::ActivationKind;
    use dgui_rt::mode::EStopReason;

    fn act(b: u16) -> Cue {
        Cue::Activation {
            button: b,
            kind: ActivationKind::Discrete,
        }
    }

    #[test]
    fn burst_is_limited_per_second_and_coalesces_to_the_latest() {
        let t0 = Instant::from_millis(1_000);
        let mut g = Gate::new(2);
        let mut heard = Vec::new();
        for i in 0..10u16 {
            let now = t0 + Duration::from_millis(50 * u64::from(i));
            g.push(act(i));
            heard.extend(g.pop(now));
        }
        assert_eq!(heard, vec![act(0), act(1)]);
        assert_eq!(g.pending(), Some(act(9)));
        assert_eq!(g.pop(t0 + Duration::from_millis(999)), None);
        assert_eq!(g.pop(t0 + Duration::from_millis(1000)), Some(act(9)));
        assert_eq!(g.coalesced, 7);
    }

    #[test]
    fn estop_is_never_held_back_nor_replaced() {
        let t0 = Instant::from_millis(1_000);
        let mut g = Gate::new(1);
        g.push(act(1));
        assert_eq!(g.pop(t0), Some(act(1)));
        g.push(Cue::EStop(EStopReason::Force));
        g.push(act(2));
        assert_eq!(g.pop(t0), Some(Cue::EStop(EStopReason::Force)));
        g.push(Cue::EStop(EStopReason::Force));
        g.push(Cue::EStop(EStopReason::LinkLoss));
        assert_eq!(g.pop(t0), Some(Cue::EStop(EStopReason::LinkLoss)));
        assert_eq!(g.pop(t0), None);
    }
}
