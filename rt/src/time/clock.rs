//! The clock trait every layer reads time through.

use std::sync::Arc;

use super::{Duration, Instant};

/// A source of monotonic time that can also wait for it.
///
/// Code that reads time or sleeps takes a clock instead of calling the OS, so the same code
/// runs against [`MonotonicClock`](super::MonotonicClock) in production and against a
/// [`SimClock`](super::SimClock) in simulations and tests, where time moves only when the
/// driver says so.
pub trait Clock: Send + Sync {
    /// Never earlier than a previous `now` on the same clock.
    fn now(&self) -> Instant;

    /// Block until `now() >= t`. Returns at once when `t` is already past.
    fn sleep_until(&self, t: Instant);

    /// Relative sleep, for callers that do not keep a schedule. Periodic work should sleep
    /// to absolute deadlines instead (see [`Schedule`](super::Schedule)) so waits do not
    /// add up their wake-up latencies.
    fn sleep(&self, d: Duration) {
        self.sleep_until(self.now() + d);
    }

    /// The instant `d` from now: a timeout to compare later `now()`s against.
    fn deadline(&self, d: Duration) -> Instant {
        self.now() + d
    }

    /// Time since `earlier`, zero if `earlier` is a stamp from the future.
    fn since(&self, earlier: Instant) -> Duration {
        self.now().saturating_since(earlier)
    }
}

/// How a clock is handed around threads and layers: one clock, many owners.
pub type SharedClock = Arc<dyn Clock>;

// Let `Arc<dyn Clock>`, `Arc<SimClock>` and `&C` go wherever a `C: Clock` is expected
// (e.g. `Ticker<SharedClock>`), so generic users need no second code path.
impl<C: Clock + ?Sized> Clock for Arc<C> {
    fn now(&self) -> Instant {
        (**self).now()
    }
    fn sleep_until(&self, t: Instant) {
        (**self).sleep_until(t)
    }
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now(&self) -> Instant {
        (**self).now()
    }
    fn sleep_until(&self, t: Instant) {
        (**self).sleep_until(t)
    }
}
