//! The synthetic renderer: deterministic from its seed, and its degradations (lighting,
//! blur, noise) are ones the detector must survive.

use std::path::Path;

use dgui::interface::VisionConfig;
use dgui::render::art::{InterfaceArt, Placed};
use dgui::render::scene::{Background, RenderOpts, Renderer};
use dgui::render::synth::Stage;
use dgui::vision::detect::{Detector, DetectorOptions};
use opencv::core::{absdiff, count_non_zero, Mat};
use opencv::imgproc;

fn config() -> VisionConfig {
    VisionConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/layouts/default.toml"))
        .unwrap()
}

fn differing_pixels(a: &Mat, b: &Mat) -> i32 {
    let mut d = Mat::default();
    absdiff(a, b, &mut d).unwrap();
    let mut g = Mat::default();
    imgproc::cvt_color(&d, &mut g, imgproc::COLOR_BGR2GRAY, 0).unwrap();
    count_non_zero(&g).unwrap()
}

#[test]
fn same_seed_same_frame_other_seed_other_noise() {
    let cfg = config();
    let art = InterfaceArt::new(&cfg.interface).unwrap();
    let stage = Stage::looking_at_plate();
    let scene = art.scene(&stage.poses(), Background::Clutter { seed: 3 });
    let opts = RenderOpts {
        noise_sigma: 3.0,
        blur_sigma_px: 0.8,
        gain: 0.9,
        bias: 8.0,
        gradient: 0.2,
        seed: 11,
    };
    let a = Renderer::new(&cfg.camera)
        .render(&scene, &stage.camera, &opts)
        .unwrap();
    let b = Renderer::new(&cfg.camera)
        .render(&scene, &stage.camera, &opts)
        .unwrap();
    assert_eq!(
        differing_pixels(&a, &b),
        0,
        "a fresh renderer reproduces the frame"
    );
    let c = Renderer::new(&cfg.camera)
        .render(&scene, &stage.camera, &RenderOpts { seed: 12, ..opts })
        .unwrap();
    assert!(
        differing_pixels(&a, &c) > 1_000_000,
        "another seed draws other noise"
    );
}

#[test]
fn markers_survive_dim_uneven_light_blur_and_noise() {
    let cfg = config();
    let art = InterfaceArt::new(&cfg.interface).unwrap();
    let mut r = Renderer::new(&cfg.camera);
    let mut det = Detector::new(
        &cfg.interface.markers,
        &cfg.camera,
        DetectorOptions::default(),
    )
    .unwrap();
    let looks = [
        RenderOpts {
            gain: 0.55,
            bias: -10.0,
            ..RenderOpts::default()
        },
        RenderOpts {
            gain: 1.3,
            bias: 20.0,
            gradient: 0.6,
            ..RenderOpts::default()
        },
        RenderOpts {
            blur_sigma_px: 1.2,
            noise_sigma: 3.0,
            ..RenderOpts::default()
        },
        RenderOpts {
            gain: 0.7,
            gradient: -0.5,
            blur_sigma_px: 0.8,
            noise_sigma: 4.0,
            ..RenderOpts::default()
        },
    ];
    for (k, o) in looks.iter().enumerate() {
        let stage = Stage::random(20 + k as u64);
        let poses = stage.poses();
        let img = r
            .render(
                &art.scene(&poses, Background::Clutter { seed: k as u64 }),
                &stage.camera,
                &RenderOpts {
                    seed: k as u64,
                    ..*o
                },
            )
            .unwrap();
        let placed = Placed {
            iface: &cfg.interface,
            layout: art.layout(),
            poses: &poses,
        };
        det.reset_tracking();
        let d = det.detect(&img).unwrap();
        let mut worst: f64 = 0.0;
        let mut expected = 0;
        for id in cfg.interface.marker_ids() {
            let Some(t) = placed.marker_corners(&cfg.camera, &stage.camera, id) else {
                continue;
            };
            if t.iter()
                .any(|p| p[0] < 10.0 || p[1] < 10.0 || p[0] > 1909.0 || p[1] > 1069.0)
            {
                continue;
            }
            expected += 1;
            let m = d
                .get(id)
                .unwrap_or_else(|| panic!("look {k}: marker {id} not found"));
            for (c, t) in m.corners.iter().zip(t) {
                worst =
                    worst.max(((c[0] as f64 - t[0]).powi(2) + (c[1] as f64 - t[1]).powi(2)).sqrt());
            }
        }
        eprintln!("look {k}: {expected} markers, worst corner error {worst:.3} px");
        assert!(expected >= 2);
        assert!(worst <= 1.0, "look {k}: {worst} px");
    }
}
