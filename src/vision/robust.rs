//! Robust selection for real eyes, as one sans-IO unit the pipeline calls at three points
//! of every gaze sample: `pre` (fixation filter, then the drift correction), `select`
//! (hit test with capture and hysteresis) and `post` (the dwell's outcome feeds the drift
//! estimate). Each part follows `[profile.gaze]`; with everything off `pre` passes the
//! sample through and `select` is the paper's hit test, so the pipeline is unchanged.

use dgui_rt::time::{Duration, Instant};

use super::capture::{self, Margins, ZoneView};
use super::drift::{angles_pixel, pixel_angles, DriftEstimator, RECAL_BUTTONS};
use super::filter::FixationFilter;
use super::pipeline::ButtonState;
use crate::interface::{CameraModel, GazeRobust};

/// Time constant of the pull of a steady, confirmed fixation on the estimate (s).
const STEADY_TAU_S: f64 = 3.0;
/// A steady fixation counts only this near the button's centre after correction (degrees).
const STEADY_NEAR_DEG: f64 = 1.5;
/// Weight of one activation's residual.
const ACTIVATION_WEIGHT: f64 = 0.5;
/// Once the estimate is established, an activation teaches it only if its residual lies
/// within this of it (degrees). With an offset near half the spacing of two buttons the
/// gaze lands on the neighbour, and that press's residual (taken against the neighbour's
/// centre) is wrong by the spacing; learnt, it walked the estimate away (sweep, poor,
/// seed 3). Larger changes — a slip of the frame — are the prompted recalibration's. A
/// fresh or aged-out estimate takes the first activation whole (half of it, by weight),
/// so any offset up to the bound is still learnt from presses alone.
const ACTIVATION_GATE_DEG: f64 = 1.5;
/// A slip of the frame moves every residual by the same step, beyond the gate. Two
/// activations of different buttons whose refused residuals agree within this (degrees)…
const SLIP_AGREE_DEG: f64 = 1.0;
/// …within this long of each other are that step, and the estimate takes it whole. A
/// single far residual is a look at the button's edge or a neighbour's press; two on
/// different buttons agreeing is the frame (sweep, poor, seed 4: three presses after a 2°
/// slip agreed within 0.7° with the true offset, and were all refused).
const SLIP_PAIR_WINDOW: Duration = Duration::from_secs(90);
/// A recalibration takes a look at the prompted button once the gaze has stayed this long
/// within `RECAL_STEADY_DEG` of its mean offset from that button…
const RECAL_FIXATION: Duration = Duration::from_millis(400);
/// …measured against the button, not in the image: the head turns toward the card while
/// the eye holds the button, which moves the gaze in the scene camera's image and broke
/// image-space fixations into pieces (sweep, poor, seed 2). Below half the spacing of the
/// card's buttons, so a move to the next one restarts it (degrees).
const RECAL_STEADY_DEG: f64 = 2.0;
/// The user needs this long to hear the prompt and move the eyes (s).
const RECAL_REACTION: Duration = Duration::from_millis(500);
/// …on the prompted button, if its centre is within the recalibration's bound plus this
/// (degrees).
const RECAL_RADIUS_EXTRA_DEG: f64 = 1.0;
/// Gaze lost for at most this long during a look at a button is a blink or a burst of
/// lost samples, not the eye leaving: the dwell is held rather than drained. Blinks last
/// 100–400 ms (most near 150 ms); Tobii's own fixation filter fills gaps up to 75 ms.
/// Draining them made the 2 s RESET dwell fail about every other try (sweep, typical,
/// seed 4: 13 stalls in a row after a force stop).
pub const BLINK_BRIDGE: Duration = Duration::from_millis(200);

fn deg_px(cam: &CameraModel, deg: f64) -> f64 {
    cam.fx * deg.to_radians().tan()
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

#[derive(Clone, Debug)]
pub struct Robust {
    cfg: GazeRobust,
    filter: FixationFilter,
    drift: DriftEstimator,
    margins: Margins,
    held: Option<usize>,
    prev_active: u32,
    rose: u32,
    rose_acc: u32,
    last_t: Option<Instant>,
    /// This sample's filtered gaze before the correction (pixels).
    raw: Option<[f64; 2]>,
    /// The last sample that had gaze.
    last_valid: Option<Instant>,
    /// When the filter's current fixation began (steady fixations teach the estimate).
    fix_start: Option<Instant>,
    /// The recalibration's current look: since, residual sum, samples.
    recal_look: Option<(Instant, [f64; 2], u32)>,
    observations: u64,
    /// The last refused activation: button, residual, when (a slip needs two agreeing).
    refused: Option<(usize, [f64; 2], Instant)>,
    /// Slips taken from agreeing refused activations.
    slips: u64,
    /// Buttons whose activations and fixations teach the estimate (bit per button).
    learnable: u32,
    /// The buttons a recalibration asks the user to look at, in this order.
    prompts: Option<[usize; RECAL_BUTTONS]>,
}

impl Robust {
    pub fn new(cfg: &GazeRobust, cam: &CameraModel) -> Self {
        Robust {
            cfg: *cfg,
            filter: FixationFilter::new(cfg.window, deg_px(cam, cfg.saccade_deg)),
            drift: DriftEstimator::new(cfg.drift_bound_deg, cfg.recal_bound_deg, cfg.drift_age_s),
            margins: Margins::all(
                deg_px(cam, cfg.take_margin_deg),
                deg_px(cam, cfg.keep_margin_deg),
            ),
            held: None,
            prev_active: 0,
            rose: 0,
            rose_acc: 0,
            last_t: None,
            raw: None,
            last_valid: None,
            fix_start: None,
            recal_look: None,
            observations: 0,
            refused: None,
            slips: 0,
            learnable: u32::MAX,
            prompts: None,
        }
    }

    /// The buttons a recalibration prompts for, in order (see `recalibrate`).
    pub fn set_recal_prompts(&mut self, prompts: Option<[usize; RECAL_BUTTONS]>) {
        self.prompts = prompts;
    }

    pub fn recal_prompts(&self) -> Option<[usize; RECAL_BUTTONS]> {
        self.prompts
    }

    /// During a recalibration: the button the user is asked to look at now.
    pub fn recal_prompt(&self) -> Option<usize> {
        let (_, n) = self.drift.recal_progress()?;
        self.prompts?.get(n).copied()
    }

    /// Only these buttons teach the drift estimate. Motion arrows must not: they sit
    /// around the point the user watches (the hand), so a look there that the estimate
    /// has shifted onto an arrow would teach the estimate to shift it further — a
    /// runaway seen in the sweep (typical, seed 2). Deliberate presses of the card's
    /// buttons are looks at a known point.
    pub fn set_learnable(&mut self, mask: u32) {
        self.learnable = mask;
    }

    /// Only these buttons take gaze from outside their zone (see `capture`); the others
    /// only keep a look that is already on them.
    pub fn set_takers(&mut self, mask: u32) {
        self.margins.take_mask = mask;
    }

    pub fn config(&self) -> &GazeRobust {
        &self.cfg
    }

    /// Filter and correct one sample (pixels). `None` stays `None`.
    pub fn pre(&mut self, t: Instant, px: Option<[f64; 2]>, cam: &CameraModel) -> Option<[f64; 2]> {
        self.drift.tick(t);
        // The filter always runs: its fixations time the drift evidence even when its
        // output is not used.
        let f = self.filter.step(px);
        match f {
            Some(f) if f.samples <= 2 => self.fix_start = Some(t),
            Some(_) => {}
            // A blink keeps the fixation (the filter keeps its average over it too); a
            // longer loss ends it.
            None => {
                let blink = self
                    .last_valid
                    .is_some_and(|v| t.saturating_since(v) <= BLINK_BRIDGE);
                if !blink {
                    self.fix_start = None;
                }
            }
        }
        let px = if self.cfg.filter { f.map(|f| f.px) } else { px };
        if px.is_some() {
            self.last_valid = Some(t);
        }
        self.raw = px;
        if !self.cfg.drift {
            return px;
        }
        let e = self.drift.value(t);
        px.map(|p| angles_pixel(cam, sub(pixel_angles(cam, p), e)))
    }

    /// The button the (filtered, corrected) gaze selects among the fresh zones. Nothing
    /// is selected during a recalibration: the user is looking at buttons on purpose.
    pub fn select(&mut self, px: [f64; 2], zones: &[ZoneView]) -> Option<usize> {
        let m = self.cfg.capture.then_some(self.margins);
        let hit = capture::select(px, zones, self.held, m);
        let hit = if self.drift.recalibrating() {
            None
        } else {
            hit
        };
        self.held = hit;
        hit
    }

    /// No gaze this sample: nothing is held.
    pub fn lost(&mut self) {
        self.held = None;
    }

    /// This sample has no gaze but is a blink within a look at a button (filter on): the
    /// dwells hold and the button stays held for when the eye is back. Never during a
    /// recalibration, and never for longer than [`BLINK_BRIDGE`] since the last gaze.
    pub fn bridges(&self, t: Instant) -> bool {
        self.cfg.filter
            && self.raw.is_none()
            && self.held.is_some()
            && self
                .last_valid
                .is_some_and(|v| t.saturating_since(v) <= BLINK_BRIDGE)
    }

    /// After the dwell stepped: rising edges and steady confirmed fixations are evidence
    /// of where the tracker's offset lies.
    pub fn post(
        &mut self,
        t: Instant,
        buttons: &[ButtonState],
        hit: Option<usize>,
        zones: &[ZoneView],
        cam: &CameraModel,
    ) {
        let active = buttons
            .iter()
            .filter(|b| b.active && (b.id as usize) < 32)
            .fold(0u32, |m, b| m | 1 << b.id);
        self.rose = active & !self.prev_active;
        self.prev_active = active;
        self.rose_acc |= self.rose;
        let dt = self
            .last_t
            .map_or(0.0, |l| t.saturating_since(l).as_secs_f64().min(0.1));
        self.last_t = Some(t);
        if !self.cfg.drift {
            return;
        }
        let Some(raw) = self.raw else { return };
        let ga = pixel_angles(cam, raw);
        let residual = |z: &ZoneView| sub(ga, pixel_angles(cam, z.centre));
        if let Some((since, _)) = self.drift.recal_progress() {
            // The prompt says which button the user looks at, so a look is attributed to
            // it and not to the nearest centre: an offset beyond half the spacing of the
            // card's buttons would put the nearest centre on a neighbour.
            let prompted = self
                .recal_prompt()
                .and_then(|b| zones.iter().find(|z| z.button == b));
            let Some(z) = prompted else {
                self.recal_look = None;
                return;
            };
            if t.saturating_since(since) < RECAL_REACTION {
                return;
            }
            let r = residual(z);
            if r[0].hypot(r[1]) > self.drift.recal_bound() + RECAL_RADIUS_EXTRA_DEG {
                self.recal_look = None;
                return;
            }
            let look = match self.recal_look {
                Some((t0, sum, n)) => {
                    let m = [sum[0] / n as f64, sum[1] / n as f64];
                    if (r[0] - m[0]).hypot(r[1] - m[1]) > RECAL_STEADY_DEG {
                        (t, r, 1)
                    } else {
                        (t0, [sum[0] + r[0], sum[1] + r[1]], n + 1)
                    }
                }
                None => (t, r, 1),
            };
            self.recal_look = Some(look);
            let (t0, sum, n) = look;
            if t.saturating_since(t0) >= RECAL_FIXATION && n >= 8 {
                let m = [sum[0] / n as f64, sum[1] / n as f64];
                let before = self.drift.recal_progress().map(|p| p.1);
                let done = self.drift.recal_fixation(z.button, m, t);
                // Still on the last button, the look is steady against the next prompt
                // too; the spread check refuses it, and it is not evidence.
                if done || self.drift.recal_progress().map(|p| p.1) != before {
                    self.observations += 1;
                }
                self.recal_look = None;
            }
            return;
        }
        let learnable = self.learnable;
        let learns = |b: usize| b < 32 && learnable & (1 << b) != 0;
        for z in zones {
            if learns(z.button) && self.rose & (1 << z.button) != 0 {
                let r = residual(z);
                let e = self.drift.value(t);
                let near = (r[0] - e[0]).hypot(r[1] - e[1]) <= ACTIVATION_GATE_DEG;
                if near || !self.drift.established(t) {
                    self.drift.observe(r, ACTIVATION_WEIGHT, t);
                    self.observations += 1;
                    self.refused = None;
                } else {
                    self.far_activation(z.button, r, t);
                }
            }
        }
        let steady = self.filter_full();
        if let (true, Some(h)) = (steady, hit) {
            let on = buttons.iter().any(|b| b.id as usize == h && b.active);
            if let (true, true, Some(z)) = (on, learns(h), zones.iter().find(|z| z.button == h)) {
                let r = residual(z);
                let e = self.drift.value(t);
                // Near the centre once corrected: a look at the button, not at its edge.
                if (r[0] - e[0]).hypot(r[1] - e[1]) <= STEADY_NEAR_DEG {
                    self.drift.observe(r, dt / STEADY_TAU_S, t);
                }
            }
        }
    }

    /// An activation whose residual the gate refused: the second on another button that
    /// agrees with the first is a slip of the frame, taken whole.
    fn far_activation(&mut self, button: usize, r: [f64; 2], t: Instant) {
        let e = self.drift.value(t);
        let pair = self.refused.filter(|&(b, r0, t0)| {
            b != button
                && t.saturating_since(t0) <= SLIP_PAIR_WINDOW
                && (r[0] - r0[0]).hypot(r[1] - r0[1]) <= SLIP_AGREE_DEG
        });
        match pair {
            Some((_, r0, _)) => {
                let m = [(r[0] + r0[0]) / 2.0, (r[1] + r0[1]) / 2.0];
                self.drift.observe(m, 1.0, t);
                self.observations += 2;
                self.slips += 1;
                self.refused = None;
                tracing::debug!(
                    target: "dgui::drift",
                    "slip: buttons agree on [{:.2} {:.2}], estimate was [{:.2} {:.2}]",
                    m[0], m[1], e[0], e[1]
                );
            }
            None => {
                self.refused = Some((button, r, t));
                tracing::debug!(
                    target: "dgui::drift",
                    "activation of button {button} refused: residual [{:.2} {:.2}], estimate [{:.2} {:.2}]",
                    r[0], r[1], e[0], e[1]
                );
            }
        }
    }

    /// Slips of the frame taken from agreeing refused activations.
    pub fn slips(&self) -> u64 {
        self.slips
    }

    fn filter_full(&self) -> bool {
        self.fix_start.is_some()
    }

    /// The button the last sample selected.
    pub fn held(&self) -> Option<usize> {
        self.held
    }

    /// Buttons that turned active on the last sample (bit per button index).
    pub fn rose(&self) -> u32 {
        self.rose
    }

    /// Buttons that turned active since the last call (for observers counting them).
    pub fn take_rose(&mut self) -> u32 {
        std::mem::take(&mut self.rose_acc)
    }

    /// The drift estimate as of the last sample.
    pub fn last_drift_deg(&self) -> Option<[f64; 2]> {
        self.drift_deg(self.last_t?)
    }

    /// The drift estimate (degrees, horizontal and vertical), when the correction is on.
    pub fn drift_deg(&self, now: Instant) -> Option<[f64; 2]> {
        self.cfg.drift.then(|| self.drift.value(now))
    }

    pub fn recalibrating(&self) -> bool {
        self.drift.recalibrating()
    }

    /// Evidence taken so far (activations and recalibration fixations).
    pub fn observations(&self) -> u64 {
        self.observations
    }

    /// The estimator itself (tests and tools that seed or inspect it).
    pub fn drift_mut(&mut self) -> &mut DriftEstimator {
        &mut self.drift
    }

    /// Re-estimate the offset from scratch from the next steady fixations on the
    /// prompted buttons, in order. Refused (false) when the correction is off or the
    /// layout has too few buttons to prompt for.
    pub fn recalibrate(&mut self, now: Instant) -> bool {
        if !self.cfg.drift || self.prompts.is_none() {
            return false;
        }
        self.drift.start_recalibration(now);
        self.refused = None;
        self.fix_start = None;
        self.recal_look = None;
        true
    }
}
