//! Scene-camera model: pinhole intrinsics K and OpenCV's (k1, k2, p1, p2, k3) distortion at a
//! calibrated resolution. Projection is our own code so the pure layers (fusion, zones,
//! ground truth in tests) need no OpenCV; a test holds it equal to `cv::projectPoints`.

use std::path::Path;

use nalgebra::Point3;

use super::diagnostic::{ConfigErrors, Diagnostic};
use super::tomlwalk::{Ctx, Table};

#[derive(Clone, Debug, PartialEq)]
pub struct CameraModel {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// OpenCV order: k1, k2, p1, p2, k3.
    pub dist: [f64; 5],
}

/// Points closer than this in front of the camera are treated as not projectable.
const NEAR_Z: f64 = 1e-3;

impl CameraModel {
    /// The authors' Tobii Pro Glasses 2 scene-camera calibration at 1920×1080 (their
    /// distortion coefficients are not published; zero here, calibrate your own pair).
    pub fn tobii_g2_1080p() -> Self {
        CameraModel {
            name: "Tobii Pro Glasses 2 scene camera (authors' calibration)".into(),
            width: 1920,
            height: 1080,
            fx: 1103.5,
            fy: 1162.8,
            cx: 921.6,
            cy: 700.4,
            dist: [0.0; 5],
        }
    }

    pub fn k(&self) -> [[f64; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }

    pub fn has_distortion(&self) -> bool {
        self.dist.iter().any(|&d| d != 0.0)
    }

    /// The same calibration at another resolution (the scene stream may be scaled).
    pub fn scaled_to(&self, width: u32, height: u32) -> Self {
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        CameraModel {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            ..self.clone()
        }
    }

    /// Apply the distortion model to normalised image coordinates.
    pub fn distort(&self, x: f64, y: f64) -> [f64; 2] {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        [
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        ]
    }

    /// Camera-frame point → pixel (OpenCV convention: integer coordinates are pixel centres).
    /// `None` behind or too close to the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<[f64; 2]> {
        // Also refuses NaN depths.
        if p.z.is_nan() || p.z <= NEAR_Z {
            return None;
        }
        let [xd, yd] = self.distort(p.x / p.z, p.y / p.z);
        Some([self.fx * xd + self.cx, self.fy * yd + self.cy])
    }

    /// Pixel → normalised undistorted coordinates (fixed-point iteration, as
    /// `cv::undistortPoints` does; converges for the mild distortion of scene cameras).
    pub fn undistort_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        let xd = (u - self.cx) / self.fx;
        let yd = (v - self.cy) / self.fy;
        if !self.has_distortion() {
            return [xd, yd];
        }
        let [k1, k2, p1, p2, k3] = self.dist;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            let nx = (xd - dx) / radial;
            let ny = (yd - dy) / radial;
            let done = (nx - x).abs() < 1e-12 && (ny - y).abs() < 1e-12;
            x = nx;
            y = ny;
            if done {
                break;
            }
        }
        [x, y]
    }

    /// Normalised gaze ([0,1]², (0,0) = top-left corner of the image) → pixel coordinates.
    /// The image's top-left corner is at (−0.5, −0.5) in pixel-centre coordinates.
    pub fn gaze_to_pixel(&self, gp: [f64; 2]) -> [f64; 2] {
        [
            gp[0] * self.width as f64 - 0.5,
            gp[1] * self.height as f64 - 0.5,
        ]
    }
    pub fn pixel_to_gaze(&self, px: [f64; 2]) -> [f64; 2] {
        [
            (px[0] + 0.5) / self.width as f64,
            (px[1] + 0.5) / self.height as f64,
        ]
    }

    pub fn from_toml_file(path: &Path) -> Result<Self, ConfigErrors> {
        let file = path.display().to_string();
        let src = crate::diagnostic::read_text(path)
            .map_err(|e| ConfigErrors::one(Diagnostic::unreadable(path, &e)))?;
        Self::from_toml_str(&file, &src)
    }

    /// `[camera]` table: width, height, fx, fy, cx, cy, optional `dist = [k1,k2,p1,p2,k3]`
    /// and `name`.
    pub fn from_toml_str(file: &str, src: &str) -> Result<Self, ConfigErrors> {
        let ctx = Ctx::new(file, src);
        let Some(doc) = ctx.parse() else {
            return Err(ctx.into_errors());
        };
        let root = Table::root(&ctx, &doc);
        let cam = match root.get("camera") {
            Some(v) => v.table().and_then(|t| {
                let c = Self::from_table(&t);
                t.finish();
                c
            }),
            None => {
                root.err("camera", "missing [camera] table");
                None
            }
        };
        root.finish();
        match cam {
            Some(c) if !ctx.has_errors() => Ok(c),
            _ => Err(ctx.into_errors()),
        }
    }

    pub(crate) fn from_table(t: &Table) -> Option<Self> {
        let name = t.opt_str("name").unwrap_or("unnamed camera").to_string();
        let dim = |key: &str| -> Option<u32> {
            let v = t.int(key)?;
            if !(16..=16384).contains(&v) {
                t.err(key, format!("{v} pixels is not a plausible image size"));
                return None;
            }
            Some(v as u32)
        };
        let width = dim("width");
        let height = dim("height");
        let positive = |key: &str| -> Option<f64> {
            let v = t.f64(key)?;
            if v <= 0.0 {
                t.err(key, "must be > 0");
                return None;
            }
            Some(v)
        };
        let fx = positive("fx");
        let fy = positive("fy");
        let cx = t.f64("cx");
        let cy = t.f64("cy");
        let dist = match t.get("dist") {
            Some(v) => v.f64_array::<5>(),
            None => Some([0.0; 5]),
        };
        Some(CameraModel {
            name,
            width: width?,
            height: height?,
            fx: fx?,
            fy: fy?,
            cx: cx?,
            cy: cy?,
            dist: dist?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let cam = CameraModel {
            dist: [-0.12, 0.05, 0.001, -0.0007, -0.01],
            ..CameraModel::tobii_g2_1080p()
        };
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.7, 0.4), (0.8, 0.5)] {
            let [xd, yd] = cam.distort(x, y);
            let [u, v] = [cam.fx * xd + cam.cx, cam.fy * yd + cam.cy];
            let [xu, yu] = cam.undistort_pixel(u, v);
            assert!(
                (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
                "({x},{y}) -> ({xu},{yu})"
            );
        }
    }

    #[test]
    fn gaze_corners_map_to_image_corners() {
        let cam = CameraModel::tobii_g2_1080p();
        assert_eq!(cam.gaze_to_pixel([0.0, 0.0]), [-0.5, -0.5]);
        assert_eq!(cam.gaze_to_pixel([1.0, 1.0]), [1919.5, 1079.5]);
        let p = [123.25, 456.75];
        let back = cam.gaze_to_pixel(cam.pixel_to_gaze(p));
        assert!((back[0] - p[0]).abs() < 1e-9 && (back[1] - p[1]).abs() < 1e-9);
    }

    #[test]
    fn camera_toml_errors_name_line_and_field() {
        let src = "[camera]\nwidth = 1920\nheight = \"tall\"\nfx = -3\nfy = 1.0\ncx = 1\ncy = 2\nzoom = 2\n";
        let e = CameraModel::from_toml_str("cam.toml", src).unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("cam.toml:3:10: camera.height: expected an integer"),
            "{s}"
        );
        assert!(s.contains("cam.toml:4:6: camera.fx: must be > 0"), "{s}");
        assert!(
            s.contains("cam.toml:8:1: camera.zoom: unknown key 'zoom' in [camera]"),
            "{s}"
        );
    }
}
