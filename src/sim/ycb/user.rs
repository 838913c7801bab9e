//! The synthetic user as the simulated glasses' gaze source: every gaze sample it looks at
//! the simulated world (the truth a person in the chair sees: hand, gripper, blocks),
//! lets the task policy choose what to look at, and lets the eye model produce the gaze
//! point and head pose. It never touches the controller: whatever it achieves goes
//! through the glasses, the vision pipeline and the dwell logic, as for a person.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Point3, Vector3};

use super::eye::{Eye, Resolved, Target};
use super::keys::Keys;
use super::motion_model::MotionModel;
use super::params::UserParams;
use super::policy::{Event, Look, Obs, Policy, Step, Tuning};
use super::table::{card_centre, plate_centre};
use crate::interface::{CameraModel, DwellKind, Interface, Profile, RigidGroup};
use crate::render::art::{group_centre, Placed};
use crate::sim::glasses::{GazeProducer, SimTime};
use crate::sim::panda::view::WorldView;
use crate::sim::panda::WorldSnapshot;

/// Head poses and gaze points the user produced, for the camera and the overlays.
#[derive(Default)]
pub struct UserShared {
    /// (elapsed µs, world_T_cam), newest last, bounded.
    pub heads: Mutex<VecDeque<(u64, Isometry3<f64>)>>,
    /// (elapsed µs, gaze) newest last, bounded.
    pub gazes: Mutex<VecDeque<(u64, Option<[f64; 2]>)>>,
    pub events: Mutex<Vec<(Event, u64)>>,
    /// Set by the session when the controller is up: the experimenter's "go".
    pub go: AtomicBool,
    /// Elapsed µs of the first sample after "go".
    pub started_us: Mutex<Option<u64>>,
    pub done: AtomicBool,
    /// The eye is on a button of the table card (for overlays of presses).
    pub on_card: AtomicBool,
    pub step: Mutex<Option<Step>>,
    /// Task time of each environment-card press (`env_card`).
    pub env_presses: Mutex<Vec<f64>>,
    /// The error model's truth and the buttons the task wants (for the sweep).
    pub truth: Mutex<super::gaze_watch::GazeTruth>,
    /// The controller's pause cue as the user hears it (`HEARD_*`). Sessions that do not
    /// pass it on leave it unknown, and the user does without.
    pub heard: AtomicU8,
    /// Buttons whose activation cue played and the user has not yet taken in (bit per
    /// button), when `HEARD_*` is passed on.
    pub clicks: AtomicU32,
}

/// `UserShared::heard`: no cue passed on.
pub const HEARD_NOTHING: u8 = 0;
/// `UserShared::heard`: not paused.
pub const HEARD_NOT_PAUSED: u8 = 1;
/// `UserShared::heard`: the "paused" cue.
pub const HEARD_PAUSED: u8 = 2;

/// The cue a user hears for a controller mode.
pub fn heard_for(mode: dgui_rt::mode::Mode) -> u8 {
    if mode == dgui_rt::mode::Mode::Paused {
        HEARD_PAUSED
    } else {
        HEARD_NOT_PAUSED
    }
}

const KEEP: usize = 64;

impl UserShared {
    /// The head pose closest to `elapsed_us`.
    pub fn head_at(&self, elapsed_us: u64) -> Option<Isometry3<f64>> {
        let h = self.heads.lock().unwrap_or_else(|e| e.into_inner());
        h.iter()
            .min_by_key(|(t, _)| t.abs_diff(elapsed_us))
            .map(|(_, p)| *p)
    }
    pub fn gaze_at(&self, elapsed_us: u64) -> Option<[f64; 2]> {
        let g = self.gazes.lock().unwrap_or_else(|e| e.into_inner());
        g.iter()
            .min_by_key(|(t, _)| t.abs_diff(elapsed_us))
            .and_then(|(_, p)| *p)
    }
}

/// The world poses of the interface groups for a hand TCP pose: (anchor, world_T_anchor),
/// far group first.
pub fn group_poses(
    iface_art_layout: &[RigidGroup],
    tcp: &Isometry3<f64>,
) -> Vec<(u32, Isometry3<f64>)> {
    // The first group is the end-effector plate, the second the table card (as in the
    // default layouts); further groups lie on the table beside the card.
    let mut out = vec![];
    for (k, g) in iface_art_layout.iter().enumerate() {
        let centre = match k {
            0 => plate_centre(tcp),
            1 => card_centre(),
            _ => Isometry3::translation(0.0, 0.25 * (k as f64 - 1.0), 0.0) * card_centre(),
        };
        out.push((g.anchor, centre * group_centre(g).inverse()));
    }
    out
}

pub struct SyntheticUser {
    /// The environment card's one lamp press, ahead of the task (`env_card`).
    env: Option<super::env_card::EnvCard>,
    sim: Arc<dyn WorldView>,
    iface: Interface,
    layout: Vec<RigidGroup>,
    cam: CameraModel,
    eye: Eye,
    policy: Policy,
    shared: Arc<UserShared>,
    last: Option<(f64, Vector3<f64>)>,
    vel: Vector3<f64>,
    t0: Option<f64>,
    card_buttons: Vec<usize>,
    on_since: (Target, f64),
    vergence: crate::sim::vergence::Vergence,
    gp3: Option<[f64; 3]>,
}

/// Everything the synthetic user is made from.
pub struct UserSetup {
    pub sim: Arc<dyn WorldView>,
    pub iface: Interface,
    pub profile: Profile,
    /// The scene camera as simulated (the user's gaze is reported in its image).
    pub cam: CameraModel,
    pub params: UserParams,
    pub seed: u64,
    /// Target square centre of each block, in order.
    pub squares: Vec<[f64; 2]>,
    pub shared: Arc<UserShared>,
}

impl SyntheticUser {
    pub fn new(s: UserSetup) -> anyhow::Result<SyntheticUser> {
        let UserSetup {
            sim,
            iface,
            profile,
            cam,
            params,
            seed,
            squares,
            shared,
        } = s;
        let profile = &profile;
        let keys = Keys::from_interface(&iface)?;
        let layout = iface.groups();
        anyhow::ensure!(
            layout.len() >= 2,
            "the layout needs a plate group and a table group"
        );
        let card_buttons = layout[1..]
            .iter()
            .flat_map(|g| g.buttons.iter().map(|(b, _)| *b))
            .collect();
        let hold = |k: DwellKind| {
            let d = profile.dwell(k);
            d.dwell.as_micros() as f64 * 1e-6 * d.a_on
        };
        let tune = Tuning {
            latency: params.latency_ms * 1e-3,
            place_tol: params.place_tolerance_m,
            ..Tuning::default()
        };
        let uf = profile.user_frame;
        let mut policy = Policy::new(
            keys,
            MotionModel::from_profile(profile),
            [uf.left, uf.forward, uf.up],
            squares,
            hold(DwellKind::Discrete) + tune.press_margin,
            hold(DwellKind::Deliberate) + tune.press_margin + 0.2,
            tune,
        )
        .with_recalibration(
            profile
                .gaze
                .drift
                .then(|| crate::vision::pipeline::recal_prompts(&iface))
                .flatten(),
        );
        policy.trace = std::env::var_os("DGUI_YCB_TRACE").is_some();
        let env = super::env_card::EnvCard::from_interface(&iface, hold(DwellKind::Discrete));
        Ok(SyntheticUser {
            env,
            sim,
            iface,
            layout,
            cam,
            eye: Eye::new(params, seed, Target::Plate),
            policy,
            shared,
            last: None,
            vel: Vector3::zeros(),
            t0: None,
            card_buttons,
            on_since: (Target::Plate, 0.0),
            vergence: crate::sim::vergence::Vergence::new(seed),
            gp3: None,
        })
    }

    fn eye_state(&self) -> (Target, f64) {
        self.on_since
    }

    fn observe(&mut self, w: &WorldSnapshot, t: f64, on: Target, since: f64) -> Obs {
        let p = w.hand_tcp.translation.vector;
        // Velocity as seen: smoothed finite differences of the hand position.
        if let Some((lt, lp)) = self.last {
            let dt = t - lt;
            if dt > 1e-3 {
                let v = (p - lp) / dt;
                self.vel = self.vel * 0.5 + v * 0.5;
            }
        }
        self.last = Some((t, p));
        let heard = self.shared.heard.load(Ordering::Relaxed);
        Obs {
            t,
            tcp: p,
            vel: self.vel,
            width: w.gripper_width,
            grasped: w.gripper_grasped,
            blocks: w
                .blocks
                .iter()
                .map(|b| (b.pose.translation.vector, b.grasped))
                .collect(),
            on,
            since,
            pressed: Vector3::new(
                w.external_wrench[0],
                w.external_wrench[1],
                w.external_wrench[2],
            ),
            paused: (heard != HEARD_NOTHING).then_some(heard == HEARD_PAUSED),
            clicks: (heard != HEARD_NOTHING).then(|| self.shared.clicks.swap(0, Ordering::Relaxed)),
        }
    }
}

impl GazeProducer for SyntheticUser {
    fn gaze(&mut self, st: SimTime) -> Option<[f64; 2]> {
        let now = st.elapsed_us as f64 * 1e-6;
        let w = self.sim.world();
        if self.shared.go.load(Ordering::Acquire) && !self.policy.done() {
            let t0 = *self.t0.get_or_insert(now);
            if let Ok(mut s) = self.shared.started_us.lock() {
                s.get_or_insert(st.elapsed_us);
            }
            let o = self.observe(&w, now - t0, Target::Plate, 0.0);
            // The eye's own state (since when it is where), in task time.
            let (on, since) = self.eye_state();
            let o = Obs {
                on,
                since: since - t0,
                ..o
            };
            let env = self.env.as_mut().and_then(|c| c.look(&o));
            if let Some(t) = self.env.as_mut().and_then(|c| c.take_press()) {
                (self.shared.env_presses.lock())
                    .unwrap_or_else(|e| e.into_inner())
                    .push(t);
            }
            match env.unwrap_or_else(|| self.policy.step(&o)) {
                Look::At(t) => self.eye.want(t, now),
                Look::Glance(t, d) => self.eye.glance(t, d, Target::Plate, now),
                Look::Keep => {}
            }
            let events = self.policy.take_events();
            if !events.is_empty() {
                let mut log = self.shared.events.lock().unwrap_or_else(|e| e.into_inner());
                for e in events {
                    log.push((e, st.elapsed_us));
                }
            }
            if let Ok(mut s) = self.shared.step.lock() {
                *s = Some(self.policy.step_now());
            }
            if self.policy.done() {
                self.shared.done.store(true, Ordering::Release);
            }
        }
        let poses = group_poses(&self.layout, &w.hand_tcp);
        let placed = Placed {
            iface: &self.iface,
            layout: &self.layout,
            poses: &poses,
        };
        let plate_c = plate_centre(&w.hand_tcp).translation.vector;
        let card_c = card_centre().translation.vector;
        let card_buttons = &self.card_buttons;
        let resolve = |t: Target| -> Resolved {
            match t {
                Target::Button(i) => {
                    let p = placed
                        .button_world(i)
                        .map(|b| b * Point3::origin())
                        .unwrap_or(Point3::from(plate_c));
                    let a = if card_buttons.contains(&i) {
                        card_c
                    } else {
                        plate_c
                    };
                    Resolved {
                        fixation: p,
                        attention: Point3::from(a),
                    }
                }
                Target::Plate => Resolved {
                    fixation: Point3::from(plate_c),
                    attention: Point3::from(plate_c),
                },
                Target::Card => Resolved {
                    fixation: Point3::from(card_c),
                    attention: Point3::from(card_c),
                },
                Target::Point(p) => Resolved {
                    fixation: Point3::from(p),
                    attention: Point3::from(p),
                },
            }
        };
        let out = self.eye.step(now, &self.cam, &resolve);
        self.on_since = (out.on, out.since);
        self.gp3 = out.gaze.and_then(|_| {
            self.vergence
                .point(out.fixation_cam.coords.map(|c| c * 1000.0).into())
        });
        let on_card = matches!(out.on, Target::Button(i) if self.card_buttons.contains(&i));
        self.shared.on_card.store(on_card, Ordering::Relaxed);
        if let Ok(mut g) = self.shared.truth.lock() {
            let button = |t: Target| match t {
                Target::Button(i) => Some(i),
                _ => None,
            };
            g.offset = self.eye.true_offset_deg();
            g.wanted = [button(self.eye.wanted()), button(out.on)];
            if g.slips.len() != self.eye.slips().len() {
                g.slips = self.eye.slips().to_vec();
            }
        }
        {
            let mut h = self.shared.heads.lock().unwrap_or_else(|e| e.into_inner());
            h.push_back((st.elapsed_us, out.world_t_cam));
            while h.len() > KEEP {
                h.pop_front();
            }
        }
        {
            let mut g = self.shared.gazes.lock().unwrap_or_else(|e| e.into_inner());
            g.push_back((st.elapsed_us, out.gaze));
            while g.len() > KEEP {
                g.pop_front();
            }
        }
        out.gaze
    }

    fn gaze3d(&mut self) -> Option<[f64; 3]> {
        self.gp3
    }
}
