//! Waiting on a [`Clock`] from async code, so the service's timeouts and pacing follow the
//! one clock (CLOCK_MONOTONIC in production, a `SimClock` in tests) without blocking a
//! runtime thread in `Clock::sleep_until`.
//!
//! The wait itself is a tokio timer for the time the clock says is left, cut into slices of
//! at most [`SLICE`], after each of which the clock is read again: on CLOCK_MONOTONIC (the
//! timeline tokio's timers run on too) that ends exactly when a plain tokio sleep would; on
//! a simulated clock it ends within a slice of real time after the simulation passed the
//! deadline.

use std::future::Future;

use dgui_rt::time::{Clock, Duration, Instant};

/// Longest real-time nap between two readings of the clock.
pub const SLICE: std::time::Duration = std::time::Duration::from_millis(50);

/// Completes once `clock.now() >= t`.
pub async fn sleep_until<C: Clock + ?Sized>(clock: &C, t: Instant) {
    loop {
        let left = t - clock.now();
        if left == Duration::ZERO {
            return;
        }
        tokio::time::sleep(left.as_std().min(SLICE)).await;
    }
}

/// Completes `d` from now on `clock`.
pub async fn sleep<C: Clock + ?Sized>(clock: &C, d: Duration) {
    sleep_until(clock, clock.deadline(d)).await
}

/// `fut`'s output, or `None` when `clock` reaches `deadline` first (and `fut` is dropped,
/// as with `tokio::time::timeout`).
pub async fn timeout_at<C: Clock + ?Sized, F: Future>(
    clock: &C,
    deadline: Instant,
    fut: F,
) -> Option<F::Output> {
    tokio::select! {
        biased;
        r = fut => Some(r),
        _ = sleep_until(clock, deadline) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::time::SimClock;

    #[test]
    fn a_sim_clock_deadline_fires_on_advance_not_before() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap();
        let clock = SimClock::new();
        let c2 = clock.clone();
        rt.block_on(async move {
            let waiter = tokio::spawn(async move {
                let never = std::future::pending::<()>();
                timeout_at(&c2, Instant::from_millis(30_000), never).await
            });
            tokio::time::sleep(SLICE * 3).await;
            assert!(!waiter.is_finished(), "simulated time has not moved");
            clock.advance(Duration::from_millis(29_999));
            tokio::time::sleep(SLICE * 3).await;
            assert!(!waiter.is_finished(), "1 µs short of the deadline");
            clock.advance(Duration::from_millis(1));
            assert_eq!(waiter.await.unwrap(), None);
        });
    }
}
