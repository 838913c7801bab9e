//! Periodic wake-ups on a [`Clock`] and lateness accounting in fixed storage.

use crate::time::{Clock, Duration, MonotonicClock, Schedule};

/// Drift-free periodic wake-ups: sleeps to the absolute deadlines of a [`Schedule`]
/// (`deadline += period`), skipping ahead when a whole period was missed.
///
/// On the default [`MonotonicClock`] each wait is one `clock_nanosleep` and one
/// `clock_gettime`: no allocation, no lock, fit for the RT thread. On a
/// [`SimClock`](crate::time::SimClock) the same schedule runs on simulated time.
pub struct Ticker<C: Clock = MonotonicClock> {
    clock: C,
    schedule: Schedule,
}

impl Ticker<MonotonicClock> {
    pub fn new(period: Duration) -> Self {
        Ticker::on(MonotonicClock, period)
    }
}

impl<C: Clock> Ticker<C> {
    /// First deadline one period from the clock's now.
    pub fn on(clock: C, period: Duration) -> Self {
        let schedule = Schedule::new(clock.now(), period);
        Ticker { clock, schedule }
    }

    /// Sleep until the next deadline; returns how late we woke (µs).
    pub fn wait(&mut self) -> u64 {
        self.clock.sleep_until(self.schedule.deadline());
        self.schedule.on_wake(self.clock.now()).lateness.as_micros()
    }

    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }
}

/// Lateness histogram in µs with log-spaced buckets; fixed storage.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Histogram {
    /// Bucket k counts values in [edge(k-1), edge(k)); edges 1, 2, 5, 10, 20, 50 … µs.
    pub counts: [u64; 24],
    pub n: u64,
    pub max: u64,
}

impl Histogram {
    pub fn edge(k: usize) -> u64 {
        let base = [1u64, 2, 5];
        base[k % 3] * 10u64.pow((k / 3) as u32)
    }
    pub fn add(&mut self, us: u64) {
        let mut k = 0;
        while k < 23 && us >= Self::edge(k) {
            k += 1;
        }
        self.counts[k] += 1;
        self.n += 1;
        self.max = self.max.max(us);
    }
    /// Upper bucket edge containing quantile `q` (a conservative estimate).
    pub fn quantile(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let want = (q * self.n as f64).ceil() as u64;
        let mut acc = 0;
        for k in 0..24 {
            acc += self.counts[k];
            if acc >= want {
                return Self::edge(k).min(self.max.max(1));
            }
        }
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::{Instant, SimClock};

    #[test]
    fn lateness_on_simulated_time_never_accumulates() {
        let clock = SimClock::new();
        let period = Duration::from_millis(1);
        let n = 2_000u64;
        // Late by k mod 7 × 100 µs on tick k, plus one 3.4-period stall at tick 500.
        let jitter = |k: u64| {
            if k == 500 {
                3_400
            } else {
                (k % 7) * 100
            }
        };
        let driver = {
            let clock = clock.clone();
            std::thread::spawn(move || {
                for k in 1..=n {
                    assert!(clock.wait_for_sleepers(1, std::time::Duration::from_secs(10)));
                    let d = clock.next_wake().unwrap();
                    clock.set(d + Duration::from_micros(jitter(k)));
                }
            })
        };
        let mut t = Ticker::on(clock.clone(), period);
        let mut grid_k = 0u64;
        for k in 1..=n {
            let late = t.wait();
            grid_k += 1;
            // Measured against start + k·period, not against the previous wake-up.
            let woke = clock.now();
            assert_eq!(
                woke,
                Instant::ZERO + Duration::from_micros(grid_k * 1000 + late)
            );
            assert_eq!(late, jitter(k), "tick {k}");
            if k == 500 {
                // 1.4, 2.4 and 3.4 ms past deadlines 501–503: those three are skipped.
                grid_k += 3;
            }
        }
        driver.join().unwrap();
        assert_eq!(
            t.schedule().deadline(),
            Instant::ZERO + Duration::from_micros((grid_k + 1) * 1000)
        );
    }

    #[test]
    fn monotonic_ticker_keeps_its_period() {
        let mut t = Ticker::new(Duration::from_millis(2));
        let start = crate::time::monotonic_now();
        for _ in 0..5 {
            t.wait();
        }
        assert!(crate::time::monotonic_now() - start >= Duration::from_millis(10));
    }
}
