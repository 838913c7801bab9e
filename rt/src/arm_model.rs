//! Which Franka arm is on the other end: its kinematic table and joint limits. The Panda's
//! numbers stay the constants in [`crate::kinematics`] (every existing caller uses them);
//! [`ArmModel`] names them and adds the Franka Research 3's, so code that must serve both
//! arms takes a `&ArmModel`.
//!
//! FR3 facts (franka-sim 1.1.7's `models/fr3.urdf`, Franka's FR3 datasheet): the joint
//! origins are the Panda's — same modified DH table, flange 0.107 m past joint 7 — but
//! every joint range is different (joint 6 no longer reaches below 0.54 rad, joint 4 stops
//! at −0.146 rad), the wrist joints are faster (5.26 / 4.18 / 5.26 rad/s) and the
//! acceleration and jerk limits are uniform (10 rad/s², 5000 rad/s³, libfranka's
//! `rate_limiting.h` for the FR3).

use nalgebra::{Isometry3, Vector3};

use crate::kinematics::{self, Jacobian, Joints};
use crate::ratelimit::JointLimits;

/// The arms dgui knows.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Arm {
    /// Franka Emika Panda (FER): the paper's arm, FCI v5.
    Panda,
    /// Franka Research 3: FCI v10 with current system images.
    Fr3,
}

impl Arm {
    pub const ALL: [Arm; 2] = [Arm::Panda, Arm::Fr3];

    /// The `[robot] model` spelling.
    pub fn name(self) -> &'static str {
        match self {
            Arm::Panda => "panda",
            Arm::Fr3 => "fr3",
        }
    }

    pub fn from_name(s: &str) -> Option<Arm> {
        Arm::ALL.into_iter().find(|a| a.name() == s)
    }

    pub fn model(self) -> &'static ArmModel {
        match self {
            Arm::Panda => &PANDA,
            Arm::Fr3 => &FR3,
        }
    }

    /// The FCI server version this arm's current system image speaks.
    pub fn default_fci_version(self) -> u16 {
        match self {
            Arm::Panda => 5,
            Arm::Fr3 => 10,
        }
    }
}

/// One arm's kinematics and limits (rad, rad/s, rad/s², rad/s³, Nm).
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModel {
    pub arm: Arm,
    /// (a, d, α) for joints 1..7, then the flange (Craig's convention).
    pub dh: [(f64, f64, f64); 8],
    pub q_min: Joints,
    pub q_max: Joints,
    pub dq_max: Joints,
    pub ddq_max: Joints,
    pub dddq_max: Joints,
    pub tau_max: Joints,
    /// A pose well inside the limits with the hand pointing down over the table.
    pub cage_middle: Joints,
}

pub static PANDA: ArmModel = ArmModel {
    arm: Arm::Panda,
    dh: kinematics::DH,
    q_min: kinematics::Q_MIN,
    q_max: kinematics::Q_MAX,
    dq_max: kinematics::DQ_MAX,
    ddq_max: kinematics::DDQ_MAX,
    dddq_max: kinematics::DDDQ_MAX,
    tau_max: kinematics::TAU_MAX,
    cage_middle: kinematics::CAGE_MIDDLE,
};

pub static FR3: ArmModel = ArmModel {
    arm: Arm::Fr3,
    dh: kinematics::DH,
    q_min: [
        -2.7501, -1.7918, -2.9065, -3.0481, -2.8101, 0.54092, -3.0196,
    ],
    q_max: [2.7501, 1.7918, 2.9065, -0.1458, 2.8101, 4.5205, 3.0196],
    dq_max: [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26],
    ddq_max: [10.0; 7],
    dddq_max: [5000.0; 7],
    tau_max: kinematics::TAU_MAX,
    // The Panda's cage pose is inside the FR3's ranges too (joint 6 at 2.62 ≥ 0.54).
    cage_middle: kinematics::CAGE_MIDDLE,
};

impl ArmModel {
    /// Base → flange.
    pub fn flange(&self, q: &Joints) -> Isometry3<f64> {
        kinematics::to_iso(&kinematics::frames_for(&self.dh, q)[7])
    }

    /// Base → TCP for a flange → TCP transform.
    pub fn forward(&self, q: &Joints, tcp: &Isometry3<f64>) -> Isometry3<f64> {
        self.flange(q) * tcp
    }

    /// Geometric TCP Jacobian (linear rows, then angular, base frame).
    pub fn jacobian(&self, q: &Joints, tcp: &Isometry3<f64>) -> Jacobian {
        let f = kinematics::frames_for(&self.dh, q);
        let tip = f[7] * tcp.to_homogeneous();
        let p = Vector3::new(tip[(0, 3)], tip[(1, 3)], tip[(2, 3)]);
        let mut j = Jacobian::zeros();
        for i in 0..7 {
            let z = Vector3::new(f[i][(0, 2)], f[i][(1, 2)], f[i][(2, 2)]);
            let o = Vector3::new(f[i][(0, 3)], f[i][(1, 3)], f[i][(2, 3)]);
            let v = z.cross(&(p - o));
            for r in 0..3 {
                j[(r, i)] = v[r];
                j[(r + 3, i)] = z[r];
            }
        }
        j
    }

    /// The rate limiter's envelope for this arm: velocity capped at `dq_cap`, acceleration
    /// and jerk at `fraction` of the arm's limits (for the Panda, the same numbers as
    /// [`JointLimits::panda`]).
    pub fn joint_limits(&self, dq_cap: f64, fraction: f64) -> JointLimits {
        let mut l = JointLimits {
            dq_max: [dq_cap; 7],
            ddq_max: self.ddq_max,
            dddq_max: self.dddq_max,
        };
        for i in 0..7 {
            l.ddq_max[i] *= fraction;
            l.dddq_max[i] *= fraction;
        }
        l
    }

    /// Every joint inside [q_min, q_max].
    pub fn within_limits(&self, q: &Joints) -> bool {
        (0..7).all(|i| q[i] >= self.q_min[i] && q[i] <= self.q_max[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn panda_model_is_the_kinematics_constants() {
        assert_eq!(PANDA.dh, kinematics::DH);
        assert_eq!(PANDA.q_min, kinematics::Q_MIN);
        assert_eq!(PANDA.dq_max, kinematics::DQ_MAX);
        let q = kinematics::READY;
        let a = PANDA.flange(&q);
        let b = kinematics::flange(&q);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-15);
    }

    #[test]
    fn panda_rate_limits_are_the_existing_ones_and_the_fr3s_are_its_own() {
        assert_eq!(PANDA.joint_limits(1.0, 0.8), JointLimits::panda(1.0, 0.8));
        let f = FR3.joint_limits(1.0, 0.8);
        assert_eq!(f.ddq_max, [8.0; 7]);
        assert_eq!(f.dddq_max, [4000.0; 7]);
    }

    #[test]
    fn fr3_limits_differ_from_the_panda_and_follow_its_urdf() {
        assert_ne!(FR3.q_min, PANDA.q_min);
        assert_ne!(FR3.dq_max, PANDA.dq_max);
        assert_eq!(FR3.q_min[5], 0.54092);
        assert_eq!(FR3.q_max[3], -0.1458);
        assert_eq!(FR3.dq_max[4], 5.26);
        for i in 0..7 {
            assert!(FR3.q_min[i] < FR3.q_max[i]);
        }
        // The zero pose is outside joint 4 (both arms) and joint 6 (FR3 only).
        assert!(!FR3.within_limits(&[0.0; 7]));
        assert!(FR3.within_limits(&FR3.cage_middle));
        assert!(FR3.within_limits(&kinematics::READY));
        // Zero pose: the flange of the shared DH table (design §6 check).
        let p = FR3.flange(&[0.0; 7]).translation.vector;
        assert!((p - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-9);
        assert_eq!(Arm::from_name("fr3"), Some(Arm::Fr3));
        assert_eq!(Arm::Fr3.default_fci_version(), 10);
        assert_eq!(Arm::from_name("FR3"), None);
    }

    proptest! {
        /// Requirement (design §4.5) on an FR3: with the FR3's ranges in the servo, no joint
        /// inside the margin of an FR3 limit is ever commanded further toward it — also
        /// where the Panda's ranges would still allow it (joint 6 below 0.64 rad, …).
        #[test]
        fn fr3_servo_never_drives_a_joint_into_its_limit_margin(
            qf in prop::array::uniform7(0.0f64..1.0),
            v in prop::array::uniform3(-0.3f64..0.3),
        ) {
            use crate::servo::{solve, ServoConfig};
            let cfg = ServoConfig { q_min: FR3.q_min, q_max: FR3.q_max, ..ServoConfig::DEFAULT };
            let mut q = [0.0; 7];
            for i in 0..7 {
                q[i] = FR3.q_min[i] + qf[i] * (FR3.q_max[i] - FR3.q_min[i]);
            }
            let tcp = kinematics::franka_hand_tcp();
            let hold = FR3.forward(&q, &tcp).rotation;
            let out = solve(&cfg, &tcp, &q, &v, &hold);
            for i in 0..7 {
                let into_max = out.dq[i] > 0.0 && q[i] > FR3.q_max[i] - cfg.joint_margin;
                let into_min = out.dq[i] < 0.0 && q[i] < FR3.q_min[i] + cfg.joint_margin;
                prop_assert!(!into_max && !into_min, "joint {} at {} commanded {}", i + 1, q[i], out.dq[i]);
            }
        }

        #[test]
        fn fr3_jacobian_matches_finite_differences(
            q in prop::array::uniform7(-1.0f64..1.0)
        ) {
            // Map the unit box into the FR3's ranges (with a margin for the step).
            let mut qq = [0.0; 7];
            for i in 0..7 {
                let mid = 0.5 * (FR3.q_min[i] + FR3.q_max[i]);
                let half = 0.45 * (FR3.q_max[i] - FR3.q_min[i]);
                qq[i] = mid + half * q[i];
            }
            let tcp = kinematics::franka_hand_tcp();
            let j = FR3.jacobian(&qq, &tcp);
            let t0 = FR3.forward(&qq, &tcp);
            let h = 1e-7;
            for i in 0..7 {
                let mut qp = qq;
                qp[i] += h;
                let t1 = FR3.forward(&qp, &tcp);
                let dp = (t1.translation.vector - t0.translation.vector) / h;
                for r in 0..3 {
                    prop_assert!((j[(r, i)] - dp[r]).abs() < 1e-5);
                }
            }
        }
    }
}
