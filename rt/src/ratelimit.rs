//! 1 kHz joint-velocity rate limiter. The real Panda differentiates the commanded `dq_c`
//! stream and raises discontinuity reflexes when acceleration or jerk exceed its limits,
//! so every command we send — including every stop — must come out of this limiter.
//!
//! Per joint: accelerate toward the target with bounded jerk, and never carry more
//! acceleration than can be ramped out before the target (a²/2j ≤ |error|), so the
//! velocity arrives without overshoot and without an acceleration step.

use crate::kinematics::{Joints, DDDQ_MAX, DDQ_MAX};

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct JointLimits {
    pub dq_max: Joints,
    pub ddq_max: Joints,
    pub dddq_max: Joints,
}

impl JointLimits {
    /// Our operating envelope: velocity capped at `dq_cap` (1 rad/s, design §4.2);
    /// acceleration and jerk at `fraction` of the Panda's datasheet limits, leaving margin
    /// for the robot's own filtering and for float rounding.
    pub fn panda(dq_cap: f64, fraction: f64) -> Self {
        let mut l = JointLimits {
            dq_max: [dq_cap; 7],
            ddq_max: DDQ_MAX,
            dddq_max: DDDQ_MAX,
        };
        for i in 0..7 {
            l.ddq_max[i] *= fraction;
            l.dddq_max[i] *= fraction;
        }
        l
    }
}

#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct RateLimiter {
    dq: Joints,
    ddq: Joints,
}

impl RateLimiter {
    pub const fn new() -> Self {
        RateLimiter {
            dq: [0.0; 7],
            ddq: [0.0; 7],
        }
    }

    /// Start from the robot's current motion (e.g. on reconnect), not from a jump.
    pub fn reset_to(&mut self, dq: Joints) {
        self.dq = dq;
        self.ddq = [0.0; 7];
    }

    /// Continue from what the robot actually executed (its reported `dq_d`, `ddq_d`) when
    /// that differs from our last command: the robot extrapolated a lost command.
    pub fn follow(&mut self, dq: Joints, ddq: Joints) {
        self.dq = dq;
        self.ddq = ddq;
    }

    pub fn velocity(&self) -> Joints {
        self.dq
    }
    pub fn acceleration(&self) -> Joints {
        self.ddq
    }
    /// Velocity and acceleration both zero: a motion may be finished here.
    pub fn at_rest(&self) -> bool {
        self.dq.iter().chain(self.ddq.iter()).all(|x| *x == 0.0)
    }

    /// One command period `dt` (s) toward `target`; returns the velocity to command.
    pub fn step(&mut self, target: &Joints, lim: &JointLimits, dt: f64) -> Joints {
        for i in 0..7 {
            let (v, a) = step_joint(
                self.dq[i],
                self.ddq[i],
                target[i],
                lim.dq_max[i],
                lim.ddq_max[i],
                lim.dddq_max[i],
                dt,
            );
            self.dq[i] = v;
            self.ddq[i] = a;
        }
        self.dq
    }
}

/// An e-stop that keeps the path: every joint's velocity stays the same fraction `s` of
/// what it was when the stop began, so all joints reach zero together and the arm stops
/// along the line it was moving on (a per-joint stop bends it, and can bend it out of the
/// cage). `s` follows a jerk- and acceleration-limited stop whose limits are those of the
/// joint with the least of them to spare; its targets then pass through the
/// [`RateLimiter`] as usual, which guarantees the limits whatever the start.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SyncStop {
    v0: Joints,
    s: f64,
    ds: f64,
}

impl SyncStop {
    pub fn start(v: &Joints, a: &Joints) -> Self {
        if !v.iter().chain(a.iter()).all(|x| x.is_finite()) {
            return SyncStop {
                v0: [0.0; 7],
                s: 0.0,
                ds: 0.0,
            };
        }
        let vv: f64 = v.iter().map(|x| x * x).sum();
        let av: f64 = v.iter().zip(a).map(|(x, y)| x * y).sum();
        // Only the part of the acceleration along the motion carries over; an arm still
        // speeding up starts its stop from zero rate (the limiter absorbs the rest).
        let ds = if vv > 0.0 { (av / vv).min(0.0) } else { 0.0 };
        SyncStop {
            v0: *v,
            s: 1.0,
            ds: if ds.is_finite() { ds } else { 0.0 },
        }
    }

    /// The joint-velocity target for the next period.
    pub fn step(&mut self, lim: &JointLimits, dt: f64) -> Joints {
        let (mut amax, mut jmax) = (f64::INFINITY, f64::INFINITY);
        for i in 0..7 {
            let v = self.v0[i].abs();
            if v > 0.0 {
                amax = amax.min(lim.ddq_max[i] / v);
                jmax = jmax.min(lim.dddq_max[i] / v);
            }
        }
        if !(amax.is_finite() && jmax.is_finite()) {
            return [0.0; 7];
        }
        let (s, ds) = step_joint(self.s, self.ds, 0.0, 1.0, amax, jmax, dt);
        self.s = s;
        self.ds = ds;
        self.v0.map(|v| v * s)
    }
}

fn step_joint(v: f64, a: f64, target: f64, vmax: f64, amax: f64, jmax: f64, dt: f64) -> (f64, f64) {
    let target = if target.is_finite() {
        target.clamp(-vmax, vmax)
    } else {
        0.0
    };
    let e = target - v;
    let dj = jmax * dt;
    // Land exactly on the target when one step can do it and the next step can bring the
    // acceleration back to zero: this is what lets a stop end at exactly 0.0.
    let a_land = e / dt;
    if (a_land - a).abs() <= dj && a_land.abs() <= dj && a_land.abs() <= amax {
        return (target, a_land);
    }
    let a_des = e.signum() * (braking_accel(e.abs() / (dt * dj)) * dj).min(amax);
    let a_new = a_des.clamp(a - dj, a + dj).clamp(-amax, amax);
    let v_new = (v + a_new * dt).clamp(-vmax, vmax);
    (v_new, (v_new - v) / dt)
}

/// Largest acceleration, in jerk steps, that can still be ramped out one jerk step per
/// period before covering `e` velocity-error units of `dt·dj`. Accelerating at (n + f)
/// steps then ramping down covers (n+1)·f + n(n+1)/2 units. The discrete form matters:
/// the continuous √(2j|e|) overshoots by a step and then needs a jerk spike to recover.
fn braking_accel(e: f64) -> f64 {
    let n = ((-1.0 + (1.0 + 8.0 * e).sqrt()) / 2.0).floor().max(0.0);
    let f = ((e - n * (n + 1.0) / 2.0) / (n + 1.0)).clamp(0.0, 1.0);
    n + f
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const DT: f64 = 0.001;

    #[test]
    fn reaches_target_and_rests_exactly() {
        let lim = JointLimits::panda(1.0, 0.5);
        let mut r = RateLimiter::new();
        let target = [0.5, -0.3, 1.0, 0.0, -1.0, 0.2, 0.9];
        for _ in 0..2000 {
            r.step(&target, &lim, DT);
        }
        assert_eq!(r.velocity(), target);
        for _ in 0..2000 {
            r.step(&[0.0; 7], &lim, DT);
        }
        assert!(r.at_rest());
    }

    #[test]
    fn velocity_cap_applies_to_targets() {
        let lim = JointLimits::panda(1.0, 0.5);
        let mut r = RateLimiter::new();
        for _ in 0..3000 {
            r.step(&[5.0; 7], &lim, DT);
        }
        assert!(r.velocity().iter().all(|v| (*v - 1.0).abs() < 1e-12));
    }

    proptest! {
        /// Requirement: every command sent respects the velocity, acceleration and jerk
        /// limits, whatever the targets (the robot would reflex otherwise).
        #[test]
        fn outputs_always_within_rate_limits(
            targets in proptest::collection::vec((proptest::array::uniform7(-3.0f64..3.0), 1usize..400), 1..12)
        ) {
            let lim = JointLimits::panda(1.0, 0.5);
            let mut r = RateLimiter::new();
            let (mut v0, mut a0) = ([0.0; 7], [0.0; 7]);
            for (t, n) in targets {
                for _ in 0..n {
                    let v = r.step(&t, &lim, DT);
                    for i in 0..7 {
                        let a = (v[i] - v0[i]) / DT;
                        let j = (a - a0[i]) / DT;
                        prop_assert!(v[i].abs() <= lim.dq_max[i] + 1e-12);
                        prop_assert!(a.abs() <= lim.ddq_max[i] * (1.0 + 1e-6) + 1e-6, "acc {a}");
                        prop_assert!(j.abs() <= lim.dddq_max[i] * (1.0 + 1e-6) + 1e-3, "jerk {j}");
                        a0[i] = a;
                    }
                    v0 = v;
                }
            }
        }

        /// Requirement: a stop from any reachable motion ends at exactly zero velocity.
        #[test]
        fn every_stop_ends_at_zero(start in proptest::array::uniform7(-1.0f64..1.0), n in 1usize..500) {
            let lim = JointLimits::panda(1.0, 0.5);
            let mut r = RateLimiter::new();
            for _ in 0..n { r.step(&start, &lim, DT); }
            for _ in 0..3000 { r.step(&[0.0; 7], &lim, DT); }
            prop_assert!(r.at_rest());
        }
    }
}
