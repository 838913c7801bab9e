//! Synthetic stages for tests, benches and simulators: where the end-effector plate, the
//! table card and the user's head are, in the robot base frame (x toward the user, z up),
//! with the user facing the robot (`UserFrame::FACING_ROBOT`).

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::scene::look_at;
use crate::interface::RigidGroup;

/// A print facing the user (its +z toward base +x), right-reading for them: print x = base
/// +y (the user's right), print y = up.
pub fn facing_user(centre: Point3<f64>) -> Isometry3<f64> {
    frame(centre, Vector3::y(), Vector3::z(), Vector3::x())
}

/// A print lying on the table, readable by the user: print x = base +y, print y = away from
/// the user (base −x), print z = up.
pub fn on_table(centre: Point3<f64>) -> Isometry3<f64> {
    frame(centre, Vector3::y(), -Vector3::x(), Vector3::z())
}

fn frame(c: Point3<f64>, x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> Isometry3<f64> {
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(c.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Poses of the interface groups and the scene camera.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Stage {
    /// world_T_anchor of the end-effector plate group (anchor: its top-left marker).
    pub plate: Isometry3<f64>,
    /// world_T_anchor of the table card group.
    pub table: Isometry3<f64>,
    /// world_T_cam (OpenCV camera axes).
    pub camera: Isometry3<f64>,
}

/// Plate anchor (marker 0) relative to the plate centre in the default layouts.
const PLATE_ANCHOR: Vector3<f64> = Vector3::new(-0.060, 0.060, 0.0);
/// Table card anchor (marker 10) relative to the card centre.
const TABLE_ANCHOR: Vector3<f64> = Vector3::new(-0.100, 0.0, 0.0);

impl Stage {
    /// The user ~0.55 m in front of the plate, looking at it from slightly above.
    pub fn looking_at_plate() -> Self {
        Self::with_eye(Point3::new(0.95, 0.02, 0.50), Point3::new(0.42, 0.0, 0.36))
    }

    /// The user looking down at the card on the table.
    pub fn looking_at_table() -> Self {
        Self::with_eye(Point3::new(0.95, 0.02, 0.50), Point3::new(0.60, 0.0, 0.0))
    }

    pub fn with_eye(eye: Point3<f64>, target: Point3<f64>) -> Self {
        let plate_c = Point3::new(0.42, 0.0, 0.36);
        let table_c = Point3::new(0.62, 0.0, 0.0);
        let plate = facing_user(plate_c)
            * Isometry3::translation(PLATE_ANCHOR.x, PLATE_ANCHOR.y, PLATE_ANCHOR.z);
        let table = on_table(table_c)
            * Isometry3::translation(TABLE_ANCHOR.x, TABLE_ANCHOR.y, TABLE_ANCHOR.z);
        Stage {
            plate,
            table,
            camera: look_at(eye, target, Vector3::z()),
        }
    }

    /// (anchor, pose) pairs for `InterfaceArt::scene` / `Placed` with the default layouts
    /// (plate anchored on marker 0, table card on marker 10), far group first.
    pub fn poses(&self) -> [(u32, Isometry3<f64>); 2] {
        [(10, self.table), (0, self.plate)]
    }

    /// The same places for any layout: the first rigid group's centre goes where the plate
    /// centre is, the second's on the table card's spot, further ones on the table beside
    /// it (0.25 m apart). Far groups first.
    pub fn poses_for(&self, layout: &[RigidGroup]) -> Vec<(u32, Isometry3<f64>)> {
        let plate_c =
            self.plate * Isometry3::translation(-PLATE_ANCHOR.x, -PLATE_ANCHOR.y, -PLATE_ANCHOR.z);
        let table_c =
            self.table * Isometry3::translation(-TABLE_ANCHOR.x, -TABLE_ANCHOR.y, -TABLE_ANCHOR.z);
        let mut out = vec![];
        for (k, g) in layout.iter().enumerate() {
            let spot = match k {
                0 => plate_c,
                1 => table_c,
                _ => Isometry3::translation(0.0, 0.25 * (k as f64 - 1.0), 0.0) * table_c,
            };
            out.push((g.anchor, spot * super::art::group_centre(g).inverse()));
        }
        out.reverse();
        out
    }

    /// A random plausible view: head anywhere in a 20 cm box, looking at a point near the
    /// plate or the card, the plate turned up to ±25° about its vertical and ±15° about its
    /// horizontal axis.
    pub fn random(seed: u64) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let eye = Point3::new(
            r.random_range(0.80..1.00),
            r.random_range(-0.10..0.10),
            r.random_range(0.40..0.60),
        );
        let on_plate = r.random_bool(0.7);
        let target = if on_plate {
            Point3::new(
                0.42,
                r.random_range(-0.05..0.05),
                r.random_range(0.28..0.40),
            )
        } else {
            Point3::new(
                0.55,
                r.random_range(-0.05..0.05),
                r.random_range(0.10..0.25),
            )
        };
        let mut s = Self::with_eye(eye, target);
        let yaw = r.random_range(-25f64..25.0).to_radians();
        let pitch = r.random_range(-15f64..15.0).to_radians();
        let c = Point3::new(0.42, 0.0, 0.36);
        let turn = Isometry3::translation(c.x, c.y, c.z)
            * Isometry3::rotation(Vector3::z() * yaw)
            * Isometry3::rotation(Vector3::y() * pitch)
            * Isometry3::translation(-c.x, -c.y, -c.z);
        s.plate = turn * s.plate;
        s
    }

    /// Smooth head motion at time `t` (s): ±3 cm sway, ±4° nod, as when sitting still.
    pub fn head_motion(t: f64) -> Self {
        let w = std::f64::consts::TAU;
        let eye = Point3::new(
            0.95 + 0.01 * (w * 0.13 * t).sin(),
            0.03 * (w * 0.21 * t).sin(),
            0.50 + 0.02 * (w * 0.17 * t).cos(),
        );
        let target = Point3::new(
            0.42,
            0.03 * (w * 0.11 * t).sin(),
            0.30 + 0.04 * (w * 0.23 * t).sin(),
        );
        Self::with_eye(eye, target)
    }
}
