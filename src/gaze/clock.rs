//! Device clock (µs since the glasses booted) → local monotonic timeline, sans-IO.
//!
//! Each datagram gives one observation `local_rx − device_ts` = offset + network delay.
//! The smallest recent observation is the best offset estimate (delay is never negative),
//! so mapped times are never later than their arrival. A two-window minimum follows the
//! slow drift between the two crystals (tens of ppm) without forgetting the estimate
//! all at once. A device clock that jumps back (the glasses rebooted) shows as
//! observations far above the estimate; a few in a row reset it.

use dgui_rt::time::Instant;

/// Window length for the running minimum.
const WINDOW_US: u64 = 10_000_000;
/// An observation this far above the estimate is a clock step, not a late packet…
const STEP_US: i64 = 1_000_000;
/// …once it happens this many times in a row.
const STEP_CONFIRM: u32 = 3;

#[derive(Clone, Debug, Default)]
pub struct ClockMap {
    cur_min: Option<i64>,
    prev_min: Option<i64>,
    window_start: u64,
    above: u32,
    pub resets: u64,
}

impl ClockMap {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn observe(&mut self, device_us: u64, local: Instant) {
        let obs = local.as_micros() as i64 - device_us as i64;
        if let Some(est) = self.offset() {
            if obs - est > STEP_US {
                self.above += 1;
                if self.above >= STEP_CONFIRM {
                    self.resets += 1;
                    self.above = 0;
                    self.cur_min = Some(obs);
                    self.prev_min = None;
                    self.window_start = local.as_micros();
                }
                return;
            }
        }
        self.above = 0;
        if local.as_micros().saturating_sub(self.window_start) > WINDOW_US {
            self.prev_min = self.cur_min;
            self.cur_min = None;
            self.window_start = local.as_micros();
        }
        self.cur_min = Some(self.cur_min.map_or(obs, |m| m.min(obs)));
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

    #[test]
    fn minimum_delay_observation_wins() {
        let mut c = ClockMap::new();
        c.observe(1_000, Instant::from_micros(51_000)); // 5 ms delay
        c.observe(2_000, Instant::from_micros(47_500)); // 0.5 ms delay
        c.observe(3_000, Instant::from_micros(60_000));
        assert_eq!(c.offset(), Some(45_500));
        assert_eq!(c.map(10_000), Some(Instant::from_micros(55_500)));
    }

    #[test]
    fn one_late_packet_is_not_a_reset_but_a_reboot_is() {
        let mut c = ClockMap::new();
        c.observe(10_000_000, Instant::from_micros(20_000_000));
        c.observe(10_100_000, Instant::from_micros(23_000_000)); // 2.9 s late
        assert_eq!(c.offset(), Some(10_000_000));
        // Device rebooted: its clock restarts near zero.
        for i in 0..3 {
            c.observe(
                1_000 + i * 20_000,
                Instant::from_micros(30_000_000 + i * 20_000),
            );
        }
        assert_eq!(c.resets, 1);
        assert_eq!(c.offset(), Some(29_999_000 + 20_000 * 2 - 20_000 * 2));
    }

    #[test]
    fn drift_is_followed_across_windows() {
        let mut c = ClockMap::new();
        // Device clock 100 ppm slow: offset grows by 100 µs per second.
        for s in 0..40u64 {
            c.observe(
                s * 1_000_000,
                Instant::from_micros(s * 1_000_100 + 5_000_000),
            );
        }
        let est = c.offset().unwrap();
        assert!((5_002_000..=5_003_900).contains(&est), "{est}");
    }
}
