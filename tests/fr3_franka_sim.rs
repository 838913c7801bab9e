//! dgui's FCI client against a simulator that is not ours: franka-sim 1.1.7 (PyPI), an
//! FR3 speaking FCI v10, started by tests/peers/franka_sim_launcher.py on 127.0.7.3 with
//! its communication-constraint and motion-limit reflexes on (the robot's rules). One flow:
//! a v5 client is refused; the v10 client connects, reads states, sets collision behaviour,
//! drives the flange at 5 cm/s toward a cage wall 4 cm away (dgui's cage, the FR3's joint
//! limits in the rate limiter), stops at the wall, finishes the motion, then survives
//! franka-sim being killed and started again.
//!
//! On a loaded 2-core VM franka-sim (Python) can fall behind; if the robot trips
//! communication_constraints_violation the trip is printed and recovered with
//! AutomaticErrorRecovery, and the motion is tried once more — the rule itself stays on.

mod peers;

use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use dgui::robot::collision::collision_behavior_near;
use dgui::robot::{ConnectOptions, FciClient, LinkError};
use dgui_rt::arm_model::FR3;
use dgui_rt::cage::Cage;
use dgui_rt::fci::{
    ErrorMask, FrankaError, MoveControllerMode, MoveMotionGeneratorMode, MoveStatus,
    ProtocolVersion, RobotCommand, RobotMode,
};
use dgui_rt::kinematics::Joints;
use dgui_rt::ratelimit::{JointLimits, RateLimiter};
use nalgebra::{Isometry3, SMatrix, SVector};

const HOST: &str = "127.0.7.3";

fn host() -> IpAddr {
    IpAddr::V4(Ipv4Addr::new(127, 0, 7, 3))
}

struct FrankaSim(Child);

impl Drop for FrankaSim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// franka-sim under SCHED_FIFO 40 (below dgui's RT loop at 80, above everything else):
/// on two cores its 1 kHz state stream falls behind otherwise.
fn start_franka_sim(py: &Path) -> FrankaSim {
    let launcher = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/franka_sim_launcher.py");
    let log = std::fs::File::create(std::env::temp_dir().join("dgui-fr3-franka-sim.log"))
        .expect("franka-sim log");
    let mut cmd = Command::new("chrt");
    cmd.args(["-f", "40"]).arg(py).arg(&launcher).arg(HOST);
    let spawned = cmd
        .stdout(log.try_clone().expect("log"))
        .stderr(log)
        .spawn();
    let child = match spawned {
        Ok(c) => c,
        // No chrt or no permission: run it plainly and say so.
        Err(e) => {
            eprintln!("franka-sim: chrt -f failed ({e}); running SCHED_OTHER");
            Command::new(py)
                .arg(&launcher)
                .arg(HOST)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("start franka-sim")
        }
    };
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::net::TcpStream::connect((HOST, 1337)).is_err() {
        assert!(
            Instant::now() < deadline,
            "franka-sim never listened on {HOST}:1337 (log: {})",
            std::env::temp_dir()
                .join("dgui-fr3-franka-sim.log")
                .display()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    FrankaSim(child)
}

fn opts(version: ProtocolVersion) -> ConnectOptions {
    ConnectOptions {
        version,
        state_timeout: Duration::from_secs(1),
        ..ConnectOptions::default()
    }
}

/// This thread at SCHED_FIFO 50 for the 1 kHz loop, as dgui's RT thread runs; refused
/// (not root) it stays SCHED_OTHER and says so.
fn realtime_thread() {
    let param = libc::sched_param { sched_priority: 50 };
    // SAFETY: changes only the calling thread's policy, with a valid param.
    let ok =
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) } == 0;
    if !ok {
        eprintln!("test loop: SCHED_FIFO refused; running SCHED_OTHER");
    }
}

/// Joint velocities for flange linear velocity `v` with no rotation (damped least squares
/// on the FR3's Jacobian).
fn joint_velocity_for(q: &Joints, v: [f64; 3]) -> Joints {
    let j = FR3.jacobian(q, &Isometry3::identity());
    let jjt: SMatrix<f64, 6, 6> = j * j.transpose() + SMatrix::<f64, 6, 6>::identity() * 1e-4;
    let twist = SVector::<f64, 6>::new(v[0], v[1], v[2], 0.0, 0.0, 0.0);
    let dq = j.transpose() * (jjt.try_inverse().expect("regular") * twist);
    core::array::from_fn(|i| dq[i])
}

fn flange_position(q: &Joints) -> [f64; 3] {
    let t = FR3.flange(q).translation.vector;
    [t.x, t.y, t.z]
}

struct Run {
    max_x: f64,
    start_x: f64,
    outside: usize,
}

/// 3 s toward +x at up to 5 cm/s, limited by the cage, rate-limited within half the FR3's
/// acceleration and jerk limits, then a smooth stop and motion_generation_finished.
fn drive_to_wall(c: &mut FciClient, cage: &Cage) -> Result<Run, LinkError> {
    let lim = {
        let mut l = JointLimits {
            dq_max: [0.5; 7],
            ddq_max: FR3.ddq_max,
            dddq_max: FR3.dddq_max,
        };
        for i in 0..7 {
            l.ddq_max[i] *= 0.5;
            l.dddq_max[i] *= 0.5;
        }
        l
    };
    c.start_motion(
        MoveControllerMode::JointImpedance,
        MoveMotionGeneratorMode::JointVelocity,
    )?;
    let mut rl = RateLimiter::new();
    let start = flange_position(&c.state().q);
    let mut run = Run {
        max_x: start[0],
        start_x: start[0],
        outside: 0,
    };
    let total = 3000u64;
    let mut k = 0u64;
    // The stop phase runs until the limiter is at rest, however long that takes.
    loop {
        let s = *c.recv_state()?;
        let p = flange_position(&s.q);
        run.max_x = run.max_x.max(p[0]);
        if !cage.contains(&p, 0.002) {
            run.outside += 1;
        }
        let want = if k < total {
            let ramp = (k as f64 / 300.0).min(1.0);
            cage.limit(&p, &[0.05 * ramp, 0.0, 0.0], 0.001)
        } else {
            [0.0; 3]
        };
        let target = joint_velocity_for(&s.q, want);
        let dq = rl.step(&target, &lim, 0.001);
        c.send_command(&RobotCommand::joint_velocity(s.message_id, dq))?;
        k += 1;
        if k >= total && rl.at_rest() {
            break;
        }
    }
    c.finish_motion()?;
    Ok(run)
}

#[test]
fn dgui_drives_franka_sim_fr3_over_fci_v10_and_survives_its_restart() {
    let Some(py) = peers::python("fr3") else {
        return;
    };
    let sim = start_franka_sim(&py);

    // A real controller refuses a client of another version; franka-sim accepts any, so
    // this is dgui's own check on the version the robot answers with.
    match FciClient::connect(host(), &opts(ProtocolVersion::V5)) {
        Err(LinkError::IncompatibleVersion { server, client }) => {
            assert_eq!((server, client), (10, 5))
        }
        other => panic!(
            "a v5 client must not accept a v10 robot: {:?}",
            other.map(|_| ())
        ),
    }

    let mut c = FciClient::connect(host(), &opts(ProtocolVersion::V10)).expect("connect v10");
    assert_eq!(c.server_version(), 10);
    realtime_thread();

    // One second of states, as the RT loop reads them.
    let first = c.state().message_id;
    let t0 = Instant::now();
    let mut n = 0u64;
    while t0.elapsed() < Duration::from_secs(1) {
        c.recv_state().expect("state");
        n += 1;
    }
    let s = *c.state();
    let ids = s.message_id - first;
    println!(
        "franka-sim states: {n} read in 1 s, message_id advanced {ids}, lost cycles {}, malformed {}",
        c.counters().lost_cycles,
        c.counters().malformed
    );
    assert!(n > 100, "only {n} states in a second");
    assert_eq!(c.counters().malformed, 0);
    assert!(FR3.within_limits(&s.q), "franka-sim's start pose {:?}", s.q);
    assert_eq!(s.robot_mode(), Some(RobotMode::Idle));

    c.set_collision_behavior(&collision_behavior_near(35.0))
        .expect("SetCollisionBehavior");

    let p0 = flange_position(&s.q);
    let cage = Cage {
        min: [p0[0] - 0.05, p0[1] - 0.05, p0[2] - 0.05],
        max: [p0[0] + 0.04, p0[1] + 0.05, p0[2] + 0.05],
        decel: 0.5,
        lag: 0.015,
    };
    let mut attempt = 0;
    let run = loop {
        attempt += 1;
        match drive_to_wall(&mut c, &cage) {
            Ok(r) => break r,
            Err(LinkError::MotionAborted { status, reflex }) if attempt < 3 => {
                // Show the trip; recover the way the appliance does; keep the rule.
                println!(
                    "franka-sim ended the motion: {status} ({}); recovering",
                    ErrorMask(reflex)
                );
                let comm = 1u64 << FrankaError::CommunicationConstraintsViolation.index();
                assert_eq!(
                    reflex & !comm,
                    0,
                    "a reflex other than lost commands: {}",
                    ErrorMask(reflex)
                );
                c.automatic_error_recovery().expect("recovery");
                c.clear_ended_motion();
            }
            Err(e) => panic!("motion failed: {e:?}"),
        }
    };
    println!(
        "cage: flange x {:.4} → max {:.4} (wall {:.4}), {} samples outside",
        run.start_x, run.max_x, cage.max[0], run.outside
    );
    assert!(
        run.max_x - run.start_x > 0.03,
        "the arm did not reach the wall"
    );
    assert!(run.max_x <= cage.max[0] + 0.002, "crossed the wall");
    assert_eq!(run.outside, 0);
    let s = *c.recv_state().expect("state after motion");
    assert_eq!(s.robot_mode(), Some(RobotMode::Idle));
    assert_eq!(
        s.error_mask(),
        0,
        "errors after the stop: {}",
        s.error_list()
    );

    // franka-sim dies and comes back: the link reports the loss, then reconnects.
    drop(sim);
    let lost = (0..3000).find_map(|_| c.recv_state().err());
    println!("franka-sim killed: {lost:?}");
    assert!(lost.is_some(), "states kept coming from a dead simulator");
    let _sim = start_franka_sim(&py);
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        match c.reconnect() {
            Ok(()) => break,
            Err(e) if Instant::now() < deadline => {
                println!("reconnect: {e}");
                std::thread::sleep(Duration::from_millis(200));
            }
            Err(e) => panic!("no reconnect within 30 s: {e}"),
        }
    }
    assert_eq!(c.counters().reconnects, 1);
    let before = c.counters().states;
    for _ in 0..200 {
        c.recv_state().expect("state after restart");
    }
    assert!(c.counters().states >= before + 200);
    c.set_collision_behavior(&collision_behavior_near(35.0))
        .expect("SetCollisionBehavior after restart");
    // A short motion after the restart ends cleanly too.
    c.start_motion(
        MoveControllerMode::JointImpedance,
        MoveMotionGeneratorMode::JointVelocity,
    )
    .expect("motion after restart");
    for _ in 0..20 {
        let s = *c.recv_state().expect("state");
        c.send_command(&RobotCommand::joint_velocity(s.message_id, [0.0; 7]))
            .expect("command");
    }
    assert_eq!(c.finish_motion(), Ok(MoveStatus::Success));
}
