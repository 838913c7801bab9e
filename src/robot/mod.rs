//! The robot link: a blocking FCI client for the RT thread ([`FciClient`]) and a gripper
//! client for a normal thread ([`GripperClient`]), both on the sans-IO codec in
//! `dgui_rt::fci`.

pub mod collision;
pub mod config;
pub mod error;
pub mod fci_client;
mod framed;
pub mod gripper;
pub mod poll;

pub use collision::{
    collision_behavior_near, DEFAULT_CARTESIAN_IMPEDANCE, DEFAULT_JOINT_IMPEDANCE,
    DGUI_FORCE_LIMIT_N,
};
pub use error::LinkError;
pub use fci_client::{ConnectOptions, FciClient, LinkCounters};
pub use gripper::{GripperClient, GripperError};
