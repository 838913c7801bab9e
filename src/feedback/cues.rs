//! What the user is told, and how producers hand it over. The producers are the vision
//! pipeline (a button fired, an action the mode refused) and the mode poller; neither may
//! ever wait on feedback, so the channel is bounded and a full channel drops and counts.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;

use dgui_rt::mode::{EStopReason, Mode};

use super::config::FeedbackCue;

/// How a D-GUI button fired.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum ActivationKind {
    /// Rising edge of a discrete button (gripper open/close, arm, reset): fired once.
    Discrete,
    /// A continuous (motion) button crossed a_on: motion starts.
    ContinuousStart,
}

impl ActivationKind {
    pub fn name(self) -> &'static str {
        match self {
            ActivationKind::Discrete => "discrete",
            ActivationKind::ContinuousStart => "continuous",
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Cue {
    /// `button` is the layout's button index (the vision side's numbering).
    Activation {
        button: u16,
        kind: ActivationKind,
    },
    ModeChanged {
        from: Mode,
        to: Mode,
    },
    EStop(EStopReason),
    /// The user asked for an action the current mode does not allow (e.g. motion while
    /// disarmed): without a cue the user cannot tell "refused" from "not seen".
    Refused,
    /// An action waits for the external confirm switch.
    ConfirmPending,
    /// The external switch confirmed it.
    Confirmed,
}

impl Cue {
    /// The config's name for the family this cue belongs to (`[feedback] cues = [...]`).
    pub fn class(&self) -> FeedbackCue {
        match self {
            Cue::Activation { .. } => FeedbackCue::Activation,
            Cue::ModeChanged { .. } => FeedbackCue::Mode,
            Cue::EStop(_) => FeedbackCue::EStop,
            Cue::Refused => FeedbackCue::Refused,
            Cue::ConfirmPending | Cue::Confirmed => FeedbackCue::Confirm,
        }
    }
    pub fn is_estop(&self) -> bool {
        matches!(self, Cue::EStop(_))
    }
}

/// Cues producers could not hand over because the consumer lagged.
#[derive(Debug, Default)]
pub struct CueCounters {
    pub dropped_full: AtomicU64,
    pub dropped_closed: AtomicU64,
}

/// The producers' end. Cloning is cheap; `send` never blocks.
#[derive(Clone, Debug)]
pub struct CueTx {
    tx: SyncSender<Cue>,
    counters: Arc<CueCounters>,
}

/// Why a cue was not queued. Either way it is counted and the producer carries on.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum SendError {
    Full,
    Closed,
}

impl CueTx {
    pub fn send(&self, cue: Cue) -> Result<(), SendError> {
        match self.tx.try_send(cue) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => {
                self.counters.dropped_full.fetch_add(1, Ordering::Relaxed);
                Err(SendError::Full)
            }
            Err(TrySendError::Disconnected(_)) => {
                self.counters.dropped_closed.fetch_add(1, Ordering::Relaxed);
                Err(SendError::Closed)
            }
        }
    }
    pub fn dropped(&self) -> u64 {
        self.counters.dropped_full.load(Ordering::Relaxed)
            + self.counters.dropped_closed.load(Ordering::Relaxed)
    }
}

/// The feedback loop's end.
#[derive(Debug)]
pub struct CueRx {
    rx: Receiver<Cue>,
    counters: Arc<CueCounters>,
    closed: bool,
}

impl CueRx {
    /// The next queued cue, if any. After every sender is gone this keeps returning
    /// `None` (the mode poller still works without producers).
    pub fn try_recv(&mut self) -> Option<Cue> {
        if self.closed {
            return None;
        }
        match self.rx.try_recv() {
            Ok(c) => Some(c),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.closed = true;
                None
            }
        }
    }
    pub fn counters(&self) -> &Arc<CueCounters> {
        &self.counters
    }
}

/// A bounded cue channel holding at most `capacity` (≥ 1) cues.
pub fn channel(capacity: usize) -> (CueTx, CueRx) {
    let (tx, rx) = mpsc::sync_channel(capacity.max(1));
    let counters = Arc::new(CueCounters::default());
    (
        CueTx {
            tx,
            counters: counters.clone(),
        },
        CueRx {
            rx,
            counters,
            closed: false,
        },
    )
}

/// Turns polled modes into cues. The executive's mode is sampled (≈50 Hz), so a mode that
/// lasted less than one poll period can be missed; the e-stop latches until a deliberate
/// reset, so it never is.
#[derive(Clone, Debug, Default)]
pub struct ModeWatcher {
    last: Option<Mode>,
}

impl ModeWatcher {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn step(&mut self, mode: Mode) -> Option<Cue> {
        let prev = self.last.replace(mode);
        match (prev, mode) {
            // Boot: the executive starts Disarmed, nothing changed for the user. A service
            // restarted into a latched e-stop must say so, though.
            (None, Mode::EStop(r)) => Some(Cue::EStop(r)),
            (None, _) => None,
            (Some(p), m) if p == m => None,
            // Entering the e-stop, or the latched reason changing: always the alarm.
            (Some(_), Mode::EStop(r)) => Some(Cue::EStop(r)),
            (Some(from), to) => Some(Cue::ModeChanged { from, to }),
        }
    }

    pub fn last(&self) -> Option<Mode> {
        self.last
    }
}
