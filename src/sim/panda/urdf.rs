//! A URDF of an arm generated from its [`ArmModel`]: the kinematic chain (each modified-DH
//! row as a joint origin) and the joint limits, with placeholder link inertias. It is what
//! the simulated robot answers GetRobotModel with; it carries no meshes.
//!
//! A Craig DH row RotX(α)·TransX(a)·RotZ(q)·TransZ(d) is a URDF joint with origin
//! xyz = (a, −d·sin α, d·cos α), rpy = (α, 0, 0) and axis z (RotZ(q) and TransZ(d)
//! commute). Link and joint names follow the FR3's published URDF (`link0`…`link8`,
//! `joint1`…`joint7`).

use std::fmt::Write;

use dgui_rt::arm_model::ArmModel;

/// Rough link masses (kg), enough for a client to build a dynamics model that is not
/// singular; dgui's simulator does not use them.
const MASS: [f64; 8] = [2.9, 2.9, 2.3, 2.4, 2.4, 2.6, 1.5, 0.5];

/// The FR3's position-based velocity limits, (velocity_offset rad/s, deceleration_limit
/// rad/s²) per joint (its published URDF): near a range end the allowed speed shrinks as
/// √(2·decel·distance) + offset. libfranka ≥ 0.18 refuses a URDF without them.
const PBV_LIMITS: [(f64, f64); 7] = [
    (0.30, 6.0),
    (0.20, 2.585),
    (0.20, 3.5),
    (0.30, 4.0),
    (0.35, 17.0),
    (0.35, 5.5),
    (0.35, 17.0),
];

pub fn urdf(model: &ArmModel) -> String {
    let mut s = String::new();
    let name = model.arm.name();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(s, "<robot name=\"{name}\">");
    for (i, m) in MASS.iter().enumerate() {
        let _ = writeln!(
            s,
            "  <link name=\"link{i}\"><inertial><origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\
             <mass value=\"{m}\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" \
             iyz=\"0\" izz=\"0.01\"/></inertial></link>"
        );
    }
    let _ = writeln!(s, "  <link name=\"link8\"/>");
    for (i, &(a, d, alpha)) in model.dh.iter().enumerate() {
        let (sa, ca) = alpha.sin_cos();
        let xyz = format!("{a} {} {}", clean(-d * sa), clean(d * ca));
        if i < 7 {
            let _ = writeln!(
                s,
                "  <joint name=\"joint{j}\" type=\"revolute\"><origin xyz=\"{xyz}\" \
                 rpy=\"{alpha} 0 0\"/><parent link=\"link{i}\"/><child link=\"link{j}\"/>\
                 <axis xyz=\"0 0 1\"/><limit lower=\"{lo}\" upper=\"{hi}\" velocity=\"{v}\" \
                 effort=\"{e}\"/><position_based_velocity_limits velocity_offset=\"{vo}\" \
                 deceleration_limit=\"{dl}\"/></joint>",
                j = i + 1,
                vo = PBV_LIMITS[i].0,
                dl = PBV_LIMITS[i].1,
                lo = model.q_min[i],
                hi = model.q_max[i],
                v = model.dq_max[i],
                e = model.tau_max[i],
            );
        } else {
            let _ = writeln!(
                s,
                "  <joint name=\"joint8\" type=\"fixed\"><origin xyz=\"{xyz}\" \
                 rpy=\"{alpha} 0 0\"/><parent link=\"link7\"/><child link=\"link8\"/></joint>"
            );
        }
    }
    s.push_str("</robot>\n");
    s
}

/// −0.0 and 1e-17 from sin/cos of ±π/2 printed as 0.
fn clean(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        0.0
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::arm_model::FR3;

    #[test]
    fn fr3_urdf_has_seven_revolute_joints_with_the_fr3_limits() {
        let u = urdf(&FR3);
        assert_eq!(u.matches("type=\"revolute\"").count(), 7);
        assert!(u.contains("<joint name=\"joint3\" type=\"revolute\"><origin xyz=\"0 -0.316 0\""));
        assert!(
            u.contains("<joint name=\"joint5\" type=\"revolute\"><origin xyz=\"-0.0825 0.384 0\"")
        );
        assert!(u.contains("lower=\"0.54092\" upper=\"4.5205\""));
        assert!(u.contains("<joint name=\"joint8\" type=\"fixed\"><origin xyz=\"0 0 0.107\""));
    }
}
