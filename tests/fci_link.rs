//! The FCI client against the simulated Panda over loopback: connect, move, stop,
//! version refusal, lost-command reflex and recovery, malformed datagrams, reconnect.

mod common;

use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::time::Duration;

use common::*;
use dgui::robot::{FciClient, LinkError};
use dgui_rt::fci::{
    self, ConnectRequest, FrankaError, MoveControllerMode, MoveMotionGeneratorMode, MoveRequest,
    MoveStatus, RobotCommand, RobotMode, RobotState,
};

#[test]
fn connect_move_joint_velocity_for_two_seconds_and_finish() {
    let sim = sim(21, |_| {});
    let mut c = connect(21);
    assert_eq!(c.server_version(), 5);
    let q0 = c.state().q;
    start_velocity_motion(&mut c);
    let (total, ramp, peak) = (2000, 500, 0.2);
    let last = drive(&mut c, total + 1, |k, _| {
        let mut dq = [0.0; 7];
        dq[0] = peak * profile(k, total, ramp);
        dq
    })
    .expect("2 s of joint velocity commands");
    assert_eq!(last.robot_mode, RobotMode::Move as u8);
    assert_eq!(
        last.motion_generator_mode,
        fci::MotionGeneratorMode::JointVelocity as u8
    );
    assert_eq!(c.finish_motion(), Ok(MoveStatus::Success));
    let s = wait_state(&mut c, 100, |s| s.robot_mode == RobotMode::Idle as u8)
        .expect("idle after finish");
    // Planned displacement: two half ramps (area ramp/2 each) plus the hold.
    let planned = peak * ((total - 2 * ramp) as f64 + ramp as f64) * 0.001;
    let moved = s.q[0] - q0[0];
    let link = sim.world().link;
    let extrapolated = (link.missed_cycles + link.skipped_ticks) as f64;
    assert!(moved >= 0.98 * planned, "moved {moved} of {planned}");
    // Each cycle without a fresh command is extrapolated at (at most) the peak velocity.
    assert!(
        moved <= planned + extrapolated * peak * 0.001 + 1e-3,
        "moved {moved}, planned {planned}, {link:?}"
    );
    for (i, (now, before)) in s.q.iter().zip(q0).enumerate().skip(1) {
        assert!((now - before).abs() < 1e-12, "joint {i} moved");
    }
    assert_eq!(s.dq, [0.0; 7]);
    assert!(c.counters().states > 2000);
    assert_eq!(c.counters().malformed, 0);
}

#[test]
fn version_mismatch_is_refused_with_both_versions_named() {
    let _sim = sim(22, |c| c.server_version = 7);
    let err = FciClient::connect(ip(22), &opts())
        .err()
        .expect("v5 client refused by a v7 robot");
    assert_eq!(
        err,
        LinkError::IncompatibleVersion {
            server: 7,
            client: 5
        }
    );
    let msg = err.to_string();
    assert!(
        msg.contains("version 7") && msg.contains("version 5"),
        "{msg}"
    );
    assert!(
        msg.contains("libfranka 0.9") && msg.contains("FR3"),
        "{msg}"
    );
}

#[test]
fn client_that_stops_answering_gets_communication_constraints_violation_and_recovers() {
    let sim = sim(23, |_| {});
    let mut c = connect(23);
    start_velocity_motion(&mut c);
    drive(&mut c, 200, |_, _| [0.0; 7]).expect("holding still");
    // Stop answering; keep listening.
    let reflex = wait_state(&mut c, 5000, |s| s.robot_mode == RobotMode::Reflex as u8)
        .expect("robot reflexes");
    assert!(reflex.errors[FrankaError::CommunicationConstraintsViolation.index()]);
    assert!(reflex.reflex_reason[FrankaError::CommunicationConstraintsViolation.index()]);
    // The client reports it on the next command (once the Move response is read).
    for _ in 0..200 {
        if !c.is_moving() {
            break;
        }
        c.recv_state().unwrap();
    }
    let err = c
        .send_command(&RobotCommand::joint_velocity(
            c.state().message_id,
            [0.0; 7],
        ))
        .unwrap_err();
    match err {
        LinkError::MotionAborted { status, reflex } => {
            assert_eq!(status, MoveStatus::ReflexAborted);
            assert_ne!(
                reflex & FrankaError::CommunicationConstraintsViolation.bit(),
                0
            );
            assert!(
                err.to_string()
                    .contains("communication_constraints_violation"),
                "{err}"
            );
        }
        other => panic!("expected MotionAborted, got {other:?}"),
    }
    // The robot stops itself after 20 lost commands in a row, as a real Panda does.
    assert!(sim.world().link.missed_cycles >= 20);
    c.automatic_error_recovery().expect("recovery accepted");
    let idle = wait_state(&mut c, 2000, |s| s.robot_mode == RobotMode::Idle as u8)
        .expect("idle after recovery");
    assert!(!idle.errors.iter().any(|&e| e), "errors cleared");
    // And the arm can move again.
    start_velocity_motion(&mut c);
    drive(&mut c, 50, |_, _| [0.0; 7]).expect("moving again");
    assert_eq!(c.finish_motion(), Ok(MoveStatus::Success));
}

#[test]
fn malformed_and_foreign_commands_are_counted_and_dropped_by_the_robot() {
    let sim = sim(24, |_| {});
    // A hand-rolled client, so it can send bad bytes from the client's own UDP socket.
    let robot = SocketAddr::new(ip(24), 1337);
    let mut tcp = TcpStream::connect_timeout(&robot, Duration::from_secs(3)).unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let local = tcp.local_addr().unwrap().ip();
    let udp = UdpSocket::bind(SocketAddr::new(local, 0)).unwrap();
    udp.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let port = udp.local_addr().unwrap().port();
    let mut buf = [0u8; 64];
    let n = fci::encode_request::<fci::Connect>(
        1,
        &ConnectRequest {
            version: 5,
            udp_port: port,
        },
        &mut buf,
    )
    .unwrap();
    std::io::Write::write_all(&mut tcp, &buf[..n]).unwrap();
    let mut resp = [0u8; 15];
    std::io::Read::read_exact(&mut tcp, &mut resp).unwrap();
    assert_eq!(
        fci::decode_response::<fci::Connect>(&resp)
            .unwrap()
            .1
            .status,
        fci::ConnectStatus::Success
    );
    let mut mv = [0u8; 68];
    fci::encode_request::<fci::Move>(
        2,
        &MoveRequest::new(
            MoveControllerMode::JointImpedance,
            MoveMotionGeneratorMode::JointVelocity,
        ),
        &mut mv,
    )
    .unwrap();
    std::io::Write::write_all(&mut tcp, &mv).unwrap();
    let mut st = [0u8; 13];
    std::io::Read::read_exact(&mut tcp, &mut st).unwrap();
    assert_eq!(
        fci::decode_response::<fci::Move>(&st).unwrap().1,
        MoveStatus::MotionStarted
    );

    let mut state_buf = [0u8; 4096];
    let mut newest = |udp: &UdpSocket| -> RobotState {
        let (n, _) = udp.recv_from(&mut state_buf).unwrap();
        RobotState::decode(&state_buf[..n]).unwrap()
    };
    let s = newest(&udp);
    let good = RobotCommand::joint_velocity(s.message_id, [0.0; 7]);
    let mut bytes = [0u8; 370];
    good.encode(&mut bytes).unwrap();
    udp.send_to(&bytes[..100], robot).unwrap(); // truncated
    let mut bad_bool = bytes;
    bad_bool[8 + 305] = 7; // motion_generation_finished = 7
    udp.send_to(&bad_bool, robot).unwrap();
    let mut future = good;
    future.message_id = s.message_id + 1_000_000; // a state the robot never sent
    let mut fut = [0u8; 370];
    future.encode(&mut fut).unwrap();
    udp.send_to(&fut, robot).unwrap();
    let mut long = [0u8; 400];
    long[..370].copy_from_slice(&bytes);
    udp.send_to(&long, robot).unwrap(); // oversized
    let stranger = UdpSocket::bind(SocketAddr::new(local, 0)).unwrap();
    stranger.send_to(&bytes, robot).unwrap(); // right bytes, wrong sender
                                              // Then keep the motion alive with good commands.
    for _ in 0..50 {
        let s = newest(&udp);
        RobotCommand::joint_velocity(s.message_id, [0.0; 7])
            .encode(&mut bytes)
            .unwrap();
        udp.send_to(&bytes, robot).unwrap();
    }
    let w = sim.world();
    assert_eq!(w.link.malformed, 4, "{:?}", w.link);
    assert_eq!(w.link.foreign, 1, "{:?}", w.link);
    assert!(w.link.commands > 0, "{:?}", w.link);
    assert_eq!(
        w.robot_mode,
        RobotMode::Move,
        "bad datagrams must not disturb the motion"
    );
    assert_eq!(w.errors, 0);
}

#[test]
fn client_reconnects_after_link_loss() {
    let first = sim(29, |_| {});
    let mut c = connect(29);
    first.shutdown();
    let err = (0..5)
        .find_map(|_| c.recv_state().err())
        .expect("link loss detected");
    assert!(err.is_link_loss(), "{err:?}");
    let _second = sim(29, |_| {});
    c.reconnect().expect("reconnects to the restarted robot");
    assert!(c.recv_state().is_ok());
    assert_eq!(c.counters().reconnects, 1);
    start_velocity_motion(&mut c);
    drive(&mut c, 20, |_, _| [0.0; 7]).unwrap();
    assert_eq!(c.finish_motion(), Ok(MoveStatus::Success));
}

#[test]
fn stop_move_brings_a_moving_arm_to_rest() {
    let _sim = sim(31, |_| {});
    let mut c = connect(31);
    start_velocity_motion(&mut c);
    drive(&mut c, 600, |k, _| {
        let mut dq = [0.0; 7];
        dq[6] = 0.3 * smooth(k, 500);
        dq
    })
    .unwrap();
    assert!(c.state().dq[6] > 0.25);
    c.stop_move().expect("stop accepted and motion preempted");
    assert!(!c.is_moving());
    let s = wait_state(&mut c, 100, |s| s.robot_mode == RobotMode::Idle as u8).expect("idle");
    assert_eq!(s.dq, [0.0; 7]);
}

#[test]
fn velocity_step_from_rest_is_a_discontinuity_reflex() {
    let _sim = sim(32, |_| {});
    let mut c = connect(32);
    start_velocity_motion(&mut c);
    let s = *c.recv_state().unwrap();
    let mut dq = [0.0; 7];
    dq[1] = 0.5;
    c.send_command(&RobotCommand::joint_velocity(s.message_id, dq))
        .unwrap();
    let r = wait_state(&mut c, 2000, |s| s.robot_mode == RobotMode::Reflex as u8).expect("reflex");
    assert!(r.reflex_reason[FrankaError::JointMotionGeneratorAccelerationDiscontinuity.index()]);
    assert!(r.reflex_reason[FrankaError::JointMotionGeneratorVelocityDiscontinuity.index()]);
    for _ in 0..200 {
        if !c.is_moving() {
            break;
        }
        c.recv_state().unwrap();
    }
    assert!(matches!(
        c.send_command(&RobotCommand::joint_velocity(r.message_id, [0.0; 7])),
        Err(LinkError::MotionAborted {
            status: MoveStatus::ReflexAborted,
            ..
        })
    ));
    // A new motion is refused until recovery.
    assert!(matches!(
        c.start_motion(
            MoveControllerMode::JointImpedance,
            MoveMotionGeneratorMode::JointVelocity
        ),
        Err(LinkError::Rejected {
            command: fci::Command::Move,
            ..
        })
    ));
    c.automatic_error_recovery().unwrap();
    start_velocity_motion(&mut c);
}

#[test]
fn load_model_library_is_answered_not_hung() {
    let _sim = sim(33, |_| {});
    let mut c = connect(33);
    let status = c
        .request::<fci::LoadModelLibrary>(&fci::LoadModelLibraryRequest {
            architecture: fci::Architecture::X64,
            system: fci::System::Linux,
        })
        .unwrap();
    assert_eq!(status, fci::LoadModelLibraryStatus::Error);
}
