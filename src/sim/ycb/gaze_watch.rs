//! What the sweep measures about gaze in a simulated session: activations the synthetic
//! user did not mean (it says which button it wants; any other button that turns active
//! is counted), and how far the pipeline's drift estimate is from the error model's true
//! offset — over the session and 30 s after each slippage step.

use serde::Serialize;

use crate::interface::MAX_BUTTONS;
use crate::vision::pipeline::Pipeline;

/// The synthetic user's side, written every gaze sample.
#[derive(Clone, Debug, Default)]
pub struct GazeTruth {
    /// The error model's offset now (degrees); `None` for the old model.
    pub offset: Option<[f64; 2]>,
    /// Slippage steps so far (session-elapsed s).
    pub slips: Vec<f64>,
    /// The buttons the task wants looked at now (what it is pressing or about to).
    pub wanted: [Option<usize>; 2],
}

/// A rising edge this long after the user last wanted that button still counts as meant
/// (the activation decays after the eye leaves; a discrete dwell is 1 s).
const MEANT_WINDOW_S: f64 = 1.0;
/// How often the drift error is sampled (s).
const SAMPLE_EVERY_S: f64 = 0.1;
/// The error is read this long after each slippage step.
pub const AFTER_SLIP_S: f64 = 30.0;

#[derive(Clone, Debug, Default, Serialize)]
pub struct GazeStats {
    pub activations: usize,
    pub unintended: usize,
    /// Button ids of the unintended activations, in order.
    pub unintended_buttons: Vec<String>,
    pub slips: usize,
    /// Recalibrations the synthetic user asked for.
    pub recalibrations: usize,
    /// Mean |estimate − true offset| over the session (degrees); with the correction off
    /// the estimate is zero, so this is the uncorrected error.
    pub drift_err_mean_deg: Option<f64>,
    /// |estimate − true offset| 30 s after each slippage step (degrees).
    pub drift_err_after_slip_deg: Vec<f64>,
    pub drift_err_end_deg: Option<f64>,
    pub true_offset_end_deg: Option<[f64; 2]>,
    pub estimate_end_deg: Option<[f64; 2]>,
}

#[derive(Clone, Debug)]
pub struct GazeWatch {
    last_wanted: [f64; MAX_BUTTONS],
    next_sample: f64,
    errs: Vec<(f64, f64)>,
    stats: GazeStats,
}

impl Default for GazeWatch {
    fn default() -> Self {
        GazeWatch {
            last_wanted: [f64::MIN; MAX_BUTTONS],
            next_sample: 0.0,
            errs: vec![],
            stats: GazeStats::default(),
        }
    }
}

impl GazeWatch {
    /// Once per simulated millisecond after the vision side ran; `t` session-elapsed s.
    /// Returns the buttons that fired since the last call (bit per button index).
    pub fn step(&mut self, t: f64, pipeline: &mut Pipeline, truth: &GazeTruth) -> u32 {
        for b in truth.wanted.iter().flatten() {
            if *b < MAX_BUTTONS {
                self.last_wanted[*b] = t;
            }
        }
        let rose = pipeline.robust_mut().take_rose();
        for b in 0..MAX_BUTTONS.min(32) {
            if rose & (1 << b) == 0 {
                continue;
            }
            self.stats.activations += 1;
            let meant = t - self.last_wanted[b] <= MEANT_WINDOW_S;
            let id = pipeline.interface().buttons.get(b).map(|x| x.id.clone());
            tracing::debug!(
                target: "dgui::gaze_watch",
                "t {t:7.1} {} {} (wanted {:?}, est {:?}, true {:?})",
                if meant { "activation" } else { "unintended" },
                id.as_deref().unwrap_or("?"),
                truth.wanted,
                pipeline.robust().last_drift_deg(),
                truth.offset
            );
            if !meant {
                self.stats.unintended += 1;
                self.stats
                    .unintended_buttons
                    .push(id.unwrap_or_else(|| b.to_string()));
            }
        }
        if t >= self.next_sample {
            self.next_sample = t + SAMPLE_EVERY_S;
            if let Some(o) = truth.offset {
                let est = pipeline.robust().last_drift_deg().unwrap_or([0.0; 2]);
                let err = (est[0] - o[0]).hypot(est[1] - o[1]);
                self.errs.push((t, err));
                self.stats.drift_err_end_deg = Some(err);
                self.stats.true_offset_end_deg = Some(o);
                self.stats.estimate_end_deg = Some(est);
                tracing::debug!(
                    target: "dgui::gaze_watch",
                    "t {t:7.1} wanted {:?} held {:?} true [{:5.2} {:5.2}] est [{:5.2} {:5.2}] err {err:4.2}",
                    truth.wanted,
                    pipeline.robust().held(),
                    o[0],
                    o[1],
                    est[0],
                    est[1]
                );
            }
            self.stats.slips = truth.slips.len();
            for &s in &truth.slips {
                let at = s + AFTER_SLIP_S;
                if t >= at && t < at + SAMPLE_EVERY_S {
                    if let Some(&(_, e)) = self.errs.last() {
                        self.stats.drift_err_after_slip_deg.push(e);
                    }
                }
            }
        }
        rose
    }

    /// The user asked for a recalibration.
    pub fn recalibrated(&mut self) {
        self.stats.recalibrations += 1;
    }

    pub fn finish(mut self) -> GazeStats {
        let n = self.errs.len();
        if n > 0 {
            self.stats.drift_err_mean_deg =
                Some(self.errs.iter().map(|(_, e)| e).sum::<f64>() / n as f64);
        }
        self.stats
    }
}
