//! An environment button's look waiting for the confirm switch (for the outputs that
//! list `confirm = true`): released by a press after the look and within the confirm
//! window, like the gate's actions; a later look replaces it.

use dgui_rt::time::{Duration, Instant};

use super::EventActivation;

#[derive(Clone, Debug, Default)]
pub struct Hold {
    held: Option<(EventActivation, Instant)>,
}

impl Hold {
    pub fn hold(&mut self, ev: EventActivation, now: Instant) {
        self.held = Some((ev, now));
    }

    pub fn clear(&mut self) {
        self.held = None;
    }

    pub fn is_holding(&self) -> bool {
        self.held.is_some()
    }

    /// A press at `t`: the held activation if the press releases it.
    pub fn press(&mut self, t: Instant, window: Duration) -> Option<EventActivation> {
        match &self.held {
            Some((_, since)) if t > *since && t.saturating_since(*since) <= window => {
                self.held.take().map(|(e, _)| e)
            }
            _ => None,
        }
    }

    /// Forgets a look whose window has closed.
    pub fn expire(&mut self, now: Instant, window: Duration) {
        if let Some((_, since)) = &self.held {
            if now.saturating_since(*since) > window {
                self.held = None;
            }
        }
    }
}
