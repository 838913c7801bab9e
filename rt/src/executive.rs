//! The executive: one deterministic function of (state, robot state, intents, now) that
//! turns what the user wants into a safe joint-velocity command, every robot tick.
//!
//! Every tick (1 kHz): force e-stop check, robot-error check, rate limiter.
//! Every `control_divider`-th tick (`message_id % 5 == 0`, 200 Hz): intent (stale ⇒ zero)
//! → cage → servo (DLS, singularity, joint margins, speed caps) → joint-velocity target.
//!
//! Nothing here reads a clock or allocates; the same inputs give the same outputs bit for
//! bit, which is what the record/replay test relies on.

use nalgebra::{Isometry3, UnitQuaternion};

use crate::cage::Cage;
use crate::estop_policy::{
    self, policy, AfterReset, CauseGone, ClearedBy, Recovery, RobotRecovery,
};
use crate::fci::errors::ReflexClass;
use crate::goto::{self, AutoStatus};
use crate::intent::{m_from_um, Action, Intent};
use crate::kinematics::{self, Joints};
use crate::mode::{EStopReason, Mode};
use crate::ratelimit::{JointLimits, RateLimiter, SyncStop};
use crate::safety::{ForceConfig, ForceMonitor, ROBOT_MODE_MOVE, ROBOT_MODE_REFLEX};
use crate::servo::{self, ServoConfig, ServoStatus};
use crate::settings::{Settings, SettingsError, SpeedMode};
use crate::time::{Duration, Instant};

/// Move `from` toward `to` by at most `step` (vector norm), keeping the direction of change.
fn accel_limited(from: &[f64; 3], to: &[f64; 3], step: f64) -> [f64; 3] {
    let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if n <= step {
        return *to;
    }
    let k = step / n;
    [from[0] + d[0] * k, from[1] + d[1] * k, from[2] + d[2] * k]
}

/// Robot period: FCI runs at 1 kHz and every command covers exactly one millisecond.
pub const ROBOT_DT: f64 = 0.001;

/// One command in five lost over the robot's window: far worse than any working link
/// (a loaded 2-core VM stays above 0.95), well before the robot's own 20-in-a-row stop.
pub const DEFAULT_MIN_SUCCESS_RATE: f64 = 0.8;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ExecConfig {
    pub servo: ServoConfig,
    pub cage: Cage,
    pub joints: JointLimits,
    pub force: ForceConfig,
    /// An intent older than this is ignored (decelerate to zero).
    pub stale: Duration,
    /// Control step every N robot ticks (5 ⇒ 200 Hz).
    pub control_divider: u64,
    /// Flange → TCP.
    pub tcp: Isometry3<f64>,
    /// Largest change of the Cartesian velocity request (m/s²). Joint targets then change
    /// slowly enough for the joint rate limiter to follow closely, so the TCP moves along
    /// the requested direction even while the request changes, and the cage's braking
    /// budget holds.
    pub cart_accel: f64,
    /// Deceleration of a stop that is not an e-stop (stale input, pause, disarm), m/s²:
    /// still along the path and inside the cage. E-stops stop in joint space, fastest,
    /// with all joints synchronised so the path is kept.
    pub cart_stop_decel: f64,
    /// The controller plans against the cage shrunk by this much (m): the joint rate
    /// limiter lags a changing request by up to ~1 mm of TCP travel (measured by the cage
    /// property test), so the configured walls themselves are never reached.
    pub cage_margin: f64,
    /// The user's part (speed modes, boost, home); replaced at run time by a profile switch.
    pub settings: Settings,
    /// The TCP crossing out of the configured cage by more than this (m) latches
    /// `CageBreach`: the cage is a guarantee, and once it failed the arm must not go on.
    pub cage_breach_tolerance: f64,
    /// Speed cap (m/s) of the retreat out of a contact after a force or collision stop.
    pub retreat_speed: f64,
    /// The robot's `control_command_success_rate` under this, while armed and moving,
    /// latches `LowSuccessRate` (0 never does).
    pub min_success_rate: f64,
}

impl ExecConfig {
    /// The paper's parameters: 0.6 m/s, 1 rad/s, 30 N, 100 ms stale, 200 Hz.
    pub fn paper() -> Self {
        ExecConfig {
            servo: ServoConfig::DEFAULT,
            cage: Cage::PAPER,
            joints: JointLimits::panda(ServoConfig::DEFAULT.joint_speed_max, 0.8),
            force: ForceConfig::PAPER,
            stale: Duration::from_millis(100),
            control_divider: 5,
            tcp: kinematics::franka_hand_tcp(),
            cart_accel: 0.5,
            cart_stop_decel: 1.0,
            cage_margin: 0.005,
            settings: Settings::DEFAULT,
            cage_breach_tolerance: 0.010,
            retreat_speed: estop_policy::RETREAT_SPEED_MPS,
            min_success_rate: DEFAULT_MIN_SUCCESS_RATE,
        }
    }
}

/// What the executive needs from one FCI RobotState.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RobotInput {
    pub message_id: u64,
    pub q: Joints,
    /// The joint velocity and acceleration the robot executed last cycle (FCI `dq_d`,
    /// `ddq_d`): our command, or its own extrapolation when that command was lost or
    /// late. Continuity is judged against these, not against what we think we sent.
    pub dq_d: Joints,
    pub ddq_d: Joints,
    /// O_F_ext_hat_K.
    pub f_ext: [f64; 6],
    pub robot_mode: u8,
    /// Any bit set in the robot's `errors` array.
    pub robot_error: bool,
    /// What those errors (and `reflex_reason`) are, for the e-stop policy.
    pub reflex: ReflexClass,
    /// FCI `control_command_success_rate`: the share of our last 100 commands that
    /// reached the robot in time. Judged only while the robot is in Move.
    pub success_rate: f64,
}

impl Default for RobotInput {
    /// A state of a robot at rest whose link is perfect (success rate 1).
    fn default() -> Self {
        RobotInput {
            message_id: 0,
            q: [0.0; 7],
            dq_d: [0.0; 7],
            ddq_d: [0.0; 7],
            f_ext: [0.0; 6],
            robot_mode: 0,
            robot_error: false,
            reflex: ReflexClass::None,
            success_rate: 1.0,
        }
    }
}

impl RobotInput {
    /// The robot's error class, counting an error or reflex mode without a known bit as
    /// `Other` (so it is never taken for no error).
    pub fn error_class(&self) -> ReflexClass {
        match self.reflex {
            ReflexClass::None if self.robot_error || self.robot_mode == ROBOT_MODE_REFLEX => {
                ReflexClass::Other
            }
            c => c,
        }
    }
}

#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum GripperRequest {
    #[default]
    None,
    Open,
    Close,
}

/// A gripper request as the RT loop hands it to the gripper task: what, when (the loop's
/// `now`), and the executive's mode epoch it was made in. The task drops one that is too
/// old or whose epoch is no longer the executive's (an e-stop, pause or disarm came in
/// between): a request never outlives the mode that allowed it.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct GripperOrder {
    pub request: GripperRequest,
    pub made_at: Instant,
    pub mode_epoch: u32,
}

#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Event {
    ModeChanged {
        from: Mode,
        to: Mode,
    },
    /// A request that the current mode does not allow (e.g. arm while the force is high).
    Refused(Action),
}

pub const MAX_EVENTS: usize = 4;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct TickOutput {
    pub dq_c: Joints,
    /// What the control step asked the rate limiter for.
    pub dq_target: Joints,
    pub mode: Option<Mode>,
    pub gripper: GripperRequest,
    /// The mode epoch `gripper` was requested in, and the executive's epoch now.
    pub gripper_epoch: u32,
    pub mode_epoch: u32,
    pub servo: ServoStatus,
    pub control_step: bool,
    /// The Cartesian velocity the control step asked for, after the cage.
    pub v_target: [f64; 3],
    pub tcp: [f64; 3],
    pub force_n: f64,
    pub at_rest: bool,
    pub speed: SpeedMode,
    /// The autonomous move (home, macro step) and how the last one ended; `auto_seq`
    /// counts status changes so a sequencer never misses a short one.
    pub auto: AutoStatus,
    pub auto_seq: u32,
    pub events: heapless::Vec<Event, MAX_EVENTS>,
}

#[derive(Clone, Debug)]
pub struct Executive {
    cfg: ExecConfig,
    plan_cage: Cage,
    mode: Mode,
    limiter: RateLimiter,
    force: ForceMonitor,
    latest: Option<Intent>,
    hold: UnitQuaternion<f64>,
    target: Joints,
    last_q: Option<Joints>,
    robot_error: bool,
    /// After arming or resuming, motion waits until the user's input has returned to
    /// neutral, so a gaze that was already on an arrow cannot start motion by surprise.
    need_neutral: bool,
    gripper: GripperRequest,
    gripper_epoch: u32,
    /// Counts mode changes; published in `Health::mode_epoch` for the gripper task.
    mode_epoch: u32,
    events: heapless::Vec<Event, MAX_EVENTS>,
    servo_status: ServoStatus,
    v_target: [f64; 3],
    /// The smoothed Cartesian request (before the cage).
    v_cmd: [f64; 3],
    settings: Settings,
    speed: SpeedMode,
    /// Since when, and in which direction, the user has kept looking (boost).
    steady: Option<(Instant, [f64; 3])>,
    /// Target of the autonomous move under way.
    auto_target: Option<[f64; 3]>,
    auto: AutoStatus,
    auto_seq: u32,
    last_message_id: Option<u64>,
    /// The last tick's time: actions carry none, and the hold-off needs one.
    now: Instant,
    latched_at: Instant,
    link_down: bool,
    last_finite: bool,
    reflex: ReflexClass,
    force_n: f64,
    /// The TCP was within the breach tolerance of the cage on the last tick: only a
    /// crossing latches, so an arm that starts outside may be driven back in.
    inside_tol: bool,
    stop: Option<SyncStop>,
    /// In retreat: the force may never rise above this (lowest force seen + margin).
    retreat_ceiling: f64,
    retreat_over: u8,
    retreat_under: u8,
    /// The last state's success rate was under the threshold (robot in Move).
    rate_low: bool,
    /// States in a row whose rate was not low.
    rate_ok_states: u32,
    /// States in a row with the robot in Move (its rate window filling up).
    move_states: u32,
}

impl Executive {
    pub fn new(cfg: ExecConfig) -> Self {
        Executive {
            plan_cage: cfg.cage.shrunk(cfg.cage_margin),
            cfg,
            mode: Mode::Disarmed,
            limiter: RateLimiter::new(),
            force: ForceMonitor::new(),
            latest: None,
            hold: UnitQuaternion::identity(),
            target: [0.0; 7],
            last_q: None,
            robot_error: false,
            need_neutral: true,
            gripper: GripperRequest::None,
            gripper_epoch: 0,
            mode_epoch: 0,
            events: heapless::Vec::new(),
            servo_status: ServoStatus::Ok,
            v_target: [0.0; 3],
            v_cmd: [0.0; 3],
            last_message_id: None,
            settings: cfg.settings,
            speed: SpeedMode::Normal,
            steady: None,
            auto_target: None,
            auto: AutoStatus::Idle,
            auto_seq: 0,
            now: Instant::default(),
            latched_at: Instant::default(),
            link_down: false,
            last_finite: true,
            reflex: ReflexClass::None,
            force_n: 0.0,
            inside_tol: false,
            stop: None,
            retreat_ceiling: 0.0,
            retreat_over: 0,
            retreat_under: 0,
            rate_low: false,
            // No low rate seen yet: a fresh executive may arm at once.
            rate_ok_states: estop_policy::RATE_RECOVERY_STATES,
            move_states: 0,
        }
    }

    /// What the robot link may recover by AutomaticErrorRecovery now (`estop_policy`).
    pub fn recovery(&self) -> Recovery {
        match self.mode {
            Mode::EStop(r) if policy(r).recovery == RobotRecovery::AfterReset => Recovery::Refused,
            Mode::EStop(_) => Recovery::AutomaticOnly,
            _ => Recovery::Any,
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// How many mode changes there have been (wrapping).
    pub fn mode_epoch(&self) -> u32 {
        self.mode_epoch
    }
    pub fn config(&self) -> &ExecConfig {
        &self.cfg
    }
    pub fn commanded(&self) -> Joints {
        self.limiter.velocity()
    }
    pub fn commanded_acceleration(&self) -> Joints {
        self.limiter.acceleration()
    }

    fn set_mode(&mut self, to: Mode) {
        if to != self.mode {
            let from = self.mode;
            self.mode = to;
            self.mode_epoch = self.mode_epoch.wrapping_add(1);
            let _ = self.events.push(Event::ModeChanged { from, to });
            if to != Mode::Armed {
                self.end_auto(AutoStatus::ModeLeft);
                self.steady = None;
            }
        }
    }

    fn set_auto(&mut self, s: AutoStatus) {
        self.auto = s;
        self.auto_seq = self.auto_seq.wrapping_add(1);
    }

    fn end_auto(&mut self, why: AutoStatus) {
        if self.auto_target.take().is_some() {
            self.set_auto(why);
        }
    }

    /// Start an autonomous move to `p` if the planning cage holds it.
    fn start_auto(&mut self, p: [f64; 3]) -> bool {
        if !p.iter().all(|x| x.is_finite()) || !self.plan_cage.contains(&p, 0.0) {
            // A refused target also ends a move under way: one status change, not two.
            self.auto_target = None;
            self.set_auto(AutoStatus::Refused);
            return false;
        }
        self.auto_target = Some(p);
        self.set_auto(AutoStatus::Running);
        true
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }
    pub fn speed(&self) -> SpeedMode {
        self.speed
    }

    /// A profile switch: the new user's speeds, boost and home, checked first (nothing is
    /// half-applied). A move under way continues at the new speed.
    pub fn apply_settings(&mut self, s: &Settings) -> Result<(), SettingsError> {
        s.check(&self.plan_cage)?;
        self.settings = *s;
        self.steady = None;
        Ok(())
    }

    /// Latch, or make the latch stricter: it shows the strictest cause seen, so a
    /// collision found during a link-loss latch needs the collision's reset.
    fn estop(&mut self, why: EStopReason) {
        if let Mode::EStop(cur) = self.mode {
            if policy(why).rank <= policy(cur).rank {
                return;
            }
        }
        self.latched_at = self.now;
        self.set_mode(Mode::EStop(why));
    }

    /// A reset by `by` of the latch `r`, as the policy allows.
    fn reset(&mut self, r: EStopReason, by: ClearedBy) -> bool {
        let p = policy(r);
        if p.cleared_by == ClearedBy::Caregiver && by != ClearedBy::Caregiver {
            return false;
        }
        if self.now.saturating_since(self.latched_at) < Duration::from_millis(p.hold_off_ms) {
            return false;
        }
        let gone = match p.cause_gone {
            CauseGone::Immediately => true,
            CauseGone::AtRest => self.limiter.at_rest(),
            CauseGone::StatesArrive => !self.link_down,
            CauseGone::RobotRecovered => !self.link_down && self.reflex == ReflexClass::None,
            CauseGone::RateRecovered => {
                !self.link_down && self.rate_ok_states >= estop_policy::RATE_RECOVERY_STATES
            }
        };
        if !gone || !self.last_finite || self.last_q.is_none() {
            return false;
        }
        if p.after_reset == AfterReset::RetreatWhileInContact && self.in_contact() {
            self.enter_retreat(r);
        } else {
            self.set_mode(Mode::Disarmed);
        }
        true
    }

    fn release_n(&self) -> f64 {
        self.cfg.force.threshold_n - estop_policy::RETREAT_RELEASE_MARGIN_N
    }

    fn in_contact(&self) -> bool {
        // A NaN force counts as contact: we cannot show it is released.
        self.force_n >= self.release_n() || self.force_n.is_nan()
    }

    fn enter_retreat(&mut self, r: EStopReason) {
        if let Some(q) = self.last_q {
            self.hold = kinematics::forward(&q, &self.cfg.tcp).rotation;
        }
        self.need_neutral = true;
        self.v_cmd = [0.0; 3];
        self.retreat_ceiling = self.force_n + estop_policy::RETREAT_RISE_MARGIN_N;
        self.retreat_over = 0;
        self.retreat_under = 0;
        self.set_mode(Mode::Retreat(r));
    }

    /// Retreat's force rules, every tick: rising above the lowest force seen (plus a
    /// margin) latches Force again; staying under the release level ends the retreat.
    fn retreat_force(&mut self, f: f64) {
        let samples = self.cfg.force.samples.max(1);
        if f <= self.retreat_ceiling {
            self.retreat_over = 0;
        } else {
            self.retreat_over = self.retreat_over.saturating_add(1);
            if self.retreat_over >= samples {
                self.estop(EStopReason::Force);
                return;
            }
        }
        if f.is_finite() {
            self.retreat_ceiling = self
                .retreat_ceiling
                .min(f + estop_policy::RETREAT_RISE_MARGIN_N);
        }
        if f < self.release_n() {
            self.retreat_under = self.retreat_under.saturating_add(1);
            if self.retreat_under >= samples {
                self.need_neutral = true;
                self.set_mode(Mode::Disarmed);
            }
        } else {
            self.retreat_under = 0;
        }
    }

    /// Retreat's motion: of the user's request only the part along the measured external
    /// force (away from what the arm presses on), at most the retreat speed.
    fn retreat_request(&mut self, now: Instant, f_ext: &[f64; 6]) -> [f64; 3] {
        let Some(i) = self.supervised(now) else {
            return [0.0; 3];
        };
        if self.need_neutral {
            return [0.0; 3];
        }
        let n = ForceMonitor::magnitude(f_ext);
        if !(n > 0.0 && n.is_finite()) {
            return [0.0; 3];
        }
        let u = [f_ext[0] / n, f_ext[1] / n, f_ext[2] / n];
        let along = i.v[0] * u[0] + i.v[1] * u[1] + i.v[2] * u[2];
        if along.is_nan() || along <= 0.0 {
            return [0.0; 3];
        }
        let s = along.min(self.cfg.retreat_speed);
        u.map(|x| x * s)
    }

    /// The conditions that caused an e-stop are gone right now.
    fn causes_clear(&self) -> bool {
        self.force.clear()
            && !self.robot_error
            && self.rate_ok_states >= estop_policy::RATE_RECOVERY_STATES
            && self.last_q.is_some()
    }

    fn arm(&mut self) {
        if let Some(q) = self.last_q {
            self.hold = kinematics::forward(&q, &self.cfg.tcp).rotation;
        }
        self.need_neutral = true;
        self.set_mode(Mode::Armed);
    }

    /// A user or caregiver action (from a D-GUI button or the control socket).
    pub fn on_action(&mut self, a: Action) {
        let ok = match (a, self.mode) {
            (Action::None, _) => true,
            (Action::Arm, Mode::Disarmed) if self.causes_clear() => {
                self.arm();
                true
            }
            // From an e-stop only where the policy lets the Arm dwell reset it too (link
            // stops); everything else needs the reset first (to Disarmed or Retreat).
            (Action::Arm, Mode::EStop(r)) if policy(r).arm_clears => {
                let cleared = self.reset(r, ClearedBy::User);
                let armable = cleared && self.mode == Mode::Disarmed && self.causes_clear();
                if armable {
                    self.arm();
                }
                armable
            }
            (Action::Arm, Mode::Armed | Mode::Paused) => true,
            (Action::EStop, _) => {
                self.estop(EStopReason::Operator);
                true
            }
            (Action::ResetEStop, Mode::EStop(r)) => self.reset(r, ClearedBy::User),
            (Action::CaregiverReset, Mode::EStop(r)) => self.reset(r, ClearedBy::Caregiver),
            // Disarming a retreat goes back to its latch: nothing moves, and the reset
            // leads back here, so the way out stays open.
            (Action::Disarm, Mode::Retreat(r)) => {
                self.latched_at = self.now;
                self.set_mode(Mode::EStop(r));
                true
            }
            (Action::Disarm, Mode::Armed | Mode::Paused | Mode::Disarmed) => {
                self.set_mode(Mode::Disarmed);
                true
            }
            (Action::Pause | Action::TogglePause, Mode::Retreat(_)) => {
                self.need_neutral = true;
                true
            }
            (Action::Pause, Mode::Armed) | (Action::TogglePause, Mode::Armed) => {
                self.set_mode(Mode::Paused);
                true
            }
            (Action::Resume, Mode::Paused) | (Action::TogglePause, Mode::Paused) => {
                self.need_neutral = true;
                self.set_mode(Mode::Armed);
                true
            }
            (Action::GripperOpen, Mode::Armed) => {
                self.gripper = GripperRequest::Open;
                self.gripper_epoch = self.mode_epoch;
                true
            }
            (Action::GripperClose, Mode::Armed) => {
                self.gripper = GripperRequest::Close;
                self.gripper_epoch = self.mode_epoch;
                true
            }
            (
                Action::SpeedSlow | Action::SpeedNormal | Action::SpeedFast | Action::SpeedToggle,
                Mode::Armed | Mode::Disarmed,
            ) => {
                self.speed = match (a, self.speed) {
                    (Action::SpeedSlow, _) => SpeedMode::Slow,
                    (Action::SpeedNormal, _) => SpeedMode::Normal,
                    (Action::SpeedFast, _) => SpeedMode::Fast,
                    (_, SpeedMode::Slow) => SpeedMode::Fast,
                    _ => SpeedMode::Slow,
                };
                self.steady = None;
                true
            }
            (Action::Home, Mode::Armed) if self.last_q.is_some() => match self.settings.home {
                Some(h) => self.start_auto(h),
                None => {
                    self.set_auto(AutoStatus::Refused);
                    false
                }
            },
            (Action::MoveTo(p), Mode::Armed) if self.last_q.is_some() => {
                self.start_auto(m_from_um(p))
            }
            (Action::Stop, _) => {
                self.end_auto(AutoStatus::Interrupted);
                // A latched motion (vision side) ends with this too; here the request
                // decays and waits for neutral input before anything moves again.
                self.need_neutral = true;
                true
            }
            // Sequenced off the RT thread; seen here only so the recording has it.
            (Action::Macro(_), _) => true,
            _ => false,
        };
        if !ok {
            let _ = self.events.push(Event::Refused(a));
        }
    }

    /// Every intent the queue delivered, in order: actions fire, the newest one drives motion.
    pub fn on_intent(&mut self, i: &Intent) {
        if self.latest.is_none_or(|l| i.seq != l.seq) {
            self.on_action(i.action);
        }
        if self.latest.is_none_or(|l| i.stamp >= l.stamp) {
            self.latest = Some(*i);
            if i.tracking && i.v == [0.0; 3] {
                self.need_neutral = false;
            }
        }
    }

    /// No robot state within the link timeout: the robot has stopped on its own (it stops
    /// after 20 lost commands); latch, and start from rest when the link returns.
    pub fn on_link_lost(&mut self) {
        self.estop(EStopReason::LinkLoss);
        self.link_down = true;
        self.limiter.reset_to([0.0; 7]);
        self.target = [0.0; 7];
        self.stop = None;
    }

    /// A new motion starts on the robot (after connect or recovery): continue from the
    /// robot's actual joint velocity rather than from a stale command.
    pub fn on_motion_start(&mut self, dq: &Joints) {
        self.limiter.reset_to(*dq);
        self.target = [0.0; 7];
        self.stop = None;
    }

    /// Shutdown: stop moving (decelerating), keep the robot held.
    pub fn request_stop(&mut self) {
        // Exactly what a Disarm action does (and is recorded as).
        self.on_action(Action::Disarm);
    }

    /// The newest intent, if it is fresh and tracking: someone is watching.
    fn supervised(&self, now: Instant) -> Option<Intent> {
        self.latest
            .filter(|i| now.saturating_since(i.stamp) <= self.cfg.stale && i.tracking)
    }

    fn fresh_velocity(&mut self, now: Instant) -> [f64; 3] {
        let Some(i) = self.supervised(now) else {
            return [0.0; 3];
        };
        if self.need_neutral || !self.mode.may_move() {
            return [0.0; 3];
        }
        i.v
    }

    /// The user's request scaled by the speed mode and, with boost on, by how long they
    /// have kept looking the same way. The caps downstream bound the result.
    fn user_request(&mut self, now: Instant) -> [f64; 3] {
        let v = self.fresh_velocity(now);
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n > 0.0 && n.is_finite()) {
            self.steady = None;
            return [0.0; 3];
        }
        let dir = v.map(|x| x / n);
        let b = self.settings.boost;
        let gain = match self.steady {
            Some((t0, d0))
                if b.enabled && dir[0] * d0[0] + dir[1] * d0[1] + dir[2] * d0[2] > 0.995 =>
            {
                (1.0 + b.rate * now.saturating_since(t0).as_secs_f64()).min(b.max_gain)
            }
            _ => {
                self.steady = Some((now, dir));
                1.0
            }
        };
        let k = self.speed.scale(&self.settings) * gain;
        v.map(|x| x * k)
    }

    /// The autonomous move's request, or why it must end now.
    fn auto_request(&mut self, now: Instant, p: &[f64; 3], target: [f64; 3]) -> [f64; 3] {
        let Some(i) = self.supervised(now) else {
            self.end_auto(AutoStatus::Unsupervised);
            return [0.0; 3];
        };
        if i.v != [0.0; 3] {
            // The user looks at a motion button: they take over, from neutral.
            self.end_auto(AutoStatus::Interrupted);
            self.need_neutral = true;
            return [0.0; 3];
        }
        let decel = 0.8 * self.cfg.cart_accel;
        match goto::velocity(p, &target, self.settings.auto_speed, decel) {
            Some(v) => v,
            None => {
                self.end_auto(AutoStatus::Arrived);
                [0.0; 3]
            }
        }
    }

    /// One robot tick.
    pub fn tick(&mut self, robot: &RobotInput, now: Instant) -> TickOutput {
        self.now = now;
        self.link_down = false;
        self.last_q = Some(robot.q);
        // States we never saw, or a command of ours that came too late (FCI counts it as
        // lost): the robot extrapolated on its own, so the next command must be
        // continuous with what it actually did, as libfranka's rate limiter does.
        let gap = self
            .last_message_id
            .is_some_and(|prev| robot.message_id != prev + 1);
        let stalled = self.last_message_id.is_some_and(|prev| {
            robot.message_id.saturating_sub(prev) > estop_policy::WATCHDOG_GAP_STATES
        });
        if stalled && !self.limiter.at_rest() && matches!(self.mode, Mode::Armed | Mode::Retreat(_))
        {
            self.estop(EStopReason::Watchdog);
        }
        if (gap || robot.dq_d != self.limiter.velocity())
            && robot.dq_d.iter().chain(&robot.ddq_d).all(|x| x.is_finite())
        {
            self.limiter.follow(robot.dq_d, robot.ddq_d);
        }
        self.last_message_id = Some(robot.message_id);
        // The robot's rate covers its last 100 commands; until a motion has run that long
        // it is a rate of a handful (or of none), not of the link. NaN counts as low: a
        // rate we cannot read does not show the link is good.
        self.move_states = if robot.robot_mode == ROBOT_MODE_MOVE {
            self.move_states.saturating_add(1)
        } else {
            0
        };
        self.rate_low = self.move_states >= estop_policy::RATE_RECOVERY_STATES
            && (robot.success_rate < self.cfg.min_success_rate || robot.success_rate.is_nan());
        self.rate_ok_states = if self.rate_low {
            0
        } else {
            self.rate_ok_states.saturating_add(1)
        };
        if self.rate_low && matches!(self.mode, Mode::Armed | Mode::Retreat(_)) {
            self.estop(EStopReason::LowSuccessRate);
        }
        let class = robot.error_class();
        let rising = class != ReflexClass::None && self.reflex == ReflexClass::None;
        self.reflex = class;
        self.robot_error = class != ReflexClass::None;

        // Fast path, every tick.
        self.force_n = ForceMonitor::magnitude(&robot.f_ext);
        let tripped = self.force.step(&self.cfg.force, &robot.f_ext);
        if let Mode::Retreat(_) = self.mode {
            self.retreat_force(self.force_n);
        } else if tripped {
            self.estop(EStopReason::Force);
        }
        // A new reflex latches in any mode; one still showing latches while the arm is
        // meant to move, and makes a latch stricter. In Retreat (and Disarmed after a
        // reset) the reflex that was reset still shows until the robot has recovered.
        if self.robot_error
            && (rising || matches!(self.mode, Mode::Armed | Mode::Paused | Mode::EStop(_)))
        {
            self.estop(estop_policy::reason_of(class));
        }
        let finite = robot
            .q
            .iter()
            .chain(robot.dq_d.iter())
            .chain(robot.ddq_d.iter())
            .all(|x| x.is_finite());
        if !finite {
            self.estop(EStopReason::InternalFault);
        }
        self.last_finite = finite;

        let pose = kinematics::forward(&robot.q, &self.cfg.tcp);
        let p = [pose.translation.x, pose.translation.y, pose.translation.z];
        let outside = !self.cfg.cage.contains(&p, self.cfg.cage_breach_tolerance);
        if outside && self.inside_tol {
            self.estop(EStopReason::CageBreach);
        }
        self.inside_tol = !outside;
        let control_step = robot
            .message_id
            .is_multiple_of(self.cfg.control_divider.max(1));
        let estopped = matches!(self.mode, Mode::EStop(_)) || !finite;
        if control_step {
            let dt = ROBOT_DT * self.cfg.control_divider as f64;
            let want = match (self.mode, self.auto_target) {
                (Mode::Retreat(_), _) if !estopped => self.retreat_request(now, &robot.f_ext),
                (m, _) if !m.may_move() => [0.0; 3],
                (_, Some(t)) if !estopped => self.auto_request(now, &p, t),
                _ => self.user_request(now),
            };
            if estopped {
                self.v_cmd = [0.0; 3];
                self.v_target = [0.0; 3];
                self.target = [0.0; 7];
                self.servo_status = ServoStatus::Ok;
            } else {
                let v_now = servo::tcp_velocity(&robot.q, &self.limiter.velocity(), &self.cfg.tcp);
                let cage = &self.plan_cage;
                let rate = if want == [0.0; 3] {
                    self.cfg.cart_stop_decel
                } else {
                    self.cfg.cart_accel
                };
                let v = cage.limit_moving(&p, &want, &v_now, dt);
                self.v_cmd = accel_limited(&self.v_cmd, &v, rate * dt);
                let v = cage.limit_moving(&p, &self.v_cmd, &v_now, dt);
                self.v_target = v;
                if v == [0.0; 3] {
                    self.target = [0.0; 7];
                    self.servo_status = ServoStatus::Ok;
                } else {
                    let s = servo::solve(&self.cfg.servo, &self.cfg.tcp, &robot.q, &v, &self.hold);
                    self.servo_status = s.status;
                    self.target = s.dq;
                    if matches!(
                        s.status,
                        ServoStatus::HaltJointLimit | ServoStatus::HaltSingularity
                    ) {
                        // Straight on is impossible: an autonomous move gives up rather
                        // than wait forever; the user can drive around the obstacle.
                        self.end_auto(AutoStatus::Blocked);
                    }
                    if s.status == ServoStatus::Fault {
                        self.estop(EStopReason::InternalFault);
                    }
                }
            }
        }
        if estopped {
            let stop = self.stop.get_or_insert_with(|| {
                SyncStop::start(&self.limiter.velocity(), &self.limiter.acceleration())
            });
            self.target = stop.step(&self.cfg.joints, ROBOT_DT);
        } else {
            self.stop = None;
        }
        let dq_c = self.limiter.step(&self.target, &self.cfg.joints, ROBOT_DT);

        let mut out = TickOutput {
            dq_c,
            dq_target: self.target,
            mode: Some(self.mode),
            gripper: core::mem::take(&mut self.gripper),
            gripper_epoch: self.gripper_epoch,
            mode_epoch: self.mode_epoch,
            servo: self.servo_status,
            control_step,
            v_target: self.v_target,
            tcp: p,
            force_n: self.force_n,
            at_rest: self.limiter.at_rest(),
            speed: self.speed,
            auto: self.auto,
            auto_seq: self.auto_seq,
            events: heapless::Vec::new(),
        };
        core::mem::swap(&mut out.events, &mut self.events);
        out
    }
}
