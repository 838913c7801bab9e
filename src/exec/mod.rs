//! Host side of the real-time executive: the RT engine for `dgui run`, the configuration
//! mapping, session logs, and replay.

pub mod console_tap;
pub mod engine;
pub mod events_hook;
pub mod fci_link;
pub mod feedback_hook;
pub mod gaze_drops;
pub mod gripper_hook;
pub mod log;
pub mod macro_player;
pub mod neon_source;
pub mod recalibrate;
pub mod telemetry_hook;
pub mod user_side;
pub mod vision_hook;
pub mod vision_input;
pub mod vision_side;
