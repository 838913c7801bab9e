//! The "feedback" service hook: a plain thread (off the RT thread and off the runtime's
//! workers) that polls the executive's mode at 50 Hz, drains the cue channel, and hands
//! each cue the config asks for to the light program and, through the rate gate, to the
//! sound thread.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::time::{Clock, MonotonicClock, SharedClock};

use tokio::task::JoinHandle;

use crate::config::FeedbackConfig;
use crate::contract::service_hook::{HookContext, ServiceHook};

use crate::feedback::cues::{channel, Cue, CueRx, CueTx, ModeWatcher};
use crate::feedback::gate::Gate;
use crate::feedback::lights::Lights;
use crate::feedback::player::{AlsaSound, Player, Sound, SoundStats};

/// Cues the vision side may have outstanding before further ones are dropped (and
/// counted): a human cannot trigger anywhere near this many within one 20 ms poll.
pub const CUE_QUEUE: usize = 64;
pub const POLL: Duration = Duration::from_millis(20);

type SoundFactory = Box<dyn FnOnce(&FeedbackConfig) -> Box<dyn Sound> + Send>;

/// What the loop did, for status lines and tests.
#[derive(Debug, Default)]
pub struct FeedbackStats {
    /// Loop turns (mode polls) so far.
    pub polls: AtomicU64,
    /// Cues from the mode watcher and the channel, before filtering.
    pub cues: AtomicU64,
    /// Not in `[feedback] cues`.
    pub filtered: AtomicU64,
    /// Handed to the sound thread.
    pub sounded: AtomicU64,
    /// Replaced by a later cue before they could be heard (rate limit).
    pub coalesced: AtomicU64,
    pub lights_started: AtomicU64,
    pub lights_killed: AtomicU64,
    /// Filled in once the sound thread runs.
    pub sound: std::sync::OnceLock<Arc<SoundStats>>,
}

pub struct FeedbackHook {
    rx: CueRx,
    sound: Option<SoundFactory>,
    stats: Arc<FeedbackStats>,
    /// The poll pacing, the cue rate gate, the light timeouts and the sound device's
    /// retry back-off run on this clock.
    clock: SharedClock,
}

impl FeedbackHook {
    /// The hook and the sender producers use to signal cues (clone it freely).
    pub fn new(capacity: usize) -> (FeedbackHook, CueTx) {
        let (tx, rx) = channel(capacity);
        (FeedbackHook::with_receiver(rx), tx)
    }

    pub fn with_receiver(rx: CueRx) -> Self {
        FeedbackHook {
            rx,
            sound: None,
            stats: Arc::new(FeedbackStats::default()),
            clock: Arc::new(MonotonicClock),
        }
    }

    /// Runs the loop on `clock` instead of CLOCK_MONOTONIC.
    pub fn with_clock(mut self, clock: SharedClock) -> Self {
        self.clock = clock;
        self
    }

    /// Plays through `make(config)` instead of ALSA (tests, other outputs). Only used when
    /// `[feedback] sound = true`.
    pub fn with_sound(
        mut self,
        make: impl FnOnce(&FeedbackConfig) -> Box<dyn Sound> + Send + 'static,
    ) -> Self {
        self.sound = Some(Box::new(make));
        self
    }

    pub fn stats(&self) -> Arc<FeedbackStats> {
        self.stats.clone()
    }
}

impl ServiceHook for FeedbackHook {
    fn name(&self) -> &'static str {
        "feedback"
    }

    fn spawn(self: Box<Self>, ctx: HookContext) -> JoinHandle<anyhow::Result<()>> {
        let this = *self;
        tokio::task::spawn_blocking(move || run(this, ctx))
    }
}

fn run(hook: FeedbackHook, ctx: HookContext) -> anyhow::Result<()> {
    let FeedbackHook {
        mut rx,
        sound,
        stats,
        clock,
    } = hook;
    let cfg = ctx.config.feedback.clone();
    let player = if cfg.sound {
        let s = match sound {
            Some(make) => make(&cfg),
            None => Box::new(
                AlsaSound::new(&cfg.device, cfg.rate_hz, cfg.volume).with_clock(clock.clone()),
            ),
        };
        match Player::spawn(s) {
            Ok(p) => {
                let _ = stats.sound.set(p.stats.clone());
                Some(p)
            }
            Err(e) => {
                tracing::warn!("feedback: no sound thread ({e}); cues stay silent");
                None
            }
        }
    } else {
        None
    };
    let mut lights = cfg
        .lights
        .command
        .as_ref()
        .map(|p| Lights::new(p, Duration::from_millis(cfg.lights.timeout_ms)));
    let mut gate = Gate::new(cfg.max_per_s);
    let mut watcher = ModeWatcher::new();
    let mut refused_seen = ctx.health.actions_refused.load(Ordering::Relaxed);
    tracing::info!(
        "feedback: sound {}, lights {}",
        if player.is_some() {
            format!("on \"{}\"", cfg.device)
        } else {
            "off".into()
        },
        cfg.lights
            .command
            .as_ref()
            .map_or("off".into(), |p| p.display().to_string())
    );

    while !*ctx.shutdown.borrow() {
        let now = clock.now();
        let mut handle = |cue: Cue| {
            stats.cues.fetch_add(1, Ordering::Relaxed);
            if !cfg.cues.contains(&cue.class()) {
                stats.filtered.fetch_add(1, Ordering::Relaxed);
                return;
            }
            if let Some(l) = lights.as_mut() {
                l.fire(&cue, now);
            }
            if player.is_some() {
                gate.push(cue);
            }
        };
        // The e-stop first: in the same poll it must not queue behind activations.
        if let Some(c) = watcher.step(ctx.health.mode()) {
            handle(c);
        }
        // The executive counts what it refused; one cue per poll however many.
        let refused = ctx.health.actions_refused.load(Ordering::Relaxed);
        if refused != refused_seen {
            refused_seen = refused;
            handle(Cue::Refused);
        }
        // Bounded: the channel holds at most its capacity, and producers keep sending.
        for _ in 0..CUE_QUEUE {
            match rx.try_recv() {
                Some(c) => handle(c),
                None => break,
            }
        }
        if let Some(p) = &player {
            let urgent = gate.pending().is_some_and(|c| c.is_estop());
            if urgent || p.idle() {
                if let Some(c) = gate.pop(now) {
                    p.submit(c);
                    stats.sounded.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        stats.coalesced.store(gate.coalesced, Ordering::Relaxed);
        stats.polls.fetch_add(1, Ordering::Release);
        if let Some(l) = lights.as_mut() {
            l.reap(now);
            stats
                .lights_started
                .store(l.stats.started, Ordering::Relaxed);
            stats.lights_killed.store(l.stats.killed, Ordering::Relaxed);
        }
        clock.sleep(POLL.into());
    }

    if let Some(p) = player {
        p.stop();
    }
    if let Some(l) = lights.as_mut() {
        l.shutdown();
    }
    let c = rx.counters();
    let dropped = c.dropped_full.load(Ordering::Relaxed);
    if dropped > 0 {
        tracing::warn!("feedback: {dropped} cues dropped because the queue was full");
    }
    tracing::debug!("feedback: {stats:?}");
    Ok(())
}
