//! What the vision side hands the caregiver console (issue 15): the latest scene frame with
//! what the pipeline made of it, in a one-frame slot, and a short log of events.
//!
//! The vision thread never waits here: it offers a frame only while a browser watches and
//! at most at the console's frame rate, moves (never copies) the image in, and skips the
//! offer if the console happens to hold the slot. JPEG encoding and drawing happen on the
//! console's own thread.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::Mutex;

use dgui_rt::time::Instant;

/// A button's zone as the pipeline last placed it, and its dwell state.
#[derive(Clone, Debug, PartialEq)]
pub struct ZoneView {
    pub name: String,
    pub polygon: [[f64; 2]; 4],
    pub activation: f64,
    pub active: bool,
    pub looked: bool,
}

/// One scene frame and the overlay to draw on it.
pub struct SceneFrame {
    pub t: Instant,
    /// BGR, CV_8UC3, as decoded from the glasses.
    pub image: opencv::core::Mat,
    pub markers: Vec<(u32, [[f32; 2]; 4])>,
    pub zones: Vec<ZoneView>,
    /// Gaze point in pixels, if the last sample was valid.
    pub gaze: Option<[f64; 2]>,
}

/// One line of the console's event list.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConsoleEvent {
    /// On the service's monotonic timeline; the page turns it into its own clock time from
    /// the status reply's `now_us` (no wall clock is read here).
    pub t_us: u64,
    pub kind: &'static str,
    pub text: String,
}

/// Events kept for the page.
pub const EVENTS_KEPT: usize = 50;

#[derive(Default)]
pub struct ConsoleFeed {
    /// Open scene streams; zero ⇒ the vision side offers nothing.
    viewers: AtomicU32,
    /// Microseconds between offered frames (set by the console from `[web] max_fps`).
    interval_us: AtomicU64,
    /// The earliest capture time (µs) of the next frame offered.
    next_due_us: AtomicU64,
    slot: Mutex<Option<SceneFrame>>,
    /// Frames offered while the console still held the slot (the vision side moved on).
    pub skipped: AtomicU64,
    events: Mutex<VecDeque<ConsoleEvent>>,
    /// Bumped on every event so a page polls the list only when it changed.
    pub events_seq: AtomicU64,
    user: Mutex<String>,
}

impl ConsoleFeed {
    pub fn new(max_fps: u32) -> Self {
        let f = ConsoleFeed::default();
        f.interval_us
            .store(1_000_000 / u64::from(max_fps.max(1)), Ordering::Relaxed);
        f
    }

    pub fn viewer_joined(&self) {
        self.viewers.fetch_add(1, Ordering::AcqRel);
    }

    pub fn viewer_left(&self) {
        let _ = self
            .viewers
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |v| v.checked_sub(1));
    }

    pub fn viewers(&self) -> u32 {
        self.viewers.load(Ordering::Acquire)
    }

    /// Whether the vision side should build a frame captured at `t`. Claims the slot's
    /// next time when it says yes, so a frame is built at most every interval.
    pub fn wants(&self, t: Instant) -> bool {
        if self.viewers() == 0 {
            return false;
        }
        let now = t.as_micros();
        let due = self.next_due_us.load(Ordering::Relaxed);
        if now < due && due - now <= 10_000_000 {
            return false;
        }
        let every = self.interval_us.load(Ordering::Relaxed);
        self.next_due_us.store(now + every, Ordering::Relaxed);
        true
    }

    /// Puts the frame in the slot, replacing an unread one; never waits.
    pub fn offer(&self, f: SceneFrame) {
        match self.slot.try_lock() {
            Ok(mut s) => *s = Some(f),
            Err(_) => {
                self.skipped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The newest frame, if one arrived since the last take (console thread).
    pub fn take(&self) -> Option<SceneFrame> {
        self.slot.lock().ok()?.take()
    }

    pub fn event(&self, t: Instant, kind: &'static str, text: String) {
        if let Ok(mut q) = self.events.lock() {
            if q.len() == EVENTS_KEPT {
                q.pop_front();
            }
            q.push_back(ConsoleEvent {
                t_us: t.as_micros(),
                kind,
                text,
            });
        }
        self.events_seq.fetch_add(1, Ordering::Release);
    }

    /// Newest last.
    pub fn events(&self) -> Vec<ConsoleEvent> {
        self.events
            .lock()
            .map(|q| q.iter().cloned().collect())
            .unwrap_or_default()
    }

    pub fn set_user(&self, name: &str) {
        if let Ok(mut u) = self.user.lock() {
            name.clone_into(&mut u);
        }
    }

    pub fn user(&self) -> String {
        self.user.lock().map(|u| u.clone()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offers_only_while_watched_and_at_most_at_the_frame_rate() {
        let f = ConsoleFeed::new(10);
        assert!(!f.wants(Instant::from_millis(0)));
        f.viewer_joined();
        assert!(f.wants(Instant::from_millis(1000)));
        assert!(!f.wants(Instant::from_millis(1040)));
        assert!(f.wants(Instant::from_millis(1100)));
        f.viewer_left();
        f.viewer_left();
        assert_eq!(f.viewers(), 0);
        assert!(!f.wants(Instant::from_millis(5000)));
    }

    #[test]
    fn the_event_list_keeps_the_newest() {
        let f = ConsoleFeed::new(10);
        for i in 0..(EVENTS_KEPT + 5) {
            f.event(Instant::from_millis(i as u64), "mode", format!("{i}"));
        }
        let e = f.events();
        assert_eq!(e.len(), EVENTS_KEPT);
        assert_eq!(e.last().unwrap().text, format!("{}", EVENTS_KEPT + 4));
    }
}
