//! `dgui bench vision`: plain full-resolution detection against the fast path on the same
//! rendered 1920×1080 frames (4–8 markers, moving head), with corner errors against the
//! ground truth, and the gaze-sample → Intent latency. JSON lines on stdout.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
// Allow-listed in tools/check-time.py: render/detect times are this process's own wall
// time set beside its CPU time (`cpu_ms`); they measure the bench, not the system's time.
use std::time::Instant as WallClock;

use anyhow::Result;
use dgui_rt::time::Instant;
use nalgebra::{Isometry3, Point3};
use opencv::core::Mat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use crate::render::art::{marker_texture, InterfaceArt, Placed};
use crate::render::scene::{Background, Plane, RenderOpts, Renderer};
use crate::render::synth::{facing_user, Stage};
use crate::vision::detect::{Detections, Detector, DetectorOptions};
use crate::vision::pipeline::Pipeline;

#[derive(clap::Args, Debug)]
#[command(about = "Vision benchmark: plain vs fast marker detection, gaze → intent latency")]
pub struct Args {
    /// Frames to render and detect.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Layout (TOML or the authors' CSV).
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Gaze samples for the latency figure.
    #[arg(long, default_value_t = 20_000)]
    gaze_samples: usize,
    /// Fast path: cornerSubPix half-window in marker cells.
    #[arg(long)]
    refine_window_cells: Option<f64>,
    /// Fast path: merge regions closer than this many marker sides.
    #[arg(long)]
    roi_merge_gap: Option<f64>,
}

pub fn default_layout() -> PathBuf {
    let local = PathBuf::from("config/layouts/default.toml");
    if local.exists() {
        local
    } else {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/config/layouts/default.toml"
        ))
    }
}

struct Frame {
    image: Mat,
    truth: Vec<(u32, [[f64; 2]; 4])>,
}

/// Markers on the wall behind the robot, not part of the interface: more to find, and
/// some of them never belong to any button.
fn wall_markers(rng: &mut ChaCha8Rng, n: usize) -> Vec<(u32, Isometry3<f64>)> {
    let spots = [
        (-0.30, 0.55),
        (0.30, 0.55),
        (-0.32, 0.18),
        (0.32, 0.18),
        (-0.18, 0.66),
        (0.18, 0.66),
    ];
    let mut ids: Vec<usize> = (0..spots.len()).collect();
    for i in (1..ids.len()).rev() {
        ids.swap(i, rng.random_range(0..=i));
    }
    ids.iter()
        .take(n)
        .map(|&k| {
            (
                20 + k as u32,
                facing_user(Point3::new(0.20, spots[k].0, spots[k].1)),
            )
        })
        .collect()
}

/// CPU time of the whole process (all threads: OpenCV's workers count too), ms.
fn cpu_ms() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we pass.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// (worst corner error px, mean corner error px, found, expected) over a frame.
fn corner_errors(f: &Frame, d: &Detections, errs: &mut Vec<f64>) -> (usize, usize) {
    let mut found = 0;
    for (id, truth) in &f.truth {
        if let Some(m) = d.get(*id) {
            found += 1;
            for (c, t) in m.corners.iter().zip(truth) {
                errs.push(((c[0] as f64 - t[0]).powi(2) + (c[1] as f64 - t[1]).powi(2)).sqrt());
            }
        }
    }
    (found, f.truth.len())
}

pub fn main(a: Args) -> Result<ExitCode> {
    let path = a.config.clone().unwrap_or_else(default_layout);
    let cfg = crate::exec::vision_input::load(&path)?;
    let cam = cfg.camera.clone();
    let art = InterfaceArt::new(&cfg.interface)?;
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let mut renderer = Renderer::new(&cam);

    // Render every frame first: segments of 20 frames, each a different head motion phase
    // and 0–4 wall markers beside the plate's four.
    let mut frames = Vec::with_capacity(a.frames);
    let mut render_ms = vec![];
    let mut extras = vec![];
    let mut textures = vec![];
    let t_phase = rng.random_range(0.0..100.0);
    for k in 0..a.frames {
        if k % 20 == 0 {
            let n = rng.random_range(0..=4);
            extras = wall_markers(&mut rng, n);
            textures = extras
                .iter()
                .map(|(id, _)| {
                    marker_texture(
                        cfg.interface.markers.dictionary,
                        *id,
                        cfg.interface.markers.side_m,
                    )
                })
                .collect::<Result<Vec<_>>>()?
                .into_iter()
                .map(|(t, s)| (Arc::new(t), s))
                .collect();
        }
        let stage = Stage::head_motion(t_phase + k as f64 / 25.0);
        let poses = stage.poses();
        let mut scene = art.scene(
            &[],
            Background::Clutter {
                seed: a.seed + (k / 20) as u64,
            },
        );
        for ((_, pose), (tex, side)) in extras.iter().zip(&textures) {
            scene.planes.push(Plane {
                pose: *pose,
                size_m: [*side, *side],
                texture: tex.clone(),
            });
        }
        for (anchor, pose) in &poses {
            art.place(&mut scene, *anchor, pose);
        }
        let opts = RenderOpts {
            noise_sigma: 2.0,
            blur_sigma_px: 0.5,
            seed: a.seed * 1000 + k as u64,
            ..RenderOpts::default()
        };
        let t0 = WallClock::now();
        let image = renderer.render(&scene, &stage.camera, &opts)?;
        render_ms.push(t0.elapsed().as_secs_f64() * 1e3);

        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        let mut truth = vec![];
        let in_image = |c: &[[f64; 2]; 4]| {
            c.iter().all(|p| {
                p[0] > 10.0
                    && p[1] > 10.0
                    && p[0] < cam.width as f64 - 10.0
                    && p[1] < cam.height as f64 - 10.0
            })
        };
        for id in cfg.interface.marker_ids() {
            if let Some(c) = placed
                .marker_corners(&cam, &stage.camera, id)
                .filter(in_image)
            {
                truth.push((id, c));
            }
        }
        for (id, pose) in &extras {
            let h = cfg.interface.markers.side_m / 2.0;
            let cam_t = stage.camera.inverse() * pose;
            let mut c = [[0.0; 2]; 4];
            let mut ok = true;
            for (o, (x, y)) in c.iter_mut().zip([(-h, h), (h, h), (h, -h), (-h, -h)]) {
                match cam.project(&(cam_t * Point3::new(x, y, 0.0))) {
                    Some(p) => *o = p,
                    None => ok = false,
                }
            }
            if ok && in_image(&c) {
                truth.push((*id, c));
            }
        }
        frames.push(Frame { image, truth });
    }
    let counts: Vec<usize> = frames.iter().map(|f| f.truth.len()).collect();
    let r = sorted(render_ms);
    println!(
        "{}",
        json!({"bench": "vision", "what": "render", "frames": a.frames, "width": cam.width, "height": cam.height,
               "markers_min": counts.iter().min(), "markers_max": counts.iter().max(),
               "median_ms": percentile(&r, 0.5), "p99_ms": percentile(&r, 0.99)})
    );

    let mut plain = Detector::new(&cfg.interface.markers, &cam, DetectorOptions::default())?;
    let mut fo = DetectorOptions::default();
    if let Some(w) = a.refine_window_cells {
        fo.refine_window_cells = w;
    }
    if let Some(g) = a.roi_merge_gap {
        fo.roi_merge_gap = g;
    }
    let mut fast = Detector::new(&cfg.interface.markers, &cam, fo)?;
    // The fast path without region tracking: every frame searched whole at reduced scale.
    let fo_scan = DetectorOptions {
        roi_tracking: false,
        ..fo
    };
    let mut scan = Detector::new(&cfg.interface.markers, &cam, fo_scan)?;
    let (mut tp, mut tf, mut ts) = (vec![], vec![], vec![]);
    let (mut cp, mut cf, mut cs) = (vec![], vec![], vec![]);
    let (mut ep, mut ef, mut es) = (vec![], vec![], vec![]);
    let (mut found_p, mut found_f, mut found_s, mut expected) = (0, 0, 0, 0);
    let mut scans = 0;
    let mut last = Detections::default();
    for f in &frames {
        let (t0, c0) = (WallClock::now(), cpu_ms());
        let dp = plain.detect_full(&f.image)?;
        tp.push(t0.elapsed().as_secs_f64() * 1e3);
        cp.push(cpu_ms() - c0);
        let (t0, c0) = (WallClock::now(), cpu_ms());
        let df = fast.detect(&f.image)?;
        tf.push(t0.elapsed().as_secs_f64() * 1e3);
        cf.push(cpu_ms() - c0);
        let (t0, c0) = (WallClock::now(), cpu_ms());
        let ds = scan.detect(&f.image)?;
        ts.push(t0.elapsed().as_secs_f64() * 1e3);
        cs.push(cpu_ms() - c0);
        found_s += corner_errors(f, &ds, &mut es).0;
        scans += df.stats.full_scan as usize;
        let (n, e) = corner_errors(f, &dp, &mut ep);
        found_p += n;
        expected += e;
        found_f += corner_errors(f, &df, &mut ef).0;
        last = df;
    }
    let (tp, tf, ts) = (sorted(tp), sorted(tf), sorted(ts));
    let (cp, cf, cs) = (sorted(cp), sorted(cf), sorted(cs));
    let (ep, ef, es) = (sorted(ep), sorted(ef), sorted(es));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    for (path, t, c, e, found) in [
        ("plain", &tp, &cp, &ep, found_p),
        ("fast", &tf, &cf, &ef, found_f),
        ("fast_no_tracking", &ts, &cs, &es, found_s),
    ] {
        println!(
            "{}",
            json!({"bench": "vision", "what": "detect", "path": path, "frames": a.frames,
                   "median_ms": percentile(t, 0.5), "p99_ms": percentile(t, 0.99),
                   "cpu_median_ms": percentile(c, 0.5),
                   "corner_err_mean_px": mean(e), "corner_err_p99_px": percentile(e, 0.99),
                   "corner_err_max_px": e.last().copied().unwrap_or(f64::NAN),
                   "markers_found": found, "markers_expected": expected})
        );
    }
    let speedup = percentile(&tp, 0.5) / percentile(&tf, 0.5);
    println!(
        "{}",
        json!({"bench": "vision", "what": "fast_vs_plain", "speedup_median": speedup,
               "cpu_speedup_median": percentile(&cp, 0.5) / percentile(&cf, 0.5), "full_scans": scans,
               "target_fast_median_ms": 5.0, "target_speedup": 6.0, "target_corner_err_px": 1.0,
               "meets_targets": percentile(&tf, 0.5) <= 5.0 && speedup >= 6.0 && ef.last().copied().unwrap_or(0.0) <= 1.0})
    );

    // Gaze → Intent: zones from the last frame (re-posted at 25 fps), gaze samples at 50 Hz
    // dwelling on one button after another.
    let mut p = Pipeline::from_config(&cfg);
    p.on_frame(Instant::ZERO, &last);
    let targets: Vec<[f64; 2]> = p
        .zones()
        .iter()
        .flatten()
        .map(|z| crate::vision::hit::centroid(&z.polygon))
        .collect();
    let (mut lat, mut frame_us) = (Vec::with_capacity(a.gaze_samples), vec![]);
    let mut moving = 0usize;
    for k in 0..a.gaze_samples {
        let t = Instant::from_millis(k as u64 * 20);
        if k % 2 == 0 {
            let t0 = WallClock::now();
            p.on_frame(t, &last);
            frame_us.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        let c = targets
            .get((k / 25) % targets.len().max(1))
            .copied()
            .unwrap_or([960.0, 540.0]);
        let px = [
            c[0] + rng.random_range(-15.0..15.0),
            c[1] + rng.random_range(-15.0..15.0),
        ];
        let gp = Some(cam.pixel_to_gaze(px));
        let t0 = WallClock::now();
        let out = p.on_gaze(t, gp);
        lat.push(t0.elapsed().as_secs_f64() * 1e6);
        moving += (out.intent.v != [0.0; 3]) as usize;
    }
    let (lat, frame_us) = (sorted(lat), sorted(frame_us));
    println!(
        "{}",
        json!({"bench": "vision", "what": "gaze_to_intent", "samples": a.gaze_samples, "zones": targets.len(),
               "median_us": percentile(&lat, 0.5), "p99_us": percentile(&lat, 0.99),
               "max_us": lat.last(), "on_frame_median_us": percentile(&frame_us, 0.5),
               "samples_with_motion": moving})
    );
    let n = a.frames.clamp(1, 20);
    super::vision_family::family_row(&cfg, crate::interface::ArucoDict::April36h11, n, a.seed)?;
    Ok(ExitCode::SUCCESS)
}
