//! The simulated glasses' scene camera: each frame renders what the seated user sees from
//! their current head pose — the stencil and blocks on the table, the D-GUI plate on the
//! end effector wherever the robot has put it, the button card on the table. Optionally
//! saves a few frames with the true zones and the gaze point drawn on them.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use nalgebra::{Isometry3, Point3, Vector3};
use opencv::core::{Mat, Point, Scalar, Vector, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;

use super::scoring::Stencil;
use super::table::{plate_centre, EYE};
use super::user::{group_poses, UserShared};
use crate::interface::{CameraModel, Interface, RigidGroup};
use crate::render::art::{InterfaceArt, Placed};
use crate::render::scene::{look_at, Background, Plane, RenderOpts, Renderer, Scene, Texture};
use crate::render::synth::on_table;
use crate::sim::glasses::{FrameProducer, SimTime};
use crate::sim::panda::view::WorldView;
use crate::sim::panda::world::BLOCK_SIZE;

/// Saving annotated frames: every `every_s` seconds of session, at most `max`.
pub struct OverlayOpts {
    pub dir: PathBuf,
    pub every_s: f64,
    pub max: usize,
}

pub struct SceneCamera {
    sim: Arc<dyn WorldView>,
    iface: Interface,
    art: InterfaceArt,
    layout: Vec<RigidGroup>,
    renderer: Renderer,
    cam: CameraModel,
    shared: Arc<UserShared>,
    stencil: Plane,
    block_tex: Vec<Arc<Texture>>,
    opts: RenderOpts,
    overlay: Option<OverlayOpts>,
    saved: usize,
    next_save_us: u64,
    next_card_save_us: u64,
    card_since: Option<u64>,
}

fn solid(bgr: [f64; 3]) -> anyhow::Result<Texture> {
    let m =
        Mat::new_rows_cols_with_default(8, 8, CV_8UC3, Scalar::new(bgr[0], bgr[1], bgr[2], 0.0))?;
    Texture::new(m)
}

/// The stencil sheet seen from above: white, its squares outlined (1 px per mm).
fn stencil_plane(s: &Stencil) -> anyhow::Result<Plane> {
    let o = s.outline;
    // Print x = base +y, print y = base −x (readable by the user); row 0 is print +y.
    let (cols, rows) = ((o.h * 1000.0) as i32, (o.w * 1000.0) as i32);
    let mut m = Mat::new_rows_cols_with_default(rows, cols, CV_8UC3, Scalar::all(245.0))?;
    for q in &s.squares {
        let px = q.cy - o.cy;
        let py = -(q.cx - o.cx);
        let c = ((px + o.h / 2.0) * 1000.0) as i32;
        let r = ((o.w / 2.0 - py) * 1000.0) as i32;
        let half = (q.w * 500.0) as i32;
        imgproc::rectangle(
            &mut m,
            opencv::core::Rect::new(c - half, r - half, 2 * half, 2 * half),
            Scalar::new(60.0, 60.0, 200.0, 0.0),
            3,
            imgproc::LINE_8,
            0,
        )?;
    }
    Ok(Plane {
        pose: on_table(Point3::new(o.cx, o.cy, 0.0005)),
        size_m: [o.h, o.w],
        texture: Arc::new(Texture::new(m)?),
    })
}

pub struct CameraSetup {
    pub sim: Arc<dyn WorldView>,
    pub iface: Interface,
    pub cam: CameraModel,
    pub stencil: Stencil,
    pub shared: Arc<UserShared>,
    pub overlay: Option<OverlayOpts>,
    /// Sensor noise σ (grey levels).
    pub noise: f64,
    pub seed: u64,
}

impl SceneCamera {
    pub fn new(s: CameraSetup) -> anyhow::Result<SceneCamera> {
        let art = InterfaceArt::new(&s.iface)?;
        let layout = art.layout().to_vec();
        if let Some(o) = &s.overlay {
            std::fs::create_dir_all(&o.dir)
                .with_context(|| format!("creating {}", o.dir.display()))?;
        }
        Ok(SceneCamera {
            sim: s.sim,
            art,
            layout,
            renderer: Renderer::new(&s.cam),
            cam: s.cam,
            shared: s.shared,
            stencil: stencil_plane(&s.stencil)?,
            block_tex: vec![
                Arc::new(solid([40.0, 40.0, 200.0])?),
                Arc::new(solid([200.0, 90.0, 30.0])?),
            ],
            opts: RenderOpts {
                noise_sigma: s.noise,
                seed: s.seed,
                ..RenderOpts::default()
            },
            overlay: s.overlay,
            saved: 0,
            next_save_us: 0,
            next_card_save_us: 0,
            card_since: None,
            iface: s.iface,
        })
    }

    fn save_overlay(
        &mut self,
        image: &Mat,
        t: SimTime,
        head: &Isometry3<f64>,
        poses: &[(u32, Isometry3<f64>)],
    ) -> anyhow::Result<()> {
        let Some(o) = &self.overlay else {
            return Ok(());
        };
        // Every few seconds, and now and then while a table button is being pressed.
        let on_card = self
            .shared
            .on_card
            .load(std::sync::atomic::Ordering::Relaxed);
        if !on_card {
            self.card_since = None;
        } else if self.card_since.is_none() {
            self.card_since = Some(t.elapsed_us);
        }
        // Once the head has turned to the card.
        let card = self.card_since.is_some_and(|s| t.elapsed_us >= s + 600_000)
            && t.elapsed_us >= self.next_card_save_us;
        if self.saved >= o.max || (t.elapsed_us < self.next_save_us && !card) {
            return Ok(());
        }
        if card {
            self.next_card_save_us = t.elapsed_us + (3.0 * o.every_s * 1e6) as u64;
        }
        let Some(start) = *self
            .shared
            .started_us
            .lock()
            .unwrap_or_else(|e| e.into_inner())
        else {
            return Ok(());
        };
        self.next_save_us = t.elapsed_us.max(start) + (o.every_s * 1e6) as u64;
        let mut img = image.clone();
        let placed = Placed {
            iface: &self.iface,
            layout: &self.layout,
            poses,
        };
        for i in 0..self.iface.buttons.len() {
            if let Some(poly) = placed.zone_polygon(&self.cam, head, i) {
                let pts: Vector<Point> = poly
                    .iter()
                    .map(|p| Point::new(p[0].round() as i32, p[1].round() as i32))
                    .collect();
                let mut v = Vector::<Vector<Point>>::new();
                v.push(pts);
                imgproc::polylines(
                    &mut img,
                    &v,
                    true,
                    Scalar::new(0.0, 200.0, 0.0, 0.0),
                    2,
                    imgproc::LINE_AA,
                    0,
                )?;
            }
        }
        if let Some(g) = self.shared.gaze_at(t.elapsed_us) {
            let px = self.cam.gaze_to_pixel(g);
            let c = Point::new(px[0].round() as i32, px[1].round() as i32);
            imgproc::circle(
                &mut img,
                c,
                10,
                Scalar::new(0.0, 0.0, 255.0, 0.0),
                2,
                imgproc::LINE_AA,
                0,
            )?;
        }
        let step = self
            .shared
            .step
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .map(|s| match s.block() {
                Some(b) => format!("block {}: {}", b + 1, s.name()),
                None => s.name().to_string(),
            })
            .unwrap_or_default();
        let label = format!(
            "t = {:.1} s  {step}",
            t.elapsed_us.saturating_sub(start) as f64 * 1e-6
        );
        imgproc::put_text(
            &mut img,
            &label,
            Point::new(12, 28),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.7,
            Scalar::new(0.0, 0.0, 0.0, 0.0),
            2,
            imgproc::LINE_AA,
            false,
        )?;
        let path = o.dir.join(format!("frame_{:03}.png", self.saved));
        opencv::imgcodecs::imwrite(
            path.display().to_string().as_str(),
            &img,
            &Vector::<i32>::new(),
        )
        .with_context(|| format!("writing {}", path.display()))?;
        self.saved += 1;
        Ok(())
    }
}

impl FrameProducer for SceneCamera {
    fn render(&mut self, _index: u64, t: SimTime, image: &mut Mat) -> anyhow::Result<()> {
        let w = self.sim.world();
        let head = self.shared.head_at(t.elapsed_us).unwrap_or_else(|| {
            let p = plate_centre(&w.hand_tcp).translation.vector;
            look_at(Point3::from(EYE), Point3::from(p), Vector3::z())
        });
        let poses = group_poses(&self.layout, &w.hand_tcp);
        let mut scene = Scene {
            planes: vec![self.stencil.clone()],
            background: Background::Flat([120, 125, 130]),
        };
        for (i, b) in w.blocks.iter().enumerate() {
            let top = b.pose * Point3::new(0.0, 0.0, BLOCK_SIZE / 2.0);
            let r = b.pose.rotation * on_table(Point3::origin()).rotation;
            scene.planes.push(Plane {
                pose: Isometry3::from_parts(top.coords.into(), r),
                size_m: [BLOCK_SIZE, BLOCK_SIZE],
                texture: self.block_tex[i % self.block_tex.len()].clone(),
            });
        }
        for (a, p) in &poses {
            self.art.place(&mut scene, *a, p);
        }
        let frame = self.renderer.render(&scene, &head, &self.opts)?;
        frame.copy_to(image)?;
        self.save_overlay(&frame, t, &head, &poses)?;
        Ok(())
    }
}
