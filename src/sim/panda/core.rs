//! One simulated Panda, sans-IO: arm + world + hand stepped together once per robot
//! millisecond, producing the RobotState the robot would send for that cycle.

use nalgebra::{Isometry3, Matrix4, Rotation3, SVector, Translation3, UnitQuaternion, Vector3};

use dgui_rt::fci::{MotionGeneratorMode, RobotCommand, RobotState};
use dgui_rt::kinematics::{self, franka_hand_tcp, to_column_major};

use super::arm::{Arm, ArmEvents, ArmInput, ArmMode, DT};
use super::hand::HandDone;
use super::world::World;

/// Franka Hand inertial data as Desk configures it (kg, m, kg·m²).
const M_EE: f64 = 0.73;
const F_X_CEE: [f64; 3] = [-0.01, 0.0, 0.03];
const I_EE: [f64; 9] = [0.001, 0.0, 0.0, 0.0, 0.0025, 0.0, 0.0, 0.0, 0.0017];

/// Column-major 4×4 → isometry (the rotation is re-orthonormalised).
pub fn iso_from_column_major(m: &[f64; 16]) -> Isometry3<f64> {
    let m = Matrix4::from_column_slice(m);
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), rot)
}

/// Accepts a column-major homogeneous transform only if it is one (finite, orthonormal
/// rotation, last row 0 0 0 1).
pub fn is_valid_transform(m: &[f64; 16]) -> bool {
    if m.iter().any(|v| !v.is_finite()) {
        return false;
    }
    let m4 = Matrix4::from_column_slice(m);
    let r = m4.fixed_view::<3, 3>(0, 0).into_owned();
    let last_row_ok = (m[3].abs() + m[7].abs() + m[11].abs() + (m[15] - 1.0).abs()) < 1e-9;
    last_row_ok
        && (r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-6
        && r.determinant() > 0.0
}

pub struct PandaCore {
    pub arm: Arm,
    pub world: World,
    /// Robot time of the last cycle (ms).
    pub now_ms: u64,
    wrench: [f64; 6],
    tau_ext: [f64; 7],
    tau_j_prev: [f64; 7],
    state: RobotState,
}

impl PandaCore {
    pub fn new(arm: Arm, world: World, start_ms: u64) -> PandaCore {
        let mut core = PandaCore {
            arm,
            world,
            now_ms: start_ms,
            wrench: [0.0; 6],
            tau_ext: [0.0; 7],
            tau_j_prev: [0.0; 7],
            state: RobotState::default(),
        };
        core.sense();
        core.fill_state();
        core
    }

    /// Flange → hand TCP: where the fingers physically are.
    pub fn hand_tcp(&self) -> Isometry3<f64> {
        kinematics::forward(&self.arm.q, &franka_hand_tcp())
    }

    /// Flange → EE as the client configured it (F_T_NE · NE_T_EE).
    fn f_t_ee(&self) -> Isometry3<f64> {
        franka_hand_tcp() * iso_from_column_major(&self.arm.ne_t_ee)
    }

    /// One robot millisecond with the newest fresh command (if any).
    pub fn tick(&mut self, command: Option<&RobotCommand>) -> (ArmEvents, Option<HandDone>) {
        self.step_ms(command, false)
    }

    /// One robot millisecond the free-running server steps late, catching up with the
    /// clock: the robot extrapolates as for a lost command, but nobody was sent a state
    /// for it, so it counts neither toward the loss limit nor the success rate.
    pub fn catch_up(&mut self) -> (ArmEvents, Option<HandDone>) {
        self.step_ms(None, true)
    }

    /// Robot time jumps to `ms` without stepping the arm or the world: the server, too
    /// late to step every millisecond it missed, keeps message_id on the clock anyway.
    pub fn skip_to(&mut self, ms: u64) {
        if ms > self.now_ms {
            self.now_ms = ms;
            self.state.message_id = ms;
        }
    }

    fn step_ms(
        &mut self,
        command: Option<&RobotCommand>,
        excused: bool,
    ) -> (ArmEvents, Option<HandDone>) {
        self.now_ms += 1;
        let input = ArmInput {
            command,
            wrench: self.wrench,
            tau_ext: self.tau_ext,
            excused,
        };
        let events = self.arm.step(&input, self.now_ms);
        let tcp = self.hand_tcp();
        let hand = self.world.step(&tcp, DT);
        self.sense();
        self.fill_state();
        (events, hand)
    }

    /// External wrench and joint torques at the current pose.
    fn sense(&mut self) {
        let tcp = self.hand_tcp();
        self.wrench = self.world.contact_wrench(&tcp);
        let j = kinematics::jacobian(&self.arm.q, &franka_hand_tcp());
        let w = SVector::<f64, 6>::from_column_slice(&self.wrench);
        let tau = j.transpose() * w;
        self.tau_ext = core::array::from_fn(|i| tau[i]);
    }

    pub fn state(&self) -> &RobotState {
        &self.state
    }

    pub fn wrench(&self) -> [f64; 6] {
        self.wrench
    }

    fn fill_state(&mut self) {
        let arm = &self.arm;
        let f_t_ee = self.f_t_ee();
        let o_t_ee = kinematics::flange(&arm.q) * f_t_ee;
        let ee_t_k = iso_from_column_major(&arm.ee_t_k);
        let o_t_k = o_t_ee * ee_t_k;
        // The contact wrench acts at the hand TCP; report it at K (shift the moment).
        let tcp = self.hand_tcp().translation.vector;
        let f = Vector3::new(self.wrench[0], self.wrench[1], self.wrench[2]);
        let m_tcp = Vector3::new(self.wrench[3], self.wrench[4], self.wrench[5]);
        let m_k = m_tcp + (tcp - o_t_k.translation.vector).cross(&f);
        let r_inv = o_t_k.rotation.inverse();
        let (f_k, m_kk) = (r_inv * f, r_inv * m_k);
        let j = kinematics::jacobian(&arm.q, &f_t_ee);
        let dq = SVector::<f64, 7>::from_column_slice(&arm.dq);
        let ddq = SVector::<f64, 7>::from_column_slice(&arm.ddq);
        let twist = j * dq;
        let acc = j * ddq;
        let o_t_ee_cm = to_column_major(&o_t_ee);
        let elbow = [arm.q[2], if arm.q[3] < 0.0 { -1.0 } else { 1.0 }];
        // No link dynamics: the torque sensors see only the external load, held
        // statically (τ_J = −τ_ext); gravity is compensated inside the robot anyway.
        let tau_j: [f64; 7] = core::array::from_fn(|i| -self.tau_ext[i]);
        let s = &mut self.state;
        s.message_id = self.now_ms;
        s.o_t_ee = o_t_ee_cm;
        s.o_t_ee_d = o_t_ee_cm;
        s.o_t_ee_c = o_t_ee_cm;
        s.f_t_ee = to_column_major(&f_t_ee);
        s.ee_t_k = arm.ee_t_k;
        s.f_t_ne = to_column_major(&franka_hand_tcp());
        s.ne_t_ee = arm.ne_t_ee;
        s.m_ee = M_EE;
        s.i_ee = I_EE;
        s.f_x_cee = F_X_CEE;
        s.m_load = arm.m_load;
        s.i_load = arm.i_load;
        s.f_x_cload = arm.f_x_cload;
        s.elbow = elbow;
        s.elbow_d = elbow;
        s.elbow_c = elbow;
        s.delbow_c = [0.0; 2];
        s.ddelbow_c = [0.0; 2];
        s.tau_j = tau_j;
        s.tau_j_d = [0.0; 7];
        s.dtau_j = core::array::from_fn(|i| (tau_j[i] - self.tau_j_prev[i]) / DT);
        s.q = arm.q;
        s.q_d = arm.q;
        s.dq = arm.dq;
        s.dq_d = arm.dq;
        s.ddq_d = arm.ddq;
        s.theta = arm.q;
        s.dtheta = arm.dq;
        s.joint_contact = arm.joint_contact;
        s.cartesian_contact = arm.cartesian_contact;
        s.joint_collision = arm.joint_collision;
        s.cartesian_collision = arm.cartesian_collision;
        s.tau_ext_hat_filtered = self.tau_ext;
        s.o_f_ext_hat_k = [f.x, f.y, f.z, m_k.x, m_k.y, m_k.z];
        s.k_f_ext_hat_k = [f_k.x, f_k.y, f_k.z, m_kk.x, m_kk.y, m_kk.z];
        s.o_dp_ee_d = core::array::from_fn(|i| twist[i]);
        s.o_dp_ee_c = s.o_dp_ee_d;
        s.o_ddp_ee_c = core::array::from_fn(|i| acc[i]);
        s.o_ddp_o = [0.0, 0.0, -9.81];
        s.motion_generator_mode = match (arm.mode, arm.motion) {
            (ArmMode::Move, Some(m)) => m.generator.state_mode() as u8,
            _ => MotionGeneratorMode::Idle as u8,
        };
        s.controller_mode = arm.controller_mode as u8;
        s.errors = arm.errors;
        s.reflex_reason = arm.reflex_reason;
        s.robot_mode = arm.robot_mode() as u8;
        s.control_command_success_rate = arm.success_rate();
        self.tau_j_prev = tau_j;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::kinematics::READY;

    #[test]
    fn state_at_ready_reports_the_hand_tcp_pose() {
        let core = PandaCore::new(Arm::new(READY, 20), World::new(0.0, 5000.0, &[]), 0);
        let s = core.state();
        assert!((s.o_t_ee[12] - 0.307).abs() < 2e-3, "{}", s.o_t_ee[12]);
        assert!(
            (s.o_t_ee[14] - (0.590 - 0.1034)).abs() < 2e-3,
            "{}",
            s.o_t_ee[14]
        );
        assert_eq!(s.robot_mode, 1);
        assert_eq!(s.o_ddp_o, [0.0, 0.0, -9.81]);
    }

    #[test]
    fn table_contact_shows_as_force_and_joint_torque() {
        // TCP at ready is ~0.487 m high; a table at 0.49 puts the fingertips 3 mm deep.
        let core = PandaCore::new(Arm::new(READY, 20), World::new(0.49, 5000.0, &[]), 0);
        let s = core.state();
        assert!(s.o_f_ext_hat_k[2] > 25.0, "{:?}", s.o_f_ext_hat_k);
        assert!(s.tau_ext_hat_filtered.iter().any(|t| t.abs() > 1.0));
        assert_eq!(s.tau_j[1], -s.tau_ext_hat_filtered[1]);
    }

    #[test]
    fn transform_validation() {
        assert!(is_valid_transform(&to_column_major(&franka_hand_tcp())));
        let mut bad = to_column_major(&franka_hand_tcp());
        bad[0] = 2.0;
        assert!(!is_valid_transform(&bad));
    }
}
