//! Device clock (µs since the glasses booted) → local monotonic timeline, sans-IO.
//!
//! Each datagram gives one observation `local_rx − device_ts` = offset + network delay.
//! The smallest recent observation is the best offset estimate (delay is never negative).
//! A two-window minimum follows the slow drift between the two crystals (tens of ppm)
//! without forgetting the estimate all at once.
//!
//! Nothing on the wire is trusted on its own (issue 18): one datagram stamped in the
//! future once pulled the minimum back and made every honest sample look stale for a
//! whole window. So:
//! - an observation outside [−`LOW_US`, +`HIGH_US`] of the estimate is an outlier: it is
//!   not mapped (the caller drops it) and does not touch the estimate;
//! - inside the band, the minimum learns `max(obs, previous obs)`: a smaller delay counts
//!   only once two datagrams in a row show it, so a single forged one never moves it;
//! - `CONFIRM` outliers in a row on the same side that agree with each other within
//!   `RUN_SPREAD_US` are a real jump (device restart, wrap, or honest data after a forged
//!   burst re-anchored us): the map re-anchors on them. A device clock jump therefore
//!   costs at most `CONFIRM` samples; a WiFi burst (whose observations fall by one sample
//!   period each) does not agree with itself and never re-anchors.

use dgui_rt::time::Instant;

/// Window length for the running minimum.
const WINDOW_US: u64 = 10_000_000;
/// Below the estimate by more than this: not a smaller delay but a different clock.
const LOW_US: i64 = 20_000;
/// Above it by more than this: too late to place, or a different clock.
const HIGH_US: i64 = 100_000;
/// Outliers in a row that make a jump (5 samples = 100 ms at 50 Hz).
pub const CONFIRM: u32 = 5;
/// How closely the outliers of one jump must agree (network jitter).
const RUN_SPREAD_US: i64 = 60_000;

/// What one observation did to the map.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Consistent with the map: the datagram may be used.
    Accepted,
    /// The map re-anchored on this and the outliers before it: usable, on a new device
    /// timeline (device timestamps may have gone back).
    Reanchored,
    /// Far from the map: drop the datagram.
    Outlier,
}

#[derive(Copy, Clone, Debug)]
struct Run {
    above: bool,
    min: i64,
    max: i64,
    n: u32,
}

#[derive(Clone, Debug, Default)]
pub struct ClockMap {
    cur_min: Option<i64>,
    prev_min: Option<i64>,
    window_start: u64,
    last_obs: Option<i64>,
    run: Option<Run>,
    pub resets: u64,
    pub outliers: u64,
}

impl ClockMap {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn observe(&mut self, device_us: u64, local: Instant) -> Verdict {
        let obs = local.as_micros() as i64 - device_us as i64;
        let now = local.as_micros();
        let Some(est) = self.offset() else {
            self.anchor(obs, now);
            return Verdict::Accepted;
        };
        let r = obs - est;
        if (-LOW_US..=HIGH_US).contains(&r) {
            self.run = None;
            if now.saturating_sub(self.window_start) > WINDOW_US {
                self.prev_min = self.cur_min;
                self.cur_min = None;
                self.window_start = now;
            }
            let learned = self.last_obs.map_or(obs, |p| p.max(obs));
            self.last_obs = Some(obs);
            self.cur_min = Some(self.cur_min.map_or(learned, |m| m.min(learned)));
            return Verdict::Accepted;
        }
        let above = r > 0;
        let run = match self.run {
            Some(run) if run.above == above => {
                let (lo, hi) = (run.min.min(obs), run.max.max(obs));
                if hi - lo <= RUN_SPREAD_US {
                    Run {
                        min: lo,
                        max: hi,
                        n: run.n + 1,
                        above,
                    }
                } else {
                    Run {
                        above,
                        min: obs,
                        max: obs,
                        n: 1,
                    }
                }
            }
            _ => Run {
                above,
                min: obs,
                max: obs,
                n: 1,
            },
        };
        if run.n >= CONFIRM {
            self.resets += 1;
            self.anchor(run.min, now);
            return Verdict::Reanchored;
        }
        self.run = Some(run);
        self.outliers += 1;
        Verdict::Outlier
    }

    fn anchor(&mut self, obs: i64, now: u64) {
        self.cur_min = Some(obs);
        self.prev_min = None;
        self.last_obs = Some(obs);
        self.window_start = now;
        self.run = None;
    }

    /// Current offset estimate (local − device, µs).
    pub fn offset(&self) -> Option<i64> {
        match (self.cur_min, self.prev_min) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    pub fn map(&self, device_us: u64) -> Option<Instant> {
        let t = device_us as i64 + self.offset()?;
        Some(Instant::from_micros(u64::try_from(t).unwrap_or(0)))
    }
}

/// The local monotonic timeline everything in dgui shares: CLOCK_MONOTONIC in µs, read in
/// one place, `dgui_rt::time` (the clock the RT loop's `clock_nanosleep` deadlines use too).
pub use dgui_rt::time::monotonic_now;

#[cfg(test)]
mod tests {
    use super::*;

    fn at(us: u64) -> Instant {
        Instant::from_micros(us)
    }

    #[test]
    fn minimum_delay_seen_twice_in_a_row_wins() {
        let mut c = ClockMap::new();
        c.observe(1_000, at(51_000)); // 5 ms delay
        c.observe(2_000, at(47_500)); // 0.5 ms delay: not trusted alone
        assert_eq!(c.offset(), Some(46_000 + 4_000));
        c.observe(3_000, at(48_400)); // 0.4 ms: two small delays in a row
        assert_eq!(c.offset(), Some(45_500));
        c.observe(4_000, at(60_000));
        assert_eq!(c.offset(), Some(45_500));
        assert_eq!(c.map(10_000), Some(at(55_500)));
    }

    #[test]
    fn one_late_packet_is_dropped_but_a_reboot_reanchors() {
        let mut c = ClockMap::new();
        c.observe(10_000_000, at(20_000_000));
        assert_eq!(c.observe(10_100_000, at(23_000_000)), Verdict::Outlier); // 2.9 s late
        assert_eq!(c.offset(), Some(10_000_000));
        assert_eq!(c.observe(10_200_000, at(20_200_000)), Verdict::Accepted);
        // Device rebooted: its clock restarts near zero.
        let v: Vec<Verdict> = (0..CONFIRM as u64)
            .map(|i| c.observe(1_000 + i * 20_000, at(30_000_000 + i * 20_000)))
            .collect();
        assert_eq!(v.last(), Some(&Verdict::Reanchored));
        assert!(v[..v.len() - 1].iter().all(|v| *v == Verdict::Outlier));
        assert_eq!(c.resets, 1);
        assert_eq!(c.offset(), Some(29_999_000));
    }

    #[test]
    fn a_burst_after_a_stall_is_not_a_jump() {
        let mut c = ClockMap::new();
        for i in 0..50u64 {
            c.observe(i * 20_000, at(1_000_000 + i * 20_000 + 2_000));
        }
        // 400 ms of silence, then the queued samples arrive together.
        let rx = 1_000_000 + 70 * 20_000;
        for i in 50..70u64 {
            c.observe(i * 20_000, at(rx));
        }
        assert_eq!(c.resets, 0);
        assert_eq!(c.offset(), Some(1_002_000));
    }

    #[test]
    fn drift_is_followed_across_windows() {
        let mut c = ClockMap::new();
        // Device clock 100 ppm slow: offset grows by 100 µs per second.
        for s in 0..40u64 {
            c.observe(s * 1_000_000, at(s * 1_000_100 + 5_000_000));
        }
        let est = c.offset().unwrap();
        assert!((5_002_000..=5_003_900).contains(&est), "{est}");
    }
}
