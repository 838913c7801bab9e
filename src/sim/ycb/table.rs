//! Where things are on the simulated bench, in the robot base frame (x toward the user,
//! z up, table surface at z = 0): the start row of blocks, the stencil, the table card with
//! the gripper/arm/pause buttons, the D-GUI plate on the end effector, the user's head.

use nalgebra::{Isometry3, Point3, Vector3};

use super::scoring::Stencil;
use crate::render::synth::{facing_user, on_table};
use crate::sim::panda::world::BLOCK_SIZE;

/// Start pose: the Franka Hand pointing down, TCP at about (0.5, 0, 0.12).
pub const START_Q: [f64; 7] = [
    0.0,
    0.222066,
    0.0,
    -2.401129,
    0.0,
    2.623196,
    core::f64::consts::FRAC_PI_4,
];

pub const TABLE_Z: f64 = 0.0;
/// The stencil sheet's centre (its 2 × 4 squares are 7 cm apart, 3 cm each).
pub const STENCIL_CENTRE: [f64; 2] = [0.50, 0.06];
/// The start row: blocks 3 cm apart along x at this y, centred on x = 0.5.
pub const START_ROW_Y: f64 = -0.10;
const START_ROW_PITCH: f64 = 0.03;

/// Cage of the generated configuration: the 40 × 30 × 20 cm box of the paper over the work
/// area, with the floor lowered so the TCP can reach a 2 cm block lying on the table.
pub const CAGE_MIN: [f64; 3] = [0.30, -0.15, 0.005];
pub const CAGE_MAX: [f64; 3] = [0.70, 0.15, 0.23];

/// TCP heights the user aims for: carrying (a held block clears the others), grasping
/// (pads around a block's centre), releasing (the held block's bottom ~5 mm over the table).
pub const TRAVEL_Z: f64 = 0.065;
pub const GRASP_Z: f64 = 0.013;
pub const RELEASE_CLEARANCE: f64 = 0.005;

/// Table card centre (between the user and the cage, on the table).
pub const CARD_CENTRE: [f64; 3] = [0.80, 0.0, 0.0];
/// The plate centre relative to the hand TCP (base frame axes; the plate stays upright,
/// facing the user, above and in front of the fingers as a printed plate on the flange).
pub const PLATE_OFFSET: [f64; 3] = [0.05, 0.0, 0.19];
/// The seated user's eyes (~50 cm from the end effector).
pub const EYE: [f64; 3] = [1.02, 0.0, 0.40];

pub fn start_row(n: usize) -> Vec<[f64; 3]> {
    let x0 = 0.5 - START_ROW_PITCH * (n.saturating_sub(1)) as f64 / 2.0;
    (0..n)
        .map(|i| {
            [
                x0 + START_ROW_PITCH * i as f64,
                START_ROW_Y,
                TABLE_Z + BLOCK_SIZE / 2.0,
            ]
        })
        .collect()
}

pub fn stencil() -> Stencil {
    Stencil::standard(STENCIL_CENTRE[0], STENCIL_CENTRE[1])
}

/// world_T_plate-centre for the hand TCP at `tcp`. Rotation is locked by the servo, so
/// only the TCP position matters.
pub fn plate_centre(tcp: &Isometry3<f64>) -> Isometry3<f64> {
    let p = tcp.translation.vector + Vector3::from(PLATE_OFFSET);
    facing_user(Point3::from(p))
}

pub fn card_centre() -> Isometry3<f64> {
    on_table(Point3::from(CARD_CENTRE))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::kinematics::{forward, franka_hand_tcp};

    #[test]
    fn start_pose_points_the_hand_down_inside_the_cage() {
        let tcp = forward(&START_Q, &franka_hand_tcp());
        let p = tcp.translation.vector;
        assert!((p - Vector3::new(0.5, 0.0, 0.12)).norm() < 0.005, "{p:?}");
        let z = tcp.rotation * Vector3::z();
        assert!(z.z < -0.999, "approach axis {z:?}");
        for k in 0..3 {
            assert!(p[k] > CAGE_MIN[k] && p[k] < CAGE_MAX[k]);
        }
    }

    #[test]
    fn blocks_and_stencil_lie_inside_the_cage() {
        let s = stencil();
        for b in start_row(8) {
            assert!(b[0] > CAGE_MIN[0] && b[0] < CAGE_MAX[0]);
            assert!(b[1] > CAGE_MIN[1] && b[1] < CAGE_MAX[1]);
            // An unmoved block is entirely off the stencil.
            assert!((b[1] - s.outline.cy).abs() > s.outline.h / 2.0 + BLOCK_SIZE);
        }
        for q in &s.squares {
            assert!(q.cx > CAGE_MIN[0] && q.cx < CAGE_MAX[0]);
            assert!(q.cy > CAGE_MIN[1] && q.cy < CAGE_MAX[1]);
        }
        const { assert!(GRASP_Z > CAGE_MIN[2] && TRAVEL_Z < CAGE_MAX[2]) };
    }
}

#[cfg(test)]
mod grasp_tests {
    use super::*;
    use crate::sim::panda::world::World;
    use dgui_rt::kinematics::{forward, franka_hand_tcp};
    use nalgebra::Translation3;

    #[test]
    fn the_start_orientation_can_grasp_a_block_on_the_table() {
        let r = forward(&START_Q, &franka_hand_tcp()).rotation;
        let w = World::new(0.0, 5000.0, &[[0.5, -0.1, 0.01]]);
        let tcp = Isometry3::from_parts(Translation3::new(0.5, -0.098, 0.014), r);
        eprintln!("finger axis {:?}", r * Vector3::y());
        assert_eq!(w.block_between_fingers(&tcp).map(|b| b.0), Some(0));
    }
}
