//! Every OpenCV marker family works end to end: the dictionary sizes we check ids against
//! are OpenCV's own, and a rendered frame of the interface printed in an AprilTag family
//! or a 7×7 ArUco dictionary is detected by the fast path with corners within a pixel.

use std::path::Path;

use dgui::interface::{ArucoDict, VisionConfig};
use dgui::render::art::{InterfaceArt, Placed};
use dgui::render::scene::{Background, RenderOpts, Renderer};
use dgui::render::synth::Stage;
use dgui::vision::detect::{Detector, DetectorOptions};
use opencv::prelude::*;

#[test]
fn dictionary_sizes_and_bits_are_opencvs() {
    for name in ArucoDict::names() {
        let d = ArucoDict::from_name(name).unwrap();
        let cv = opencv::aruco::get_predefined_dictionary_i32(d.opencv_id()).unwrap();
        assert_eq!(cv.bytes_list().rows() as u32, d.len(), "{name}");
        assert_eq!(cv.marker_size() as u32, d.bits(), "{name}");
    }
}

#[test]
fn apriltag_36h11_7x7_16h5_and_original_frames_are_detected() {
    let base = VisionConfig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("config/layouts/default.toml"),
    )
    .unwrap();
    for (k, dict) in [
        ArucoDict::April36h11,
        ArucoDict::D7x7_1000,
        ArucoDict::April16h5,
        ArucoDict::Original,
    ]
    .into_iter()
    .enumerate()
    {
        let mut cfg = base.clone();
        cfg.interface.markers.dictionary = dict;
        let art = InterfaceArt::new(&cfg.interface).unwrap();
        let stage = Stage::looking_at_plate();
        let poses = stage.poses();
        let scene = art.scene(&poses, Background::Clutter { seed: k as u64 });
        let opts = RenderOpts {
            noise_sigma: 2.0,
            blur_sigma_px: 0.5,
            seed: k as u64,
            ..RenderOpts::default()
        };
        let img = Renderer::new(&cfg.camera)
            .render(&scene, &stage.camera, &opts)
            .unwrap();
        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        let mut det = Detector::new(
            &cfg.interface.markers,
            &cfg.camera,
            DetectorOptions::default(),
        )
        .unwrap();
        let d = det.detect(&img).unwrap();
        let mut expected = 0;
        for id in cfg.interface.marker_ids() {
            let Some(truth) = placed.marker_corners(&cfg.camera, &stage.camera, id) else {
                continue;
            };
            if truth
                .iter()
                .any(|p| p[0] < 10.0 || p[1] < 10.0 || p[0] > 1910.0 || p[1] > 1070.0)
            {
                continue;
            }
            expected += 1;
            let m = d
                .get(id)
                .unwrap_or_else(|| panic!("{}: marker {id} not found", dict.name()));
            for (c, t) in m.corners.iter().zip(truth) {
                let e = ((c[0] as f64 - t[0]).powi(2) + (c[1] as f64 - t[1]).powi(2)).sqrt();
                assert!(
                    e <= 1.0,
                    "{}: marker {id} corner off {e:.2} px",
                    dict.name()
                );
            }
        }
        assert!(
            expected >= 4,
            "{}: the plate's markers are in view",
            dict.name()
        );
        // Nothing that is not on the interface (clutter read as a code).
        for m in &d.markers {
            assert!(
                cfg.interface.marker_ids().contains(&m.id),
                "{}: stray marker {}",
                dict.name(),
                m.id
            );
        }
        eprintln!("{}: {}/{} markers", dict.name(), d.markers.len(), expected);
    }
}
