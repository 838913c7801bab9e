//! The YCB Block Pick-and-Place session: the bench (table, blocks, stencil, interface),
//! the synthetic user (task policy, eyes, head), the scene camera, the session runner,
//! scoring and the report.

pub mod bench;
pub mod camera;
pub mod config_gen;
pub mod env_card;
pub mod eye;
pub mod gaze_sweep;
pub mod gaze_watch;
pub mod keys;
pub mod motion_model;
pub mod neon_glasses;
pub mod params;
pub mod policy;
pub mod report;
pub mod scoring;
pub mod session;
pub mod table;
pub mod user;
pub mod virtual_gripper;
pub mod virtual_link;
pub mod virtual_session;

/// How time passes in a simulated session.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Clock {
    /// Wall clock: robot and glasses on loopback sockets, the controller's threads.
    #[default]
    Real,
    /// Simulated time: the whole loop in lockstep on one thread, as fast as it computes,
    /// deterministic for a seed.
    Virtual,
}
