//! Franka Control Interface (FCI) wire protocol, sans-IO: the exact bytes libfranka and
//! the robot exchange, as plain structs with `decode`/`encode` over caller buffers.
//! Nothing here opens a socket, reads a clock or allocates.
//!
//! Source of truth: libfranka-common's public headers (`research_interface/robot/
//! service_types.h`, `rbk_types.h`, `error.h`, `gripper/types.h`); all messages are
//! `#pragma pack(1)`, little-endian. Server version 5 (libfranka 0.9.0–0.9.2, Panda with
//! system ≥ 4.2.1) is complete; [`ProtocolVersion`] is the switch where 6/7/10 go later.
//!
//! Transport (design §5):
//! - TCP 1337: requests and responses, each a 12-byte [`CommandHeader`] (`u32 command,
//!   u32 command_id, u32 size`; **`size` counts the header too**) plus a packed payload.
//!   Responses echo the request's `command` and `command_id`; their first payload byte is
//!   a `u8` status.
//! - UDP: [`RobotState`] (2373 bytes) robot → client at 1 kHz, [`RobotCommand`] (370
//!   bytes) client → robot, one per state, echoing the state's `message_id`.
//! - Gripper ([`gripper`]): its own TCP 1338 / UDP protocol, version 3, 10-byte header.

pub mod command;
pub mod errors;
pub mod gripper;
pub mod header;
pub mod modes;
pub mod service;
pub mod state;
pub mod status;
pub mod v10;
pub mod wire;

#[cfg(test)]
mod layout_tests;
#[cfg(test)]
mod robustness_tests;
#[cfg(test)]
mod v10_layout_tests;

pub use command::{ControllerCommand, MotionGeneratorCommand, RobotCommand};
pub use errors::{ErrorList, ErrorMask, FrankaError, ERROR_COUNT};
pub use header::{Command, CommandHeader, HEADER_LEN};
pub use modes::{
    ControllerMode, MotionGeneratorMode, MoveControllerMode, MoveMotionGeneratorMode, RobotMode,
};
pub use service::*;
pub use state::RobotState;
pub use status::*;

/// TCP port of the robot's command service.
pub const COMMAND_PORT: u16 = 1337;

/// One FCI server version this codebase can speak. The robot's Connect response carries
/// its version; anything else is refused with both numbers in the error.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum ProtocolVersion {
    /// libfranka 0.9.0–0.9.2, Franka Panda (FER) with system ≥ 4.2.1 — the paper's arm.
    V5,
    /// libfranka ≥ 0.18 (pylibfranka 0.21), Franka Research 3 — see [`v10`].
    V10,
}

impl ProtocolVersion {
    /// The version this build implements completely.
    pub const CURRENT: ProtocolVersion = ProtocolVersion::V5;

    pub const fn server_version(self) -> u16 {
        match self {
            ProtocolVersion::V5 => 5,
            ProtocolVersion::V10 => 10,
        }
    }

    pub fn from_server_version(v: u16) -> Option<Self> {
        match v {
            5 => Some(ProtocolVersion::V5),
            10 => Some(ProtocolVersion::V10),
            _ => None,
        }
    }

    /// UDP RobotState datagram length.
    pub const fn state_len(self) -> usize {
        match self {
            ProtocolVersion::V5 => RobotState::WIRE_LEN,
            ProtocolVersion::V10 => v10::STATE_LEN,
        }
    }

    /// UDP RobotCommand datagram length.
    pub const fn command_len(self) -> usize {
        match self {
            ProtocolVersion::V5 => RobotCommand::WIRE_LEN,
            ProtocolVersion::V10 => v10::COMMAND_LEN,
        }
    }

    /// Human-readable pairing for error messages ("libfranka 0.9.x, Panda system ≥ 4.2.1").
    pub const fn describe(self) -> &'static str {
        match self {
            ProtocolVersion::V5 => "libfranka 0.9.0-0.9.2, Panda (FER) system >= 4.2.1",
            ProtocolVersion::V10 => "libfranka >= 0.18 (pylibfranka 0.21), FR3",
        }
    }

    /// Decodes one state datagram of this version into `out` (unchanged on error).
    pub fn decode_state_into(self, out: &mut RobotState, bytes: &[u8]) -> Result<(), CodecError> {
        match self {
            ProtocolVersion::V5 => out.decode_into(bytes),
            ProtocolVersion::V10 => v10::decode_state_into(out, bytes),
        }
    }

    pub fn encode_state(self, s: &RobotState, out: &mut [u8]) -> Result<usize, CodecError> {
        match self {
            ProtocolVersion::V5 => s.encode(out),
            ProtocolVersion::V10 => v10::encode_state(s, out),
        }
    }

    pub fn encode_command(self, c: &RobotCommand, out: &mut [u8]) -> Result<usize, CodecError> {
        match self {
            ProtocolVersion::V5 => c.encode(out),
            ProtocolVersion::V10 => v10::encode_command(c, out),
        }
    }

    pub fn decode_command(self, bytes: &[u8]) -> Result<RobotCommand, CodecError> {
        match self {
            ProtocolVersion::V5 => RobotCommand::decode(bytes),
            ProtocolVersion::V10 => v10::decode_command(bytes).map(|(c, _)| c),
        }
    }
}

/// The largest state / command datagram of any version, for buffers that serve both.
pub const MAX_STATE_LEN: usize = RobotState::WIRE_LEN;
pub const MAX_COMMAND_LEN: usize = v10::COMMAND_LEN;

/// What the libfranka 0.x release line of a given server version is, for error messages
/// when the robot speaks a version we do not implement.
pub fn describe_server_version(v: u16) -> &'static str {
    match v {
        5 => "libfranka 0.9.0-0.9.2, Panda (FER) system >= 4.2.1",
        6 => "libfranka 0.10.0-0.13.2, FR3",
        7 => "libfranka 0.13.3-0.13.6, FR3",
        8 | 9 => "libfranka 0.14-0.17, FR3",
        10 => "libfranka >= 0.18, FR3",
        0..=4 => "libfranka < 0.9, Panda with older system image",
        _ => "an unknown libfranka release",
    }
}

/// Why bytes could not be turned into a message (or a message into bytes). Small and
/// `Copy` so the RT loop can count and report it without allocating.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum CodecError {
    /// Fewer bytes than the message needs.
    Truncated { needed: usize, got: usize },
    /// A fixed-size datagram or message of the wrong length.
    WrongLength { expected: usize, got: usize },
    /// The output buffer is too small.
    BufferTooSmall { needed: usize, got: usize },
    /// A header `command` value outside the v5 list.
    UnknownCommand { value: u32 },
    /// A valid header for a different command than the one being decoded.
    UnexpectedCommand { expected: u32, got: u32 },
    /// The header's `size` disagrees with the message layout.
    SizeMismatch { header_size: u32, expected: usize },
    /// A C++ `bool` byte that is neither 0 nor 1.
    InvalidBool { offset: usize, value: u8 },
    /// An enum or status value the protocol does not define.
    InvalidEnum { field: &'static str, value: u32 },
}

impl core::fmt::Display for CodecError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            CodecError::Truncated { needed, got } => {
                write!(f, "truncated message: need {needed} bytes, got {got}")
            }
            CodecError::WrongLength { expected, got } => {
                write!(
                    f,
                    "wrong message length: expected {expected} bytes, got {got}"
                )
            }
            CodecError::BufferTooSmall { needed, got } => {
                write!(
                    f,
                    "output buffer too small: need {needed} bytes, have {got}"
                )
            }
            CodecError::UnknownCommand { value } => write!(f, "unknown command {value}"),
            CodecError::UnexpectedCommand { expected, got } => {
                write!(f, "unexpected command {got} (expected {expected})")
            }
            CodecError::SizeMismatch {
                header_size,
                expected,
            } => {
                write!(
                    f,
                    "header size field {header_size} but the message is {expected} bytes"
                )
            }
            CodecError::InvalidBool { offset, value } => {
                write!(
                    f,
                    "bool at byte {offset} has value {value} (must be 0 or 1)"
                )
            }
            CodecError::InvalidEnum { field, value } => write!(f, "{field}: invalid value {value}"),
        }
    }
}

impl std::error::Error for CodecError {}
