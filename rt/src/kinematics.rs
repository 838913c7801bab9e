//! Franka Panda forward kinematics and geometric Jacobian from the modified (Craig) DH
//! table (design §6). Each link transform is RotX(α)·TransX(a)·RotZ(q)·TransZ(d).

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Rotation3, SMatrix, Translation3, UnitQuaternion, Vector3,
};

pub type Jacobian = SMatrix<f64, 6, 7>;
pub type Joints = [f64; 7];

/// (a, d, α) for joints 1..7, then the flange.
pub const DH: [(f64, f64, f64); 8] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -core::f64::consts::FRAC_PI_2),
    (0.0, 0.316, core::f64::consts::FRAC_PI_2),
    (0.0825, 0.0, core::f64::consts::FRAC_PI_2),
    (-0.0825, 0.384, -core::f64::consts::FRAC_PI_2),
    (0.0, 0.0, core::f64::consts::FRAC_PI_2),
    (0.088, 0.0, core::f64::consts::FRAC_PI_2),
    (0.0, 0.107, 0.0),
];

pub const Q_MIN: Joints = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
pub const Q_MAX: Joints = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
pub const DQ_MAX: Joints = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
pub const DDQ_MAX: Joints = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];
pub const DDDQ_MAX: Joints = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0];
pub const TAU_MAX: Joints = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// The hand pointing straight down at (0.5, 0, 0.12): the middle of the paper's cage, where
/// tests, benchmarks and simulations start.
pub const CAGE_MIDDLE: Joints = [
    0.0,
    0.22206616641481292,
    0.0,
    -2.40112947117464,
    0.0,
    2.6231956375894496,
    core::f64::consts::FRAC_PI_4,
];

/// The "ready" pose libfranka's examples move to.
pub const READY: Joints = [
    0.0,
    -core::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * core::f64::consts::FRAC_PI_4,
    0.0,
    core::f64::consts::FRAC_PI_2,
    core::f64::consts::FRAC_PI_4,
];

/// Flange → TCP of the Franka Hand: 0.1034 m along z, −π/4 about z.
pub fn franka_hand_tcp() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.1034),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -core::f64::consts::FRAC_PI_4),
    )
}

fn link(a: f64, d: f64, alpha: f64, q: f64) -> Matrix4<f64> {
    let (sa, ca) = alpha.sin_cos();
    let (sq, cq) = q.sin_cos();
    // RotX(α)·TransX(a)·RotZ(q)·TransZ(d), multiplied out.
    Matrix4::new(
        cq,
        -sq,
        0.0,
        a,
        sq * ca,
        cq * ca,
        -sa,
        -d * sa,
        sq * sa,
        cq * sa,
        ca,
        d * ca,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// Joint frames 1..7 and the flange, each in the base frame.
pub fn frames(q: &Joints) -> [Matrix4<f64>; 8] {
    frames_for(&DH, q)
}

/// [`frames`] for another arm's modified DH table (see [`crate::arm_model`]).
pub fn frames_for(dh: &[(f64, f64, f64); 8], q: &Joints) -> [Matrix4<f64>; 8] {
    let mut out = [Matrix4::identity(); 8];
    let mut t = Matrix4::identity();
    for (i, &(a, d, alpha)) in dh.iter().enumerate() {
        let qi = if i < 7 { q[i] } else { 0.0 };
        t *= link(a, d, alpha, qi);
        out[i] = t;
    }
    out
}

pub(crate) fn to_iso(m: &Matrix4<f64>) -> Isometry3<f64> {
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), rot)
}

/// Base → flange.
pub fn flange(q: &Joints) -> Isometry3<f64> {
    to_iso(&frames(q)[7])
}

/// Base → TCP, for a flange → TCP transform.
pub fn forward(q: &Joints, tcp: &Isometry3<f64>) -> Isometry3<f64> {
    flange(q) * tcp
}

/// Column-major 4×4 as FCI's O_T_EE carries it.
pub fn to_column_major(pose: &Isometry3<f64>) -> [f64; 16] {
    let m = pose.to_homogeneous();
    let mut out = [0.0; 16];
    out.copy_from_slice(m.as_slice());
    out
}

/// Geometric Jacobian of the TCP (rows: linear velocity, then angular velocity, base frame).
pub fn jacobian(q: &Joints, tcp: &Isometry3<f64>) -> Jacobian {
    let f = frames(q);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vector3<f64>, b: [f64; 3], tol: f64) -> bool {
        (a - Vector3::from(b)).norm() < tol
    }

    #[test]
    fn zero_pose_flange_matches_design() {
        let p = flange(&[0.0; 7]).translation.vector;
        assert!(close(p, [0.088, 0.0, 0.926], 1e-9), "{p:?}");
    }

    #[test]
    fn ready_pose_flange_matches_design() {
        let p = flange(&READY).translation.vector;
        assert!(close(p, [0.307, 0.0, 0.590], 1e-3), "{p:?}");
    }

    #[test]
    fn ready_pose_hand_points_down() {
        let t = forward(&READY, &franka_hand_tcp());
        let z = t.rotation * Vector3::z();
        assert!(close(z, [0.0, 0.0, -1.0], 1e-6), "{z:?}");
        assert!((t.translation.z - (0.590 - 0.1034)).abs() < 1e-3);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let tcp = franka_hand_tcp();
        let qs = [
            READY,
            [0.3, -0.2, 0.5, -1.8, 0.4, 1.9, -0.6],
            [-1.0, 0.7, -0.4, -2.2, -1.1, 2.5, 1.3],
        ];
        for q in qs {
            let j = jacobian(&q, &tcp);
            let h = 1e-7;
            let t0 = forward(&q, &tcp);
            for i in 0..7 {
                let mut qp = q;
                qp[i] += h;
                let t1 = forward(&qp, &tcp);
                let dp = (t1.translation.vector - t0.translation.vector) / h;
                let dr = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
                for r in 0..3 {
                    assert!((j[(r, i)] - dp[r]).abs() < 1e-5, "linear J[{r},{i}]");
                    assert!((j[(r + 3, i)] - dr[r]).abs() < 1e-5, "angular J[{r},{i}]");
                }
            }
        }
    }

    #[test]
    fn column_major_layout_puts_translation_at_12_to_14() {
        let t = flange(&READY);
        let m = to_column_major(&t);
        assert_eq!(m[15], 1.0);
        assert!((m[12] - t.translation.x).abs() < 1e-12);
        assert!((m[14] - t.translation.z).abs() < 1e-12);
    }
}
