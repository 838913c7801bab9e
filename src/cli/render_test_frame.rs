//! `dgui render-test-frame --config FILE --out frame.png`: a synthetic scene-camera frame
//! of the interface (plate on the arm, card on the table) seen by a seated user — to try
//! `dgui inspect` without glasses. Prints where each visible button centre is, as the
//! normalised gaze point that would look at it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Result};
use clap::ValueEnum;
use opencv::core::Vector;
use opencv::imgcodecs;
use serde_json::json;

use crate::render::art::{InterfaceArt, Placed};
use crate::render::scene::{Background, RenderOpts, Renderer};
use crate::render::synth::Stage;
use crate::vision::project::centre_pixel;

#[derive(Copy, Clone, Debug, ValueEnum)]
enum View {
    /// Looking at the end-effector plate.
    Plate,
    /// Looking down at the table card.
    Table,
    /// A random head pose (from --seed).
    Random,
}

#[derive(clap::Args, Debug)]
#[command(about = "Render a synthetic scene-camera frame of an interface")]
pub struct Args {
    #[arg(long)]
    config: PathBuf,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value_t = View::Plate)]
    view: View,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sensor noise σ (grey levels).
    #[arg(long, default_value_t = 2.0)]
    noise: f64,
    /// Blur σ (pixels).
    #[arg(long, default_value_t = 0.5)]
    blur: f64,
    #[command(flatten)]
    markers: super::marker_args::MarkerArgs,
}

pub fn main(a: Args) -> Result<ExitCode> {
    let cfg = a.markers.load(&a.config)?;
    let art = InterfaceArt::new(&cfg.interface)?;
    let stage = match a.view {
        View::Plate => Stage::looking_at_plate(),
        View::Table => Stage::looking_at_table(),
        View::Random => Stage::random(a.seed),
    };
    let poses = stage.poses_for(art.layout());
    let scene = art.scene(&poses, Background::Clutter { seed: a.seed });
    let opts = RenderOpts {
        noise_sigma: a.noise,
        blur_sigma_px: a.blur,
        seed: a.seed,
        ..RenderOpts::default()
    };
    let img = Renderer::new(&cfg.camera).render(&scene, &stage.camera, &opts)?;
    if !imgcodecs::imwrite(&a.out, &img, &Vector::new())? {
        bail!("could not write {}", a.out.display());
    }
    let placed = Placed {
        iface: &cfg.interface,
        layout: art.layout(),
        poses: &poses,
    };
    let cam_t_world = stage.camera.inverse();
    let buttons: Vec<_> = cfg
        .interface
        .buttons
        .iter()
        .enumerate()
        .filter_map(|(i, b)| {
            let px = centre_pixel(&cfg.camera, &(cam_t_world * placed.button_world(i)?))?;
            let g = cfg.camera.pixel_to_gaze(px);
            ((0.0..=1.0).contains(&g[0]) && (0.0..=1.0).contains(&g[1]))
                .then(|| json!({"id": b.id, "gaze": [round3(g[0]), round3(g[1])]}))
        })
        .collect();
    println!(
        "{}",
        json!({"out": a.out.display().to_string(), "buttons_in_view": buttons})
    );
    Ok(ExitCode::SUCCESS)
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
