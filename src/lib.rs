//! dgui — the appliance around the real-time core. Folders are layers; each imports only
//! from the layers before it (checked by `tools/layers.py` in `./run.sh test`):
//!
//! 1. `dgui_rt` (the deterministic core) and `dgui_wire` (wire formats), separate crates;
//! 2. [`interface`] (the crate `dgui-interface`, re-exported): layouts, buttons, camera
//!    models, user profiles; [`sys`]: the OS facilities every layer shares (the
//!    child-process registry);
//! 3. drivers, each owning its config section: [`robot`], [`gaze`], [`vision`],
//!    [`render`], [`confirm`], [`feedback`], [`events`];
//! 4. [`config`]: the whole `dgui.toml`, validated before anything moves;
//! 5. [`contract`]: the seams between the executive and the service;
//! 6. [`exec`] (the executive's engine and its hooks), then [`appliance`] (the service);
//! 7. [`sim`], [`bench`], [`print`];
//! 8. [`cli`]: argument parsing and the one production wiring.

/// A crate of its own (`interface/`, no OpenCV) so the fuzz targets can link the CSV
/// importer; re-exported so `crate::interface::…` reads as before.
pub use dgui_interface as interface;
pub mod sys;

pub mod confirm;
pub mod events;
pub mod feedback;
pub mod gaze;
pub mod render;
pub mod robot;
pub mod vision;

pub mod config;

pub mod contract;

pub mod exec;

pub mod appliance;

pub mod bench;
pub mod print;
pub mod sim;

pub mod cli;
