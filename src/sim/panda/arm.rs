//! The simulated arm's motion supervisor, sans-IO: what the Panda's controller does with
//! each incoming command at 1 kHz. It integrates joint velocities (or differentiates
//! joint positions) and enforces what the real robot enforces on a motion generator:
//! velocity, acceleration and jerk limits of the command by finite differences (a step
//! from rest is a discontinuity), joint position limits, the lost-command budget, and
//! the collision thresholds. Any violation is a reflex: the arm stops, `robot_mode`
//! becomes Reflex with the error bits set, and the Move is answered `ReflexAborted`.
//!
//! Tracking is ideal (measured = commanded): the simulator has no link dynamics.

use dgui_rt::arm_model::{ArmModel, PANDA};
use dgui_rt::fci::errors::flags_from_mask;
use dgui_rt::fci::{
    AutomaticErrorRecoveryStatus, ControllerMode, FrankaError, MoveControllerMode,
    MoveMotionGeneratorMode, MoveRequest, MoveStatus, RobotCommand, RobotMode,
    SetCollisionBehaviorRequest, StopMoveStatus, ERROR_COUNT,
};

/// Control period (s).
pub const DT: f64 = 0.001;
/// Relative slack on the limit checks, so a client rate-limiting exactly to a limit is
/// not tripped by floating-point rounding of the finite differences.
const LIMIT_SLACK: f64 = 1e-6;
/// Above this joint acceleration (rad/s²) the "acceleration" collision thresholds apply.
const ACCELERATING: f64 = 1.0;

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ArmMode {
    Idle,
    Move,
    Reflex,
    /// AutomaticErrorRecovery runs until this robot time.
    Recovering {
        until_ms: u64,
    },
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Motion {
    pub command_id: u32,
    pub generator: MoveMotionGeneratorMode,
    pub controller: MoveControllerMode,
    /// Consecutive cycles without a fresh command.
    pub misses: u32,
    /// StopMove request waiting for the arm to come to rest.
    pub stop_request: Option<u32>,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ArmEvent {
    MoveFinished {
        command_id: u32,
        status: MoveStatus,
    },
    StopMoveDone {
        command_id: u32,
        status: StopMoveStatus,
    },
    RecoveryDone {
        command_id: u32,
        status: AutomaticErrorRecoveryStatus,
    },
    Reflex {
        mask: u64,
    },
}

pub type ArmEvents = heapless::Vec<ArmEvent, 4>;

/// One control cycle's input.
#[derive(Copy, Clone, Debug)]
pub struct ArmInput<'a> {
    /// The newest fresh command, if one arrived since the last cycle.
    pub command: Option<&'a RobotCommand>,
    /// External wrench on the EE in the base frame (N, Nm).
    pub wrench: [f64; 6],
    /// External joint torques J^T·wrench (Nm).
    pub tau_ext: [f64; 7],
    /// A cycle the simulator stepped late, catching up with the clock: no state went out
    /// for it, so its missing command is the simulator's fault, not a lost command.
    pub excused: bool,
}

/// Share of the last 100 control cycles that got a command.
#[derive(Copy, Clone, Debug, Default)]
struct SuccessWindow {
    bits: u128,
    len: u32,
}

impl SuccessWindow {
    fn push(&mut self, ok: bool) {
        self.bits = (self.bits << 1) | ok as u128;
        self.len = (self.len + 1).min(100);
    }
    fn rate(&self) -> f64 {
        if self.len == 0 {
            return 0.0;
        }
        let mask = (1u128 << self.len) - 1;
        (self.bits & mask).count_ones() as f64 / self.len as f64
    }
}

/// libfranka's `setDefaultBehavior` thresholds, which is what a freshly booted arm
/// driven by libfranka examples runs with.
pub fn default_collision_behavior() -> SetCollisionBehaviorRequest {
    let t = [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0];
    let f = [20.0, 20.0, 20.0, 25.0, 25.0, 25.0];
    SetCollisionBehaviorRequest {
        lower_torque_thresholds_acceleration: t,
        upper_torque_thresholds_acceleration: t,
        lower_torque_thresholds_nominal: t,
        upper_torque_thresholds_nominal: t,
        lower_force_thresholds_acceleration: f,
        upper_force_thresholds_acceleration: f,
        lower_force_thresholds_nominal: f,
        upper_force_thresholds_nominal: f,
    }
}

const IDENTITY: [f64; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

#[derive(Clone, Debug)]
pub struct Arm {
    pub q: [f64; 7],
    pub dq: [f64; 7],
    pub ddq: [f64; 7],
    pub mode: ArmMode,
    pub motion: Option<Motion>,
    pub controller_mode: ControllerMode,
    pub errors: [bool; ERROR_COUNT],
    pub reflex_reason: [bool; ERROR_COUNT],
    pub collision: SetCollisionBehaviorRequest,
    pub joint_impedance: [f64; 7],
    pub cartesian_impedance: [f64; 6],
    pub ee_t_k: [f64; 16],
    pub ne_t_ee: [f64; 16],
    pub m_load: f64,
    pub f_x_cload: [f64; 3],
    pub i_load: [f64; 9],
    pub guiding_mode: [bool; 6],
    pub guiding_nullspace: bool,
    pub joint_contact: [f64; 7],
    pub cartesian_contact: [f64; 6],
    pub joint_collision: [f64; 7],
    pub cartesian_collision: [f64; 6],
    /// Consecutive lost commands that trigger communication_constraints_violation.
    pub loss_limit: u32,
    /// How long AutomaticErrorRecovery takes (robot ms).
    pub recovery_ms: u64,
    window: SuccessWindow,
    prev_wrench: [f64; 6],
    prev_tau: [f64; 7],
    pending_recovery: Option<u32>,
    /// Whose limits the arm enforces (the Panda's unless it serves as an FR3).
    pub model: &'static ArmModel,
}

impl Arm {
    pub fn new(q: [f64; 7], loss_limit: u32) -> Arm {
        Arm {
            model: &PANDA,
            q,
            dq: [0.0; 7],
            ddq: [0.0; 7],
            mode: ArmMode::Idle,
            motion: None,
            controller_mode: ControllerMode::JointImpedance,
            errors: [false; ERROR_COUNT],
            reflex_reason: [false; ERROR_COUNT],
            collision: default_collision_behavior(),
            joint_impedance: [3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0],
            cartesian_impedance: [3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0],
            ee_t_k: IDENTITY,
            ne_t_ee: IDENTITY,
            m_load: 0.0,
            f_x_cload: [0.0; 3],
            i_load: [0.0; 9],
            guiding_mode: [true; 6],
            guiding_nullspace: false,
            joint_contact: [0.0; 7],
            cartesian_contact: [0.0; 6],
            joint_collision: [0.0; 7],
            cartesian_collision: [0.0; 6],
            loss_limit: loss_limit.max(1),
            recovery_ms: 100,
            window: SuccessWindow::default(),
            prev_wrench: [0.0; 6],
            prev_tau: [0.0; 7],
            pending_recovery: None,
        }
    }

    pub fn robot_mode(&self) -> RobotMode {
        match self.mode {
            ArmMode::Idle => RobotMode::Idle,
            ArmMode::Move => RobotMode::Move,
            ArmMode::Reflex => RobotMode::Reflex,
            ArmMode::Recovering { .. } => RobotMode::AutomaticErrorRecovery,
        }
    }

    pub fn success_rate(&self) -> f64 {
        self.window.rate()
    }

    /// Setters are refused while a motion runs, as on the robot.
    pub fn accepts_setters(&self) -> bool {
        matches!(self.mode, ArmMode::Idle | ArmMode::Reflex)
    }

    /// Handles a Move request; `Ok` means answer `MotionStarted`.
    pub fn start_move(&mut self, command_id: u32, req: &MoveRequest) -> Result<(), MoveStatus> {
        if self.mode != ArmMode::Idle || self.errors.iter().any(|&e| e) {
            return Err(MoveStatus::CommandNotPossibleRejected);
        }
        let supported_generator = matches!(
            req.motion_generator_mode,
            MoveMotionGeneratorMode::JointVelocity | MoveMotionGeneratorMode::JointPosition
        );
        let supported_controller = matches!(
            req.controller_mode,
            MoveControllerMode::JointImpedance | MoveControllerMode::CartesianImpedance
        );
        if !supported_generator || !supported_controller {
            return Err(MoveStatus::CommandNotPossibleRejected);
        }
        let dev_ok = |d: &dgui_rt::fci::Deviation| {
            [d.translation, d.rotation, d.elbow]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0)
        };
        if !dev_ok(&req.maximum_path_deviation) || !dev_ok(&req.maximum_goal_pose_deviation) {
            return Err(MoveStatus::InvalidArgumentRejected);
        }
        self.motion = Some(Motion {
            command_id,
            generator: req.motion_generator_mode,
            controller: req.controller_mode,
            misses: 0,
            stop_request: None,
        });
        self.mode = ArmMode::Move;
        self.window = SuccessWindow::default();
        self.reflex_reason = [false; ERROR_COUNT];
        self.controller_mode = req.controller_mode.state_mode();
        self.dq = [0.0; 7];
        self.ddq = [0.0; 7];
        Ok(())
    }

    /// StopMove: answered now when nothing moves, otherwise once the arm is at rest.
    pub fn stop_move(&mut self, command_id: u32) -> Option<StopMoveStatus> {
        match (&mut self.motion, self.mode) {
            (Some(m), ArmMode::Move) => {
                m.stop_request = Some(command_id);
                None
            }
            _ => Some(StopMoveStatus::Success),
        }
    }

    /// AutomaticErrorRecovery: a reflex is cleared after `recovery_ms`.
    pub fn recover(
        &mut self,
        command_id: u32,
        now_ms: u64,
    ) -> Option<AutomaticErrorRecoveryStatus> {
        match self.mode {
            ArmMode::Move | ArmMode::Recovering { .. } => {
                Some(AutomaticErrorRecoveryStatus::CommandNotPossibleRejected)
            }
            ArmMode::Reflex => {
                self.mode = ArmMode::Recovering {
                    until_ms: now_ms + self.recovery_ms,
                };
                self.pending_recovery = Some(command_id);
                None
            }
            ArmMode::Idle => {
                self.clear_errors();
                Some(AutomaticErrorRecoveryStatus::Success)
            }
        }
    }

    fn clear_errors(&mut self) {
        self.errors = [false; ERROR_COUNT];
        self.joint_collision = [0.0; 7];
        self.cartesian_collision = [0.0; 6];
    }

    /// One 1 ms control cycle at robot time `now_ms`.
    pub fn step(&mut self, input: &ArmInput<'_>, now_ms: u64) -> ArmEvents {
        let mut ev = ArmEvents::new();
        self.update_contact_flags(&input.wrench, &input.tau_ext);
        match self.mode {
            ArmMode::Recovering { until_ms } => {
                self.hold();
                if now_ms >= until_ms {
                    self.clear_errors();
                    self.mode = ArmMode::Idle;
                    if let Some(id) = self.pending_recovery.take() {
                        let _ = ev.push(ArmEvent::RecoveryDone {
                            command_id: id,
                            status: AutomaticErrorRecoveryStatus::Success,
                        });
                    }
                }
            }
            ArmMode::Move => self.step_motion(input, &mut ev),
            ArmMode::Idle | ArmMode::Reflex => self.hold(),
        }
        self.prev_wrench = input.wrench;
        self.prev_tau = input.tau_ext;
        ev
    }

    fn hold(&mut self) {
        self.dq = [0.0; 7];
        self.ddq = [0.0; 7];
    }

    fn step_motion(&mut self, input: &ArmInput<'_>, ev: &mut ArmEvents) {
        let Some(mut m) = self.motion else {
            self.mode = ArmMode::Idle;
            return;
        };
        if let Some(stop_id) = m.stop_request {
            self.decelerate();
            if self.dq.iter().all(|&v| v == 0.0) {
                self.motion = None;
                self.mode = ArmMode::Idle;
                let _ = ev.push(ArmEvent::MoveFinished {
                    command_id: m.command_id,
                    status: MoveStatus::Preempted,
                });
                let _ = ev.push(ArmEvent::StopMoveDone {
                    command_id: stop_id,
                    status: StopMoveStatus::Success,
                });
            }
            return;
        }
        let collision = self.collision_violation(&input.wrench, &input.tau_ext);
        if collision != 0 {
            self.reflex(collision, ev);
            return;
        }
        let (target, finished, fresh) = match input.command {
            Some(c) => {
                m.misses = 0;
                let t = match m.generator {
                    MoveMotionGeneratorMode::JointPosition => {
                        core::array::from_fn(|i| (c.motion.q_c[i] - self.q[i]) / DT)
                    }
                    _ => c.motion.dq_c,
                };
                (t, c.motion.motion_generation_finished, true)
            }
            None if input.excused => (self.dq, false, false),
            None => {
                m.misses += 1;
                // The robot extrapolates a lost command by holding its velocity.
                (self.dq, false, false)
            }
        };
        if input.command.is_some() || !input.excused {
            self.window.push(fresh);
        }
        self.motion = Some(m);
        if m.misses >= self.loss_limit {
            self.reflex(FrankaError::CommunicationConstraintsViolation.bit(), ev);
            return;
        }
        // Finishing hands control back to the robot, which holds still: the command
        // becomes zero velocity and must itself be reachable within the limits.
        let target = if finished { [0.0; 7] } else { target };
        let mut violations = if fresh {
            check_limits_for(self.model, &self.dq, &self.ddq, &target)
        } else {
            0
        };
        for (i, t) in target.iter().enumerate() {
            let q_next = self.q[i] + t * DT;
            if !(self.model.q_min[i]..=self.model.q_max[i]).contains(&q_next) {
                violations |= FrankaError::JointPositionLimitsViolation.bit();
            }
        }
        if violations != 0 {
            self.reflex(violations, ev);
            return;
        }
        for (i, t) in target.iter().enumerate() {
            self.ddq[i] = (t - self.dq[i]) / DT;
            self.dq[i] = *t;
            self.q[i] += t * DT;
        }
        if finished {
            self.motion = None;
            self.mode = ArmMode::Idle;
            let _ = ev.push(ArmEvent::MoveFinished {
                command_id: m.command_id,
                status: MoveStatus::Success,
            });
        }
    }

    /// The robot's own stop after StopMove: half the acceleration limit, per joint.
    fn decelerate(&mut self) {
        for (i, a_max) in self.model.ddq_max.iter().enumerate() {
            let dv = 0.5 * a_max * DT;
            let v = self.dq[i];
            let nv = if v.abs() <= dv {
                0.0
            } else {
                v - dv.copysign(v)
            };
            self.ddq[i] = (nv - v) / DT;
            self.dq[i] = nv;
            self.q[i] += nv * DT;
        }
    }

    fn reflex(&mut self, mask: u64, ev: &mut ArmEvents) {
        let flags = flags_from_mask(mask);
        for (e, f) in self.errors.iter_mut().zip(flags) {
            *e |= f;
        }
        self.reflex_reason = flags;
        self.mode = ArmMode::Reflex;
        self.hold();
        if let Some(m) = self.motion.take() {
            let _ = ev.push(ArmEvent::MoveFinished {
                command_id: m.command_id,
                status: MoveStatus::ReflexAborted,
            });
            if let Some(s) = m.stop_request {
                let _ = ev.push(ArmEvent::StopMoveDone {
                    command_id: s,
                    status: StopMoveStatus::ReflexAborted,
                });
            }
        }
        let _ = ev.push(ArmEvent::Reflex { mask });
    }

    fn accelerating(&self) -> bool {
        self.ddq.iter().any(|a| a.abs() > ACCELERATING)
    }

    fn update_contact_flags(&mut self, wrench: &[f64; 6], tau: &[f64; 7]) {
        let c = &self.collision;
        let (fl, tl) = if self.accelerating() {
            (
                &c.lower_force_thresholds_acceleration,
                &c.lower_torque_thresholds_acceleration,
            )
        } else {
            (
                &c.lower_force_thresholds_nominal,
                &c.lower_torque_thresholds_nominal,
            )
        };
        for i in 0..6 {
            self.cartesian_contact[i] = (wrench[i].abs() > fl[i]) as u8 as f64;
        }
        for i in 0..7 {
            self.joint_contact[i] = (tau[i].abs() > tl[i]) as u8 as f64;
        }
    }

    /// A collision is a load above the upper threshold that is still growing: the arm
    /// pushing further into contact. A load that stays (the arm resting against the
    /// table after a reflex) does not re-trigger, so a recovered client can back off.
    fn collision_violation(&mut self, wrench: &[f64; 6], tau: &[f64; 7]) -> u64 {
        let c = self.collision;
        let (fu, tu) = if self.accelerating() {
            (
                c.upper_force_thresholds_acceleration,
                c.upper_torque_thresholds_acceleration,
            )
        } else {
            (
                c.upper_force_thresholds_nominal,
                c.upper_torque_thresholds_nominal,
            )
        };
        let mut mask = 0;
        for i in 0..6 {
            if wrench[i].abs() > fu[i] && wrench[i].abs() > self.prev_wrench[i].abs() {
                self.cartesian_collision[i] = 1.0;
                mask |= FrankaError::CartesianReflex.bit();
            }
        }
        for i in 0..7 {
            if tau[i].abs() > tu[i] && tau[i].abs() > self.prev_tau[i].abs() {
                self.joint_collision[i] = 1.0;
                mask |= FrankaError::JointReflex.bit();
            }
        }
        mask
    }
}

/// Velocity, acceleration and jerk of a new joint velocity command against the previous
/// cycle (finite differences at 1 kHz), as error bits.
pub fn check_limits(dq_prev: &[f64; 7], ddq_prev: &[f64; 7], dq_new: &[f64; 7]) -> u64 {
    check_limits_for(&PANDA, dq_prev, ddq_prev, dq_new)
}

/// [`check_limits`] against another arm's limits (the FR3's when serving FCI v10).
pub fn check_limits_for(
    m: &ArmModel,
    dq_prev: &[f64; 7],
    ddq_prev: &[f64; 7],
    dq_new: &[f64; 7],
) -> u64 {
    let mut mask = 0;
    let over = |v: f64, limit: f64| v.abs() > limit * (1.0 + LIMIT_SLACK);
    for i in 0..7 {
        if !dq_new[i].is_finite() {
            mask |= FrankaError::JointMotionGeneratorVelocityLimitsViolation.bit();
            continue;
        }
        if over(dq_new[i], m.dq_max[i]) {
            mask |= FrankaError::JointMotionGeneratorVelocityLimitsViolation.bit();
        }
        let ddq = (dq_new[i] - dq_prev[i]) / DT;
        if over(ddq, m.ddq_max[i]) {
            mask |= FrankaError::JointMotionGeneratorVelocityDiscontinuity.bit();
        }
        let jerk = (ddq - ddq_prev[i]) / DT;
        if over(jerk, m.dddq_max[i]) {
            mask |= FrankaError::JointMotionGeneratorAccelerationDiscontinuity.bit();
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::kinematics::READY;

    fn input(cmd: Option<&RobotCommand>) -> ArmInput<'_> {
        ArmInput {
            command: cmd,
            wrench: [0.0; 6],
            tau_ext: [0.0; 7],
            excused: false,
        }
    }

    fn moving_arm() -> Arm {
        let mut arm = Arm::new(READY, 20);
        arm.start_move(
            1,
            &MoveRequest::new(
                MoveControllerMode::JointImpedance,
                MoveMotionGeneratorMode::JointVelocity,
            ),
        )
        .unwrap();
        arm
    }

    /// Smooth ramp on joint 1: raised cosine to `peak` over `n` cycles.
    fn ramp(k: u64, n: u64, peak: f64) -> [f64; 7] {
        let x = (k.min(n) as f64 / n as f64) * core::f64::consts::PI;
        let mut dq = [0.0; 7];
        dq[0] = peak * 0.5 * (1.0 - x.cos());
        dq
    }

    #[test]
    fn velocity_step_from_rest_is_an_acceleration_discontinuity_reflex() {
        let mut arm = moving_arm();
        let mut dq = [0.0; 7];
        dq[1] = 0.5;
        let cmd = RobotCommand::joint_velocity(1, dq);
        let ev = arm.step(&input(Some(&cmd)), 1);
        assert!(ev.contains(&ArmEvent::MoveFinished {
            command_id: 1,
            status: MoveStatus::ReflexAborted
        }));
        assert_eq!(arm.robot_mode(), RobotMode::Reflex);
        assert!(
            arm.reflex_reason[FrankaError::JointMotionGeneratorAccelerationDiscontinuity.index()]
        );
        assert!(arm.reflex_reason[FrankaError::JointMotionGeneratorVelocityDiscontinuity.index()]);
    }

    #[test]
    fn smooth_ramp_then_finish_at_zero_velocity_succeeds() {
        let mut arm = moving_arm();
        let q0 = arm.q[0];
        for k in 1..=1000 {
            let cmd = RobotCommand::joint_velocity(k, ramp(k, 500, 0.2));
            assert!(arm.step(&input(Some(&cmd)), k).is_empty(), "cycle {k}");
        }
        for k in 1001..=1500 {
            let cmd = RobotCommand::joint_velocity(k, ramp(1500 - k, 500, 0.2));
            assert!(arm.step(&input(Some(&cmd)), k).is_empty(), "cycle {k}");
        }
        let mut fin = RobotCommand::joint_velocity(1501, [0.0; 7]);
        fin.motion.motion_generation_finished = true;
        let ev = arm.step(&input(Some(&fin)), 1501);
        assert_eq!(
            ev.as_slice(),
            &[ArmEvent::MoveFinished {
                command_id: 1,
                status: MoveStatus::Success
            }]
        );
        assert_eq!(arm.robot_mode(), RobotMode::Idle);
        // 0.5 s ramp up, 0.5 s hold, 0.5 s down at 0.2 rad/s peak ⇒ 0.2 rad.
        assert!((arm.q[0] - q0 - 0.2).abs() < 1e-3, "{}", arm.q[0] - q0);
        assert_eq!(arm.success_rate(), 1.0);
    }

    #[test]
    fn finishing_while_moving_fast_is_a_reflex() {
        let mut arm = moving_arm();
        for k in 1..=600 {
            arm.step(
                &input(Some(&RobotCommand::joint_velocity(k, ramp(k, 500, 0.3)))),
                k,
            );
        }
        let mut fin = RobotCommand::joint_velocity(601, ramp(601, 500, 0.3));
        fin.motion.motion_generation_finished = true;
        let ev = arm.step(&input(Some(&fin)), 601);
        assert!(ev.contains(&ArmEvent::MoveFinished {
            command_id: 1,
            status: MoveStatus::ReflexAborted
        }));
        assert!(arm.reflex_reason[FrankaError::JointMotionGeneratorVelocityDiscontinuity.index()]);
    }

    #[test]
    fn cycles_the_simulator_steps_late_are_not_lost_commands() {
        let mut arm = moving_arm();
        let cmd = RobotCommand::joint_velocity(1, [0.0; 7]);
        arm.step(&input(Some(&cmd)), 1);
        for t in 0..100 {
            let ev = arm.step(
                &ArmInput {
                    excused: true,
                    ..input(None)
                },
                2 + t,
            );
            assert!(ev.is_empty(), "{ev:?}");
        }
        assert_eq!(arm.mode, ArmMode::Move);
        assert_eq!(arm.success_rate(), 1.0);
    }

    #[test]
    fn twenty_lost_commands_are_a_communication_constraints_violation() {
        let mut arm = moving_arm();
        for k in 1..20 {
            assert!(
                arm.step(&input(None), k).is_empty(),
                "miss {k} is still extrapolated"
            );
        }
        let ev = arm.step(&input(None), 20);
        assert!(ev.contains(&ArmEvent::MoveFinished {
            command_id: 1,
            status: MoveStatus::ReflexAborted
        }));
        assert!(arm.errors[FrankaError::CommunicationConstraintsViolation.index()]);
        assert_eq!(arm.success_rate(), 0.0);
    }

    #[test]
    fn recovery_clears_the_reflex_after_its_duration() {
        let mut arm = moving_arm();
        for k in 1..=20 {
            arm.step(&input(None), k);
        }
        assert_eq!(arm.recover(9, 20), None);
        assert_eq!(arm.robot_mode(), RobotMode::AutomaticErrorRecovery);
        let mut done = None;
        for k in 21..=200 {
            for e in arm.step(&input(None), k) {
                done = Some((k, e));
            }
        }
        let (k, e) = done.unwrap();
        assert_eq!(
            e,
            ArmEvent::RecoveryDone {
                command_id: 9,
                status: AutomaticErrorRecoveryStatus::Success
            }
        );
        assert_eq!(k, 120);
        assert_eq!(arm.robot_mode(), RobotMode::Idle);
        assert!(!arm.errors.iter().any(|&e| e));
        // The reason of the aborted motion stays readable until the next motion.
        assert!(arm.reflex_reason[FrankaError::CommunicationConstraintsViolation.index()]);
    }

    #[test]
    fn joint_limit_stops_the_arm() {
        let mut arm = moving_arm();
        arm.q[0] = dgui_rt::kinematics::Q_MAX[0] - 0.005;
        let mut hit = false;
        for k in 1..=2000 {
            let ev = arm.step(
                &input(Some(&RobotCommand::joint_velocity(k, ramp(k, 300, 0.2)))),
                k,
            );
            if !ev.is_empty() {
                hit = true;
                break;
            }
        }
        assert!(hit);
        assert!(arm.reflex_reason[FrankaError::JointPositionLimitsViolation.index()]);
        assert!(arm.q[0] <= dgui_rt::kinematics::Q_MAX[0]);
    }

    #[test]
    fn growing_force_above_threshold_is_a_cartesian_reflex() {
        let mut arm = moving_arm();
        let cmd = RobotCommand::joint_velocity(1, [0.0; 7]);
        let mut w = [0.0; 6];
        w[2] = 21.0;
        let ev = arm.step(
            &ArmInput {
                wrench: w,
                ..input(Some(&cmd))
            },
            1,
        );
        assert!(ev.contains(&ArmEvent::Reflex {
            mask: FrankaError::CartesianReflex.bit()
        }));
        assert_eq!(arm.cartesian_collision[2], 1.0);
    }

    #[test]
    fn rejected_move_while_in_reflex() {
        let mut arm = moving_arm();
        for k in 1..=20 {
            arm.step(&input(None), k);
        }
        let req = MoveRequest::new(
            MoveControllerMode::JointImpedance,
            MoveMotionGeneratorMode::JointVelocity,
        );
        assert_eq!(
            arm.start_move(2, &req),
            Err(MoveStatus::CommandNotPossibleRejected)
        );
    }

    #[test]
    fn stop_move_decelerates_then_preempts() {
        let mut arm = moving_arm();
        for k in 1..=500 {
            arm.step(
                &input(Some(&RobotCommand::joint_velocity(k, ramp(k, 500, 0.3)))),
                k,
            );
        }
        assert_eq!(arm.stop_move(5), None);
        let mut events = Vec::new();
        for k in 501..=1000 {
            events.extend(arm.step(&input(None), k));
            if !events.is_empty() {
                break;
            }
        }
        assert_eq!(
            events,
            vec![
                ArmEvent::MoveFinished {
                    command_id: 1,
                    status: MoveStatus::Preempted
                },
                ArmEvent::StopMoveDone {
                    command_id: 5,
                    status: StopMoveStatus::Success
                }
            ]
        );
    }
}
