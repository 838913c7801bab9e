//! The synthetic user's task policy, sans-IO: from what they see (the sim's truth about
//! the hand, the gripper and the blocks) and where their own eye is, decide what to look
//! at next. It arms the controller with the deliberate ARM dwell, then for each block:
//! hand above it, down, CLOSE, up, above its square, down, OPEN, up — steering with the
//! arrow that reduces the largest position error in the user's frame: long looks while far
//! (looking away early enough for the hand to coast to a stop), short planned glances
//! to nudge it when close, until the error is within tolerance.

use nalgebra::Vector3;

use super::eye::Target;
use super::keys::{bit, Arrow, Keys};
use super::motion_model::MotionModel;
use super::table::{GRASP_Z, RELEASE_CLEARANCE, TRAVEL_Z};
use crate::sim::panda::world::BLOCK_SIZE;

/// What the user perceives at one instant.
#[derive(Clone, Debug)]
pub struct Obs {
    pub t: f64,
    pub tcp: Vector3<f64>,
    /// Hand velocity (m/s), base frame, as judged by eye.
    pub vel: Vector3<f64>,
    pub width: f64,
    pub grasped: bool,
    /// Block centres and whether each is in the hand.
    pub blocks: Vec<(Vector3<f64>, bool)>,
    /// Where the eye is and since when.
    pub on: Target,
    pub since: f64,
    /// The force the hand is pressed with by what it touches (N, base frame, pointing
    /// away from it): a person sees the hand squashed against the table or a block.
    pub pressed: Vector3<f64>,
    /// The controller's "paused" cue as heard, when the session passes its cues on.
    pub paused: Option<bool>,
    /// The buttons whose activation cue was heard since the last observation (bit per
    /// button), when the session passes its cues on.
    pub clicks: Option<u32>,
}

/// A user who hears the activation cues holds a button until its click, up to this long
/// past the planned hold (s).
const CLICK_PATIENCE_S: f64 = 1.5;

/// Pressed this hard, the hand is stuck against something (the software stop is at
/// 30 N, and a retreat lasts while it stays above 20 N); a held block weighs under 5 N.
const PRESSED_N: f64 = 15.0;
/// How long a person looks at the arrow that backs the hand away from a contact.
const BACK_AWAY_S: f64 = 1.5;

/// What the policy asks of the eye.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Look {
    At(Target),
    /// A planned glance of that many seconds, then back to the plate.
    Glance(Target, f64),
    /// Carry on (a planned glance is running).
    Keep,
}

#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Step {
    Arm,
    Above(usize),
    Descend(usize),
    Close(usize),
    /// Lift; `true` while carrying the block.
    Lift(usize, bool),
    AboveSquare(usize),
    DescendPlace(usize),
    Open(usize),
    Done,
}

impl Step {
    pub fn name(self) -> &'static str {
        match self {
            Step::Arm => "arm",
            Step::Above(_) => "move above block",
            Step::Descend(_) => "descend",
            Step::Close(_) => "close gripper",
            Step::Lift(_, true) => "lift",
            Step::Lift(_, false) => "retreat",
            Step::AboveSquare(_) => "move above square",
            Step::DescendPlace(_) => "lower onto square",
            Step::Open(_) => "open gripper",
            Step::Done => "done",
        }
    }
    pub fn block(self) -> Option<usize> {
        match self {
            Step::Arm | Step::Done => None,
            Step::Above(i)
            | Step::Descend(i)
            | Step::Close(i)
            | Step::Lift(i, _)
            | Step::AboveSquare(i)
            | Step::DescendPlace(i)
            | Step::Open(i) => Some(i),
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq)]
enum Sub {
    /// Watching the hand come to rest before judging the error.
    Settle {
        entered: f64,
        still_since: Option<f64>,
    },
    /// Looking at an arrow while the hand moves; `glance` = planned duration.
    Drive {
        arrow: Arrow,
        glance: Option<f64>,
        started: f64,
    },
    /// Holding a button for `hold` seconds of fixation.
    Press {
        button: usize,
        hold: f64,
        started: f64,
    },
    /// Back on the hand after a press, waiting for its effect.
    Await { since: f64 },
    /// Following a recalibration's prompts: a steady look at each button in turn.
    Recal { k: usize, since: f64 },
}

/// How long the user looks at each prompted button of a recalibration (s): the pipeline
/// takes a fixation after 400 ms; a person told "look at OPEN" stays a little longer.
const RECAL_LOOK_S: f64 = 1.5;
/// A recalibration that has not finished by then is abandoned (s).
const RECAL_GIVE_UP_S: f64 = 15.0;
/// The user does not ask for another recalibration sooner than this (s).
const RECAL_AGAIN_S: f64 = 30.0;
/// The hand still moves this fast (m/s)…
const UNWANTED_MPS: f64 = 0.01;
/// …this long after the eye left every arrow (s): the hand moves by itself. A look that
/// ended stops the motion within the dwell's drain (0.32 s) and the servo's deceleration.
const UNWANTED_AFTER_S: f64 = 1.0;
/// A motion's start click this long after the eye left every arrow is not that look's
/// (it fires 160 ms after the gaze arrives, plus the pipeline's lag) (s).
const CLICK_AFTER_S: f64 = 0.6;
/// A look at an arrow moves the hand its way within this (s): the motion of the look
/// before has stopped, and this one has started (160 ms).
const WRONG_WAY_AFTER_S: f64 = 0.6;

#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    Step {
        step: Step,
        t: f64,
    },
    GaveUp {
        block: usize,
        t: f64,
        why: &'static str,
    },
    Rearm {
        t: f64,
    },
    /// Nothing responds to the user's looks: they ask for a recalibration (the paper's
    /// users were told to recalibrate when the robot "did not respond").
    Recalibrate {
        t: f64,
    },
    /// The robot did what the user did not ask: the hand moved by itself or another way
    /// than the arrow looked at, the gripper moved on another button's press, or a cue
    /// came (a click, the pause) that no look of the user's asked for.
    Unwanted {
        t: f64,
        what: &'static str,
    },
}

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Tuning {
    /// Horizontal tolerance when picking (m).
    pub pick_tol: f64,
    pub place_tol: f64,
    /// Vertical tolerance at the grasp / release height (m).
    pub z_tol: f64,
    /// Beyond this error a long look (with an early look-away), below it a planned glance.
    pub coarse: f64,
    /// The user's own saccade latency (s), which they allow for.
    pub latency: f64,
    /// Extra fixation beyond the dwell a button needs (s).
    pub press_margin: f64,
    /// Give a block up after this long (s).
    pub block_budget: f64,
}

impl Default for Tuning {
    fn default() -> Self {
        Tuning {
            pick_tol: 0.004,
            place_tol: 0.003,
            z_tol: 0.0025,
            coarse: 0.025,
            latency: 0.2,
            press_margin: 0.3,
            block_budget: 180.0,
        }
    }
}

pub struct Policy {
    keys: Keys,
    /// The card's buttons and the arrows, as activation masks (for the cues heard).
    card_mask: u32,
    arrow_mask: u32,
    model: MotionModel,
    /// Base-frame directions of the user's left, forward, up.
    dirs: [Vector3<f64>; 3],
    squares: Vec<[f64; 2]>,
    discrete_hold: f64,
    deliberate_hold: f64,
    tune: Tuning,
    step: Step,
    sub: Sub,
    block_start: f64,
    retries: u32,
    stalls: u32,
    presses: u32,
    width_hist: Option<(f64, f64)>,
    /// Hand position at the last glance decision and how many glances in a row left it
    /// where it was (the controller is not responding).
    last_glance: Option<Vector3<f64>>,
    idle_glances: u32,
    /// Width when a press started (to see the gripper respond).
    width_at_press: f64,
    /// After this press (a reset), press ARM next.
    then_arm: bool,
    /// The recalibration's prompts when the controller offers one (its drift correction
    /// is on), and when the user last asked for it.
    recal: Option<[usize; 3]>,
    last_recal: f64,
    /// Rounds of three unanswered presses (what the next round tries).
    press_rounds: u32,
    /// The pause cue at the last step, and the button of the last press.
    heard_paused: Option<bool>,
    last_press: Option<usize>,
    /// PAUSE presses since the pause cue that did not resume.
    unpause_tries: u32,
    events: Vec<Event>,
    /// Print every change of what the user is doing (DGUI_YCB_TRACE=1).
    pub trace: bool,
}

impl Policy {
    pub fn new(
        keys: Keys,
        model: MotionModel,
        dirs: [[f64; 3]; 3],
        squares: Vec<[f64; 2]>,
        discrete_hold: f64,
        deliberate_hold: f64,
        tune: Tuning,
    ) -> Policy {
        Policy {
            card_mask: keys.card_mask(),
            arrow_mask: keys.arrow_mask(),
            keys,
            model,
            dirs: dirs.map(Vector3::from),
            squares,
            discrete_hold,
            deliberate_hold,
            tune,
            step: Step::Arm,
            sub: Sub::Settle {
                entered: 0.0,
                still_since: None,
            },
            block_start: 0.0,
            retries: 0,
            stalls: 0,
            presses: 0,
            width_hist: None,
            last_glance: None,
            idle_glances: 0,
            width_at_press: 0.0,
            then_arm: false,
            recal: None,
            last_recal: f64::MIN,
            press_rounds: 0,
            heard_paused: None,
            last_press: None,
            unpause_tries: 0,
            events: vec![Event::Step {
                step: Step::Arm,
                t: 0.0,
            }],
            trace: false,
        }
    }

    /// The controller can recalibrate the gaze, prompting for these buttons in order.
    pub fn with_recalibration(mut self, prompts: Option<[usize; 3]>) -> Self {
        self.recal = prompts;
        self
    }

    /// Nothing responded twice over: ask for a recalibration, if the controller offers
    /// one and the last was a while ago.
    fn wants_recal(&self, t: f64) -> bool {
        self.recal.is_some() && t - self.last_recal > RECAL_AGAIN_S
    }

    fn start_recal(&mut self, t: f64) -> Look {
        self.last_recal = t;
        self.events.push(Event::Recalibrate { t });
        self.sub = Sub::Recal { k: 0, since: t };
        Look::At(Target::Plate)
    }

    fn follow_recal(&mut self, o: &Obs, k: usize, since: f64) -> Look {
        let Some(p) = self.recal else {
            return Look::At(Target::Plate);
        };
        let t = o.t;
        // The prompt is heard after the request; the first look follows it.
        if t - since < 0.3 {
            return Look::At(Target::Plate);
        }
        if k >= p.len() || t - since > RECAL_GIVE_UP_S {
            self.sub = Sub::Settle {
                entered: t,
                still_since: None,
            };
            return Look::At(Target::Plate);
        }
        if o.on == Target::Button(p[k]) && t - o.since >= RECAL_LOOK_S {
            self.sub = Sub::Recal { k: k + 1, since };
        }
        Look::At(Target::Button(p[k.min(p.len() - 1)]))
    }

    pub fn step_now(&self) -> Step {
        self.step
    }
    pub fn done(&self) -> bool {
        self.step == Step::Done
    }
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    fn go(&mut self, s: Step, t: f64) {
        if let (Some(a), Some(b)) = (s.block(), self.step.block()) {
            if a != b {
                self.block_start = t;
                self.retries = 0;
            }
        } else if s.block().is_some() {
            self.block_start = t;
        }
        self.step = s;
        self.presses = 0;
        self.press_rounds = 0;
        self.sub = Sub::Settle {
            entered: t,
            still_since: None,
        };
        self.events.push(Event::Step { step: s, t });
    }

    fn next_block(&mut self, i: usize, t: f64) {
        if i + 1 < self.squares.len() {
            self.go(Step::Above(i + 1), t);
        } else {
            self.go(Step::Done, t);
        }
    }

    /// Desired minus current, base frame, and (horizontal, vertical) tolerance — or `None`
    /// for steps that are button presses.
    fn goal(&self, o: &Obs) -> Option<(Vector3<f64>, f64, f64)> {
        let block = |i: usize| o.blocks.get(i).map(|b| b.0).unwrap_or(o.tcp);
        match self.step {
            Step::Above(i) => {
                let b = block(i);
                Some((
                    Vector3::new(b.x - o.tcp.x, b.y - o.tcp.y, TRAVEL_Z - o.tcp.z),
                    self.tune.pick_tol,
                    0.02,
                ))
            }
            Step::Descend(i) => {
                let b = block(i);
                Some((
                    Vector3::new(b.x - o.tcp.x, b.y - o.tcp.y, GRASP_Z - o.tcp.z),
                    self.tune.pick_tol * 1.5,
                    self.tune.z_tol,
                ))
            }
            Step::Lift(_, _) => Some((
                Vector3::new(0.0, 0.0, TRAVEL_Z - o.tcp.z),
                f64::INFINITY,
                0.015,
            )),
            Step::AboveSquare(i) => {
                let (b, s) = (block(i), self.squares[i]);
                Some((
                    Vector3::new(s[0] - b.x, s[1] - b.y, TRAVEL_Z - o.tcp.z),
                    self.tune.place_tol,
                    0.02,
                ))
            }
            Step::DescendPlace(i) => {
                let (b, s) = (block(i), self.squares[i]);
                let bottom = b.z - BLOCK_SIZE / 2.0;
                Some((
                    Vector3::new(s[0] - b.x, s[1] - b.y, RELEASE_CLEARANCE - bottom),
                    self.tune.place_tol + 0.001,
                    self.tune.z_tol,
                ))
            }
            _ => None,
        }
    }

    fn gripper_settled(&mut self, o: &Obs) -> bool {
        let settled = match self.width_hist {
            Some((w, since)) if (o.width - w).abs() < 0.0005 => o.t - since > 0.25,
            _ => {
                self.width_hist = Some((o.width, o.t));
                false
            }
        };
        settled && (o.width - self.width_at_press).abs() > 0.003
    }

    /// One gaze sample's worth of deciding.
    pub fn step(&mut self, o: &Obs) -> Look {
        let before = self.sub;
        let look = self.decide(o);
        if self.trace && std::mem::discriminant(&before) != std::mem::discriminant(&self.sub) {
            eprintln!(
                "ycb-user t={:.2} {:?} {:?} -> {:?} look {:?} eye {:?}",
                o.t, self.step, before, self.sub, look, o.on
            );
        }
        look
    }

    fn decide(&mut self, o: &Obs) -> Look {
        let t = o.t;
        let turned_paused = self.heard_paused == Some(false) && o.paused == Some(true);
        self.heard_paused = o.paused;
        if o.paused != Some(true) {
            self.unpause_tries = 0;
        }
        if turned_paused && self.last_press != Some(self.keys.pause) {
            if let Some(l) = self.unwanted(o, "paused on a look at another button") {
                return l;
            }
        }
        if let Some(i) = self.step.block() {
            if t - self.block_start > self.tune.block_budget && !matches!(self.step, Step::Open(_))
            {
                self.events.push(Event::GaveUp {
                    block: i,
                    t,
                    why: "out of time",
                });
                if o.grasped {
                    self.go(Step::Open(i), t);
                } else {
                    self.next_block(i, t);
                }
                return Look::At(Target::Plate);
            }
            let carrying = matches!(
                self.step,
                Step::AboveSquare(_) | Step::DescendPlace(_) | Step::Lift(_, true)
            );
            if carrying && !o.blocks.get(i).is_some_and(|b| b.1) {
                self.events.push(Event::GaveUp {
                    block: i,
                    t,
                    why: "dropped",
                });
                self.go(Step::Lift(i, false), t);
            }
        }
        match self.sub {
            Sub::Settle {
                entered,
                still_since,
            } => self.settle(o, entered, still_since),
            Sub::Drive {
                arrow,
                glance,
                started,
            } => self.drive(o, arrow, glance, started),
            Sub::Press {
                button,
                hold,
                started,
            } => {
                let clicked = o.clicks.map(|c| c & bit(button) != 0);
                let others = o.clicks.unwrap_or(0) & self.card_mask & !bit(button);
                if others != 0 {
                    // Another card button clicked during the press: the look lands on it.
                    if let Some(l) = self.unwanted(o, "another button clicked on a press") {
                        return l;
                    }
                }
                let gripper_key = button == self.keys.open || button == self.keys.close;
                if !gripper_key && (o.width - self.width_at_press).abs() > 0.003 {
                    // A press of ARM (or RESET, PAUSE) moved the gripper: the look lands
                    // on a neighbour of the button.
                    self.width_at_press = o.width;
                    if let Some(l) = self.unwanted(o, "gripper moved on a press of another button")
                    {
                        return l;
                    }
                }
                // Held long enough: as planned, or, hearing the cues, once it clicked (or
                // it never does, with some patience).
                let held = o.on == Target::Button(button) && t - o.since >= hold;
                let done = match clicked {
                    None => held,
                    Some(c) => c || (held && t - o.since >= hold + CLICK_PATIENCE_S),
                };
                if done {
                    if std::mem::take(&mut self.then_arm) {
                        return self.press(self.keys.arm, self.deliberate_hold, t);
                    }
                    self.sub = Sub::Await { since: t };
                    self.width_hist = None;
                    return Look::At(Target::Plate);
                }
                if t - started > hold + 5.0 {
                    self.then_arm = false;
                    // Something keeps the eye off it (glances, blinks): start over.
                    self.sub = Sub::Await { since: t };
                    return Look::At(Target::Plate);
                }
                Look::At(Target::Button(button))
            }
            Sub::Await { since } => {
                if self.moves_by_itself(o, since) {
                    if let Some(l) = self.unwanted(o, "hand moves while only watched") {
                        return l;
                    }
                }
                self.await_effect(o, since)
            }
            Sub::Recal { k, since } => self.follow_recal(o, k, since),
        }
    }

    fn press(&mut self, button: usize, hold: f64, t: f64) -> Look {
        self.presses += 1;
        self.last_press = Some(button);
        self.sub = Sub::Press {
            button,
            hold,
            started: t,
        };
        Look::At(Target::Button(button))
    }

    fn settle(&mut self, o: &Obs, entered: f64, still_since: Option<f64>) -> Look {
        let t = o.t;
        let speed = o.vel.norm();
        let still = if speed < 0.002 {
            still_since.or(Some(t))
        } else {
            None
        };
        self.sub = Sub::Settle {
            entered,
            still_since: still,
        };
        let rested = still.is_some_and(|s| t - s >= 0.2) && t - entered >= 0.35;
        if !rested {
            if self.moves_by_itself(o, entered) {
                if let Some(l) = self.unwanted(o, "hand moves while only watched") {
                    return l;
                }
            }
            return Look::At(Target::Plate);
        }
        // Stuck against the table or a block (after a collision stop and its reset, the
        // controller only lets the hand move away from it): back away first, with the
        // arrow that points most nearly away from the contact.
        if let Some(arrow) = self.away_from_contact(o) {
            self.sub = Sub::Drive {
                arrow,
                glance: Some(BACK_AWAY_S),
                started: t,
            };
            return Look::Glance(Target::Button(arrow.button), BACK_AWAY_S);
        }
        if o.paused == Some(true) && self.unpause_tries < 2 && self.step != Step::Done {
            // The pause cue was heard: resume first. Twice without effect, the look
            // misses PAUSE too: on as if not heard (the rounds end in a recalibration).
            self.unpause_tries += 1;
            return self.press(self.keys.pause, self.discrete_hold, t);
        }
        match self.step {
            Step::Done => Look::At(Target::Plate),
            Step::Arm => {
                self.width_at_press = o.width;
                self.press(self.keys.arm, self.deliberate_hold, t)
            }
            // Already held (a press the user did not see take, before a surprise):
            // pressing CLOSE again would change nothing, forever.
            Step::Close(i) if o.grasped && o.blocks.get(i).is_some_and(|b| b.1) => {
                self.retries = 0;
                self.go(Step::Lift(i, true), t);
                Look::At(Target::Plate)
            }
            Step::Close(_) => {
                self.width_at_press = o.width;
                self.press(self.keys.close, self.discrete_hold, t)
            }
            Step::Open(_) => {
                self.width_at_press = o.width;
                self.press(self.keys.open, self.discrete_hold, t)
            }
            _ => {
                let Some((e, tol_h, tol_v)) = self.goal(o) else {
                    return Look::At(Target::Plate);
                };
                let eu = self.dirs.map(|d| d.dot(&e));
                let tol = [tol_h, tol_h, tol_v];
                let worst = (0..3)
                    .map(|k| (k, eu[k].abs() - tol[k]))
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, -1.0));
                if worst.1 <= 0.0 {
                    let next = match self.step {
                        Step::Above(i) => Step::Descend(i),
                        Step::Descend(i) => Step::Close(i),
                        Step::Lift(i, true) => Step::AboveSquare(i),
                        Step::Lift(i, false) => {
                            self.next_block(i, t);
                            return Look::At(Target::Plate);
                        }
                        Step::AboveSquare(i) => Step::DescendPlace(i),
                        Step::DescendPlace(i) => Step::Open(i),
                        s => s,
                    };
                    self.go(next, t);
                    return Look::At(Target::Plate);
                }
                let k = worst.0;
                let Some(arrow) = self.keys.arrow(k, eu[k].signum()) else {
                    return Look::At(Target::Plate);
                };
                let dist = eu[k].abs();
                if dist > self.tune.coarse {
                    self.sub = Sub::Drive {
                        arrow,
                        glance: None,
                        started: t,
                    };
                    Look::At(Target::Button(arrow.button))
                } else {
                    // Glances that leave the hand where it was: the controller is not
                    // responding (stopped, disarmed). A person re-arms.
                    let moved = self.last_glance.is_none_or(|p| (o.tcp - p).norm() > 0.0005);
                    self.idle_glances = if moved { 0 } else { self.idle_glances + 1 };
                    self.last_glance = Some(o.tcp);
                    if self.idle_glances >= 3 {
                        self.idle_glances = 0;
                        self.last_glance = None;
                        return self.stalled(o);
                    }
                    // Aim a little short: an undershoot costs a glance, an overshoot two.
                    let d = self.model.glance_for(k, 0.85 * dist);
                    self.sub = Sub::Drive {
                        arrow,
                        glance: Some(d),
                        started: t,
                    };
                    Look::Glance(Target::Button(arrow.button), d)
                }
            }
        }
    }

    /// Watching the hand, not an arrow, for a while, and it still moves — or, hearing
    /// the cues, a motion's start click comes.
    fn moves_by_itself(&self, o: &Obs, watching_since: f64) -> bool {
        let watching = o.on == Target::Plate;
        let for_s = o.t - watching_since.max(o.since);
        let clicked = o.clicks.is_some_and(|c| c & self.arrow_mask != 0);
        watching
            && ((for_s >= UNWANTED_AFTER_S && o.vel.norm() > UNWANTED_MPS)
                || (for_s >= CLICK_AFTER_S && clicked))
    }

    /// The robot did something the user did not ask for: it is the gaze, as the paper's
    /// users were told; ask for a recalibration (if offered, and not just done).
    fn unwanted(&mut self, o: &Obs, what: &'static str) -> Option<Look> {
        let t = o.t;
        if !self.wants_recal(t) {
            return None;
        }
        self.events.push(Event::Unwanted { t, what });
        // Whatever moved the hand may have moved it off the block or the square: check
        // the position again before the grasp or the release.
        match self.step {
            Step::Close(i) if !o.grasped => self.go(Step::Descend(i), t),
            Step::Open(i) if o.blocks.get(i).is_some_and(|b| b.1) => {
                self.go(Step::DescendPlace(i), t)
            }
            _ => {}
        }
        Some(self.start_recal(t))
    }

    fn away_from_contact(&self, o: &Obs) -> Option<Arrow> {
        let n = o.pressed.norm();
        if n.is_nan() || n < PRESSED_N {
            return None;
        }
        let u = o.pressed / n;
        let (k, c) = (0..3)
            .map(|k| (k, self.dirs[k].dot(&u)))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))?;
        // The arrow must point clearly away: half the push or more along it.
        if c.abs() < 0.5 {
            return None;
        }
        self.keys.arrow(k, c.signum())
    }

    fn drive(&mut self, o: &Obs, arrow: Arrow, glance: Option<f64>, started: f64) -> Look {
        let t = o.t;
        let settle = Sub::Settle {
            entered: t,
            still_since: None,
        };
        let on_it = o.on == Target::Button(arrow.button);
        if o.vel.norm() > 0.01 {
            self.stalls = 0;
        }
        // Looking at the arrow and nothing moves: the controller is not armed (or paused,
        // or stopped). A person re-arms; if that does not help, toggles pause.
        if on_it && t - o.since > 1.2 && o.vel.norm() < 0.001 {
            return self.stalled(o);
        }
        // Looking at the arrow and the hand goes another way: the look lands on a
        // neighbouring arrow.
        let speed = o.vel.norm();
        let along = self.dirs[arrow.axis].dot(&o.vel) * arrow.sign;
        if on_it && t - o.since > WRONG_WAY_AFTER_S && speed > UNWANTED_MPS && along < 0.5 * speed {
            if let Some(l) = self.unwanted(o, "hand moves another way than the arrow looked at") {
                return l;
            }
        }
        match glance {
            Some(_) => {
                // The eye runs the glance; it is over once the eye is back on the plate.
                let back = o.on == Target::Plate && o.since > started;
                if back || t - started > 8.0 {
                    self.sub = settle;
                    return Look::At(Target::Plate);
                }
                Look::Keep
            }
            None => {
                let Some((e, _, _)) = self.goal(o) else {
                    self.sub = settle;
                    return Look::At(Target::Plate);
                };
                let k = arrow.axis;
                let d = self.dirs[k];
                let remaining = d.dot(&e) * arrow.sign;
                let v = d.dot(&o.vel) * arrow.sign;
                let stop = self
                    .model
                    .stopping_distance(k, v.max(0.0), self.tune.latency);
                if remaining - stop <= 0.006 || t - started > 20.0 {
                    self.sub = settle;
                    return Look::At(Target::Plate);
                }
                Look::At(Target::Button(arrow.button))
            }
        }
    }

    /// Looking at arrows moves nothing: re-arm; if that did not help and the card has a
    /// RESET button, reset (then re-arm: a stop that Arm cannot clear, like a collision,
    /// needs the reset first); if that did not help either, toggle pause (a user who
    /// paused by a stray look). Without a RESET button: arm and pause in turn.
    fn stalled(&mut self, o: &Obs) -> Look {
        self.stalls += 1;
        let cycle = if self.keys.reset.is_some() { 3 } else { 2 };
        // Re-arming (and resetting) did not help: it is the gaze, not the arm.
        if self.stalls.is_multiple_of(cycle) && self.wants_recal(o.t) {
            return self.start_recal(o.t);
        }
        self.events.push(Event::Rearm { t: o.t });
        self.width_at_press = o.width;
        match (self.stalls % cycle, self.keys.reset) {
            (1, _) => self.press(self.keys.arm, self.deliberate_hold, o.t),
            (2, Some(reset)) => {
                self.then_arm = true;
                self.press(reset, self.deliberate_hold, o.t)
            }
            _ => self.press(self.keys.pause, self.discrete_hold, o.t),
        }
    }

    fn await_effect(&mut self, o: &Obs, since: f64) -> Look {
        let t = o.t;
        match self.step {
            Step::Arm => {
                if t - since > 0.3 {
                    let first = self.squares.is_empty();
                    if first {
                        self.go(Step::Done, t);
                    } else {
                        self.go(Step::Above(0), t);
                    }
                }
            }
            Step::Close(i) => {
                if self.gripper_settled(o) {
                    if o.grasped && o.blocks.get(i).is_some_and(|b| b.1) {
                        // Held: the misses before it are over. Left counting, the
                        // release on the square would read as "open after a missed
                        // grasp" and send the user back for the same block, forever
                        // (a CI run re-placed block 1 seven times until its timeout).
                        self.retries = 0;
                        self.go(Step::Lift(i, true), t);
                    } else {
                        // Missed: open and try again (twice), then leave it.
                        self.retries += 1;
                        self.go(Step::Open(i), t);
                    }
                } else if t - since > 3.0 {
                    self.retry_press(o, t);
                }
            }
            Step::Open(i) => {
                if self.gripper_settled(o) || (o.width > 0.075 && t - since > 0.3) {
                    let placed = !o.blocks.get(i).is_some_and(|b| b.1);
                    if placed && self.retries > 0 && self.retries <= 2 {
                        // Open after a missed grasp: back above the block.
                        self.go(Step::Above(i), t);
                    } else {
                        if self.retries > 2 {
                            self.events.push(Event::GaveUp {
                                block: i,
                                t,
                                why: "grasp failed",
                            });
                        }
                        self.retries = 0;
                        self.go(Step::Lift(i, false), t);
                    }
                } else if t - since > 3.0 {
                    self.retry_press(o, t);
                }
            }
            // After a re-arm or pause toggle: back to steering.
            _ => {
                if t - since > 0.3 {
                    self.sub = Sub::Settle {
                        entered: t,
                        still_since: None,
                    };
                }
            }
        }
        Look::At(Target::Plate)
    }

    /// The button press had no visible effect: press again (the controller may have been
    /// disarmed); after three, re-arm first.
    fn retry_press(&mut self, o: &Obs, t: f64) {
        self.width_at_press = o.width;
        if self.presses >= 3 {
            self.presses = 0;
            self.press_rounds += 1;
            // Re-arm; if that did not help, reset then arm (a latched stop such as a
            // collision needs the reset); then it is the gaze: recalibrate.
            let round = self.press_rounds % 3;
            if round == 0 && self.wants_recal(t) {
                self.start_recal(t);
                return;
            }
            self.events.push(Event::Rearm { t });
            let hold = self.deliberate_hold;
            match (round, self.keys.reset) {
                (2, Some(reset)) => {
                    self.then_arm = true;
                    self.press(reset, hold, t);
                }
                _ => {
                    let arm = self.keys.arm;
                    self.press(arm, hold, t);
                }
            }
            // After the arm press, Await → the same step's press again.
            return;
        }
        self.sub = Sub::Settle {
            entered: t,
            still_since: None,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::super::eye::{Eye, Resolved};
    use super::super::params::UserParams;
    use super::*;
    use crate::interface::{ButtonAction, CameraModel, Profile};
    use dgui_rt::dwell::Dwell;
    use dgui_rt::time::Instant;
    use nalgebra::Point3;

    /// The policy on the shipped layout and profile, with these target squares.
    fn default_policy(squares: Vec<[f64; 2]>) -> (Policy, Keys, crate::interface::Interface) {
        let text = super::super::config_gen::default_layout_text();
        let vc = crate::interface::toml_layout::parse(std::path::Path::new("layout.toml"), &text)
            .unwrap();
        let profile = Profile::default();
        let keys = Keys::from_interface(&vc.interface).unwrap();
        let uf = profile.user_frame;
        let p = Policy::new(
            keys.clone(),
            MotionModel::from_profile(&profile),
            [uf.left, uf.forward, uf.up],
            squares,
            1.1,
            2.5,
            Tuning::default(),
        );
        (p, keys, vc.interface)
    }

    /// The policy against an idealised controller: the default layout's dwell on every
    /// button the eye is on, v = v_ref · activation along the arrow's user axis, the arm
    /// moving exactly as commanded. Returns the hand and the step reached.
    fn closed_loop(block: Vector3<f64>, seconds: f64) -> (Vector3<f64>, Step) {
        let (mut p, keys, iface) = default_policy(vec![[0.40, 0.03]]);
        let profile = Profile::default();
        let uf = profile.user_frame;
        let mut eye = Eye::new(UserParams::zero_noise(), 1, Target::Plate);
        let cam = CameraModel::tobii_g2_1080p();
        let resolve = |_: Target| Resolved {
            fixation: Point3::new(0.5, 0.0, 0.3),
            attention: Point3::new(0.5, 0.0, 0.3),
        };
        let mut dwell: Vec<Dwell> = iface.buttons.iter().map(|_| Dwell::new()).collect();
        let mut tcp = Vector3::new(0.5, 0.0, 0.12);
        let mut vel = Vector3::zeros();
        let dt = 0.02;
        let mut on = (Target::Plate, 0.0);
        for n in 0..(seconds / dt) as u64 {
            let t = n as f64 * dt;
            let o = Obs {
                t,
                tcp,
                vel,
                width: 0.08,
                grasped: false,
                blocks: vec![(block, false)],
                on: on.0,
                since: on.1,
                pressed: Vector3::zeros(),
                paused: None,
                clicks: None,
            };
            match p.step(&o) {
                Look::At(x) => eye.want(x, t),
                Look::Glance(x, d) => eye.glance(x, d, Target::Plate, t),
                Look::Keep => {}
            }
            let e = eye.step(t, &cam, &resolve);
            on = (e.on, e.since);
            let now = Instant::from_micros((t * 1e6) as u64);
            let mut a = [0.0; 3];
            for (i, b) in iface.buttons.iter().enumerate() {
                let prof = profile.dwell(b.dwell);
                let d = dwell[i].step(prof, e.on == Target::Button(i), now);
                if let (ButtonAction::Axis { .. }, true) = (b.action, d.active) {
                    if let Some(arrow) = keys.arrows.iter().find(|x| x.button == i) {
                        a[arrow.axis] += arrow.sign * d.activation;
                    }
                }
            }
            let v = Vector3::from(uf.to_base(a, profile.v_ref));
            tcp += v * dt;
            vel = v;
            if matches!(p.step_now(), Step::Close(_)) {
                break;
            }
        }
        (tcp, p.step_now())
    }

    /// Close(0) after one missed grasp, then the release on the square: where the user
    /// goes next.
    fn after_a_miss_then_a_grasp_and_a_release() -> Step {
        let (mut p, _, _) = default_policy(vec![[0.40, 0.03], [0.46, 0.03]]);
        let block = Vector3::new(0.43, -0.10, 0.01);
        let obs = |t: f64, width: f64, held: bool| Obs {
            t,
            tcp: Vector3::new(0.43, -0.10, 0.02),
            vel: Vector3::zeros(),
            width,
            grasped: held,
            blocks: vec![(block, held), (block, false)],
            on: Target::Plate,
            since: 0.0,
            pressed: Vector3::zeros(),
            paused: None,
            clicks: None,
        };
        p.retries = 1;
        p.step = Step::Close(0);
        p.width_at_press = 0.08;
        let mut t = 0.0;
        while p.step == Step::Close(0) && t < 5.0 {
            p.await_effect(&obs(t, 0.02, true), 0.0);
            t += 0.02;
        }
        assert_eq!(p.step, Step::Lift(0, true), "the grasp held");
        p.step = Step::Open(0);
        p.width_at_press = 0.02;
        p.width_hist = None;
        let since = t;
        while p.step == Step::Open(0) && t < since + 5.0 {
            p.await_effect(&obs(t, 0.08, false), since);
            t += 0.02;
        }
        p.step
    }

    #[test]
    fn a_block_held_after_a_missed_grasp_is_left_where_it_was_placed() {
        assert_eq!(
            after_a_miss_then_a_grasp_and_a_release(),
            Step::Lift(0, false)
        );
    }

    #[test]
    fn the_user_brings_the_hand_down_onto_a_block_within_tolerance() {
        let block = Vector3::new(0.43, -0.10, 0.01);
        let (tcp, step) = closed_loop(block, 60.0);
        assert_eq!(step, Step::Close(0), "hand at {tcp:?}");
        let t = Tuning::default();
        assert!((tcp.x - block.x).abs() <= t.pick_tol * 1.5, "{tcp:?}");
        assert!((tcp.y - block.y).abs() <= t.pick_tol * 1.5, "{tcp:?}");
        assert!((tcp.z - GRASP_Z).abs() <= t.z_tol, "{tcp:?}");
    }

    #[test]
    fn a_hand_pressed_against_the_table_is_backed_away_with_the_arrow_pointing_away() {
        let (mut p, keys, _) = default_policy(vec![[0.40, 0.03]]);
        let block = Vector3::new(0.43, -0.10, 0.01);
        p.step = Step::Close(0);
        let obs = |t: f64, pressed: Vector3<f64>| Obs {
            t,
            tcp: Vector3::new(0.43, -0.10, 0.012),
            vel: Vector3::zeros(),
            width: 0.08,
            grasped: false,
            blocks: vec![(block, false)],
            on: Target::Plate,
            since: 0.0,
            pressed,
            paused: None,
            clicks: None,
        };
        let first_look = |p: &mut Policy, pressed: Vector3<f64>| {
            p.sub = Sub::Settle {
                entered: 0.0,
                still_since: None,
            };
            let mut t = 0.0;
            loop {
                match p.step(&obs(t, pressed)) {
                    Look::At(Target::Plate) | Look::Keep => t += 0.02,
                    other => return other,
                }
                assert!(t < 5.0, "the user never looked anywhere but the plate");
            }
        };
        // Pushed up by the table at 25 N: the UP arrow, for a planned look.
        let up = keys.arrow(2, 1.0).unwrap();
        assert_eq!(
            first_look(&mut p, Vector3::new(0.0, 0.0, 25.0)),
            Look::Glance(Target::Button(up.button), BACK_AWAY_S)
        );
        // Touching lightly (a held block's weight): on with the grasp.
        assert_eq!(
            first_look(&mut p, Vector3::new(0.0, 0.0, 4.0)),
            Look::At(Target::Button(keys.close))
        );
    }

    #[test]
    fn a_robot_that_does_what_was_not_asked_makes_the_user_ask_for_a_recalibration() {
        let fresh = || {
            let (p, keys, _) = default_policy(vec![[0.40, 0.03]]);
            let mut p = p.with_recalibration(Some([keys.open, keys.close, keys.arm]));
            p.step = Step::Above(0);
            (p, keys)
        };
        let (mut p, keys) = fresh();
        let right = keys.arrow(0, -1.0).unwrap();
        // Steps the policy from `from` to `to` s with the hand moving at `vel`, the eye on
        // `on` since 0 and the pause cue `paused`; true if the user asked for a
        // recalibration.
        let asks_heard = |p: &mut Policy,
                          on: Target,
                          vel: Vector3<f64>,
                          paused: Option<bool>,
                          from: f64,
                          to: f64| {
            let mut t = from;
            while t < to {
                p.step(&Obs {
                    t,
                    tcp: Vector3::new(0.43, -0.10, 0.15),
                    vel,
                    width: 0.08,
                    grasped: false,
                    blocks: vec![(Vector3::new(0.40, 0.03, 0.01), false)],
                    on,
                    since: 0.0,
                    pressed: Vector3::zeros(),
                    paused,
                    clicks: None,
                });
                t += 0.02;
            }
            p.take_events()
                .iter()
                .any(|e| matches!(e, Event::Recalibrate { .. }))
        };
        let asks = |p: &mut Policy, on: Target, vel: Vector3<f64>, from: f64, to: f64| {
            asks_heard(p, on, vel, None, from, to)
        };
        let up = Vector3::new(0.0, 0.0, 0.05);
        let watching = |p: &mut Policy, at: f64| {
            p.sub = Sub::Settle {
                entered: at,
                still_since: None,
            };
        };

        // Watching the hand: coasting to a stop just after a look at an arrow is expected;
        // still moving a second later, it moves by itself.
        watching(&mut p, 0.0);
        assert!(!asks(&mut p, Target::Plate, up, 0.0, 0.9));
        assert!(asks(&mut p, Target::Plate, up, 0.9, 1.2));
        assert!(matches!(p.sub, Sub::Recal { .. }));
        // Not again at once: the recalibration gets its time.
        watching(&mut p, 1.2);
        assert!(!asks(&mut p, Target::Plate, up, 1.2, 6.0));

        // Looking at RIGHT: the hand going right is the look's doing; going up is not.
        let on_right = Target::Button(right.button);
        let rightwards = p.dirs[right.axis] * right.sign * 0.05;
        for (vel, expected) in [(rightwards, false), (up, true)] {
            let (mut p, _) = fresh();
            p.sub = Sub::Drive {
                arrow: right,
                glance: Some(5.0),
                started: 0.0,
            };
            assert!(
                !asks(&mut p, on_right, vel, 0.0, 0.5),
                "the motion before may coast"
            );
            assert_eq!(asks(&mut p, on_right, vel, 0.5, 1.0), expected, "{vel:?}");
        }

        // The pause cue after a look at another button: the look landed on PAUSE.
        let still = Vector3::zeros();
        let (mut p, _) = fresh();
        watching(&mut p, 0.0);
        assert!(!asks_heard(
            &mut p,
            Target::Plate,
            still,
            Some(false),
            0.0,
            0.1
        ));
        assert!(asks_heard(
            &mut p,
            Target::Plate,
            still,
            Some(true),
            0.1,
            0.2
        ));
    }

    #[test]
    fn a_user_who_hears_the_clicks_holds_until_the_press_clicks_and_knows_a_wrong_click() {
        let (p, keys, _) = default_policy(vec![[0.40, 0.03]]);
        let mut p = p.with_recalibration(Some([keys.open, keys.close, keys.arm]));
        let obs = |t: f64, clicks: u32| Obs {
            t,
            tcp: Vector3::new(0.40, 0.03, 0.012),
            vel: Vector3::zeros(),
            width: 0.08,
            grasped: false,
            blocks: vec![(Vector3::new(0.40, 0.03, 0.01), false)],
            on: Target::Button(keys.close),
            since: 0.0,
            pressed: Vector3::zeros(),
            paused: Some(false),
            clicks: Some(clicks),
        };
        let pressing = |p: &mut Policy| {
            p.step = Step::Close(0);
            p.sub = Sub::Press {
                button: keys.close,
                hold: 1.1,
                started: 0.0,
            };
        };
        pressing(&mut p);
        let mut t = 0.0;
        // No click yet: still on CLOSE past the planned hold…
        while t < 2.0 {
            assert_eq!(
                p.step(&obs(t, 0)),
                Look::At(Target::Button(keys.close)),
                "t {t}"
            );
            t += 0.02;
        }
        // …until it clicks.
        assert_eq!(p.step(&obs(t, 1 << keys.close)), Look::At(Target::Plate));
        assert!(matches!(p.sub, Sub::Await { .. }));
        // PAUSE clicked while pressing CLOSE: the look lands on PAUSE.
        pressing(&mut p);
        p.take_events();
        p.step(&obs(3.0, 1 << keys.pause));
        assert!(p
            .take_events()
            .iter()
            .any(|e| matches!(e, Event::Recalibrate { .. })));
    }
}
