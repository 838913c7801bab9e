//! What the vision hook does with each gaze event, without the IO: frames go to the
//! detector, gaze samples through the pipeline, the confirm gate and the cues to an
//! intent with its sequence number and stamp. The live hook (`vision_hook::run`) and the
//! lockstep YCB driver (`sim::ycb::virtual_session`) both call this, so a simulated
//! session in virtual time exercises the same per-event logic as the service.

use dgui_rt::health::Health;
use dgui_rt::intent::{Action, Intent};
use dgui_rt::mode::Mode;
use dgui_rt::probe::{self, Point};
use dgui_rt::queue::Tx;
use dgui_rt::time::Instant;

use super::user_side::UserSide;
use crate::confirm::Confirm;
use crate::contract::engine::CommandSink;
use crate::contract::vision_health::VisionHealth;
use crate::events::counters::EventCounters;
use crate::events::dispatch::EventTx;
use crate::events::hold::Hold;
use crate::feedback::{ActivationKind, Cue, CueTx};
use crate::gaze::{GazeEvent, LinkStatus, Stream};
use crate::vision::gate3d::GazeDepth;
use crate::vision::pipeline::Vision;
use crate::vision::still::Stillness;

/// The vergence point a sample carries, aged in samples (none if it claims to be newer:
/// the glasses' counter started over).
pub fn depth_of(s: &crate::gaze::GazeSample) -> Option<GazeDepth> {
    let p = s.gp3?;
    Some(GazeDepth {
        mm: p.mm,
        age_samples: s.gidx.checked_sub(p.gidx)?,
    })
}

/// An event the caller must handle itself (it owns the pipeline's configuration).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Unhandled {
    Link { stream: Stream, status: LinkStatus },
}

/// The per-event state of the vision side: the confirm gate, the intent sequence
/// number, whether the user was moving (for the start-of-motion cue), and how many
/// dropped intents were last reported.
pub struct VisionSide {
    pub confirm: Option<Confirm>,
    cues: CueTx,
    seq: u32,
    user_moving: bool,
    dropped_reported: u64,
    /// The RT heartbeat as the last `poll` saw it, and when the last drop was reported:
    /// they tell a stalled loop from a flood of input.
    heartbeat: u64,
    heartbeat_at_report: u64,
    /// Environment buttons' activations go here (none ⇒ no event outputs).
    events: Option<Events>,
    /// The web console's view of frames, gaze and activations (inert without a feed).
    pub console: super::console_tap::ConsoleTap,
    /// `[glasses] gaze_hold_still_deg`: zone motion per frame below which samples skip
    /// the wait for their frame (0: they always wait).
    pub still_deg: f64,
    still: Option<Stillness>,
    /// A frame went through the detector since the last `take_still`.
    frame_done: Option<Instant>,
}

struct Events {
    tx: EventTx,
    counters: std::sync::Arc<EventCounters>,
    /// Some output waits for the confirm switch: hold each look until a press.
    confirm: bool,
    hold: Hold,
}

impl VisionSide {
    pub fn new(confirm: Option<Confirm>, cues: CueTx) -> Self {
        VisionSide {
            confirm,
            cues,
            seq: 0,
            user_moving: false,
            dropped_reported: 0,
            heartbeat: 0,
            heartbeat_at_report: 0,
            events: None,
            console: Default::default(),
            still_deg: crate::gaze::config::GAZE_HOLD_STILL_DEG,
            still: None,
            frame_done: None,
        }
    }

    /// After a frame: until when the gaze source may hand samples on without waiting for
    /// their frame (`GazeSource::set_still`); none when no frame came since the last call.
    pub fn take_still(&mut self, vision: &Vision, now: Instant) -> Option<Option<Instant>> {
        let t = self.frame_done.take()?;
        let deg = self.still_deg;
        let still = self
            .still
            .get_or_insert_with(|| Stillness::new(vision.pipeline.camera(), deg));
        let until = still.on_frame(t, vision.pipeline.zones(), now);
        tracing::trace!(
            target: "dgui::still",
            "frame {}: zones moved {:.2} px, {}",
            t.as_micros(),
            still.last_motion_px,
            if until.is_some() { "still" } else { "moving" }
        );
        Some(until)
    }

    /// Hands the event buttons' activations to `tx` (counted in `counters`); `confirm`:
    /// some output waits for the confirm switch.
    pub fn with_events(
        mut self,
        tx: EventTx,
        counters: std::sync::Arc<EventCounters>,
        confirm: bool,
    ) -> Self {
        self.events = Some(Events {
            tx,
            counters,
            confirm,
            hold: Hold::default(),
        });
        self
    }

    /// Once per pass before the next event: the latch follows the executive's mode and
    /// the macro player may send its next step.
    pub fn poll(
        &mut self,
        vision: &mut Vision,
        users: &mut UserSide,
        health: &Health,
        commands: &dyn CommandSink,
        now: Instant,
    ) {
        self.heartbeat = health.heartbeat.load(std::sync::atomic::Ordering::Relaxed);
        // A latch may only carry on while the executive lets the arm move.
        vision
            .pipeline
            .set_motion_allowed(health.mode() == Mode::Armed);
        let (send, msg) = users.poll(health, self.user_moving, now);
        if let Some(a) = send {
            if let Err(e) = commands.send(a) {
                tracing::warn!("macro step {a:?} not delivered: {}", e.message());
            }
        }
        if let Some(m) = msg {
            tracing::info!("{m}");
        }
    }

    /// One event from the glasses. Link changes are handed back: rebuilding the
    /// pipeline needs the caller's configuration.
    pub fn on_event(
        &mut self,
        e: GazeEvent,
        vision: &mut Vision,
        users: &mut UserSide,
        intents: &mut Tx<Intent>,
        vh: &VisionHealth,
    ) -> Option<Unhandled> {
        match e {
            GazeEvent::Frame { t, image, .. } => match vision.on_image(t, &image) {
                Ok(d) => {
                    vh.set_markers_in_view(d.markers.len() as u32);
                    self.console.on_frame(vision, t, image);
                    self.frame_done = Some(t);
                }
                Err(e) => tracing::warn!("vision: frame dropped: {e:#}"),
            },
            GazeEvent::Gaze(s) => {
                // `dgui bench latency`'s trace points (inert in the service: see rt::probe).
                probe::mark_now(Point::GazeToVision, s.device_ts, 0);
                let gp = if s.valid { s.gp } else { None };
                let i = self.on_gaze(vision, users, s.t, gp, depth_of(&s));
                let r = vision.pipeline.robust();
                vh.drift.set(
                    r.last_drift_deg(),
                    r.recalibrating(),
                    r.observations(),
                    r.slips(),
                );
                let g = vision.pipeline.gate3d();
                vh.gate3d.set(g.enabled(), g.counts());
                // Read before the push: once pushed, the RT thread may act on the intent
                // before this thread runs again.
                let published = probe::active().then(dgui_rt::time::monotonic_now);
                intents.push(i);
                if let Some(at) = published {
                    probe::mark(
                        Point::IntentPublished,
                        s.device_ts,
                        u64::from(i.v != [0.0; 3]),
                        at,
                    );
                }
                let d = intents.dropped();
                if d > self.dropped_reported && d.is_power_of_two() {
                    // Name the side that is behind: a stalled RT loop stops its heartbeat;
                    // gaze arriving faster than the 200 Hz step takes it does not.
                    let hb = self.heartbeat;
                    let why = if hb == self.heartbeat_at_report {
                        "the RT loop is not draining it (its heartbeat stopped)"
                    } else {
                        "gaze is arriving faster than the control step takes it (flooded or duplicated input?)"
                    };
                    self.heartbeat_at_report = hb;
                    tracing::warn!("intent queue full: {d} intents dropped so far: {why}");
                }
                self.dropped_reported = d;
            }
            GazeEvent::Link { stream, status } => return Some(Unhandled::Link { stream, status }),
        }
        None
    }

    /// What `on_gaze` does with each event button that fired: a cue, the look held for
    /// the confirm switch when an output waits for it, and the activation handed to the
    /// dispatcher. Public for drivers that build their own `GazeOutput`.
    pub fn fire_event(&mut self, button: u16, e: crate::events::EventActivation, t: Instant) {
        let Some(ev) = self.events.as_mut() else {
            return;
        };
        let _ = self.cues.send(Cue::Activation {
            button,
            kind: ActivationKind::Discrete,
        });
        if ev.confirm {
            if let Some(c) = self.confirm.as_mut() {
                c.supersede();
                ev.hold.hold(e.clone(), t);
                let _ = self.cues.send(Cue::ConfirmPending);
            }
        }
        ev.send(e, false);
    }

    fn on_gaze(
        &mut self,
        vision: &mut Vision,
        users: &mut UserSide,
        t: Instant,
        gp: Option<[f64; 2]>,
        depth: Option<GazeDepth>,
    ) -> Intent {
        let out = vision.on_gaze_3d(t, gp, depth);
        self.console.on_gaze(gp, &out.buttons);
        self.seq = self.seq.wrapping_add(1);
        let mut i = out.intent;
        let chosen = i.action;
        let cues = &self.cues;
        let mut released_event = None;
        if let Some(c) = self.confirm.as_mut() {
            let window = c.gate().config().window;
            let passed = c.filter(i.action, t).filter(|a| *a != Action::None);
            let released = match self.events.as_mut() {
                Some(ev) if passed.is_none() => {
                    let hold = &mut ev.hold;
                    let r = c.poll_with(t, &mut |p| match hold.press(p, window) {
                        Some(e) => {
                            released_event = Some(e);
                            true
                        }
                        None => false,
                    });
                    hold.expire(t, window);
                    r
                }
                _ => passed.is_none().then(|| c.poll(t)).flatten(),
            };
            if chosen != Action::None && passed.is_none() {
                let _ = cues.send(Cue::ConfirmPending);
                // The user's most recent look is the one a press confirms.
                if let Some(ev) = self.events.as_mut() {
                    ev.hold.clear();
                }
            }
            if released.is_some() || released_event.is_some() {
                let _ = cues.send(Cue::Confirmed);
            }
            i.action = passed.or(released).unwrap_or(Action::None);
        }
        if let (Some(ev), Some(e)) = (self.events.as_ref(), released_event) {
            ev.send(e, true);
        }
        if self.events.is_some() {
            for &b in &out.fired_events {
                if let Some(e) = vision.pipeline.event_activation(b, t.as_micros() * 1000) {
                    self.fire_event(b, e, t);
                }
            }
        }
        let cues = &self.cues;
        // Off the RT thread, never blocking: a full cue queue drops and counts.
        if chosen != Action::None {
            self.console.on_action(vision, out.hit, chosen, t);
            if let Some(b) = out.hit {
                let _ = cues.send(Cue::Activation {
                    button: b,
                    kind: ActivationKind::Discrete,
                });
            }
        }
        if !self.user_moving && i.v != [0.0; 3] {
            if let Some(b) = out.hit {
                let _ = cues.send(Cue::Activation {
                    button: b,
                    kind: ActivationKind::ContinuousStart,
                });
            }
        }
        self.user_moving = i.v != [0.0; 3];
        if i.action != Action::None {
            if let Some(m) = users.on_action(i.action) {
                tracing::info!("{m}");
            }
        }
        i.seq = self.seq;
        i.stamp = t;
        i
    }
}

impl Events {
    fn send(&self, e: crate::events::EventActivation, confirmed: bool) {
        if !confirmed {
            EventCounters::add(&self.counters.activations, 1);
        }
        if !self.tx.send(e, confirmed) {
            EventCounters::add(&self.counters.dropped_full, 1);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::Ordering;
    use std::sync::Arc;

    use super::*;
    use crate::events::dispatch::{channel, Delivery};
    use crate::events::EventActivation;

    fn lamp(at_ms: u64) -> EventActivation {
        EventActivation {
            event: "lamp".into(),
            button_id: "L".into(),
            label: Some("Lamp".into()),
            at_ns: at_ms * 1_000_000,
        }
    }

    #[test]
    fn fired_event_buttons_reach_the_dispatcher_and_a_full_inbox_is_counted() {
        let (cues, mut crx) = crate::feedback::cues::channel(8);
        let (tx, rx) = channel(2);
        let counters: Arc<EventCounters> = Arc::default();
        let mut side = VisionSide::new(None, cues).with_events(tx, counters.clone(), false);
        for i in 0..3 {
            side.fire_event(7, lamp(i), Instant::from_millis(i));
        }
        for i in 0..2 {
            assert_eq!(
                rx.try_recv().unwrap(),
                Delivery {
                    ev: lamp(i),
                    confirmed: false
                }
            );
        }
        assert!(rx.try_recv().is_err());
        assert_eq!(counters.activations.load(Ordering::Relaxed), 3);
        assert_eq!(counters.dropped_full.load(Ordering::Relaxed), 1);
        // The user hears the press like any discrete button's.
        assert_eq!(
            crx.try_recv(),
            Some(Cue::Activation {
                button: 7,
                kind: ActivationKind::Discrete
            })
        );
        // Without event outputs nothing is sent or counted.
        let (cues, _crx) = crate::feedback::cues::channel(8);
        let mut plain = VisionSide::new(None, cues);
        plain.fire_event(7, lamp(9), Instant::from_millis(9));
    }
}
