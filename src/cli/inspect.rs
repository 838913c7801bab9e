//! `dgui inspect --config FILE --image IMG [--gaze X,Y] [--json] [--overlay OUT.png]`: the
//! caregiver's setup check — which markers the scene camera sees, where every button's zone
//! lands, and which button a gaze point would press.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use dgui_rt::time::Instant;
use nalgebra::Isometry3;
use opencv::core::{self, Mat, Point, Point2f, Scalar, Vector};
use opencv::prelude::*;
use opencv::{aruco, calib3d, imgcodecs, imgproc};
use serde_json::{json, Value};

use crate::interface::button::action_name;
use crate::interface::{ButtonAction, CameraModel, VisionConfig};
use crate::vision::detect::{Detections, Detector, DetectorOptions};
use crate::vision::pipeline::Pipeline;

#[derive(clap::Args, Debug)]
#[command(about = "Detect markers and zones in a scene image (setup tool)")]
pub struct Args {
    /// Layout: our TOML (names its camera and profile) or the authors' button-map CSV.
    #[arg(long)]
    config: PathBuf,
    /// Scene-camera image (PNG, JPEG, …).
    #[arg(long)]
    image: PathBuf,
    /// Gaze point, normalised to the image: X,Y in [0,1], (0,0) top-left.
    #[arg(long, value_parser = parse_gaze)]
    gaze: Option<[f64; 2]>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write the image with markers, axes, zones and the gaze point drawn on it.
    #[arg(long)]
    overlay: Option<PathBuf>,
    /// Use plain full-resolution detection instead of the fast path.
    #[arg(long)]
    plain: bool,
    #[command(flatten)]
    markers: super::marker_args::MarkerArgs,
}

fn parse_gaze(s: &str) -> Result<[f64; 2], String> {
    let (x, y) = s.split_once(',').ok_or("expected X,Y")?;
    let p = |v: &str| v.trim().parse::<f64>().map_err(|e| format!("'{v}': {e}"));
    let g = [p(x)?, p(y)?];
    if g.iter().all(|v| v.is_finite()) {
        Ok(g)
    } else {
        Err("not finite".into())
    }
}

fn pose_json(p: &Isometry3<f64>) -> Value {
    let q = p.rotation.quaternion();
    let t = p.translation.vector;
    json!({"t_m": [t.x, t.y, t.z], "q_wxyz": [q.w, q.i, q.j, q.k], "distance_m": t.norm()})
}

pub fn main(a: Args) -> Result<ExitCode> {
    let cfg = a.markers.load(&a.config)?;
    let image = imgcodecs::imread(&a.image, imgcodecs::IMREAD_COLOR)
        .with_context(|| format!("reading {}", a.image.display()))?;
    if image.empty() {
        bail!("{}: not an image (or unreadable)", a.image.display());
    }
    let mut cam = cfg.camera.clone();
    let mut notes = vec![];
    if (image.cols() as u32, image.rows() as u32) != (cam.width, cam.height) {
        notes.push(format!(
            "image is {}×{}, calibration is {}×{}: intrinsics scaled",
            image.cols(),
            image.rows(),
            cam.width,
            cam.height
        ));
        cam = cam.scaled_to(image.cols() as u32, image.rows() as u32);
    }
    let mut det = Detector::new(&cfg.interface.markers, &cam, DetectorOptions::default())?;
    let d = if a.plain {
        det.detect_full(&image)?
    } else {
        det.detect(&image)?
    };
    let mut pipe = Pipeline::new(&cfg.interface, &cam, &cfg.profile);
    pipe.on_frame(Instant::ZERO, &d);
    let hit = a
        .gaze
        .and_then(|g| pipe.on_gaze(Instant::ZERO, Some(g)).hit);

    let known = cfg.interface.marker_ids();
    let report = json!({
        "config": a.config.display().to_string(),
        "image": a.image.display().to_string(),
        "camera": {"name": cam.name, "width": cam.width, "height": cam.height,
                   "fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy, "dist": cam.dist},
        "detector": if a.plain { "plain" } else { "fast" },
        "notes": notes,
        "markers": d.markers.iter().map(|m| json!({
            "id": m.id, "in_interface": known.contains(&m.id),
            "corners_px": m.corners, "side_px": m.side_px(), "side_m": m.side_m,
            "reproj_px": m.reproj_px, "pose": pose_json(&m.cam_t_marker)})).collect::<Vec<_>>(),
        "missing_markers": known.iter().filter(|id| d.get(**id).is_none()).collect::<Vec<_>>(),
        "buttons": cfg.interface.buttons.iter().zip(pipe.zones()).map(|(b, z)| {
            let action = match b.action {
                ButtonAction::Axis { .. } => "move".to_string(),
                ButtonAction::Button { action, .. } => action_name(action).to_string(),
                ButtonAction::Event => format!("event:{}", b.event.as_deref().unwrap_or(&b.id)),
            };
            json!({"id": b.id, "joy": (!b.action.is_event()).then(|| b.action.joy_name()), "action": action, "dwell": b.dwell.name(),
                   "visible": z.is_some(),
                   "zone_px": z.as_ref().map(|z| z.polygon),
                   "pose": z.as_ref().map(|z| pose_json(&z.cam_t_button)),
                   "parents_used": z.as_ref().map(|z| z.parents.to_vec()).unwrap_or_default()})
        }).collect::<Vec<_>>(),
        "gaze": a.gaze.map(|g| json!({"normalized": g, "px": cam.gaze_to_pixel(g),
                                      "hit": hit.map(|h| pipe.button_id(h).to_string())})),
    });

    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&cfg, &d, &pipe, a.gaze, hit, &notes);
    }
    if let Some(out) = &a.overlay {
        let img = overlay(&image, &cam, &d, &pipe, a.gaze, hit)?;
        if !imgcodecs::imwrite(out, &img, &Vector::new())? {
            bail!("could not write {}", out.display());
        }
        if !a.json {
            println!("overlay written to {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_table(
    cfg: &VisionConfig,
    d: &Detections,
    pipe: &Pipeline,
    gaze: Option<[f64; 2]>,
    hit: Option<u16>,
    notes: &[String],
) {
    for n in notes {
        println!("note: {n}");
    }
    let known = cfg.interface.marker_ids();
    println!("markers: {} found", d.markers.len());
    for m in &d.markers {
        let t = m.cam_t_marker.translation.vector;
        println!(
            "  {:>4}{}  side {:5.1} px  at {:5.3} m  reprojection {:.2} px",
            m.id,
            if known.contains(&m.id) { " " } else { "?" },
            m.side_px(),
            t.norm(),
            m.reproj_px
        );
    }
    let missing: Vec<String> = known
        .iter()
        .filter(|id| d.get(**id).is_none())
        .map(|id| id.to_string())
        .collect();
    if !missing.is_empty() {
        println!("  not seen: {}", missing.join(", "));
    }
    println!("buttons:");
    for (b, z) in cfg.interface.buttons.iter().zip(pipe.zones()) {
        match z {
            Some(z) => {
                let c = crate::vision::hit::centroid(&z.polygon);
                let parents: Vec<String> = z.parents.iter().map(|p| p.to_string()).collect();
                println!(
                    "  {:<14} {:<7} zone centre ({:6.1}, {:6.1}) px  from markers {}",
                    b.id,
                    joy_or_event(b),
                    c[0],
                    c[1],
                    parents.join(",")
                );
            }
            None => println!(
                "  {:<14} {:<7} not visible (no parent marker seen)",
                b.id,
                joy_or_event(b)
            ),
        }
    }
    if let Some(g) = gaze {
        match hit {
            Some(h) => println!(
                "gaze ({:.3}, {:.3}) hits '{}'",
                g[0],
                g[1],
                pipe.button_id(h)
            ),
            None => println!("gaze ({:.3}, {:.3}) hits no button", g[0], g[1]),
        }
    }
}

/// The table's Joy column: an event button has none.
fn joy_or_event(b: &crate::interface::Button) -> String {
    match b.action {
        ButtonAction::Event => "event".into(),
        a => a.joy_name(),
    }
}

fn overlay(
    image: &Mat,
    cam: &CameraModel,
    d: &Detections,
    pipe: &Pipeline,
    gaze: Option<[f64; 2]>,
    hit: Option<u16>,
) -> Result<Mat> {
    let mut img = image.try_clone()?;
    let corners: Vector<Vector<Point2f>> = d
        .markers
        .iter()
        .map(|m| m.corners.iter().map(|c| Point2f::new(c[0], c[1])).collect())
        .collect();
    let ids: Vector<i32> = d.markers.iter().map(|m| m.id as i32).collect();
    if !ids.is_empty() {
        aruco::draw_detected_markers(&mut img, &corners, &ids, Scalar::new(0.0, 255.0, 0.0, 0.0))?;
    }
    let k = Mat::from_slice_2d(&cam.k())?;
    let dist = Mat::from_slice(&cam.dist)?.try_clone()?;
    for m in &d.markers {
        let r = m.cam_t_marker.rotation.scaled_axis();
        let t = m.cam_t_marker.translation.vector;
        let rvec = Mat::from_slice(&[r.x, r.y, r.z])?.try_clone()?;
        let tvec = Mat::from_slice(&[t.x, t.y, t.z])?.try_clone()?;
        calib3d::draw_frame_axes(
            &mut img,
            &k,
            &dist,
            &rvec,
            &tvec,
            (m.side_m * 0.75) as f32,
            2,
        )?;
    }
    // Zones: hit one filled translucent, all outlined with their id.
    let mut fill = img.try_clone()?;
    for (i, z) in pipe.zones().iter().enumerate() {
        let Some(z) = z else { continue };
        let pts: Vector<Point> = z
            .polygon
            .iter()
            .map(|p| Point::new(p[0].round() as i32, p[1].round() as i32))
            .collect();
        let is_hit = hit == Some(i as u16);
        let colour = if is_hit {
            Scalar::new(0.0, 0.0, 255.0, 0.0)
        } else {
            Scalar::new(255.0, 160.0, 0.0, 0.0)
        };
        if is_hit {
            imgproc::fill_poly(
                &mut fill,
                &Vector::<Vector<Point>>::from(vec![pts.clone()]),
                colour,
                imgproc::LINE_AA,
                0,
                Point::default(),
            )?;
        }
        imgproc::polylines(
            &mut img,
            &Vector::<Vector<Point>>::from(vec![pts]),
            true,
            colour,
            if is_hit { 4 } else { 2 },
            imgproc::LINE_AA,
            0,
        )?;
        let c = crate::vision::hit::centroid(&z.polygon);
        imgproc::put_text(
            &mut img,
            pipe.button_id(i as u16),
            Point::new(
                c[0] as i32 - 30,
                z.polygon.iter().map(|p| p[1]).fold(f64::MIN, f64::max) as i32 + 18,
            ),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.5,
            colour,
            1,
            imgproc::LINE_AA,
            false,
        )?;
    }
    if hit.is_some() {
        let mut blended = Mat::default();
        core::add_weighted(&img, 0.65, &fill, 0.35, 0.0, &mut blended, -1)?;
        img = blended;
    }
    if let Some(g) = gaze {
        let p = cam.gaze_to_pixel(g);
        let c = Point::new(p[0].round() as i32, p[1].round() as i32);
        imgproc::circle(
            &mut img,
            c,
            12,
            Scalar::new(0.0, 255.0, 255.0, 0.0),
            2,
            imgproc::LINE_AA,
            0,
        )?;
        imgproc::circle(
            &mut img,
            c,
            3,
            Scalar::new(0.0, 255.0, 255.0, 0.0),
            -1,
            imgproc::LINE_AA,
            0,
        )?;
    }
    Ok(img)
}
