//! The synthetic renderer: marker and symbol artwork, and scene-camera frames of an
//! interface drawn from a camera pose. Printing and the simulators use it; detection does
//! not (it only ever sees pixels).

pub mod art;
pub mod scene;
pub mod synth;
