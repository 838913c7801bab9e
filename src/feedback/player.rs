//! The sound side: a thread that owns the audio device and plays one cue at a time, fed
//! through a one-cue mailbox. The feedback loop never waits on it; an e-stop cue cuts the
//! current tone short.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use dgui_rt::time::{Clock, Instant, MonotonicClock, SharedClock};

use super::alsa::{AlsaPcm, Played};
use super::cues::Cue;
use super::tone;

/// What became of one cue.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    Heard,
    Interrupted,
    /// No device (or it failed): nothing was heard.
    Unavailable,
}

/// Where tones go. The service uses [`AlsaSound`]; tests can record cues instead.
pub trait Sound: Send {
    /// Plays `cue`, returning early when `stop()` turns true.
    fn play(&mut self, cue: &Cue, stop: &dyn Fn() -> bool) -> Outcome;
}

/// After a failed open or write, the device is tried again no sooner than this, doubling
/// up to [`RETRY_MAX`] while it keeps failing (alsa-lib prints its own lines to stderr on
/// every failed open; a box without a sound card should not fill the journal).
pub const RETRY_AFTER: Duration = Duration::from_secs(10);
pub const RETRY_MAX: Duration = Duration::from_secs(300);

/// Tones rendered per cue and played on an ALSA PCM that is opened on first use, and
/// reopened (with back-off, on the next cue) after it failed. The first failure of a
/// streak is a warning; the rest are debug lines, so a box without a sound card logs once.
pub struct AlsaSound {
    device: String,
    rate: u32,
    volume: f64,
    pcm: Option<AlsaPcm>,
    retry_at: Option<Instant>,
    backoff: Duration,
    warned: bool,
    /// The retry back-off and the device's drain limit are kept on this clock.
    clock: SharedClock,
}

impl AlsaSound {
    pub fn new(device: &str, rate: u32, volume: f64) -> Self {
        AlsaSound {
            device: device.to_string(),
            rate,
            volume,
            pcm: None,
            retry_at: None,
            backoff: RETRY_AFTER,
            warned: false,
            clock: Arc::new(MonotonicClock),
        }
    }

    /// Keeps the retry back-off on `clock` instead of CLOCK_MONOTONIC.
    pub fn with_clock(mut self, clock: SharedClock) -> Self {
        self.clock = clock;
        self
    }

    fn fail(&mut self, e: &dyn std::fmt::Display, now: Instant) {
        if self.warned {
            tracing::debug!("sound: {e}");
        } else {
            tracing::warn!(
                "sound: {e}; cues stay silent, retried on later cues (after {} s, then less often)",
                RETRY_AFTER.as_secs()
            );
            self.warned = true;
        }
        self.pcm = None;
        self.retry_at = Some(now + self.backoff.into());
        self.backoff = (self.backoff * 2).min(RETRY_MAX);
    }

    fn device_ready(&mut self, now: Instant) -> bool {
        if self.pcm.is_some() {
            return true;
        }
        if self.retry_at.is_some_and(|t| now < t) {
            return false;
        }
        match AlsaPcm::open(&self.device, self.rate) {
            Ok(p) => {
                if self.warned {
                    tracing::info!("sound: ALSA PCM \"{}\" is back", self.device);
                }
                if p.rate() != self.rate {
                    tracing::info!(
                        "sound: \"{}\" plays at {} Hz (asked for {})",
                        self.device,
                        p.rate(),
                        self.rate
                    );
                }
                self.warned = false;
                self.backoff = RETRY_AFTER;
                self.pcm = Some(p);
                true
            }
            Err(e) => {
                self.fail(&e, now);
                false
            }
        }
    }
}

impl Sound for AlsaSound {
    fn play(&mut self, cue: &Cue, stop: &dyn Fn() -> bool) -> Outcome {
        let now = self.clock.now();
        if !self.device_ready(now) {
            return Outcome::Unavailable;
        }
        let Some(pcm) = self.pcm.as_mut() else {
            return Outcome::Unavailable;
        };
        // Rendered at the rate the device granted, so pitch is right without resampling.
        let samples = tone::render(tone::pattern(cue), pcm.rate(), self.volume);
        match pcm.play_on(&samples, stop, &*self.clock) {
            Ok(Played::Done) => Outcome::Heard,
            Ok(Played::Interrupted) => Outcome::Interrupted,
            Err(e) => {
                self.fail(&e, now);
                Outcome::Unavailable
            }
        }
    }
}

#[derive(Debug, Default)]
pub struct SoundStats {
    pub heard: AtomicU64,
    pub interrupted: AtomicU64,
    pub unavailable: AtomicU64,
}

#[derive(Default)]
struct Slot {
    next: Option<Cue>,
    playing: bool,
    quit: bool,
}

#[derive(Default)]
struct Mailbox {
    slot: Mutex<Slot>,
    wake: Condvar,
    /// Cut the current tone: an e-stop is waiting, or the service stops.
    cut: AtomicBool,
}

pub struct Player {
    mb: Arc<Mailbox>,
    thread: Option<JoinHandle<()>>,
    pub stats: Arc<SoundStats>,
}

impl Player {
    pub fn spawn(mut sound: Box<dyn Sound>) -> std::io::Result<Player> {
        let mb = Arc::new(Mailbox::default());
        let stats = Arc::new(SoundStats::default());
        let thread = std::thread::Builder::new()
            .name("dgui-sound".into())
            .spawn({
                let mb = mb.clone();
                let stats = stats.clone();
                move || loop {
                    let cue = {
                        let mut s = mb.slot.lock().unwrap_or_else(|p| p.into_inner());
                        s.playing = false;
                        while s.next.is_none() && !s.quit {
                            s = mb.wake.wait(s).unwrap_or_else(|p| p.into_inner());
                        }
                        if s.quit {
                            return;
                        }
                        s.playing = true;
                        mb.cut.store(false, Ordering::Release);
                        s.next.take()
                    };
                    let Some(cue) = cue else { continue };
                    let stop = || mb.cut.load(Ordering::Acquire);
                    let counter = match sound.play(&cue, &stop) {
                        Outcome::Heard => &stats.heard,
                        Outcome::Interrupted => &stats.interrupted,
                        Outcome::Unavailable => &stats.unavailable,
                    };
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            })?;
        Ok(Player {
            mb,
            thread: Some(thread),
            stats,
        })
    }

    /// Nothing playing and nothing waiting.
    pub fn idle(&self) -> bool {
        let s = self.mb.slot.lock().unwrap_or_else(|p| p.into_inner());
        !s.playing && s.next.is_none()
    }

    /// Queues `cue` as the next one (replacing a waiting one); an e-stop also cuts what
    /// is playing.
    pub fn submit(&self, cue: Cue) {
        let mut s = self.mb.slot.lock().unwrap_or_else(|p| p.into_inner());
        if cue.is_estop() {
            self.mb.cut.store(true, Ordering::Release);
        }
        s.next = Some(cue);
        self.mb.wake.notify_one();
    }

    /// Cuts what plays and joins the thread (bounded: a play checks the cut every period).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        {
            let mut s = self.mb.slot.lock().unwrap_or_else(|p| p.into_inner());
            s.quit = true;
            self.mb.cut.store(true, Ordering::Release);
            self.mb.wake.notify_one();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Player {
    fn drop(&mut self) {
        self.shutdown();
    }
}
