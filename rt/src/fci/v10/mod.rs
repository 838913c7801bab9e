//! FCI server version 10 (libfranka ≥ 0.18, FR3 system images of 2025): the wire layouts
//! that changed since v5, and transcoders between them and the v5 messages the rest of
//! dgui speaks.
//!
//! Why transcode instead of a second message set: libfranka itself keeps one in-memory
//! `franka::RobotState` (doubles) and converts the v10 float arrays at the socket. dgui does
//! the same: the RT loop, the simulator core and every test keep the v5 structs, and only
//! the bytes at the socket differ. Each transcoder works over caller buffers, allocates
//! nothing and never panics (the RT thread runs them every cycle).
//!
//! What changed in v10 (libfranka-common `robot/service_types.h`, `robot/rbk_types.h`,
//! commit "fix: robot version change to 10"):
//! - `RobotState` arrays are `float`, two accelerometer blocks (6×3 floats each) precede
//!   the modes, `control_command_success_rate` is a float: 1377 bytes ([`state`]).
//! - `ControllerCommand` gains `bool torque_command_finished`: `RobotCommand` is 371 bytes.
//! - Commands are renumbered: GetCartesianLimit, SetFilters and LoadModelLibrary are gone,
//!   GetRobotModel (11) answers the robot's URDF ([`tcp`]).
//! - `Move::Request` gains `bool use_async_motion_generator` and `double
//!   maximum_velocity[7]`: 113 bytes.
//! - Every status enum gains "…DueToActivatedSafetyFunctions" members, shifting the
//!   values after them.
//! - Unchanged: the 12-byte header, Connect, the 41 error bits (`robot/error.h`) and the
//!   gripper protocol (still version 3, same messages).

pub mod command;
pub mod state;
pub mod tcp;

pub use command::{decode_command, encode_command, COMMAND_LEN};
pub use state::{decode_state_into, encode_state, STATE_LEN};
pub use tcp::{
    request_from_v10, request_to_v10, response_from_v10, response_to_v10, Command10,
    GET_ROBOT_MODEL, MOVE_REQUEST_LEN,
};

/// Largest v5 or v10 TCP message the transcoders produce for a fixed-size command (the
/// GetRobotModel answer carries a URDF and is written by its own encoder).
pub const MAX_FIXED_MESSAGE: usize = 512;
