//! Environment buttons' outputs (issue 14): what happens off the robot when the user
//! looks at a lamp, a door or a piano key. The vision side hands each activation to
//! [`dispatch::EventTx`] (never blocking: full ⇒ dropped and counted); the dispatcher
//! thread gates it per output (listed events, mode, confirm, rate limit — [`gate`],
//! pure and replayable), records the decision ([`record`]) and hands it to the outputs:
//! MQTT with Home Assistant discovery ([`mqtt`], [`discovery`]) and the command hook
//! ([`command`]). Nothing here runs on, or waits for, the RT thread.

pub mod command;
pub mod config;
pub mod counters;
pub mod discovery;
pub mod dispatch;
pub mod gate;
pub mod hold;
pub mod mqtt;
pub mod record;

pub use crate::interface::EventActivation;
