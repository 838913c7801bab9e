//! Online estimate of the eye tracker's offset (calibration error, drift, frame slippage)
//! in the scene camera's angular frame, sans-IO. Evidence comes from moments when the user
//! certainly looks at a known point: a button that just activated, or a steady fixation on
//! a button that is active. Each residual (gaze angle − button-centre angle) pulls the
//! estimate toward it; the estimate is clamped to a bound, so a wrong attribution can
//! shift the gaze by that much at most, and fades back to zero when no evidence arrived
//! for a while (the glasses may have been taken off and put on again).
//!
//! Recalibration starts from scratch: the estimate is dropped and the next few fixations
//! on distinct buttons (attributed to the prompted button within a wide radius, since the
//! offset may be large) are averaged into a new one. A recalibration has a bound of its
//! own, wider than the online one: the user was told where to look, so its attribution is
//! not a guess, and a frame that slipped on the face can sit 5° off (Niehorster et al.
//! 2020; the poor preset's 2° offset plus a 3° slip). Its result is the anchor the online
//! evidence then moves around, by at most the online bound.

use dgui_rt::time::{Duration, Instant};

use crate::interface::CameraModel;

/// Horizontal and vertical angles (degrees) of a pixel's ray in the scene camera.
pub fn pixel_angles(cam: &CameraModel, px: [f64; 2]) -> [f64; 2] {
    let [x, y] = cam.undistort_pixel(px[0], px[1]);
    [x.atan().to_degrees(), y.atan().to_degrees()]
}

/// The pixel whose ray has these angles.
pub fn angles_pixel(cam: &CameraModel, a: [f64; 2]) -> [f64; 2] {
    let x = a[0].clamp(-80.0, 80.0).to_radians().tan();
    let y = a[1].clamp(-80.0, 80.0).to_radians().tan();
    let [xd, yd] = cam.distort(x, y);
    [cam.fx * xd + cam.cx, cam.fy * yd + cam.cy]
}

/// Fixations collected by a recalibration before it ends.
pub const RECAL_BUTTONS: usize = 3;
/// A recalibration that did not see enough fixations ends after this long, keeping the
/// old estimate.
pub const RECAL_TIMEOUT: Duration = Duration::from_secs(20);
/// The offset is common to every fixation of one recalibration: a fixation whose residual
/// lies farther than this from the others' mean was not on the prompted button (a look
/// elsewhere, or still on the previous one) and is not taken (degrees).
pub const RECAL_SPREAD_DEG: f64 = 2.0;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DriftEstimator {
    est: [f64; 2],
    /// The last recalibration's result (zero before one): online evidence moves the
    /// estimate at most `bound` from it.
    anchor: [f64; 2],
    bound: f64,
    recal_bound: f64,
    age: f64,
    last: Option<Instant>,
    recal: Option<Recal>,
}

#[derive(Copy, Clone, Debug, PartialEq)]
struct Recal {
    since: Instant,
    old: [f64; 2],
    old_anchor: [f64; 2],
    buttons: [usize; RECAL_BUTTONS],
    sums: [[f64; 2]; RECAL_BUTTONS],
    n: usize,
}

fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn clamp_norm(v: [f64; 2], bound: f64) -> [f64; 2] {
    let n = norm(v);
    if !n.is_finite() {
        return [0.0; 2];
    }
    if n > bound {
        let k = bound / n;
        [v[0] * k, v[1] * k]
    } else {
        v
    }
}

impl DriftEstimator {
    /// `bound_deg`: how far online evidence may move the estimate from the last
    /// recalibration; `recal_bound_deg`: the bound of a recalibration's result, and of the
    /// estimate altogether (never below `bound_deg`).
    pub fn new(bound_deg: f64, recal_bound_deg: f64, age_s: f64) -> Self {
        // `f64::max` takes the other side of a NaN.
        let bound = bound_deg.max(0.0);
        let recal_bound = recal_bound_deg.max(bound);
        DriftEstimator {
            est: [0.0; 2],
            anchor: [0.0; 2],
            bound,
            recal_bound,
            age: age_s.max(1e-3),
            last: None,
            recal: None,
        }
    }

    /// The online bound (around the last recalibration's result).
    pub fn bound(&self) -> f64 {
        self.bound
    }

    /// The bound of a recalibration's result and of the estimate altogether.
    pub fn recal_bound(&self) -> f64 {
        self.recal_bound
    }

    /// The fade of the estimate at `now`: 1 for `age` s after the last evidence, then
    /// falling with the same time constant.
    fn fade(&self, now: Instant) -> f64 {
        let Some(last) = self.last else {
            return 1.0;
        };
        let dt = now.saturating_since(last).as_secs_f64();
        if dt <= self.age {
            1.0
        } else {
            (-(dt - self.age) / self.age).exp()
        }
    }

    /// Evidence arrived within the age: the estimate is established, not a default.
    pub fn established(&self, now: Instant) -> bool {
        self.last
            .is_some_and(|l| now.saturating_since(l).as_secs_f64() <= self.age)
    }

    /// The estimate at `now` (degrees): constant for `age` s after the last evidence, then
    /// fading with the same time constant.
    pub fn value(&self, now: Instant) -> [f64; 2] {
        let k = self.fade(now);
        [self.est[0] * k, self.est[1] * k]
    }

    /// The last recalibration's result at `now` (fading with the estimate).
    pub fn anchor(&self, now: Instant) -> [f64; 2] {
        let k = self.fade(now);
        [self.anchor[0] * k, self.anchor[1] * k]
    }

    /// Evidence: the gaze (uncorrected) was `residual` degrees off a point the user looked
    /// at; `weight` in (0, 1] is how far the estimate moves toward it, and never farther
    /// than the online bound from the last recalibration's result.
    pub fn observe(&mut self, residual: [f64; 2], weight: f64, now: Instant) {
        if !(residual[0].is_finite() && residual[1].is_finite() && weight.is_finite()) {
            return;
        }
        let w = weight.clamp(0.0, 1.0);
        let e = self.value(now);
        let a = self.anchor(now);
        let moved = clamp_norm(
            [
                e[0] + w * (residual[0] - e[0]) - a[0],
                e[1] + w * (residual[1] - e[1]) - a[1],
            ],
            self.bound,
        );
        self.est = clamp_norm([a[0] + moved[0], a[1] + moved[1]], self.recal_bound);
        self.anchor = a;
        self.last = Some(now);
    }

    pub fn reset(&mut self) {
        self.est = [0.0; 2];
        self.anchor = [0.0; 2];
        self.last = None;
        self.recal = None;
    }

    /// Start a recalibration: until it ends the estimate is zero and fixations feed it.
    pub fn start_recalibration(&mut self, now: Instant) {
        let old = self.value(now);
        let old_anchor = self.anchor(now);
        self.est = [0.0; 2];
        self.anchor = [0.0; 2];
        self.last = Some(now);
        self.recal = Some(Recal {
            since: now,
            old,
            old_anchor,
            buttons: [usize::MAX; RECAL_BUTTONS],
            sums: [[0.0; 2]; RECAL_BUTTONS],
            n: 0,
        });
    }

    pub fn recalibrating(&self) -> bool {
        self.recal.is_some()
    }

    /// During a recalibration: when it started and how many fixations it has taken.
    pub fn recal_progress(&self) -> Option<(Instant, usize)> {
        self.recal.map(|r| (r.since, r.n))
    }

    /// During a recalibration: one steady fixation attributed to `button`. Returns true
    /// when the recalibration finished with it. A recalibration that times out restores
    /// the old estimate.
    pub fn recal_fixation(&mut self, button: usize, residual: [f64; 2], now: Instant) -> bool {
        let Some(mut r) = self.recal else {
            return false;
        };
        if now.saturating_since(r.since) > RECAL_TIMEOUT {
            self.restore(r, now);
            return false;
        }
        if !(residual[0].is_finite() && residual[1].is_finite()) {
            return false;
        }
        if r.n > 0 {
            let k = 1.0 / r.n as f64;
            let m = r.sums[..r.n]
                .iter()
                .fold([0.0; 2], |a, v| [a[0] + v[0] * k, a[1] + v[1] * k]);
            if norm([residual[0] - m[0], residual[1] - m[1]]) > RECAL_SPREAD_DEG {
                return false;
            }
        }
        // One fixation per button: averaging over distinct places separates the offset
        // from where on each button the user happened to look.
        if !r.buttons[..r.n].contains(&button) {
            r.buttons[r.n] = button;
            r.sums[r.n] = residual;
            r.n += 1;
        }
        if r.n == RECAL_BUTTONS {
            let k = 1.0 / r.n as f64;
            let s = r
                .sums
                .iter()
                .fold([0.0; 2], |a, v| [a[0] + v[0], a[1] + v[1]]);
            self.est = clamp_norm([s[0] * k, s[1] * k], self.recal_bound);
            self.anchor = self.est;
            self.last = Some(now);
            self.recal = None;
            return true;
        }
        self.recal = Some(r);
        false
    }

    /// Called every sample so a recalibration nobody finishes ends by itself.
    pub fn tick(&mut self, now: Instant) {
        if let Some(r) = self.recal {
            if now.saturating_since(r.since) > RECAL_TIMEOUT {
                self.restore(r, now);
            }
        }
    }

    /// A recalibration that did not finish: back to the estimate before it.
    fn restore(&mut self, r: Recal, now: Instant) {
        self.est = clamp_norm(r.old, self.recal_bound);
        self.anchor = clamp_norm(r.old_anchor, self.recal_bound);
        self.last = Some(now);
        self.recal = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_round_trip_through_the_camera() {
        let cam = CameraModel::tobii_g2_1080p();
        let a = pixel_angles(&cam, [1500.0, 200.0]);
        let p = angles_pixel(&cam, a);
        assert!((p[0] - 1500.0).abs() < 1e-6 && (p[1] - 200.0).abs() < 1e-6);
    }

    #[test]
    fn recalibration_averages_three_buttons_from_scratch() {
        let t0 = Instant::from_micros(1_000_000);
        let mut d = DriftEstimator::new(3.0, 6.0, 300.0);
        d.observe([-2.0, 0.0], 1.0, t0);
        d.start_recalibration(t0);
        assert_eq!(d.value(t0), [0.0, 0.0]);
        assert!(!d.recal_fixation(1, [1.0, 1.0], t0));
        assert!(!d.recal_fixation(1, [5.0, 5.0], t0));
        // Far from the first: not a look at the prompted button.
        assert!(!d.recal_fixation(2, [4.0, -2.0], t0));
        assert!(!d.recal_fixation(2, [1.2, 0.8], t0));
        assert!(d.recal_fixation(3, [0.8, 1.2], t0));
        let v = d.value(t0);
        assert!(
            (v[0] - 1.0).abs() < 1e-9 && (v[1] - 1.0).abs() < 1e-9,
            "{v:?}"
        );
    }
}
