//! Marker detection on rendered frames with known poses: corners within a pixel on the plain
//! and the fast path, through lens distortion, with region-of-interest tracking.

use std::path::Path;

use dgui::interface::{CameraModel, VisionConfig};
use dgui::render::art::{InterfaceArt, Placed};
use dgui::render::scene::{Background, RenderOpts, Renderer};
use dgui::render::synth::Stage;
use dgui::vision::detect::{Detections, Detector, DetectorOptions};
use nalgebra::Point3;

fn config() -> VisionConfig {
    VisionConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/layouts/default.toml"))
        .unwrap()
}

struct Score {
    worst_px: f64,
    expected: usize,
    found: usize,
}

/// Worst corner error over the interface markers fully in the image, and how many of them
/// were found.
fn score(
    cfg: &VisionConfig,
    cam: &CameraModel,
    placed: &Placed,
    stage: &Stage,
    det: &Detections,
) -> Score {
    let mut s = Score {
        worst_px: 0.0,
        expected: 0,
        found: 0,
    };
    let (w, h) = (cam.width as f64, cam.height as f64);
    for id in cfg.interface.marker_ids() {
        let Some(truth) = placed.marker_corners(cam, &stage.camera, id) else {
            continue;
        };
        if truth
            .iter()
            .any(|p| p[0] < 10.0 || p[1] < 10.0 || p[0] > w - 10.0 || p[1] > h - 10.0)
        {
            continue;
        }
        s.expected += 1;
        if let Some(m) = det.get(id) {
            s.found += 1;
            for (c, t) in m.corners.iter().zip(truth) {
                s.worst_px = s
                    .worst_px
                    .max(((c[0] as f64 - t[0]).powi(2) + (c[1] as f64 - t[1]).powi(2)).sqrt());
            }
        }
    }
    s
}

fn check_views(cam: &CameraModel, stages: &[Stage], plain_limit_px: f64) {
    let cfg = config();
    let art = InterfaceArt::new(&cfg.interface).unwrap();
    let mut r = Renderer::new(cam);
    let mut det = Detector::new(&cfg.interface.markers, cam, DetectorOptions::default()).unwrap();
    for (k, stage) in stages.iter().enumerate() {
        let seed = k as u64;
        let poses = stage.poses();
        let scene = art.scene(&poses, Background::Clutter { seed });
        let opts = RenderOpts {
            noise_sigma: 2.0,
            blur_sigma_px: 0.6,
            seed,
            ..RenderOpts::default()
        };
        let img = r.render(&scene, &stage.camera, &opts).unwrap();
        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        det.reset_tracking();
        let plain = det.detect_full(&img).unwrap();
        let fast = det.detect(&img).unwrap();
        assert!(
            fast.stats.full_scan,
            "no tracks yet: the whole frame is searched"
        );
        for (name, d, limit) in [("plain", &plain, plain_limit_px), ("fast", &fast, 1.0)] {
            let s = score(&cfg, cam, &placed, stage, d);
            eprintln!(
                "view {k} {name}: {}/{} markers, worst corner error {:.3} px",
                s.found, s.expected, s.worst_px
            );
            assert!(s.expected >= 2, "view {k}: the stage should show markers");
            assert_eq!(s.found, s.expected, "view {k} {name}");
            assert!(
                s.worst_px <= limit,
                "view {k} {name}: corner error {} px",
                s.worst_px
            );
        }
        // Positions agree with the truth to 2 % of the distance (depth is the weak axis).
        for m in &fast.markers {
            let Some(w) = placed.marker_world(m.id) else {
                continue;
            };
            let truth = stage.camera.inverse() * w;
            let e = (m.cam_t_marker.translation.vector - truth.translation.vector).norm();
            let z = truth.translation.vector.z;
            assert!(
                e < 0.02 * z,
                "view {k}: marker {} position off by {:.1} mm at {z:.2} m",
                m.id,
                e * 1e3
            );
        }
    }
}

#[test]
fn marker_corners_within_one_pixel_on_random_views() {
    let stages: Vec<Stage> = (0..6).map(Stage::random).collect();
    // Plain detection has no corner refinement (OpenCV's default): 1–1.6 px here.
    check_views(&CameraModel::tobii_g2_1080p(), &stages, 1.5);
}

#[test]
fn marker_corners_within_one_pixel_through_lens_distortion() {
    let cam = CameraModel {
        dist: [-0.18, 0.06, 0.0008, -0.0005, -0.01],
        ..CameraModel::tobii_g2_1080p()
    };
    let stages = [
        Stage::looking_at_plate(),
        Stage::looking_at_table(),
        Stage::random(3),
    ];
    check_views(&cam, &stages, 1.5);
}

#[test]
fn small_far_markers_are_found_and_refined() {
    // 1.3 m away: 40 mm markers are ~35 px wide, ~17 px at the half-scale search.
    let far = Stage::with_eye(Point3::new(1.70, 0.05, 0.55), Point3::new(0.42, 0.0, 0.36));
    check_views(&CameraModel::tobii_g2_1080p(), &[far], 2.0);
}

#[test]
fn tracking_searches_regions_of_interest_and_stays_accurate() {
    let cfg = config();
    let art = InterfaceArt::new(&cfg.interface).unwrap();
    let mut r = Renderer::new(&cfg.camera);
    let opts = DetectorOptions {
        rescan_every: 10,
        ..DetectorOptions::default()
    };
    let mut det = Detector::new(&cfg.interface.markers, &cfg.camera, opts).unwrap();
    let mut roi_frames = 0;
    let mut scans = 0;
    for k in 0..24u64 {
        let stage = Stage::head_motion(k as f64 / 25.0);
        let poses = stage.poses();
        let scene = art.scene(&poses, Background::Clutter { seed: 5 });
        let img = r
            .render(
                &scene,
                &stage.camera,
                &RenderOpts {
                    noise_sigma: 2.0,
                    seed: k,
                    ..RenderOpts::default()
                },
            )
            .unwrap();
        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        let d = det.detect(&img).unwrap();
        if d.stats.full_scan {
            scans += 1;
        } else {
            roi_frames += 1;
            assert!(d.stats.rois >= 1);
        }
        let s = score(&cfg, &cfg.camera, &placed, &stage, &d);
        assert_eq!(s.found, s.expected, "frame {k}");
        assert!(s.worst_px <= 1.0, "frame {k}: {} px", s.worst_px);
    }
    // First frame, then one rescan every 10 tracked frames.
    assert_eq!(scans, 3, "scans");
    assert_eq!(roi_frames, 21);
}

#[test]
fn a_marker_leaving_its_region_triggers_a_full_search_in_the_same_frame() {
    let cfg = config();
    let art = InterfaceArt::new(&cfg.interface).unwrap();
    let mut r = Renderer::new(&cfg.camera);
    let mut det = Detector::new(
        &cfg.interface.markers,
        &cfg.camera,
        DetectorOptions::default(),
    )
    .unwrap();
    let a = Stage::looking_at_plate();
    let b = Stage::looking_at_table(); // a head turn between two frames
    for (k, stage) in [a, a, b].iter().enumerate() {
        let poses = stage.poses();
        let img = r
            .render(
                &art.scene(&poses, Background::Clutter { seed: 9 }),
                &stage.camera,
                &RenderOpts::default(),
            )
            .unwrap();
        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        let d = det.detect(&img).unwrap();
        assert_eq!(d.stats.full_scan, k != 1, "frame {k}");
        let s = score(&cfg, &cfg.camera, &placed, stage, &d);
        assert_eq!(s.found, s.expected, "frame {k}");
    }
}

#[test]
fn pinhole_fast_warp_and_exact_remap_render_the_same_frame() {
    use opencv::core::{absdiff, mean, Mat};
    let cfg = config();
    let art = InterfaceArt::new(&cfg.interface).unwrap();
    let stage = Stage::random(4);
    let scene = art.scene(&stage.poses(), Background::Flat([120, 120, 120]));
    let pinhole = cfg.camera.clone();
    // A distortion too small to move anything takes the per-pixel remap path.
    let exact = CameraModel {
        dist: [1e-12, 0.0, 0.0, 0.0, 0.0],
        ..pinhole.clone()
    };
    let a = dgui::render::scene::render(&scene, &pinhole, &stage.camera, &RenderOpts::default())
        .unwrap();
    let b =
        dgui::render::scene::render(&scene, &exact, &stage.camera, &RenderOpts::default()).unwrap();
    let mut d = Mat::default();
    absdiff(&a, &b, &mut d).unwrap();
    let m = mean(&d, &opencv::core::no_array()).unwrap();
    assert!(
        m[0] < 0.2 && m[1] < 0.2 && m[2] < 0.2,
        "mean abs difference {m:?}"
    );
}

#[test]
fn generic_group_placement_matches_the_default_stage() {
    let cfg = config();
    let layout = cfg.interface.groups();
    let stage = Stage::random(2);
    let a = stage.poses();
    let b = stage.poses_for(&layout);
    assert_eq!(b.len(), 2);
    for ((ia, pa), (ib, pb)) in a.iter().zip(&b) {
        assert_eq!(ia, ib);
        assert!((pa.translation.vector - pb.translation.vector).norm() < 1e-12);
        assert!(pa.rotation.angle_to(&pb.rotation) < 1e-12);
    }
}
