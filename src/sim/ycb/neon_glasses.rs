//! `dgui sim --glasses-kind neon`: the same synthetic user and scene camera behind a
//! simulated Pupil Labs Neon instead of the Tobii, and the controller's `dgui.toml` saying
//! `[glasses] kind = "neon"`.

use std::path::Path;

use anyhow::Context;

use super::session::SessionOptions;
use crate::sim::glasses::neon::{NeonSim, NeonSimConfig};
use crate::sim::glasses::{FrameProducer, GazeProducer};

/// Mark the generated configuration's glasses as a Neon (the rest of `[glasses]` stands).
pub fn configure(config: &Path) -> anyhow::Result<()> {
    let src =
        std::fs::read_to_string(config).with_context(|| format!("reading {}", config.display()))?;
    anyhow::ensure!(
        src.lines().filter(|l| l.trim() == "[glasses]").count() == 1,
        "the generated configuration has no single [glasses] table"
    );
    let out = src.replacen("[glasses]\n", "[glasses]\nkind = \"neon\"\n", 1);
    std::fs::write(config, out).with_context(|| format!("writing {}", config.display()))
}

pub fn spawn(
    o: &SessionOptions,
    frames: Box<dyn FrameProducer>,
    gaze: Box<dyn GazeProducer>,
) -> anyhow::Result<NeonSim> {
    NeonSim::spawn(
        NeonSimConfig {
            listen: o.glasses,
            width: o.width as i32,
            height: o.height as i32,
            fps: o.fps,
            ..NeonSimConfig::default()
        },
        frames,
        gaze,
    )
}

/// (gaze, video) each have an RTSP session playing.
pub fn streaming(g: &NeonSim) -> (bool, bool) {
    let (gaze, world) = g.viewers();
    (gaze > 0, world > 0)
}
