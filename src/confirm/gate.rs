//! The confirm gate: a discrete action chosen by gaze waits for an external switch press
//! before it is released (the Midas-touch remedy: looking alone never acts). Sans-IO —
//! every input carries its time, nothing here reads a clock.
//!
//! Ordering rules, on the executive's timeline:
//! - the look comes first: a press confirms a pending action only if it happened strictly
//!   *after* the look (`press > look`). A press stamped at the very same microsecond is
//!   treated as "before" — the two stamps come from different threads, so equality says
//!   nothing about order, and the safe reading is "not confirmed";
//! - the window is closed at its end: `press − look ≤ window` confirms; `poll(now)` expires
//!   the pending action once `now − look > window`;
//! - only the latest look counts: any newer action replaces the pending one;
//! - stops never wait: `Pause`, `Disarm`, `Stop` and `TogglePause` (which pauses an armed
//!   arm, and the gate cannot know the mode) pass at once and cancel whatever is pending,
//!   so a press after a stop can never release an action chosen before it.

use dgui_rt::intent::Action;
use dgui_rt::time::{Duration, Instant};

/// Every action variant, in declaration order (the bit index of [`ActionSet`]); the ones
/// with a payload stand for all their values.
pub const ALL_ACTIONS: [Action; 19] = [
    Action::None,
    Action::GripperOpen,
    Action::GripperClose,
    Action::Arm,
    Action::Disarm,
    Action::Pause,
    Action::Resume,
    Action::TogglePause,
    Action::ResetEStop,
    Action::SpeedSlow,
    Action::SpeedNormal,
    Action::SpeedFast,
    Action::SpeedToggle,
    Action::Home,
    Action::MoveTo([0; 3]),
    Action::Stop,
    Action::Macro(0),
    Action::EStop,
    Action::CaregiverReset,
];

/// A set of actions as a bitmask over the `Action` variants.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct ActionSet(u32);

impl ActionSet {
    pub const EMPTY: ActionSet = ActionSet(0);

    const fn bit(a: Action) -> u32 {
        1 << a.code()
    }

    /// Every action that may wait for a switch: all but `None` and the stops.
    pub const fn confirmable() -> Self {
        let mut m = 0u32;
        let mut i = 0;
        while i < ALL_ACTIONS.len() {
            let a = ALL_ACTIONS[i];
            if !matches!(a, Action::None) && !a.is_stop() {
                m |= Self::bit(a);
            }
            i += 1;
        }
        ActionSet(m)
    }

    pub fn from_actions(list: &[Action]) -> Self {
        list.iter().fold(Self::EMPTY, |s, a| s.with(*a))
    }

    #[must_use]
    pub const fn with(self, a: Action) -> Self {
        ActionSet(self.0 | Self::bit(a))
    }

    pub const fn contains(self, a: Action) -> bool {
        self.0 & Self::bit(a) != 0
    }

    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    pub fn iter(self) -> impl Iterator<Item = Action> {
        ALL_ACTIONS.into_iter().filter(move |a| self.contains(*a))
    }
}

/// What the gate needs to know. The service section (`[confirm]`) builds it.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct GateConfig {
    /// How long after the look a press still confirms.
    pub window: Duration,
    /// Which actions wait for a press. `None` and stops in here are ignored: they never wait.
    pub actions: ActionSet,
}

impl Default for GateConfig {
    fn default() -> Self {
        GateConfig {
            window: Duration::from_millis(3000),
            actions: ActionSet::confirmable(),
        }
    }
}

impl GateConfig {
    pub fn needs(&self, a: Action) -> bool {
        !matches!(a, Action::None) && !a.is_stop() && self.actions.contains(a)
    }
}

/// An action waiting for its press.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Pending {
    pub action: Action,
    /// When the look fired it.
    pub since: Instant,
}

/// What happened to presses and pending actions, for status and logs.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct GateCounters {
    /// Pending actions released by a press.
    pub confirmed: u64,
    /// Pending actions whose window closed without a press.
    pub expired: u64,
    /// Pending actions replaced by a newer look before any press.
    pub replaced: u64,
    /// Pending actions dropped because a stop passed.
    pub cancelled: u64,
    /// Presses that released nothing: nothing pending, or pressed before the look.
    pub stray_presses: u64,
}

#[derive(Clone, Debug, Default)]
pub struct Gate {
    cfg: GateConfig,
    pending: Option<Pending>,
    counters: GateCounters,
}

impl Gate {
    pub fn new(cfg: GateConfig) -> Self {
        Gate {
            cfg,
            pending: None,
            counters: GateCounters::default(),
        }
    }

    pub fn config(&self) -> &GateConfig {
        &self.cfg
    }

    pub fn pending(&self) -> Option<Pending> {
        self.pending
    }

    pub fn counters(&self) -> GateCounters {
        self.counters
    }

    /// An action the gaze pipeline emitted at `now`: returned at once if it needs no press,
    /// otherwise held until [`Gate::on_switch`] (and `None` is returned).
    pub fn on_action(&mut self, a: Action, now: Instant) -> Option<Action> {
        if matches!(a, Action::None) {
            return None;
        }
        if a.is_stop() {
            if self.pending.take().is_some() {
                self.counters.cancelled += 1;
            }
            return Some(a);
        }
        // A newer look supersedes the older one even when it passes straight through: a
        // press confirms only the user's most recent choice.
        if self.pending.take().is_some() {
            self.counters.replaced += 1;
        }
        if !self.cfg.needs(a) {
            return Some(a);
        }
        self.pending = Some(Pending {
            action: a,
            since: now,
        });
        None
    }

    /// A switch press at `now`: releases the pending action if the press came after its
    /// look and within the window. At most one action per press; never an action by itself.
    pub fn on_switch(&mut self, now: Instant) -> Option<Action> {
        match self.pending {
            Some(p) if now > p.since && now.saturating_since(p.since) <= self.cfg.window => {
                self.pending = None;
                self.counters.confirmed += 1;
                Some(p.action)
            }
            Some(p) if now > p.since => {
                // Pressed after the window closed but before a poll noticed: it expired.
                self.pending = None;
                self.counters.expired += 1;
                self.counters.stray_presses += 1;
                None
            }
            _ => {
                self.counters.stray_presses += 1;
                None
            }
        }
    }

    /// A newer look at something this gate does not hold (an environment button waiting
    /// for the switch) supersedes the pending action.
    pub fn supersede(&mut self) {
        if self.pending.take().is_some() {
            self.counters.replaced += 1;
        }
    }

    /// Expires the pending action once its window has closed.
    pub fn poll(&mut self, now: Instant) {
        if let Some(p) = self.pending {
            if now.saturating_since(p.since) > self.cfg.window {
                self.pending = None;
                self.counters.expired += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(x: u64) -> Instant {
        Instant::from_millis(x)
    }

    #[test]
    fn default_set_is_everything_but_none_and_stops() {
        let s = ActionSet::confirmable();
        let listed: Vec<Action> = s.iter().collect();
        assert_eq!(
            listed,
            [
                Action::GripperOpen,
                Action::GripperClose,
                Action::Arm,
                Action::Resume,
                Action::ResetEStop,
                Action::SpeedSlow,
                Action::SpeedNormal,
                Action::SpeedFast,
                Action::SpeedToggle,
                Action::Home,
                Action::MoveTo([0; 3]),
                Action::Macro(0),
                // `estop` is a stop: never listed, never waits for the switch.
                Action::CaregiverReset,
            ]
        );
    }

    #[test]
    fn press_in_window_releases_once() {
        let mut g = Gate::new(GateConfig::default());
        assert_eq!(g.on_action(Action::GripperClose, ms(100)), None);
        assert_eq!(g.pending().map(|p| p.action), Some(Action::GripperClose));
        assert_eq!(g.on_switch(ms(3100)), Some(Action::GripperClose));
        assert_eq!(g.on_switch(ms(3101)), None);
        assert_eq!(g.counters().confirmed, 1);
        assert_eq!(g.counters().stray_presses, 1);
    }

    #[test]
    fn press_at_the_look_instant_or_before_does_not_confirm() {
        let mut g = Gate::new(GateConfig::default());
        g.on_action(Action::Arm, ms(500));
        assert_eq!(g.on_switch(ms(400)), None);
        assert_eq!(g.on_switch(ms(500)), None);
        assert_eq!(g.pending().map(|p| p.action), Some(Action::Arm));
        assert_eq!(
            g.on_switch(Instant::from_micros(500_001)),
            Some(Action::Arm)
        );
    }

    #[test]
    fn window_expires_on_poll_and_late_press_does_nothing() {
        let mut g = Gate::new(GateConfig::default());
        g.on_action(Action::GripperOpen, ms(0));
        g.poll(ms(3000));
        assert!(g.pending().is_some(), "the window's end still confirms");
        g.poll(Instant::from_micros(3_000_001));
        assert!(g.pending().is_none());
        assert_eq!(g.on_switch(ms(3001)), None);
        assert_eq!(g.counters().expired, 1);
    }

    #[test]
    fn late_press_before_poll_expires_instead_of_confirming() {
        let mut g = Gate::new(GateConfig::default());
        g.on_action(Action::GripperOpen, ms(0));
        assert_eq!(g.on_switch(ms(3001)), None);
        assert!(g.pending().is_none());
        assert_eq!(g.counters().expired, 1);
    }

    #[test]
    fn stops_pass_at_once_and_cancel_the_pending_action() {
        let mut g = Gate::new(GateConfig {
            window: Duration::from_millis(3000),
            actions: ActionSet::from_actions(&ALL_ACTIONS),
        });
        g.on_action(Action::GripperClose, ms(0));
        assert_eq!(g.on_action(Action::Pause, ms(10)), Some(Action::Pause));
        assert_eq!(g.on_switch(ms(20)), None);
        for stop in [Action::Disarm, Action::TogglePause] {
            assert_eq!(g.on_action(stop, ms(30)), Some(stop));
        }
        assert_eq!(g.counters().cancelled, 1);
    }

    #[test]
    fn newer_look_replaces_older_pending() {
        let mut g = Gate::new(GateConfig::default());
        g.on_action(Action::GripperOpen, ms(0));
        g.on_action(Action::GripperClose, ms(50));
        assert_eq!(g.on_switch(ms(60)), Some(Action::GripperClose));
        assert_eq!(g.counters().replaced, 1);
    }

    #[test]
    fn unlisted_actions_pass_through() {
        let mut g = Gate::new(GateConfig {
            window: Duration::from_millis(1000),
            actions: ActionSet::EMPTY.with(Action::Arm),
        });
        assert_eq!(
            g.on_action(Action::GripperOpen, ms(0)),
            Some(Action::GripperOpen)
        );
        assert_eq!(g.on_action(Action::None, ms(0)), None);
        assert_eq!(g.on_action(Action::Arm, ms(0)), None);
        assert_eq!(
            g.on_action(Action::GripperOpen, ms(1)),
            Some(Action::GripperOpen)
        );
        assert_eq!(g.on_switch(ms(2)), None, "the newer look replaced Arm");
    }
}
