//! Synthetic scene renderer: textured planes placed in 3-D, seen through the scene-camera
//! model (K and distortion) as a 1920×1080 BGR frame, with optional lighting change, blur
//! and sensor noise — deterministic from a seed.
//!
//! Each plane is drawn by an exact inverse mapping limited to its bounding box in the image:
//! for every pixel the undistorted viewing ray (from a precomputed grid, interpolated) meets
//! the plane at a texture coordinate (a homography), and `cv::remap` samples the texture
//! there. Planes are drawn in list order: later planes cover earlier ones.

use std::sync::Arc;

use anyhow::{ensure, Result};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use opencv::core::{self, Mat, Rect, Scalar, Size, CV_32FC1, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::interface::CameraModel;

/// A BGR u8 image with its mip pyramid (so far-away planes are not aliased).
pub struct Texture {
    levels: Vec<Mat>,
}

impl Texture {
    pub fn new(image: Mat) -> Result<Self> {
        ensure!(image.typ() == CV_8UC3, "textures are BGR u8");
        ensure!(image.cols() >= 2 && image.rows() >= 2, "texture too small");
        let mut levels = vec![image];
        loop {
            let last = levels.last().unwrap();
            if last.cols() < 16 || last.rows() < 16 {
                break;
            }
            let mut down = Mat::default();
            imgproc::pyr_down(last, &mut down, Size::default(), core::BORDER_REPLICATE)?;
            levels.push(down);
        }
        Ok(Texture { levels })
    }
    pub fn image(&self) -> &Mat {
        &self.levels[0]
    }
    pub fn size(&self) -> (i32, i32) {
        (self.levels[0].cols(), self.levels[0].rows())
    }
}

/// A flat printed thing: centred at `pose` (world_T_plane), spanning `size_m` along its x and
/// y axes, visible from its +z side. Texture row 0 is the plane's +y edge.
#[derive(Clone)]
pub struct Plane {
    pub pose: Isometry3<f64>,
    pub size_m: [f64; 2],
    pub texture: Arc<Texture>,
}

#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Background {
    Flat([u8; 3]),
    /// Random grey shapes (edges and corners for the detector to reject), from the seed.
    Clutter {
        seed: u64,
    },
}

#[derive(Clone)]
pub struct Scene {
    pub planes: Vec<Plane>,
    pub background: Background,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            planes: vec![],
            background: Background::Flat([128, 128, 128]),
        }
    }
}

/// Image degradations, applied in the order light → blur → noise.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RenderOpts {
    /// Brightness scale and offset (lighting change).
    pub gain: f64,
    pub bias: f64,
    /// Left-to-right illumination ramp: gain goes from 1 − g/2 to 1 + g/2 across the image.
    pub gradient: f64,
    /// Gaussian blur σ in pixels (defocus / motion); 0 = none.
    pub blur_sigma_px: f64,
    /// Additive Gaussian noise σ in grey levels; 0 = none.
    pub noise_sigma: f64,
    pub seed: u64,
}

impl Default for RenderOpts {
    fn default() -> Self {
        RenderOpts {
            gain: 1.0,
            bias: 0.0,
            gradient: 0.0,
            blur_sigma_px: 0.0,
            noise_sigma: 0.0,
            seed: 0,
        }
    }
}

/// Grid spacing of the precomputed undistortion (pixels); distortion is smooth at this scale.
const GRID: usize = 8;

/// Keeps per-camera precomputation (undistortion grid, background, lighting ramp) between
/// frames.
pub struct Renderer {
    cam: CameraModel,
    gw: usize,
    grid: Vec<[f64; 2]>,
    background: Option<(Background, Mat)>,
    ramp: Option<(f64, Mat)>,
    noise: Option<(f64, Mat)>,
}

/// Extra rows and columns of the noise field, so windows can start anywhere in it.
const NOISE_PAD: i32 = 64;

/// Camera pose looking from `eye` at `target` (OpenCV camera axes: x right, y down, z
/// forward), as world_T_cam.
pub fn look_at(eye: Point3<f64>, target: Point3<f64>, up: Vector3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x = z.cross(&up).normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(eye.coords.into(), UnitQuaternion::from_rotation_matrix(&r))
}

/// One-off render (builds a [`Renderer`]; keep one for repeated frames).
pub fn render(
    scene: &Scene,
    cam: &CameraModel,
    world_t_cam: &Isometry3<f64>,
    opts: &RenderOpts,
) -> Result<Mat> {
    Renderer::new(cam).render(scene, world_t_cam, opts)
}

impl Renderer {
    pub fn new(cam: &CameraModel) -> Self {
        let gw = (cam.width as usize).div_ceil(GRID) + 2;
        let gh = (cam.height as usize).div_ceil(GRID) + 2;
        let mut grid = Vec::with_capacity(gw * gh);
        for j in 0..gh {
            for i in 0..gw {
                grid.push(cam.undistort_pixel((i * GRID) as f64, (j * GRID) as f64));
            }
        }
        Renderer {
            cam: cam.clone(),
            gw,
            grid,
            background: None,
            ramp: None,
            noise: None,
        }
    }

    pub fn camera(&self) -> &CameraModel {
        &self.cam
    }

    /// Undistorted normalised ray for a pixel, bilinear on the grid.
    fn ray(&self, u: usize, v: usize) -> [f64; 2] {
        let (i, fi) = (u / GRID, (u % GRID) as f64 / GRID as f64);
        let (j, fj) = (v / GRID, (v % GRID) as f64 / GRID as f64);
        let g = |a: usize, b: usize| self.grid[b * self.gw + a];
        let (p00, p10, p01, p11) = (g(i, j), g(i + 1, j), g(i, j + 1), g(i + 1, j + 1));
        let mut r = [0.0; 2];
        for k in 0..2 {
            let top = p00[k] + (p10[k] - p00[k]) * fi;
            let bot = p01[k] + (p11[k] - p01[k]) * fi;
            r[k] = top + (bot - top) * fj;
        }
        r
    }

    pub fn render(
        &mut self,
        scene: &Scene,
        world_t_cam: &Isometry3<f64>,
        opts: &RenderOpts,
    ) -> Result<Mat> {
        let mut frame = self.background(scene.background)?;
        let cam_t_world = world_t_cam.inverse();
        for plane in &scene.planes {
            self.draw_plane(&mut frame, &(cam_t_world * plane.pose), plane)?;
        }
        self.post(&mut frame, opts)?;
        Ok(frame)
    }

    fn background(&mut self, bg: Background) -> Result<Mat> {
        if let Some((b, m)) = &self.background {
            if *b == bg {
                return Ok(m.try_clone()?);
            }
        }
        let (w, h) = (self.cam.width as i32, self.cam.height as i32);
        let m = match bg {
            Background::Flat([b, g, r]) => Mat::new_rows_cols_with_default(
                h,
                w,
                CV_8UC3,
                Scalar::new(b as f64, g as f64, r as f64, 0.0),
            )?,
            Background::Clutter { seed } => clutter(w, h, seed)?,
        };
        self.background = Some((bg, m.try_clone()?));
        Ok(m)
    }

    fn draw_plane(
        &self,
        frame: &mut Mat,
        cam_t_plane: &Isometry3<f64>,
        plane: &Plane,
    ) -> Result<()> {
        let r = cam_t_plane.rotation.to_rotation_matrix();
        let t = cam_t_plane.translation.vector;
        let normal = r.matrix().column(2).into_owned();
        if normal.dot(&t) >= 0.0 {
            return Ok(()); // seen from behind (or edge-on)
        }
        let [w_m, h_m] = plane.size_m;
        // Bounding box from the outline, sampled densely enough to follow the distortion.
        let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        let mut any_in_front = false;
        let mut all_in_front = true;
        const N: usize = 16;
        for k in 0..4 * N {
            let s = (k % N) as f64 / N as f64;
            let (x, y) = match k / N {
                0 => (-0.5 + s, 0.5),
                1 => (0.5, 0.5 - s),
                2 => (0.5 - s, -0.5),
                _ => (-0.5, -0.5 + s),
            };
            let p = cam_t_plane * Point3::new(x * w_m, y * h_m, 0.0);
            match self.cam.project(&p) {
                Some([u, v]) => {
                    any_in_front = true;
                    u0 = u0.min(u);
                    v0 = v0.min(v);
                    u1 = u1.max(u);
                    v1 = v1.max(v);
                }
                None => all_in_front = false,
            }
        }
        if !any_in_front {
            return Ok(());
        }
        let (wi, hi) = (self.cam.width as f64, self.cam.height as f64);
        if !all_in_front {
            (u0, v0, u1, v1) = (0.0, 0.0, wi - 1.0, hi - 1.0);
        }
        let x0 = (u0.floor() - 2.0).clamp(0.0, wi - 1.0) as i32;
        let y0 = (v0.floor() - 2.0).clamp(0.0, hi - 1.0) as i32;
        let x1 = (u1.ceil() + 2.0).clamp(0.0, wi - 1.0) as i32;
        let y1 = (v1.ceil() + 2.0).clamp(0.0, hi - 1.0) as i32;
        if x1 <= x0 || y1 <= y0 {
            return Ok(());
        }
        let roi = Rect::new(x0, y0, x1 - x0 + 1, y1 - y0 + 1);

        // Mip level: texels per image pixel near 1..2 at the plane's distance.
        let (tw0, _) = plane.texture.size();
        let texel_per_m = tw0 as f64 / w_m;
        let px_per_m = self.cam.fx.min(self.cam.fy) / t.z.max(1e-3);
        let ratio = texel_per_m / px_per_m;
        let level = (ratio.max(1.0).log2().floor() as usize).min(plane.texture.levels.len() - 1);
        let tex = &plane.texture.levels[level];
        let (tw, th) = (tex.cols() as f64, tex.rows() as f64);

        // Ray (xn, yn, 1) → plane (s, t): inverse of [r0 r1 t]; then plane → texel.
        let m = Matrix3::from_columns(&[
            r.matrix().column(0).into_owned(),
            r.matrix().column(1).into_owned(),
            t,
        ]);
        let Some(minv) = m.try_inverse() else {
            return Ok(());
        };
        let to_tex = Matrix3::new(
            tw / w_m,
            0.0,
            tw / 2.0 - 0.5,
            0.0,
            -th / h_m,
            th / 2.0 - 0.5,
            0.0,
            0.0,
            1.0,
        );
        let a = to_tex * minv;

        if !self.cam.has_distortion() {
            // Pinhole: ROI pixel → texel is one homography; warpPerspective does it in SIMD.
            // Safe only where every ray meets the plane in front (w > 0 at the ROI's corners,
            // hence everywhere in it, w being linear in the pixel).
            let kinv_roi = Matrix3::new(
                1.0 / self.cam.fx,
                0.0,
                (x0 as f64 - self.cam.cx) / self.cam.fx,
                0.0,
                1.0 / self.cam.fy,
                (y0 as f64 - self.cam.cy) / self.cam.fy,
                0.0,
                0.0,
                1.0,
            );
            let h = a * kinv_roi;
            let (rw, rh) = ((roi.width - 1) as f64, (roi.height - 1) as f64);
            let in_front = [(0.0, 0.0), (rw, 0.0), (0.0, rh), (rw, rh)]
                .iter()
                .all(|&(u, v)| h[(2, 0)] * u + h[(2, 1)] * v + h[(2, 2)] > 0.0);
            if in_front {
                let m = Mat::from_slice_2d(&[
                    [h[(0, 0)], h[(0, 1)], h[(0, 2)]],
                    [h[(1, 0)], h[(1, 1)], h[(1, 2)]],
                    [h[(2, 0)], h[(2, 1)], h[(2, 2)]],
                ])?;
                let mut dst = frame.roi_mut(roi)?;
                imgproc::warp_perspective(
                    tex,
                    &mut dst,
                    &m,
                    Size::new(roi.width, roi.height),
                    imgproc::INTER_LINEAR | imgproc::WARP_INVERSE_MAP,
                    core::BORDER_TRANSPARENT,
                    Scalar::default(),
                )?;
                return Ok(());
            }
        }

        let mut mapx =
            Mat::new_rows_cols_with_default(roi.height, roi.width, CV_32FC1, Scalar::all(-10.0))?;
        let mut mapy =
            Mat::new_rows_cols_with_default(roi.height, roi.width, CV_32FC1, Scalar::all(-10.0))?;
        {
            let mx = mapx.data_typed_mut::<f32>()?;
            let my = mapy.data_typed_mut::<f32>()?;
            let rw = roi.width as usize;
            for j in 0..roi.height as usize {
                for i in 0..rw {
                    let [xn, yn] = self.ray(x0 as usize + i, y0 as usize + j);
                    let c = a[(2, 0)] * xn + a[(2, 1)] * yn + a[(2, 2)];
                    if c <= 0.0 {
                        continue;
                    }
                    let u = (a[(0, 0)] * xn + a[(0, 1)] * yn + a[(0, 2)]) / c;
                    let v = (a[(1, 0)] * xn + a[(1, 1)] * yn + a[(1, 2)]) / c;
                    if u > -1.0 && v > -1.0 && u < tw && v < th {
                        mx[j * rw + i] = u as f32;
                        my[j * rw + i] = v as f32;
                    }
                }
            }
        }
        let mut dst = frame.roi_mut(roi)?;
        imgproc::remap(
            tex,
            &mut dst,
            &mapx,
            &mapy,
            imgproc::INTER_LINEAR,
            core::BORDER_TRANSPARENT,
            Scalar::default(),
        )?;
        Ok(())
    }

    fn post(&mut self, frame: &mut Mat, o: &RenderOpts) -> Result<()> {
        if o.gain != 1.0 || o.bias != 0.0 {
            let mut out = Mat::default();
            frame.convert_to(&mut out, -1, o.gain, o.bias)?;
            *frame = out;
        }
        if o.gradient != 0.0 {
            let ramp = self.ramp(o.gradient)?;
            let mut out = Mat::default();
            core::multiply(frame, ramp, &mut out, 1.0 / 128.0, -1)?;
            *frame = out;
        }
        if o.blur_sigma_px > 0.0 {
            let mut out = Mat::default();
            imgproc::gaussian_blur(
                frame,
                &mut out,
                Size::default(),
                o.blur_sigma_px,
                o.blur_sigma_px,
                core::BORDER_REPLICATE,
            )?;
            *frame = out;
        }
        if o.noise_sigma > 0.0 {
            // A window of a pre-drawn noise field at a seed-chosen offset: as random frame to
            // frame as a fresh draw for the detector's purposes, and ~10× cheaper.
            let (w, h) = (frame.cols(), frame.rows());
            let field = self.noise_field(o.noise_sigma, w, h)?;
            let mut r = ChaCha8Rng::seed_from_u64(o.seed);
            let (dx, dy) = (r.random_range(0..NOISE_PAD), r.random_range(0..NOISE_PAD));
            let window = Mat::roi(field, Rect::new(dx, dy, w, h))?;
            let mut out = Mat::default();
            core::add(frame, &window, &mut out, &core::no_array(), core::CV_8U)?;
            *frame = out;
        }
        Ok(())
    }

    fn noise_field(&mut self, sigma: f64, w: i32, h: i32) -> Result<&Mat> {
        if self.noise.as_ref().is_none_or(|(s, _)| *s != sigma) {
            let mut field = Mat::new_rows_cols_with_default(
                h + NOISE_PAD,
                w + NOISE_PAD,
                core::CV_16SC3,
                Scalar::all(0.0),
            )?;
            let mut rng = core::RNG::new(0x5eed_0f00_15e0)?;
            rng.fill(
                &mut field,
                core::RNG_NORMAL,
                &Scalar::all(0.0),
                &Scalar::all(sigma),
                false,
            )?;
            self.noise = Some((sigma, field));
        }
        Ok(&self.noise.as_ref().unwrap().1)
    }

    /// Illumination ramp as u8 gains scaled by 128 (128 = ×1), cached per strength.
    fn ramp(&mut self, g: f64) -> Result<&Mat> {
        if self.ramp.as_ref().is_none_or(|(k, _)| *k != g) {
            let (w, h) = (self.cam.width as i32, self.cam.height as i32);
            let mut row = Mat::new_rows_cols_with_default(1, w, CV_8UC3, Scalar::all(0.0))?;
            {
                let d = row.data_bytes_mut()?;
                for x in 0..w as usize {
                    let gain = 1.0 + g * (x as f64 / (w - 1) as f64 - 0.5);
                    let q = (gain * 128.0).round().clamp(0.0, 255.0) as u8;
                    d[3 * x..3 * x + 3].fill(q);
                }
            }
            let full = core::repeat(&row, h, 1)?;
            self.ramp = Some((g, full));
        }
        Ok(&self.ramp.as_ref().unwrap().1)
    }
}

/// A cluttered grey background: a soft vertical shade plus rectangles, bars and discs.
fn clutter(w: i32, h: i32, seed: u64) -> Result<Mat> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut m = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0))?;
    let bands = 12;
    for b in 0..bands {
        let g = 95.0 + 60.0 * (b as f64 / bands as f64);
        let y = b * h / bands;
        imgproc::rectangle(
            &mut m,
            Rect::new(0, y, w, h / bands + 1),
            Scalar::new(g, g + 4.0, g + 8.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )?;
    }
    for _ in 0..40 {
        let g = rng.random_range(30.0..230.0);
        let color = Scalar::new(
            g,
            g * rng.random_range(0.8..1.2),
            g * rng.random_range(0.8..1.2),
            0.0,
        );
        let x = rng.random_range(0..w);
        let y = rng.random_range(0..h);
        match rng.random_range(0..3) {
            0 => {
                let r = Rect::new(x, y, rng.random_range(20..260), rng.random_range(20..200));
                imgproc::rectangle(&mut m, r, color, -1, imgproc::LINE_AA, 0)?;
            }
            1 => {
                let p2 = core::Point::new(
                    x + rng.random_range(-300..300),
                    y + rng.random_range(-300..300),
                );
                let th = rng.random_range(2..14);
                imgproc::line(
                    &mut m,
                    core::Point::new(x, y),
                    p2,
                    color,
                    th,
                    imgproc::LINE_AA,
                    0,
                )?;
            }
            _ => {
                let r = rng.random_range(8..90);
                imgproc::circle(
                    &mut m,
                    core::Point::new(x, y),
                    r,
                    color,
                    -1,
                    imgproc::LINE_AA,
                    0,
                )?;
            }
        }
    }
    Ok(m)
}
