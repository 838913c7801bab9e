//! Cartesian servo (in the spirit of MoveIt Servo): a linear TCP velocity with the
//! orientation locked → joint velocities by damped least squares, then the safety
//! scalings — singularity, joint-limit margin, joint and TCP speed caps. Every scaling is
//! uniform, so the commanded direction is kept.

use nalgebra::{Isometry3, Matrix6, SymmetricEigen, UnitQuaternion, Vector3, Vector6};

use crate::kinematics::{self, Joints, Q_MAX, Q_MIN};

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ServoConfig {
    /// DLS damping λ (keeps the solve bounded near singularities).
    pub damping: f64,
    /// Condition number where slowing down starts (MoveIt: lower_singularity_threshold).
    pub cond_lower: f64,
    /// Condition number where motion toward the singularity stops (hard_stop_…).
    pub cond_stop: f64,
    /// Joints within this distance of a limit and moving toward it halt the motion.
    pub joint_margin: f64,
    /// Planned joint deceleration before the margin (rad/s²), for braking distance.
    pub joint_decel: f64,
    pub joint_speed_max: f64,
    pub ee_speed_max: f64,
    /// Orientation-hold gain (1/s) and the largest corrective rotation speed (rad/s).
    pub rot_gain: f64,
    pub rot_speed_max: f64,
    /// The arm's joint ranges the margin is kept from (the Panda's by default; see
    /// [`crate::arm_model`] for the FR3's).
    pub q_min: Joints,
    pub q_max: Joints,
}

impl ServoConfig {
    pub const DEFAULT: ServoConfig = ServoConfig {
        damping: 0.01,
        cond_lower: 17.0,
        cond_stop: 30.0,
        joint_margin: 0.1,
        joint_decel: 2.0,
        joint_speed_max: 1.0,
        ee_speed_max: 0.6,
        rot_gain: 2.0,
        rot_speed_max: 0.5,
        q_min: Q_MIN,
        q_max: Q_MAX,
    };
}

#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum ServoStatus {
    #[default]
    Ok,
    /// Slowed down: condition number above the lower threshold, moving toward it.
    NearSingularity,
    /// Stopped: condition number at the hard stop, moving toward it.
    HaltSingularity,
    /// Stopped: a joint within the margin of its limit and moving toward it.
    HaltJointLimit,
    /// The solve produced a non-finite value; nothing is commanded.
    Fault,
}

#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct ServoOutput {
    pub dq: Joints,
    /// The uniform factor applied by all scalings (1 = unscaled).
    pub scale: f64,
    pub cond: f64,
    pub status: ServoStatus,
}

fn vec3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// TCP linear velocity (m/s, base frame) of joint velocity `dq` at `q`.
pub fn tcp_velocity(q: &Joints, dq: &Joints, tcp: &Isometry3<f64>) -> [f64; 3] {
    let j = kinematics::jacobian(q, tcp);
    let v = j * nalgebra::SVector::<f64, 7>::from_column_slice(dq);
    [v[0], v[1], v[2]]
}

/// TCP linear speed (m/s) of joint velocity `dq` at `q`.
pub fn tcp_speed(q: &Joints, dq: &Joints, tcp: &Isometry3<f64>) -> f64 {
    vec3(&tcp_velocity(q, dq, tcp)).norm()
}

fn condition_and_singular_direction(j: &kinematics::Jacobian) -> (f64, Vector6<f64>) {
    let jjt: Matrix6<f64> = j * j.transpose();
    let eig = SymmetricEigen::new(jjt);
    let (mut imin, mut imax) = (0, 0);
    for i in 0..6 {
        if eig.eigenvalues[i] < eig.eigenvalues[imin] {
            imin = i;
        }
        if eig.eigenvalues[i] > eig.eigenvalues[imax] {
            imax = i;
        }
    }
    let lmin = eig.eigenvalues[imin].max(1e-300);
    let cond = (eig.eigenvalues[imax] / lmin).sqrt();
    (cond, eig.eigenvectors.column(imin).into_owned())
}

fn dls(
    j: &kinematics::Jacobian,
    xdot: &Vector6<f64>,
    lambda: f64,
) -> Option<nalgebra::SVector<f64, 7>> {
    let a: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
    let y = a.cholesky()?.solve(xdot);
    Some(j.transpose() * y)
}

/// One servo solve at `q` for TCP linear velocity `v` (base frame, m/s), holding the TCP
/// orientation at `hold`.
pub fn solve(
    cfg: &ServoConfig,
    tcp: &Isometry3<f64>,
    q: &Joints,
    v: &[f64; 3],
    hold: &UnitQuaternion<f64>,
) -> ServoOutput {
    let zero = ServoOutput {
        dq: [0.0; 7],
        scale: 0.0,
        cond: 0.0,
        status: ServoStatus::Ok,
    };
    let v = vec3(v);
    if !v.iter().all(|x| x.is_finite()) {
        return ServoOutput {
            status: ServoStatus::Fault,
            ..zero
        };
    }
    let j = kinematics::jacobian(q, tcp);
    let (cond, mut toward) = condition_and_singular_direction(&j);
    if v.norm() == 0.0 {
        return ServoOutput {
            cond,
            scale: 1.0,
            ..zero
        };
    }
    // Orientation lock: rotate back toward the held orientation while moving.
    let pose = kinematics::forward(q, tcp);
    let err = (hold * pose.rotation.inverse()).scaled_axis() * cfg.rot_gain;
    let w = if err.norm() > cfg.rot_speed_max {
        err * (cfg.rot_speed_max / err.norm())
    } else {
        err
    };
    let xdot = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
    let Some(dqv) = dls(&j, &xdot, cfg.damping) else {
        return ServoOutput {
            status: ServoStatus::Fault,
            cond,
            ..zero
        };
    };
    let mut dq = [0.0; 7];
    dq.copy_from_slice(dqv.as_slice());
    let mut scale = 1.0;
    let mut status = ServoStatus::Ok;

    // Singularity: which way along the weakest direction raises the condition number?
    // Probe a small step and flip the vector if it lowered it (as MoveIt Servo does).
    if cond > cfg.cond_lower {
        if let Some(probe) = dls(&j, &(toward * 0.01), cfg.damping) {
            let mut qp = *q;
            for i in 0..7 {
                qp[i] += probe[i];
            }
            let (cond_p, _) = condition_and_singular_direction(&kinematics::jacobian(&qp, tcp));
            if cond_p < cond {
                toward = -toward;
            }
        }
        if xdot.dot(&toward) > 0.0 {
            if cond >= cfg.cond_stop {
                scale = 0.0;
                status = ServoStatus::HaltSingularity;
            } else {
                scale *= 1.0 - (cond - cfg.cond_lower) / (cfg.cond_stop - cfg.cond_lower);
                status = ServoStatus::NearSingularity;
            }
        }
    }

    // Joint limits: halt inside the margin, brake before it (√(2·a·d) in joint space).
    for i in 0..7 {
        if dq[i] == 0.0 {
            continue;
        }
        let d = if dq[i] > 0.0 {
            cfg.q_max[i] - q[i]
        } else {
            q[i] - cfg.q_min[i]
        } - cfg.joint_margin;
        if d <= 0.0 {
            scale = 0.0;
            status = ServoStatus::HaltJointLimit;
        } else {
            let cap = (2.0 * cfg.joint_decel * d).sqrt();
            if dq[i].abs() * scale > cap {
                scale = cap / dq[i].abs();
            }
        }
    }

    // Speed caps, uniform so the direction is kept.
    let qmax = dq.iter().fold(0.0f64, |m, x| m.max(x.abs())) * scale;
    if qmax > cfg.joint_speed_max {
        scale *= cfg.joint_speed_max / qmax;
    }
    let lin = (j.fixed_rows::<3>(0) * dqv).norm() * scale;
    if lin > cfg.ee_speed_max {
        scale *= cfg.ee_speed_max / lin;
    }
    for x in dq.iter_mut() {
        *x *= scale;
    }
    if !dq.iter().all(|x| x.is_finite()) {
        return ServoOutput {
            status: ServoStatus::Fault,
            cond,
            ..zero
        };
    }
    ServoOutput {
        dq,
        scale,
        cond,
        status,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{franka_hand_tcp, READY};
    use proptest::prelude::*;

    fn hold(q: &Joints) -> UnitQuaternion<f64> {
        kinematics::forward(q, &franka_hand_tcp()).rotation
    }

    #[test]
    fn tracks_linear_velocity_at_ready_pose() {
        let tcp = franka_hand_tcp();
        let v = [0.05, -0.03, 0.02];
        let out = solve(&ServoConfig::DEFAULT, &tcp, &READY, &v, &hold(&READY));
        assert_eq!(out.status, ServoStatus::Ok);
        let j = kinematics::jacobian(&READY, &tcp);
        let x = j * nalgebra::SVector::<f64, 7>::from_column_slice(&out.dq);
        for i in 0..3 {
            assert!((x[i] - v[i]).abs() < 1e-3, "axis {i}: {} vs {}", x[i], v[i]);
        }
        for i in 3..6 {
            assert!(x[i].abs() < 1e-3, "orientation held");
        }
    }

    #[test]
    fn fast_request_is_scaled_keeping_direction_and_joint_cap_binds_first() {
        let tcp = franka_hand_tcp();
        let v = [0.6, 0.0, 0.0];
        let out = solve(&ServoConfig::DEFAULT, &tcp, &READY, &v, &hold(&READY));
        let qmax = out.dq.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((qmax - 1.0).abs() < 1e-9, "joint cap binds: {qmax}");
        assert!(tcp_speed(&READY, &out.dq, &tcp) < 0.6);
    }

    #[test]
    fn halts_joint_moving_into_limit_margin_and_brakes_before_it() {
        let tcp = franka_hand_tcp();
        // With the base joint near its max, one sideways direction turns it further.
        let mut q = READY;
        q[0] = kinematics::Q_MAX[0] - 0.3;
        let mut left = [0.0, 0.1, 0.0];
        if solve(&ServoConfig::DEFAULT, &tcp, &q, &left, &hold(&q)).dq[0] < 0.0 {
            left[1] = -0.1;
        }
        q[0] = kinematics::Q_MAX[0] - 0.05;
        let out = solve(&ServoConfig::DEFAULT, &tcp, &q, &left, &hold(&q));
        assert_eq!(out.status, ServoStatus::HaltJointLimit);
        assert!(out.dq.iter().all(|x| *x == 0.0));
        // Moving away from the limit is still allowed.
        let right = solve(
            &ServoConfig::DEFAULT,
            &tcp,
            &q,
            &[0.0, -left[1], 0.0],
            &hold(&q),
        );
        assert!(right.dq[0] < 0.0);
        // Outside the margin the joint is braked to √(2·a·d).
        q[0] = kinematics::Q_MAX[0] - 0.15;
        let fast = solve(
            &ServoConfig::DEFAULT,
            &tcp,
            &q,
            &[0.0, 6.0 * left[1], 0.0],
            &hold(&q),
        );
        assert!(
            fast.dq[0] <= (2.0f64 * 2.0 * 0.05).sqrt() + 1e-9,
            "{}",
            fast.dq[0]
        );
    }

    #[test]
    fn motion_toward_singularity_stops_and_away_is_allowed() {
        let tcp = franka_hand_tcp();
        let q = [0.0, 0.5, 0.0, -0.2, 0.0, 0.7, 0.0]; // elbow nearly straight
        let toward = solve(&ServoConfig::DEFAULT, &tcp, &q, &[0.1, 0.0, 0.0], &hold(&q));
        assert!(toward.cond > 30.0, "cond {}", toward.cond);
        assert_eq!(toward.status, ServoStatus::HaltSingularity);
        assert!(toward.dq.iter().all(|x| *x == 0.0));
        let away = solve(
            &ServoConfig::DEFAULT,
            &tcp,
            &q,
            &[0.0, 0.0, -0.1],
            &hold(&q),
        );
        assert!(away.dq.iter().any(|x| *x != 0.0));
    }

    proptest! {
        /// Requirement (design §4.2): every joint ≤ 1 rad/s and the TCP ≤ 0.6 m/s, for any
        /// request at any reachable pose.
        #[test]
        fn speed_caps_hold_for_any_request_and_pose(
            qf in proptest::array::uniform7(0.05f64..0.95),
            v in proptest::array::uniform3(-3.0f64..3.0),
        ) {
            let tcp = franka_hand_tcp();
            let mut q = [0.0; 7];
            for i in 0..7 { q[i] = Q_MIN[i] + qf[i] * (Q_MAX[i] - Q_MIN[i]); }
            let out = solve(&ServoConfig::DEFAULT, &tcp, &q, &v, &hold(&q));
            for x in out.dq { prop_assert!(x.abs() <= 1.0 + 1e-9); }
            prop_assert!(tcp_speed(&q, &out.dq, &tcp) <= 0.6 + 1e-9);
        }
    }
}
