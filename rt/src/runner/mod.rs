//! The RT thread: OS set-up (SCHED_FIFO, mlockall, stack prefault, CPU affinity), a
//! drift-free absolute-deadline ticker, lateness accounting without allocation, and the
//! loop that moves data between the robot link, the executive and the queues.
//!
//! The robot clocks the loop when connected (each state is answered within its
//! millisecond); with no robot the [`LoopbackLink`] clocks itself with the ticker.

#[allow(unsafe_code)]
mod os;

mod io;
mod links;
mod loop_body;
mod ticker;

pub use io::{queues, HostQueues, RtIo, Telemetry, RECORD_QUEUE};
pub use links::{IdealRobot, LinkError, LoopbackLink, RobotLink};
pub use loop_body::{loop_once, run, LoopStats, MAX_INTENTS_PER_TICK};
pub use os::{setup_current_thread, RtGrant, RtSettings};
pub use ticker::{Histogram, Ticker};

/// Kept at its old path; the one implementation lives in [`crate::time`].
pub use crate::time::monotonic_now;
