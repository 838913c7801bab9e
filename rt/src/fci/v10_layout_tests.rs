//! Every v10 size and offset pinned to libfranka-common at "robot version change to 10"
//! (`rbk_types.h`, `service_types.h`), by encoding marked values and reading the bytes
//! back where the C++ packed structs put them — independent of the macro's arithmetic.
#![allow(clippy::field_reassign_with_default)]

use super::v10::command::RobotCommandV10;
use super::v10::state::RobotStateV10;
use super::v10::*;
use super::*;

fn f32_at(buf: &[u8], off: usize) -> f32 {
    f32::from_le_bytes(buf[off..off + 4].try_into().unwrap())
}

fn f64_at(buf: &[u8], off: usize) -> f64 {
    f64::from_le_bytes(buf[off..off + 8].try_into().unwrap())
}

fn u32_at(buf: &[u8], off: usize) -> u32 {
    u32::from_le_bytes(buf[off..off + 4].try_into().unwrap())
}

#[test]
fn v10_robot_state_is_1377_bytes() {
    // 8 + 4·(6·16 + 1+9+3 + 1+9+3 + 2+2 + 8·7 + 7+6+7+6 + 7+6+6+6 + 3+2+2+2 + 16+6+6 + 7+7
    //   + 2·18) + 2 + 2·41 + 1 + 4
    assert_eq!(STATE_LEN, 1377);
    assert_eq!(ProtocolVersion::V10.state_len(), 1377);
}

#[test]
fn v10_robot_state_offsets() {
    let expect = [
        ("message_id", 0),
        ("o_t_ee", 8),
        ("o_t_ee_d", 72),
        ("ne_t_ee", 328),
        ("m_ee", 392),
        ("i_ee", 396),
        ("m_load", 444),
        ("elbow", 496),
        ("tau_j", 512),
        ("q", 596),
        ("dq", 652),
        ("tau_ext_hat_filtered", 840),
        ("o_f_ext_hat_k", 868),
        ("o_ddp_o", 940),
        ("o_t_ee_c", 976),
        ("theta", 1088),
        ("dtheta", 1116),
        ("accelerometer_top", 1144),
        ("accelerometer_bottom", 1216),
        ("motion_generator_mode", 1288),
        ("controller_mode", 1289),
        ("errors", 1290),
        ("reflex_reason", 1331),
        ("robot_mode", 1372),
        ("control_command_success_rate", 1373),
    ];
    for (name, off) in expect {
        assert_eq!(RobotStateV10::field_offset(name), Some(off), "{name}");
    }
}

#[test]
fn v10_state_bytes_sit_where_the_header_puts_them() {
    let mut s = RobotState::default();
    s.message_id = 0x0102_0304_0506_0708;
    s.o_t_ee[12] = 0.5;
    s.q = [0.1, 0.2, 0.3, -1.5, 0.5, 1.6, 0.7];
    s.dq[6] = -0.25;
    s.o_f_ext_hat_k[2] = 12.5;
    s.motion_generator_mode = MotionGeneratorMode::JointVelocity as u8;
    s.controller_mode = ControllerMode::JointImpedance as u8;
    s.errors[FrankaError::CommunicationConstraintsViolation.index()] = true;
    s.reflex_reason[40] = true;
    s.robot_mode = RobotMode::Move as u8;
    s.control_command_success_rate = 0.75;
    let mut buf = [0u8; STATE_LEN];
    assert_eq!(encode_state(&s, &mut buf), Ok(STATE_LEN));
    assert_eq!(&buf[..8], &0x0102_0304_0506_0708u64.to_le_bytes());
    assert_eq!(f32_at(&buf, 8 + 12 * 4), 0.5);
    assert_eq!(f32_at(&buf, 596), 0.1);
    assert_eq!(f32_at(&buf, 596 + 3 * 4), -1.5);
    assert_eq!(f32_at(&buf, 652 + 6 * 4), -0.25);
    assert_eq!(f32_at(&buf, 868 + 2 * 4), 12.5);
    assert_eq!(buf[1288], 2);
    assert_eq!(buf[1289], 0);
    assert_eq!(buf[1290 + 25], 1);
    assert_eq!(buf[1331 + 40], 1);
    assert_eq!(buf[1372], 2);
    assert_eq!(f32_at(&buf, 1373), 0.75);
    let mut back = RobotState::default();
    decode_state_into(&mut back, &buf).unwrap();
    assert_eq!(back.message_id, s.message_id);
    assert_eq!(back.q[3], f64::from(-1.5f32));
    assert!((back.q[0] - 0.1).abs() < 1e-7);
    assert_eq!(back.error_mask(), 1 << 25);
    assert_eq!(back.reflex_mask(), 1 << 40);
    assert_eq!(back.robot_mode(), Some(RobotMode::Move));
}

#[test]
fn v10_state_of_wrong_length_or_bad_bool_is_refused_and_leaves_state_alone() {
    let mut s = RobotState::default();
    s.message_id = 7;
    let mut buf = [0u8; STATE_LEN + 1];
    encode_state(&s, &mut buf).unwrap();
    let mut out = RobotState::default();
    assert!(decode_state_into(&mut out, &buf[..STATE_LEN - 1]).is_err());
    assert!(decode_state_into(&mut out, &buf).is_err());
    assert!(decode_state_into(&mut out, &[0u8; 2373]).is_err());
    buf[1290] = 2;
    assert_eq!(
        decode_state_into(&mut out, &buf[..STATE_LEN]),
        Err(CodecError::InvalidBool {
            offset: 1290,
            value: 2
        })
    );
    assert_eq!(out, RobotState::default());
}

#[test]
fn v10_robot_command_is_371_bytes() {
    assert_eq!(COMMAND_LEN, 371);
    assert_eq!(ProtocolVersion::V10.command_len(), 371);
    assert_eq!(RobotCommandV10::field_offset("motion"), Some(8));
    assert_eq!(RobotCommandV10::field_offset("control"), Some(314));
    let mut c = RobotCommand::joint_velocity(42, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.125]);
    c.motion.motion_generation_finished = true;
    c.control.tau_j_d[0] = 3.0;
    let mut buf = [0u8; COMMAND_LEN];
    assert_eq!(encode_command(&c, &mut buf), Ok(371));
    assert_eq!(&buf[..8], &42u64.to_le_bytes());
    // dq_c after q_c: 8 + 56, element 6.
    assert_eq!(f64_at(&buf, 8 + 56 + 6 * 8), 0.125);
    // valid_elbow 8 + 304, motion_generation_finished 8 + 305.
    assert_eq!(buf[312], 0);
    assert_eq!(buf[313], 1);
    assert_eq!(f64_at(&buf, 314), 3.0);
    // torque_command_finished closes the datagram.
    assert_eq!(buf[370], 0);
    let (back, torque_finished) = decode_command(&buf).unwrap();
    assert_eq!(back, c);
    assert!(!torque_finished);
    assert!(decode_command(&buf[..370]).is_err());
    assert!(decode_command(&[0u8; 370]).is_err());
}

fn v5_request<S: Service>(id: u32, req: &S::Request) -> ([u8; 512], usize) {
    let mut buf = [0u8; 512];
    let n = encode_request::<S>(id, req, &mut buf).unwrap();
    (buf, n)
}

#[test]
fn v10_command_numbers_follow_service_types_h() {
    use v10::Command10 as C;
    let expect = [
        (C::Connect, 0),
        (C::Move, 1),
        (C::StopMove, 2),
        (C::SetCollisionBehavior, 3),
        (C::SetJointImpedance, 4),
        (C::SetCartesianImpedance, 5),
        (C::SetGuidingMode, 6),
        (C::SetEEToK, 7),
        (C::SetNEToEE, 8),
        (C::SetLoad, 9),
        (C::AutomaticErrorRecovery, 10),
        (C::GetRobotModel, 11),
    ];
    for (c, v) in expect {
        assert_eq!(c as u32, v, "{c}");
    }
    // SetCollisionBehavior is 4 at v5 and 3 at v10; its 416-byte payload is unchanged.
    let req = super::super::fci::SetCollisionBehaviorRequest::default();
    let (v5, n) = v5_request::<SetCollisionBehavior>(9, &req);
    let mut out = [0u8; 512];
    let m = request_to_v10(&v5[..n], &mut out).unwrap();
    assert_eq!(m, 12 + 416);
    assert_eq!(u32_at(&out, 0), 3);
    assert_eq!(u32_at(&out, 4), 9);
    assert_eq!(u32_at(&out, 8), 428);
    let mut again = [0u8; 512];
    let k = request_from_v10(&out[..m], &mut again).unwrap();
    assert_eq!(&again[..k], &v5[..n]);
}

#[test]
fn v10_move_request_is_113_bytes_with_async_fields_off() {
    assert_eq!(MOVE_REQUEST_LEN, 113);
    let req = MoveRequest::new(
        MoveControllerMode::JointImpedance,
        MoveMotionGeneratorMode::JointVelocity,
    );
    let (v5, n) = v5_request::<Move>(5, &req);
    let mut out = [0u8; 512];
    let m = request_to_v10(&v5[..n], &mut out).unwrap();
    assert_eq!(m, 12 + 113);
    assert_eq!(u32_at(&out, 8), 125);
    assert_eq!(u32_at(&out, 12), 0);
    assert_eq!(u32_at(&out, 16), 1);
    assert_eq!(f64_at(&out, 20), 10.0);
    assert_eq!(out[12 + 56], 0, "use_async_motion_generator");
    assert!(
        out[12 + 57..125].iter().all(|&b| b == 0),
        "maximum_velocity"
    );
    let mut back = [0u8; 512];
    let k = request_from_v10(&out[..m], &mut back).unwrap();
    assert_eq!(&back[..k], &v5[..n]);
    // A robot that runs only the 1 kHz generators refuses the async one.
    out[12 + 56] = 1;
    assert!(request_from_v10(&out[..m], &mut back).is_err());
    // v10 has no GetCartesianLimit / SetFilters / LoadModelLibrary.
    let (gcl, n) = v5_request::<GetCartesianLimit>(1, &GetCartesianLimitRequest { id: 0 });
    assert!(matches!(
        request_to_v10(&gcl[..n], &mut back),
        Err(CodecError::UnknownCommand { value: 3 })
    ));
}

fn v10_response(command: u32, id: u32, body: &[u8]) -> Vec<u8> {
    let mut m = Vec::new();
    m.extend_from_slice(&command.to_le_bytes());
    m.extend_from_slice(&id.to_le_bytes());
    m.extend_from_slice(&((12 + body.len()) as u32).to_le_bytes());
    m.extend_from_slice(body);
    m
}

#[test]
fn v10_statuses_map_to_the_v5_status_a_client_acts_on() {
    let mut out = [0u8; 64];
    let cases: [(u32, u8, u32, u8); 12] = [
        // (v10 command, v10 status, v5 command, v5 status)
        (1, 1, 1, MoveStatus::MotionStarted as u8),
        (1, 3, 1, MoveStatus::Preempted as u8),
        (1, 4, 1, MoveStatus::CommandNotPossibleRejected as u8),
        (1, 8, 1, MoveStatus::ReflexAborted as u8),
        (1, 11, 1, MoveStatus::Aborted as u8),
        (2, 4, 2, StopMoveStatus::ReflexAborted as u8),
        (2, 2, 2, StopMoveStatus::CommandNotPossibleRejected as u8),
        (3, 3, 4, SetterStatus::CommandNotPossibleRejected as u8),
        (3, 2, 4, SetterStatus::InvalidArgumentRejected as u8),
        (
            10,
            3,
            12,
            AutomaticErrorRecoveryStatus::ManualErrorRecoveryRequiredRejected as u8,
        ),
        (10, 6, 12, AutomaticErrorRecoveryStatus::Aborted as u8),
        (10, 0, 12, AutomaticErrorRecoveryStatus::Success as u8),
    ];
    for (c10, s10, c5, s5) in cases {
        // franka-sim pads status-only responses to 4 bytes; libfranka reads the status.
        let msg = v10_response(c10, 77, &[s10, 0, 0, 0]);
        let n = response_from_v10(&msg, &mut out).unwrap();
        assert_eq!(n, 13, "{c10}/{s10}");
        assert_eq!(u32_at(&out, 0), c5);
        assert_eq!(u32_at(&out, 4), 77);
        assert_eq!(u32_at(&out, 8), 13);
        assert_eq!(out[12], s5, "{c10}/{s10}");
    }
    // An undefined status is an error, not a guess.
    assert!(response_from_v10(&v10_response(1, 1, &[12]), &mut out).is_err());
    // Server direction: every v5 Move status has a v10 value and comes back unchanged.
    for s in MoveStatus::ALL {
        let mut v5 = [0u8; 32];
        let n = encode_response::<Move>(3, s, &mut v5).unwrap();
        let mut v10 = [0u8; 32];
        let m = response_to_v10(&v5[..n], &mut v10).unwrap();
        let k = response_from_v10(&v10[..m], &mut out).unwrap();
        assert_eq!(&out[..k], &v5[..n], "{s}");
    }
}

#[test]
fn v10_connect_is_unchanged_and_carries_version_10() {
    let (v5, n) = v5_request::<Connect>(
        1,
        &ConnectRequest {
            version: 10,
            udp_port: 4242,
        },
    );
    let mut out = [0u8; 64];
    let m = request_to_v10(&v5[..n], &mut out).unwrap();
    assert_eq!(&out[..m], &v5[..n]);
    assert_eq!(m, 16);
    let resp = v10_response(0, 1, &[0, 10, 0]);
    let k = response_from_v10(&resp, &mut out).unwrap();
    let (_, r) = decode_response::<Connect>(&out[..k]).unwrap();
    assert_eq!(r.status, ConnectStatus::Success);
    assert_eq!(r.version, 10);
}

#[test]
fn v10_robot_model_header_announces_the_urdf() {
    let mut out = [0u8; 16];
    let n = v10::tcp::encode_robot_model_header(4, 1000, &mut out).unwrap();
    assert_eq!(n, 13);
    assert_eq!(u32_at(&out, 0), 11);
    assert_eq!(u32_at(&out, 4), 4);
    assert_eq!(u32_at(&out, 8), 1013);
    assert_eq!(out[12], 0);
}

mod robustness {
    //! Bad bytes are errors at v10 too, never panics: every v10 decoder and transcoder over
    //! random input and over mutations of valid messages.
    use super::super::v10::*;
    use super::super::*;
    use proptest::prelude::*;

    fn all(bytes: &[u8]) {
        let mut s = RobotState::default();
        let before = s;
        if decode_state_into(&mut s, bytes).is_err() {
            assert_eq!(s, before, "a refused state left the old one alone");
        }
        let _ = decode_command(bytes);
        let mut out = [0u8; MAX_FIXED_MESSAGE];
        let _ = request_to_v10(bytes, &mut out);
        let _ = request_from_v10(bytes, &mut out);
        let _ = response_to_v10(bytes, &mut out);
        let _ = response_from_v10(bytes, &mut out);
        // A too-small output buffer is an error, not a panic.
        let mut tiny = [0u8; 13];
        let _ = request_to_v10(bytes, &mut tiny);
        let _ = response_from_v10(bytes, &mut tiny);
    }

    fn valid_move_v10() -> Vec<u8> {
        let req = MoveRequest::new(
            MoveControllerMode::JointImpedance,
            MoveMotionGeneratorMode::JointVelocity,
        );
        let mut v5 = [0u8; 512];
        let n = encode_request::<Move>(3, &req, &mut v5).unwrap();
        let mut out = [0u8; 512];
        let m = request_to_v10(&v5[..n], &mut out).unwrap();
        out[..m].to_vec()
    }

    proptest! {
        #[test]
        fn v10_decoders_never_panic_on_random_bytes(
            bytes in proptest::collection::vec(any::<u8>(), 0..1500)
        ) {
            all(&bytes);
        }

        #[test]
        fn v10_decoders_never_panic_on_mutated_messages(
            which in 0usize..3,
            flips in proptest::collection::vec((0usize..1377, any::<u8>()), 1..8),
            cut in 0usize..1400,
        ) {
            let mut msg = match which {
                0 => {
                    let mut b = vec![0u8; STATE_LEN];
                    encode_state(&RobotState::default(), &mut b).unwrap();
                    b
                }
                1 => {
                    let mut b = vec![0u8; COMMAND_LEN];
                    encode_command(&RobotCommand::default(), &mut b).unwrap();
                    b
                }
                _ => valid_move_v10(),
            };
            for (at, v) in flips {
                let n = msg.len();
                msg[at % n] = v;
            }
            all(&msg);
            all(&msg[..cut.min(msg.len())]);
        }
    }
}
