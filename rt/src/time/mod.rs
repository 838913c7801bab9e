//! Monotonic time as plain numbers, and the one clock abstraction every layer shares.
//!
//! Pure logic in the core never reads a clock: callers pass `now`, so the RT loop, the
//! simulator, replays and tests all run the same code. Whoever does need to read time or
//! wait (the RT runner, the shell's drivers) goes through a [`Clock`]: [`MonotonicClock`] in
//! production, [`SimClock`] when a simulation or a test owns time. [`Schedule`] is the
//! drift-free periodic deadline arithmetic, kept apart from any clock so both can use it.

use core::ops::{Add, AddAssign, Sub};

mod clock;
#[allow(unsafe_code)]
mod monotonic;
mod schedule;
mod sim;

pub use clock::{Clock, SharedClock};
pub use monotonic::{monotonic_now, MonotonicClock};
pub use schedule::{Schedule, Tick};
pub use sim::SimClock;

/// A point on a monotonic timeline, in microseconds since an arbitrary epoch.
/// The robot's `message_id` (robot milliseconds) maps onto it with [`Instant::from_robot_ms`].
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Instant(u64);

/// A span of time in microseconds.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Duration(u64);

impl Instant {
    pub const ZERO: Instant = Instant(0);

    pub const fn from_micros(us: u64) -> Self {
        Instant(us)
    }
    pub const fn from_millis(ms: u64) -> Self {
        Instant(ms.saturating_mul(1000))
    }
    /// FCI `message_id` counts robot milliseconds at 1 kHz.
    pub const fn from_robot_ms(message_id: u64) -> Self {
        Self::from_millis(message_id)
    }
    pub const fn as_micros(self) -> u64 {
        self.0
    }
    /// `self - earlier`, or zero if `earlier` is in the future (clocks never run backwards
    /// here, but a replay or a reconnect may present an older stamp).
    pub const fn saturating_since(self, earlier: Instant) -> Duration {
        Duration(self.0.saturating_sub(earlier.0))
    }
    /// Where this instant sits on its clock's timeline; with [`Duration::as_std`] it is the
    /// bridge to APIs that count time as a `std::time::Duration`.
    pub const fn since_epoch(self) -> Duration {
        Duration(self.0)
    }
    /// `self - d`, stopping at the epoch: a look-back window longer than the uptime
    /// simply starts at zero.
    pub const fn saturating_sub(self, d: Duration) -> Instant {
        Instant(self.0.saturating_sub(d.0))
    }
}

impl Duration {
    pub const ZERO: Duration = Duration(0);
    /// Far enough to mean "never" on a microsecond timeline (≈584 000 years).
    pub const MAX: Duration = Duration(u64::MAX);

    pub const fn from_micros(us: u64) -> Self {
        Duration(us)
    }
    pub const fn from_millis(ms: u64) -> Self {
        Duration(ms.saturating_mul(1000))
    }
    pub const fn as_micros(self) -> u64 {
        self.0
    }
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-6
    }
    pub fn from_secs_f64(s: f64) -> Self {
        if s.is_finite() && s > 0.0 {
            Duration((s * 1e6).round() as u64)
        } else {
            Duration(0)
        }
    }
    pub const fn from_secs(s: u64) -> Self {
        Duration(s.saturating_mul(1_000_000))
    }
    /// Truncates below a microsecond (the resolution of this timeline) and saturates at
    /// `u64::MAX` µs, which is what "wait forever" spans such as `Duration::MAX` become.
    pub const fn from_std(d: std::time::Duration) -> Self {
        let us = d.as_micros();
        Duration(if us > u64::MAX as u128 {
            u64::MAX
        } else {
            us as u64
        })
    }
    pub const fn as_std(self) -> std::time::Duration {
        std::time::Duration::from_micros(self.0)
    }
    pub const fn saturating_sub(self, d: Duration) -> Duration {
        Duration(self.0.saturating_sub(d.0))
    }
}

impl From<std::time::Duration> for Duration {
    fn from(d: std::time::Duration) -> Self {
        Duration::from_std(d)
    }
}

impl From<Duration> for std::time::Duration {
    fn from(d: Duration) -> Self {
        d.as_std()
    }
}

impl Add<Duration> for Instant {
    type Output = Instant;
    fn add(self, d: Duration) -> Instant {
        Instant(self.0.saturating_add(d.0))
    }
}

impl AddAssign<Duration> for Instant {
    fn add_assign(&mut self, d: Duration) {
        self.0 = self.0.saturating_add(d.0);
    }
}

impl Sub<Instant> for Instant {
    type Output = Duration;
    fn sub(self, rhs: Instant) -> Duration {
        self.saturating_since(rhs)
    }
}

impl Add for Duration {
    type Output = Duration;
    fn add(self, d: Duration) -> Duration {
        Duration(self.0.saturating_add(d.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_ms_maps_to_micros() {
        assert_eq!(Instant::from_robot_ms(5).as_micros(), 5000);
        assert_eq!(
            Instant::from_robot_ms(7) - Instant::from_robot_ms(2),
            Duration::from_millis(5)
        );
    }

    #[test]
    fn subtraction_saturates_instead_of_wrapping() {
        assert_eq!(
            Instant::from_micros(1) - Instant::from_micros(9),
            Duration::ZERO
        );
    }

    #[test]
    fn std_duration_converts_both_ways_at_microsecond_resolution() {
        let d = std::time::Duration::from_nanos(1_234_567);
        assert_eq!(Duration::from_std(d), Duration::from_micros(1234));
        assert_eq!(
            Duration::from_micros(1234).as_std(),
            std::time::Duration::from_micros(1234)
        );
        assert_eq!(
            Duration::from_std(std::time::Duration::MAX).as_micros(),
            u64::MAX
        );
        assert_eq!(Duration::from_secs(2), Duration::from_millis(2000));
        let t = Instant::from_millis(3);
        assert_eq!(Instant::ZERO + t.since_epoch(), t);
        assert_eq!(t.saturating_sub(Duration::from_secs(1)), Instant::ZERO);
    }

    #[test]
    fn secs_roundtrip() {
        assert_eq!(Duration::from_secs_f64(0.4), Duration::from_millis(400));
        assert_eq!(Duration::from_secs_f64(f64::NAN), Duration::ZERO);
        assert!((Duration::from_millis(160).as_secs_f64() - 0.16).abs() < 1e-12);
    }
}
