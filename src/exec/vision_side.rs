//! What the vision hook does with each gaze event, without the IO: frames go to the
//! detector, gaze samples through the pipeline, the confirm gate and the cues to an
//! intent with its sequence number and stamp. The live hook (`vision_hook::run`) and the
//! lockstep YCB driver (`sim::ycb::virtual_session`) both call this, so a simulated
//! session in virtual time exercises the same per-event logic as the service.

use dgui_rt::health::Health;
use dgui_rt::intent::{Action, Intent};
use dgui_rt::mode::Mode;
use dgui_rt::queue::Tx;
use dgui_rt::time::Instant;

use super::user_side::UserSide;
use crate::confirm::Confirm;
use crate::contract::engine::CommandSink;
use crate::contract::vision_health::VisionHealth;
use crate::feedback::{ActivationKind, Cue, CueTx};
use crate::gaze::{GazeEvent, LinkStatus, Stream};
use crate::vision::pipeline::Vision;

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
        }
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
                Ok(d) => vh.set_markers_in_view(d.markers.len() as u32),
                Err(e) => tracing::warn!("vision: frame dropped: {e:#}"),
            },
            GazeEvent::Gaze(s) => {
                let i = self.on_gaze(vision, users, s.t, if s.valid { s.gp } else { None });
                let r = vision.pipeline.robust();
                vh.drift
                    .set(r.last_drift_deg(), r.recalibrating(), r.observations());
                intents.push(i);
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

    fn on_gaze(
        &mut self,
        vision: &mut Vision,
        users: &mut UserSide,
        t: Instant,
        gp: Option<[f64; 2]>,
    ) -> Intent {
        let out = vision.on_gaze(t, gp);
        self.seq = self.seq.wrapping_add(1);
        let mut i = out.intent;
        let chosen = i.action;
        let cues = &self.cues;
        if let Some(c) = self.confirm.as_mut() {
            let passed = c.filter(i.action, t).filter(|a| *a != Action::None);
            let released = passed.is_none().then(|| c.poll(t)).flatten();
            if chosen != Action::None && passed.is_none() {
                let _ = cues.send(Cue::ConfirmPending);
            }
            if released.is_some() {
                let _ = cues.send(Cue::Confirmed);
            }
            i.action = passed.or(released).unwrap_or(Action::None);
        }
        // Off the RT thread, never blocking: a full cue queue drops and counts.
        if chosen != Action::None {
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
