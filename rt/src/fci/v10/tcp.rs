//! TCP (port 1337) messages at v10: renumbered commands, the longer Move request and the
//! shifted status values, transcoded to and from the v5 messages dgui's client, simulator
//! and services are written against. The header and its framing are unchanged.
//!
//! Status values that v5 has no name for (the "…DueToActivatedSafetyFunctions" family)
//! map to the v5 status a v5 client would act on the same way: a safety preemption is a
//! `Preempted`, a safety rejection a `CommandNotPossibleRejected`.

use crate::fci::header::{Command, CommandHeader, HEADER_LEN};
use crate::fci::wire::{wire_enum, Writer};
use crate::fci::CodecError;

wire_enum! {
    /// `research_interface::robot::Command` at v10 (`uint32_t`).
    pub enum Command10: u32 {
        Connect = 0,
        Move = 1,
        StopMove = 2,
        SetCollisionBehavior = 3,
        SetJointImpedance = 4,
        SetCartesianImpedance = 5,
        SetGuidingMode = 6,
        SetEEToK = 7,
        SetNEToEE = 8,
        SetLoad = 9,
        AutomaticErrorRecovery = 10,
        GetRobotModel = 11,
    }
}

/// The v10 command number of GetRobotModel (no v5 equivalent).
pub const GET_ROBOT_MODEL: u32 = Command10::GetRobotModel as u32;

/// v5 Move payload (56) + `bool use_async_motion_generator` + `double maximum_velocity[7]`.
pub const MOVE_REQUEST_LEN: usize = 56 + 1 + 7 * 8;
const MOVE_V5_LEN: usize = 56;

fn to_v10(c: Command) -> Option<Command10> {
    Some(match c {
        Command::Connect => Command10::Connect,
        Command::Move => Command10::Move,
        Command::StopMove => Command10::StopMove,
        Command::SetCollisionBehavior => Command10::SetCollisionBehavior,
        Command::SetJointImpedance => Command10::SetJointImpedance,
        Command::SetCartesianImpedance => Command10::SetCartesianImpedance,
        Command::SetGuidingMode => Command10::SetGuidingMode,
        Command::SetEEToK => Command10::SetEEToK,
        Command::SetNEToEE => Command10::SetNEToEE,
        Command::SetLoad => Command10::SetLoad,
        Command::AutomaticErrorRecovery => Command10::AutomaticErrorRecovery,
        Command::GetCartesianLimit | Command::SetFilters | Command::LoadModelLibrary => {
            return None
        }
    })
}

fn from_v10(c: Command10) -> Option<Command> {
    Some(match c {
        Command10::Connect => Command::Connect,
        Command10::Move => Command::Move,
        Command10::StopMove => Command::StopMove,
        Command10::SetCollisionBehavior => Command::SetCollisionBehavior,
        Command10::SetJointImpedance => Command::SetJointImpedance,
        Command10::SetCartesianImpedance => Command::SetCartesianImpedance,
        Command10::SetGuidingMode => Command::SetGuidingMode,
        Command10::SetEEToK => Command::SetEEToK,
        Command10::SetNEToEE => Command::SetNEToEE,
        Command10::SetLoad => Command::SetLoad,
        Command10::AutomaticErrorRecovery => Command::AutomaticErrorRecovery,
        Command10::GetRobotModel => return None,
    })
}

/// Status byte v10 → v5, per command family; `None` for a value v10 does not define.
fn status_from_v10(c: Command, s: u8) -> Option<u8> {
    const MOVE: [u8; 12] = [0, 1, 2, 2, 3, 3, 4, 5, 6, 7, 8, 9];
    const STOP: [u8; 6] = [0, 1, 1, 2, 3, 4];
    const SETTER: [u8; 4] = [0, 1, 2, 1];
    const AER: [u8; 7] = [0, 1, 1, 2, 3, 4, 5];
    const CONNECT: [u8; 2] = [0, 1];
    let table: &[u8] = match c {
        Command::Connect => &CONNECT,
        Command::Move => &MOVE,
        Command::StopMove => &STOP,
        Command::AutomaticErrorRecovery => &AER,
        _ => &SETTER,
    };
    table.get(s as usize).copied()
}

/// Status byte v5 → v10.
fn status_to_v10(c: Command, s: u8) -> Option<u8> {
    const MOVE: [u8; 10] = [0, 1, 2, 5, 6, 7, 8, 9, 10, 11];
    const STOP: [u8; 5] = [0, 1, 3, 4, 5];
    const SETTER: [u8; 3] = [0, 1, 2];
    const AER: [u8; 6] = [0, 1, 3, 4, 5, 6];
    const CONNECT: [u8; 2] = [0, 1];
    let table: &[u8] = match c {
        Command::Connect => &CONNECT,
        Command::Move => &MOVE,
        Command::StopMove => &STOP,
        Command::AutomaticErrorRecovery => &AER,
        _ => &SETTER,
    };
    table.get(s as usize).copied()
}

/// The whole message `msg` (header + payload, `header.size` bytes), checked.
fn split(msg: &[u8]) -> Result<(CommandHeader, &[u8]), CodecError> {
    let h = CommandHeader::decode(msg)?;
    let size = h.size as usize;
    let body = msg.get(HEADER_LEN..size).ok_or(CodecError::Truncated {
        needed: size,
        got: msg.len(),
    })?;
    Ok((h, body))
}

fn write(
    out: &mut [u8],
    command: u32,
    command_id: u32,
    parts: &[&[u8]],
) -> Result<usize, CodecError> {
    let len = HEADER_LEN + parts.iter().map(|p| p.len()).sum::<usize>();
    let mut w = Writer::new(out, len)?;
    w.put(&command.to_le_bytes());
    w.put(&command_id.to_le_bytes());
    w.put(&(len as u32).to_le_bytes());
    for p in parts {
        w.put(p);
    }
    Ok(w.position())
}

fn v5_command(value: u32) -> Result<Command, CodecError> {
    Command::from_wire(value).ok_or(CodecError::UnknownCommand { value })
}

fn v10_command(value: u32) -> Result<Command10, CodecError> {
    Command10::from_wire(value).ok_or(CodecError::UnknownCommand { value })
}

/// Client side, outgoing: a v5 request → the v10 request. A Move gains the (synchronous)
/// async-generator fields; commands v10 dropped are `UnknownCommand`.
pub fn request_to_v10(v5: &[u8], out: &mut [u8]) -> Result<usize, CodecError> {
    let (h, body) = split(v5)?;
    let c = v5_command(h.command)?;
    let c10 = to_v10(c).ok_or(CodecError::UnknownCommand { value: h.command })?;
    if c == Command::Move {
        if body.len() != MOVE_V5_LEN {
            return Err(CodecError::SizeMismatch {
                header_size: h.size,
                expected: HEADER_LEN + MOVE_V5_LEN,
            });
        }
        let tail = [0u8; MOVE_REQUEST_LEN - MOVE_V5_LEN];
        return write(out, c10 as u32, h.command_id, &[body, &tail]);
    }
    write(out, c10 as u32, h.command_id, &[body])
}

/// Server side, incoming: a v10 request → the v5 request the services decode. Move keeps
/// its first 56 bytes (a request for the async generator is refused: dgui's robot runs the
/// 1 kHz generators only). GetRobotModel has no v5 form: the caller answers it first
/// (`UnexpectedCommand` here).
pub fn request_from_v10(v10: &[u8], out: &mut [u8]) -> Result<usize, CodecError> {
    let (h, body) = split(v10)?;
    let c10 = v10_command(h.command)?;
    let c = from_v10(c10).ok_or(CodecError::UnexpectedCommand {
        expected: Command10::Move as u32,
        got: h.command,
    })?;
    if c == Command::Move {
        if body.len() != MOVE_REQUEST_LEN {
            return Err(CodecError::SizeMismatch {
                header_size: h.size,
                expected: HEADER_LEN + MOVE_REQUEST_LEN,
            });
        }
        if body[MOVE_V5_LEN] > 1 {
            return Err(CodecError::InvalidBool {
                offset: HEADER_LEN + MOVE_V5_LEN,
                value: body[MOVE_V5_LEN],
            });
        }
        if body[MOVE_V5_LEN] == 1 {
            return Err(CodecError::InvalidEnum {
                field: "Move.use_async_motion_generator",
                value: 1,
            });
        }
        return write(out, c as u32, h.command_id, &[&body[..MOVE_V5_LEN]]);
    }
    write(out, c as u32, h.command_id, &[body])
}

/// Shared by both response directions: same shape, status remapped, the v5 message cut to
/// its declared length (a v10 peer may pad a status-only response; libfranka reads the
/// status and ignores the rest).
fn response(
    msg: &[u8],
    out: &mut [u8],
    command: impl Fn(u32) -> Result<(Command, u32), CodecError>,
    status: fn(Command, u8) -> Option<u8>,
) -> Result<usize, CodecError> {
    let (h, body) = split(msg)?;
    let (c, out_command) = command(h.command)?;
    let first = *body.first().ok_or(CodecError::Truncated {
        needed: HEADER_LEN + 1,
        got: msg.len(),
    })?;
    let s = status(c, first).ok_or(CodecError::InvalidEnum {
        field: "response status",
        value: u32::from(first),
    })?;
    // Connect: status + u16 version; every other fixed response here is status only.
    let keep = if c == Command::Connect { 3 } else { 1 };
    let rest = body.get(1..keep).ok_or(CodecError::Truncated {
        needed: HEADER_LEN + keep,
        got: msg.len(),
    })?;
    write(out, out_command, h.command_id, &[&[s], rest])
}

/// Client side, incoming: a v10 response → the v5 response. GetRobotModel is not decoded
/// here (dgui's client never asks for it).
pub fn response_from_v10(v10: &[u8], out: &mut [u8]) -> Result<usize, CodecError> {
    response(
        v10,
        out,
        |value| {
            let c10 = v10_command(value)?;
            let c = from_v10(c10).ok_or(CodecError::UnknownCommand { value })?;
            Ok((c, c as u32))
        },
        status_from_v10,
    )
}

/// Server side, outgoing: a v5 response → the v10 response.
pub fn response_to_v10(v5: &[u8], out: &mut [u8]) -> Result<usize, CodecError> {
    response(
        v5,
        out,
        |value| {
            let c = v5_command(value)?;
            let c10 = to_v10(c).ok_or(CodecError::UnknownCommand { value })?;
            Ok((c, c10 as u32))
        },
        status_to_v10,
    )
}

/// The GetRobotModel answer's header + status (`size` covering the URDF that follows,
/// which the caller sends right after).
pub fn encode_robot_model_header(
    command_id: u32,
    urdf_len: usize,
    out: &mut [u8],
) -> Result<usize, CodecError> {
    let len = HEADER_LEN + 1;
    let mut w = Writer::new(out, len)?;
    w.put(&GET_ROBOT_MODEL.to_le_bytes());
    w.put(&command_id.to_le_bytes());
    w.put(&((len + urdf_len) as u32).to_le_bytes());
    w.put(&[0u8]);
    Ok(w.position())
}
