//! Button poses, zones and hits from rendered frames against the ground truth, fusion under
//! noise, and our projection against OpenCV's.

use std::path::Path;

use dgui::interface::{CameraModel, VisionConfig};
use dgui::render::art::{InterfaceArt, Placed};
use dgui::render::scene::{Background, RenderOpts, Renderer};
use dgui::render::synth::Stage;
use dgui::vision::detect::{Detections, DetectorOptions, MarkerObs};
use dgui::vision::fusion::{fuse_button, WEIGHT_EXPONENT};
use dgui::vision::hit::{centroid, distance_to_edge, point_in_polygon};
use dgui::vision::pipeline::Vision;
use dgui_rt::time::Instant;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2d, Point3d, Vector};
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn config() -> VisionConfig {
    VisionConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/layouts/default.toml"))
        .unwrap()
}

fn inside_image(cam: &CameraModel, poly: &[[f64; 2]; 4]) -> bool {
    poly.iter().all(|p| {
        p[0] >= 0.0
            && p[1] >= 0.0
            && p[0] <= cam.width as f64 - 1.0
            && p[1] <= cam.height as f64 - 1.0
    })
}

#[test]
fn zone_corners_within_2px_and_hits_agree_with_ground_truth() {
    let cfg = config();
    let art = InterfaceArt::new(&cfg.interface).unwrap();
    let mut r = Renderer::new(&cfg.camera);
    let mut vision = Vision::new(&cfg, DetectorOptions::default()).unwrap();
    let mut checked_zones = 0;
    let mut checked_points = 0;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for seed in 10..22u64 {
        let stage = Stage::random(seed);
        let poses = stage.poses();
        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        let scene = art.scene(&poses, Background::Clutter { seed });
        let opts = RenderOpts {
            noise_sigma: 2.0,
            blur_sigma_px: 0.7,
            gain: 0.85,
            bias: 12.0,
            gradient: 0.3,
            seed,
        };
        let img = r.render(&scene, &stage.camera, &opts).unwrap();
        vision.detector.reset_tracking();
        let t = Instant::from_millis(seed * 1000);
        vision.on_image(t, &img).unwrap();

        // Zones: every button whose true zone is fully in the image must be found, within 2 px.
        let truth: Vec<_> = (0..cfg.interface.buttons.len())
            .map(|i| placed.zone_polygon(&cfg.camera, &stage.camera, i))
            .collect();
        let mut worst: f64 = 0.0;
        for (i, tz) in truth.iter().enumerate() {
            let Some(tz) = tz.filter(|z| inside_image(&cfg.camera, z)) else {
                continue;
            };
            // Only buttons with at least one parent marker fully in view can be seen.
            let parent_in_view = cfg.interface.buttons[i].parents.iter().any(|l| {
                placed
                    .marker_corners(&cfg.camera, &stage.camera, l.marker)
                    .is_some_and(|c| {
                        c.iter()
                            .all(|p| p[0] > 5.0 && p[1] > 5.0 && p[0] < 1914.0 && p[1] < 1074.0)
                    })
            });
            if !parent_in_view {
                continue;
            }
            let z = vision.pipeline.zones()[i]
                .as_ref()
                .unwrap_or_else(|| panic!("seed {seed}: zone {i} missing"));
            for (a, b) in z.polygon.iter().zip(tz) {
                worst = worst.max(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
            }
            checked_zones += 1;
        }
        eprintln!("seed {seed}: worst zone corner error {worst:.2} px");
        assert!(worst <= 2.0, "seed {seed}: zone corner error {worst:.2} px");

        // Hits: random gaze points, most of them near buttons, at least 5 px from every edge.
        for k in 0..600 {
            let px = if k % 3 == 0 {
                [rng.random_range(0.0..1919.0), rng.random_range(0.0..1079.0)]
            } else {
                let Some(tz) = truth[rng.random_range(0..truth.len())] else {
                    continue;
                };
                let c = centroid(&tz);
                [
                    c[0] + rng.random_range(-90.0..90.0),
                    c[1] + rng.random_range(-90.0..90.0),
                ]
            };
            let near_edge = truth
                .iter()
                .flatten()
                .any(|tz| distance_to_edge(px, tz) < 5.0);
            if near_edge {
                continue;
            }
            let want = truth.iter().enumerate().find_map(|(i, tz)| {
                tz.filter(|tz| point_in_polygon(px, tz))
                    .filter(|_| vision.pipeline.zones()[i].is_some())
                    .map(|_| i as u16)
            });
            let got = vision.on_gaze(t, Some(cfg.camera.pixel_to_gaze(px))).hit;
            assert_eq!(got, want, "seed {seed}: gaze at {px:?}");
            checked_points += 1;
        }
    }
    assert!(checked_zones >= 30, "only {checked_zones} zones checked");
    assert!(
        checked_points >= 2000,
        "only {checked_points} gaze points checked"
    );
}

/// A marker pose with noise: ~`rot_deg` rotation, ~`trans_mm` translation per axis.
fn noisy(
    rng: &mut ChaCha8Rng,
    pose: &Isometry3<f64>,
    rot_deg: f64,
    trans_mm: f64,
) -> Isometry3<f64> {
    let mut g = || rng.random_range(-1.0..1.0f64);
    let axis = Vector3::new(g(), g(), g()) * rot_deg.to_radians();
    let dt = Vector3::new(g(), g(), g()) * trans_mm * 1e-3;
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + dt),
        UnitQuaternion::from_scaled_axis(axis) * pose.rotation,
    )
}

#[test]
fn fusing_more_parents_reduces_button_pose_error() {
    let cfg = config();
    let stage = Stage::looking_at_plate();
    let layout = cfg.interface.groups();
    let poses = stage.poses();
    let placed = Placed {
        iface: &cfg.interface,
        layout: &layout,
        poses: &poses,
    };
    let cam_t_world = stage.camera.inverse();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    // The left arrow: markers 0 and 3 are 60 mm away, 1 and 2 are 134 mm away.
    let bi = cfg.interface.button_index("left").unwrap();
    let button = &cfg.interface.buttons[bi];
    let truth = cam_t_world * placed.button_world(bi).unwrap();
    let mut mean_pos = vec![];
    let mut mean_rot = vec![];
    for visible in [&[0u32][..], &[0, 3], &[0, 3, 1]] {
        let (mut ep, mut er) = (0.0, 0.0);
        const TRIALS: usize = 3000;
        for _ in 0..TRIALS {
            let markers: Vec<MarkerObs> = visible
                .iter()
                .map(|&id| MarkerObs {
                    id,
                    corners: [[0.0; 2]; 4],
                    cam_t_marker: noisy(
                        &mut rng,
                        &(cam_t_world * placed.marker_world(id).unwrap()),
                        2.0,
                        2.0,
                    ),
                    side_m: 0.04,
                    reproj_px: 0.0,
                })
                .collect();
            let f = fuse_button(button, &markers, WEIGHT_EXPONENT).unwrap();
            assert_eq!(f.parents.len(), visible.len());
            ep += (f.cam_t_button.translation.vector - truth.translation.vector).norm();
            er += f.cam_t_button.rotation.angle_to(&truth.rotation);
        }
        mean_pos.push(ep / TRIALS as f64 * 1e3);
        mean_rot.push((er / TRIALS as f64).to_degrees());
    }
    eprintln!("mean position error (mm) for 1, 2, 3 parents: {mean_pos:.3?}; rotation (deg): {mean_rot:.3?}");
    assert!(mean_pos[1] < 0.85 * mean_pos[0], "{mean_pos:?}");
    assert!(mean_pos[2] < mean_pos[1], "{mean_pos:?}");
    assert!(mean_rot[1] < 0.85 * mean_rot[0], "{mean_rot:?}");
    assert!(mean_rot[2] < mean_rot[1], "{mean_rot:?}");
    // No visible parent: no pose at all.
    assert!(fuse_button(button, &[], WEIGHT_EXPONENT).is_none());
    let stranger = MarkerObs {
        id: 11,
        corners: [[0.0; 2]; 4],
        cam_t_marker: truth,
        side_m: 0.04,
        reproj_px: 0.0,
    };
    assert!(
        fuse_button(button, &[stranger], WEIGHT_EXPONENT).is_none(),
        "marker 11 is not a parent"
    );
    let _ = Detections::default();
}

#[test]
fn our_projection_equals_opencv_project_points() {
    let cam = CameraModel {
        dist: [-0.21, 0.08, 0.0012, -0.0009, -0.015],
        ..CameraModel::tobii_g2_1080p()
    };
    let pose = Isometry3::from_parts(
        Translation3::new(0.03, -0.02, 0.6),
        UnitQuaternion::from_euler_angles(0.3, -0.4, 0.2),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let pts: Vec<Point3<f64>> = (0..200)
        .map(|_| {
            Point3::new(
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.1..0.1),
            )
        })
        .collect();
    let obj: Vector<Point3d> = pts.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
    let r = pose.rotation.scaled_axis();
    let rvec = Mat::from_slice(&[r.x, r.y, r.z])
        .unwrap()
        .try_clone()
        .unwrap();
    let t = pose.translation.vector;
    let tvec = Mat::from_slice(&[t.x, t.y, t.z])
        .unwrap()
        .try_clone()
        .unwrap();
    let k = Mat::from_slice_2d(&cam.k()).unwrap();
    let d = Mat::from_slice(&cam.dist).unwrap().try_clone().unwrap();
    let mut out: Vector<Point2d> = Vector::new();
    let mut jac = Mat::default();
    opencv::calib3d::project_points(&obj, &rvec, &tvec, &k, &d, &mut out, &mut jac, 0.0).unwrap();
    for (p, cv) in pts.iter().zip(out.iter()) {
        let ours = cam.project(&(pose * p)).unwrap();
        assert!(
            (ours[0] - cv.x).abs() < 1e-6 && (ours[1] - cv.y).abs() < 1e-6,
            "{ours:?} vs {cv:?}"
        );
    }
}
