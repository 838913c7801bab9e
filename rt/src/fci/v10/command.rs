//! The v10 `RobotCommand` datagram: v5's plus `torque_command_finished` at the end of the
//! controller part, 371 bytes. A pure torque controller ends with that flag; dgui only
//! runs motion generators, so it is sent false and read into nothing.

use crate::fci::command::MotionGeneratorCommand;
use crate::fci::wire::{wire_struct, Reader, WireField, Writer};
use crate::fci::{CodecError, ControllerCommand, RobotCommand};

wire_struct! {
    /// 57 bytes.
    pub struct ControllerCommandV10 {
        pub tau_j_d: [f64; 7],
        pub torque_command_finished: bool,
    }
}

wire_struct! {
    pub struct RobotCommandV10 {
        pub message_id: u64,
        pub motion: MotionGeneratorCommand,
        pub control: ControllerCommandV10,
    }
}

/// Bytes in a v10 command datagram.
pub const COMMAND_LEN: usize = RobotCommandV10::WIRE_LEN;

pub fn encode_command(c: &RobotCommand, out: &mut [u8]) -> Result<usize, CodecError> {
    let mut w = Writer::new(out, COMMAND_LEN)?;
    RobotCommandV10 {
        message_id: c.message_id,
        motion: c.motion,
        control: ControllerCommandV10 {
            tau_j_d: c.control.tau_j_d,
            torque_command_finished: false,
        },
    }
    .write(&mut w);
    Ok(w.position())
}

/// Decodes one v10 datagram; the second value is `torque_command_finished`.
pub fn decode_command(bytes: &[u8]) -> Result<(RobotCommand, bool), CodecError> {
    if bytes.len() != COMMAND_LEN {
        return Err(if bytes.len() < COMMAND_LEN {
            CodecError::Truncated {
                needed: COMMAND_LEN,
                got: bytes.len(),
            }
        } else {
            CodecError::WrongLength {
                expected: COMMAND_LEN,
                got: bytes.len(),
            }
        });
    }
    let c = RobotCommandV10::read(&mut Reader::new(bytes))?;
    Ok((
        RobotCommand {
            message_id: c.message_id,
            motion: c.motion,
            control: ControllerCommand {
                tau_j_d: c.control.tau_j_d,
            },
        },
        c.control.torque_command_finished,
    ))
}
