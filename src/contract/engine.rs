//! The seam between the service shell and the real-time executive.
//!
//! `dgui run` calls `RtEngine::start` FIRST — before the tokio runtime exists — so the
//! engine can create its thread, lock memory and switch that thread to SCHED_FIFO without
//! any runtime thread inheriting the policy. Everything after that talks to the RT side
//! only through `Health` (atomics) and the command queue.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::Arc;

use dgui_rt::health::Health;
use dgui_rt::intent::Action;

use crate::config::Config;

/// Mode commands from the control socket (Arm, Disarm, Pause, Resume, ResetEStop). A bounded
/// std channel: `try_recv` on it is lock-free and does not allocate, so the RT thread may
/// drain it every tick (or forward it into its own queue).
pub type CommandRx = Receiver<Action>;

/// Depth of the command queue: a caregiver cannot type faster than the RT loop drains it.
pub const COMMAND_QUEUE_DEPTH: usize = 16;

pub trait RtEngine: Send {
    fn name(&self) -> &'static str;

    /// Creates the RT thread (and whatever it owns: robot link, executive), locks memory,
    /// sets its scheduling, and returns once the thread runs. Must not block for long: the
    /// supervisor waits for `health.heartbeat` to move before telling systemd READY=1.
    fn start(
        &mut self,
        cfg: &Config,
        health: Arc<Health>,
        commands: CommandRx,
    ) -> anyhow::Result<Box<dyn RtHandle>>;

    /// Test hooks (stall the loop, …); `None` for a real engine.
    fn debug(&self) -> Option<Arc<dyn DebugControl>> {
        None
    }
}

pub trait RtHandle: Send {
    /// Asks the loop to bring the arm to rest and leave; returns at once.
    fn request_stop(&self);
    /// Waits for the RT thread to finish. `dgui run` calls it from a helper thread and gives
    /// up after its shutdown budget.
    fn join(self: Box<Self>) -> anyhow::Result<()>;
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum CommandError {
    /// The RT side has not drained the queue: it is stalled or gone.
    QueueFull,
    /// The RT side dropped its receiver.
    Disconnected,
}

impl CommandError {
    pub fn message(self) -> &'static str {
        match self {
            CommandError::QueueFull => "command queue full: the RT loop is not draining it",
            CommandError::Disconnected => "the RT loop is not running",
        }
    }
}

/// Where the control socket delivers commands. Implemented for the std bounded sender; a
/// closure works too, so the executive may bring its own queue.
pub trait CommandSink: Send + Sync {
    fn send(&self, action: Action) -> Result<(), CommandError>;
}

impl CommandSink for SyncSender<Action> {
    fn send(&self, action: Action) -> Result<(), CommandError> {
        self.try_send(action).map_err(|e| match e {
            TrySendError::Full(_) => CommandError::QueueFull,
            TrySendError::Disconnected(_) => CommandError::Disconnected,
        })
    }
}

impl<F> CommandSink for F
where
    F: Fn(Action) -> Result<(), CommandError> + Send + Sync,
{
    fn send(&self, action: Action) -> Result<(), CommandError> {
        self(action)
    }
}

/// `debug <what>` requests on the control socket, answered only by test engines.
pub trait DebugControl: Send + Sync {
    fn debug(&self, what: &str) -> Result<String, String>;
}
