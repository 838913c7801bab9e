//! The service configuration → the executive's parameters. One place, so `dgui run`,
//! `dgui sim` and the replay header all agree.

use dgui_rt::cage::Cage;
use dgui_rt::executive::ExecConfig;
use dgui_rt::ratelimit::JointLimits;
use dgui_rt::time::Duration;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::config::Config;

pub fn exec_config(c: &Config) -> ExecConfig {
    let mut e = ExecConfig::paper();
    e.servo.ee_speed_max = c.limits.ee_speed_max;
    e.servo.joint_speed_max = c.limits.joint_speed_max;
    e.servo.joint_margin = c.limits.joint_margin_rad;
    e.servo.cond_lower = c.limits.cond_lower;
    e.servo.cond_stop = c.limits.cond_stop;
    e.joints = JointLimits::panda(c.limits.joint_speed_max, 0.8);
    // An FR3 brakes within its own acceleration/jerk limits and keeps its margin from its
    // own (mostly narrower) joint ranges.
    if let Some(arm) = dgui_rt::arm_model::Arm::from_name(&c.robot.model) {
        let m = arm.model();
        e.joints = m.joint_limits(c.limits.joint_speed_max, 0.8);
        e.servo.q_min = m.q_min;
        e.servo.q_max = m.q_max;
    }
    e.stale = Duration::from_millis(c.limits.stale_ms);
    e.force.threshold_n = c.safety.force_n;
    e.force.samples = c.safety.force_filter_samples.clamp(1, 255) as u8;
    e.cage = Cage {
        min: c.cage.min,
        max: c.cage.max,
        decel: c.cage.decel,
        lag: Cage::PAPER.lag,
    };
    e.cage_breach_tolerance = c.cage.breach_tolerance_mm * 1e-3;
    e.min_success_rate = c.robot.min_success_rate;
    let t = c.robot.tcp;
    e.tcp = Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c.robot.tcp_yaw_deg.to_radians()),
    );
    e
}

/// The cage the executive plans in (the configured one less its margin): where homes and
/// macro points must lie.
pub fn plan_cage(c: &Config) -> Cage {
    let e = exec_config(c);
    e.cage.shrunk(e.cage_margin)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_defaults_are_the_paper_parameters() {
        let e = exec_config(&Config::default());
        assert_eq!(e.force.threshold_n, 30.0);
        assert_eq!(e.servo.ee_speed_max, 0.6);
        assert_eq!(e.servo.joint_speed_max, 1.0);
        assert_eq!(e.stale, Duration::from_millis(100));
        let hand = dgui_rt::kinematics::franka_hand_tcp();
        assert!((e.tcp.translation.vector - hand.translation.vector).norm() < 1e-12);
        assert!(e.tcp.rotation.angle_to(&hand.rotation) < 1e-9);
    }
}
