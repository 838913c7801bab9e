//! Shared helpers for the robot-link tests: each test owns one loopback address
//! 127.0.0.N (ports are fixed), drives motions with bounded loops, and asserts behaviour
//! rather than timing.
#![allow(dead_code)]

use std::net::{IpAddr, Ipv4Addr};
use std::time::Duration;

use dgui::robot::{ConnectOptions, FciClient, LinkError};
use dgui::sim::panda::{SimConfig, SimHandle, SimPanda};
use dgui_rt::fci::{MoveControllerMode, MoveMotionGeneratorMode, RobotCommand, RobotState};
use dgui_rt::kinematics::{franka_hand_tcp, jacobian, Joints};
use nalgebra::{SMatrix, SVector};

pub fn ip(n: u8) -> IpAddr {
    IpAddr::V4(Ipv4Addr::new(127, 0, 0, n))
}

/// A simulator on 127.0.0.N with the robot's own rule (20 lost commands stop it).
pub fn sim(n: u8, tweak: impl FnOnce(&mut SimConfig)) -> SimHandle {
    let mut cfg = SimConfig {
        listen: ip(n),
        ..SimConfig::default()
    };
    tweak(&mut cfg);
    SimPanda::spawn(cfg).expect("simulator binds its loopback address")
}

/// Client options tolerant of scheduling stalls (1 s state timeout).
pub fn opts() -> ConnectOptions {
    ConnectOptions {
        state_timeout: Duration::from_secs(1),
        ..ConnectOptions::default()
    }
}

pub fn connect(n: u8) -> FciClient {
    FciClient::connect(ip(n), &opts()).expect("client connects to the simulator")
}

pub fn start_velocity_motion(c: &mut FciClient) {
    c.start_motion(
        MoveControllerMode::JointImpedance,
        MoveMotionGeneratorMode::JointVelocity,
    )
    .expect("motion starts");
}

/// Raised-cosine ramp 0 → 1 over `n` steps (bounded jerk, zero acceleration at both ends).
pub fn smooth(k: u64, n: u64) -> f64 {
    let x = k.min(n) as f64 / n as f64;
    0.5 * (1.0 - (x * core::f64::consts::PI).cos())
}

/// Trapezoid-with-smooth-corners speed factor over `total` commands: up in `ramp`, hold,
/// down in `ramp`, zero at the end.
pub fn profile(k: u64, total: u64, ramp: u64) -> f64 {
    if k >= total {
        0.0
    } else if k + ramp >= total {
        smooth(total - k, ramp)
    } else {
        smooth(k, ramp)
    }
}

/// One cycle: newest state in, command echoing its id out. The profile is indexed by
/// the number of commands sent, so a lost cycle (extrapolated by the robot) does not
/// turn into a velocity jump when the client catches up.
pub fn drive(
    c: &mut FciClient,
    cycles: u64,
    mut f: impl FnMut(u64, &RobotState) -> [f64; 7],
) -> Result<RobotState, LinkError> {
    let mut last = *c.state();
    for k in 0..cycles {
        last = *c.recv_state()?;
        let dq = f(k, &last);
        c.send_command(&RobotCommand::joint_velocity(last.message_id, dq))?;
    }
    Ok(last)
}

/// Joint velocities giving the hand TCP linear velocity `v` with no rotation (damped
/// least squares).
pub fn joint_velocity_for(q: &Joints, v: [f64; 3]) -> [f64; 7] {
    let j = jacobian(q, &franka_hand_tcp());
    let jjt: SMatrix<f64, 6, 6> = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * 1e-4;
    let twist = SVector::<f64, 6>::new(v[0], v[1], v[2], 0.0, 0.0, 0.0);
    let inv = jjt.try_inverse().expect("regular at test poses");
    let dq = j.transpose() * (inv * twist);
    core::array::from_fn(|i| dq[i])
}

/// Receives states (without commanding) until `pred` holds or `max` states passed.
pub fn wait_state(
    c: &mut FciClient,
    max: u32,
    pred: impl Fn(&RobotState) -> bool,
) -> Option<RobotState> {
    for _ in 0..max {
        match c.recv_state() {
            Ok(s) if pred(s) => return Some(*s),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
    None
}
