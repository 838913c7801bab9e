//! Drift-free periodic deadlines, sans-IO: the arithmetic of a ticker without the sleeping,
//! so the RT ticker, a shell loop on any [`Clock`](super::Clock) and a test all share it.

use super::{Duration, Instant};

/// Deadlines on the grid `start + k·period`.
///
/// Each deadline is the previous one plus the period, never "wake-up time plus period", so
/// late wake-ups do not accumulate into drift. When a wake-up is so late that later
/// deadlines have passed too, those are skipped (and counted) instead of being run in a
/// burst to catch up: a control loop wants the newest tick, not a backlog.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Schedule {
    period: Duration,
    next: Instant,
}

/// One wake-up, accounted.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Tick {
    /// The grid deadline this wake-up served.
    pub deadline: Instant,
    /// How long after `deadline` the wake-up came.
    pub lateness: Duration,
    /// Grid deadlines after `deadline` that had already passed and will not be served.
    pub skipped: u64,
}

impl Schedule {
    /// First deadline one period after `start`. A zero period is taken as 1 µs: a ticker
    /// that never advances would spin.
    pub fn new(start: Instant, period: Duration) -> Self {
        let period = period.max(Duration::from_micros(1));
        Schedule {
            period,
            next: start + period,
        }
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    /// The deadline to sleep until.
    pub fn deadline(&self) -> Instant {
        self.next
    }

    /// Account a wake-up at `now` for [`Schedule::deadline`] and move to the next grid
    /// deadline not yet passed (one due exactly at `now` still counts as not passed).
    pub fn on_wake(&mut self, now: Instant) -> Tick {
        let deadline = self.next;
        let lateness = now.saturating_since(deadline);
        let p = self.period.as_micros();
        // Deadlines deadline + k·p with k ≥ 1 that lie strictly before `now`.
        let skipped = lateness.as_micros().saturating_sub(1) / p;
        self.next = deadline + Duration::from_micros(p.saturating_mul(skipped + 1));
        Tick {
            deadline,
            lateness,
            skipped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jittery_wake_ups_stay_on_the_grid() {
        let start = Instant::from_micros(123);
        let p = Duration::from_millis(1);
        let mut s = Schedule::new(start, p);
        // Deterministic jitter up to 0.9 periods: never enough to skip.
        let mut x = 1u64;
        for k in 1..=10_000u64 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let jitter = Duration::from_micros((x >> 33) % 900);
            let grid = start + Duration::from_micros(k * 1000);
            assert_eq!(s.deadline(), grid);
            let t = s.on_wake(grid + jitter);
            assert_eq!(t.deadline, grid);
            assert_eq!(t.lateness, jitter);
            assert_eq!(t.skipped, 0);
        }
        assert_eq!(s.deadline(), start + Duration::from_micros(10_001 * 1000));
    }

    #[test]
    fn a_long_stall_skips_missed_deadlines_and_keeps_the_phase() {
        let mut s = Schedule::new(Instant::ZERO, Duration::from_millis(1));
        // Woke 3.5 periods late for the 1 ms deadline: 2, 3 and 4 ms have passed.
        let t = s.on_wake(Instant::from_micros(4_500));
        assert_eq!(t.lateness, Duration::from_micros(3_500));
        assert_eq!(t.skipped, 3);
        assert_eq!(s.deadline(), Instant::from_millis(5));
    }

    #[test]
    fn a_deadline_due_exactly_now_is_not_skipped() {
        let mut s = Schedule::new(Instant::ZERO, Duration::from_millis(1));
        let t = s.on_wake(Instant::from_millis(2));
        assert_eq!((t.lateness, t.skipped), (Duration::from_millis(1), 0));
        assert_eq!(s.deadline(), Instant::from_millis(2));
    }

    #[test]
    fn early_wake_up_is_not_late() {
        let mut s = Schedule::new(Instant::ZERO, Duration::from_millis(1));
        let t = s.on_wake(Instant::from_micros(10));
        assert_eq!((t.lateness, t.skipped), (Duration::ZERO, 0));
        assert_eq!(s.deadline(), Instant::from_millis(2));
    }

    #[test]
    fn zero_period_still_advances() {
        let mut s = Schedule::new(Instant::ZERO, Duration::ZERO);
        s.on_wake(Instant::ZERO);
        assert!(s.deadline() > Instant::ZERO);
    }
}
