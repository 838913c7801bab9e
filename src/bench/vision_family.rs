//! `dgui bench vision`'s AprilTag row: the same interface printed in
//! `DICT_APRILTAG_36h11`, rendered under the same head motion, through the fast path — the
//! family OpenCV decodes with more bits per marker (6×6 data cells, 587 codes).

use anyhow::Result;
use dgui_rt::time::monotonic_now;
use serde_json::json;

use crate::interface::{ArucoDict, VisionConfig};
use crate::render::art::{InterfaceArt, Placed};
use crate::render::scene::{Background, RenderOpts, Renderer};
use crate::render::synth::Stage;
use crate::vision::detect::{Detector, DetectorOptions};

/// Render `frames` frames of `cfg`'s interface in `dict` and print one JSON row.
pub fn family_row(cfg: &VisionConfig, dict: ArucoDict, frames: usize, seed: u64) -> Result<()> {
    let mut cfg = cfg.clone();
    cfg.interface.markers.dictionary = dict;
    let cam = cfg.camera.clone();
    let art = InterfaceArt::new(&cfg.interface)?;
    let mut renderer = Renderer::new(&cam);
    let mut det = Detector::new(&cfg.interface.markers, &cam, DetectorOptions::default())?;
    let (mut ms, mut errs) = (vec![], vec![]);
    let (mut found, mut expected) = (0usize, 0usize);
    for k in 0..frames {
        let stage = Stage::head_motion(seed as f64 + k as f64 / 25.0);
        let poses = stage.poses();
        let scene = art.scene(
            &poses,
            Background::Clutter {
                seed: seed + k as u64,
            },
        );
        let opts = RenderOpts {
            noise_sigma: 2.0,
            blur_sigma_px: 0.5,
            seed: seed * 1000 + k as u64,
            ..RenderOpts::default()
        };
        let image = renderer.render(&scene, &stage.camera, &opts)?;
        let t0 = monotonic_now();
        let d = det.detect(&image)?;
        ms.push(monotonic_now().saturating_since(t0).as_secs_f64() * 1e3);
        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        for id in cfg.interface.marker_ids() {
            let Some(truth) = placed.marker_corners(&cam, &stage.camera, id) else {
                continue;
            };
            let inside = truth.iter().all(|p| {
                p[0] > 10.0
                    && p[1] > 10.0
                    && p[0] < cam.width as f64 - 10.0
                    && p[1] < cam.height as f64 - 10.0
            });
            if !inside {
                continue;
            }
            expected += 1;
            if let Some(m) = d.get(id) {
                found += 1;
                for (c, t) in m.corners.iter().zip(truth) {
                    errs.push(((c[0] as f64 - t[0]).powi(2) + (c[1] as f64 - t[1]).powi(2)).sqrt());
                }
            }
        }
    }
    ms.sort_by(f64::total_cmp);
    errs.sort_by(f64::total_cmp);
    let median = ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN);
    println!(
        "{}",
        json!({"bench": "vision", "what": "detect", "path": "fast", "dictionary": dict.name(),
               "frames": frames, "median_ms": median, "max_ms": ms.last(),
               "corner_err_max_px": errs.last(), "markers_found": found,
               "markers_expected": expected})
    );
    Ok(())
}
