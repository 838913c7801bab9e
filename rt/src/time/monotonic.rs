//! The real clock: CLOCK_MONOTONIC, read and slept on through libc.
//!
//! This is the only place the crate reads the OS clock. It allocates and locks nothing,
//! so the RT thread may use it.

use super::{Clock, Instant};

/// CLOCK_MONOTONIC as [`MonotonicClock`]; zero-sized, so it costs nothing to copy.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct MonotonicClock;

/// CLOCK_MONOTONIC in µs: the local timeline everything in dgui stamps with, and the
/// clock the RT loop's `clock_nanosleep` deadlines are on.
pub fn monotonic_now() -> Instant {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes only into the timespec we own; CLOCK_MONOTONIC always
    // exists on Linux, so the call cannot fail and leave it unset.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    Instant::from_micros(ts.tv_sec as u64 * 1_000_000 + ts.tv_nsec as u64 / 1000)
}

/// Sleep to an absolute CLOCK_MONOTONIC time. Absolute, so a signal or a late wake-up never
/// stretches the schedule: a retry after EINTR aims at the same instant.
fn sleep_until_monotonic(t: Instant) {
    let us = t.as_micros();
    let ts = libc::timespec {
        // u64::MAX µs is ≈1.8e13 s, well inside time_t: "forever" stays a valid timespec.
        tv_sec: (us / 1_000_000) as libc::time_t,
        tv_nsec: ((us % 1_000_000) * 1000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid, normalised timespec on our stack; the remaining-time
        // pointer may be null with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            break;
        }
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Instant {
        monotonic_now()
    }
    fn sleep_until(&self, t: Instant) {
        sleep_until_monotonic(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::Duration;

    #[test]
    fn never_runs_backwards() {
        let mut last = monotonic_now();
        for _ in 0..10_000 {
            let t = MonotonicClock.now();
            assert!(t >= last);
            last = t;
        }
    }

    #[test]
    fn sleeps_to_an_absolute_deadline() {
        let c = MonotonicClock;
        let d = c.deadline(Duration::from_millis(3));
        c.sleep_until(d);
        assert!(c.now() >= d);
    }

    #[test]
    fn a_deadline_in_the_past_returns_at_once() {
        let c = MonotonicClock;
        let t0 = std::time::Instant::now();
        c.sleep_until(Instant::ZERO);
        c.sleep_until(c.now().saturating_sub(Duration::from_secs(1)));
        // Generous: a loaded 2-core VM can stall a thread for milliseconds.
        assert!(t0.elapsed() < std::time::Duration::from_millis(500));
    }
}
