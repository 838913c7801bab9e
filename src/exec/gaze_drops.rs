//! Publishes the glasses' drop counters (malformed, foreign, stale, clock outliers) to
//! `VisionHealth` for `ctl status`, and logs them when they changed — at most once a
//! minute, so a flood of forged datagrams cannot flood the journal too.

use dgui_rt::time::{Duration, Instant};

use crate::contract::vision_health::VisionHealth;
use crate::gaze::counters::GazeDrops;

const LOG_EVERY: Duration = Duration::from_secs(60);
/// Reading the counters takes a lock the socket threads share: not on every event.
const PUBLISH_EVERY: Duration = Duration::from_millis(500);

#[derive(Default)]
pub struct DropReport {
    logged: GazeDrops,
    next_log: Option<Instant>,
    next_publish: Option<Instant>,
}

impl DropReport {
    pub fn due(&self, now: Instant) -> bool {
        self.next_publish.is_none_or(|t| now >= t)
    }

    /// Returns the counts to log, if it is time and they changed.
    pub fn update(&mut self, d: GazeDrops, vh: &VisionHealth, now: Instant) -> Option<GazeDrops> {
        self.next_publish = Some(now + PUBLISH_EVERY);
        vh.set_gaze_drops(&d);
        if self.next_log.is_some_and(|t| now < t) || d == self.logged {
            return None;
        }
        self.next_log = Some(now + LOG_EVERY);
        self.logged = d;
        Some(d)
    }

    /// A new connection starts its counters from zero.
    pub fn restart(&mut self) {
        self.logged = GazeDrops::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logs_changes_at_most_once_a_minute() {
        let vh = VisionHealth::new();
        let mut r = DropReport::default();
        let d = |foreign| GazeDrops {
            foreign,
            ..GazeDrops::default()
        };
        let s = |v: u64| Instant::from_millis(v * 1000);
        assert_eq!(r.update(d(0), &vh, s(1)), None);
        assert_eq!(r.update(d(3), &vh, s(2)), Some(d(3)));
        assert_eq!(r.update(d(5), &vh, s(30)), None);
        assert_eq!(
            vh.gaze_foreign.load(std::sync::atomic::Ordering::Relaxed),
            5
        );
        assert_eq!(r.update(d(5), &vh, s(62)), Some(d(5)));
        assert_eq!(r.update(d(5), &vh, s(200)), None);
    }
}
