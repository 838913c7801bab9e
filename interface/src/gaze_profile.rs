//! A user's robust-selection settings (`[profile.gaze]`): the fixation filter, hit capture
//! with hysteresis, the online drift correction and the 3D gaze gate, each switchable on
//! its own. Off by default so a profile without the table behaves exactly as the paper's
//! pipeline.

use super::tomlwalk::Table;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct GazeRobust {
    /// Fixation filter: average within a fixation, follow a saccade after one sample.
    pub filter: bool,
    /// A jump farther than this (degrees) is a saccade candidate, not fixation noise.
    pub saccade_deg: f64,
    /// Samples averaged within one fixation.
    pub window: usize,
    /// Capture: gaze within `take_margin_deg` outside a zone takes it, within
    /// `keep_margin_deg` keeps the button already looked at; never when another zone is
    /// about as near.
    pub capture: bool,
    pub take_margin_deg: f64,
    pub keep_margin_deg: f64,
    /// Online drift correction of the tracker's offset, in the scene camera's angles.
    pub drift: bool,
    /// Online evidence (presses, steady looks) moves the estimate at most this far from
    /// the last recalibration's result, zero before one (degrees).
    pub drift_bound_deg: f64,
    /// A prompted recalibration's result, and so the estimate, never exceeds this
    /// (degrees; at least `drift_bound_deg`).
    pub recal_bound_deg: f64,
    /// Without fresh evidence for this long the estimate fades back to zero (s).
    pub drift_age_s: f64,
    /// 3D gaze gate: a sample whose vergence depth (`gp3`) lies far beyond the looked-at
    /// button selects nothing. Off by default: vergence depth is noisy (tens of % at 1 m)
    /// and not every tracker sends it.
    pub gate3d: bool,
    /// "Far beyond": deeper than this many times the button's distance from the scene
    /// camera (and never nearer than the gate's floor).
    pub gate3d_factor: f64,
}

impl GazeRobust {
    /// Everything off: the paper's pipeline.
    pub const OFF: GazeRobust = GazeRobust {
        filter: false,
        saccade_deg: 1.5,
        window: 5,
        capture: false,
        take_margin_deg: 1.5,
        keep_margin_deg: 2.5,
        drift: false,
        drift_bound_deg: 3.0,
        recal_bound_deg: 6.0,
        drift_age_s: 300.0,
        gate3d: false,
        gate3d_factor: 2.0,
    };
    /// The filter, capture and drift correction on, with the default parameters (the 3D
    /// gate stays a choice of its own: it needs a tracker that sends `gp3`).
    pub const ON: GazeRobust = GazeRobust {
        filter: true,
        capture: true,
        drift: true,
        ..GazeRobust::OFF
    };

    pub fn any(&self) -> bool {
        self.filter || self.capture || self.drift
    }

    /// `[profile.gaze]`: every key optional; unknown keys and out-of-range values are
    /// reported with their position.
    pub(crate) fn from_table(t: &Table) -> Option<GazeRobust> {
        let mut g = GazeRobust::OFF;
        let mut ok = true;
        for (k, slot) in [
            ("filter", &mut g.filter),
            ("capture", &mut g.capture),
            ("drift", &mut g.drift),
            ("gate3d", &mut g.gate3d),
        ] {
            if let Some(v) = t.get(k) {
                match v.bool() {
                    Some(b) => *slot = b,
                    None => ok = false,
                }
            }
        }
        let ranged: [(&str, &mut f64, f64, f64); 7] = [
            ("saccade_deg", &mut g.saccade_deg, 0.2, 10.0),
            ("take_margin_deg", &mut g.take_margin_deg, 0.0, 5.0),
            ("keep_margin_deg", &mut g.keep_margin_deg, 0.0, 6.0),
            ("drift_bound_deg", &mut g.drift_bound_deg, 0.0, 6.0),
            ("recal_bound_deg", &mut g.recal_bound_deg, 0.0, 10.0),
            ("drift_age_s", &mut g.drift_age_s, 1.0, 86_400.0),
            // Below 1.2 the vergence noise alone would block looks at the button itself.
            ("gate3d_factor", &mut g.gate3d_factor, 1.2, 20.0),
        ];
        for (k, slot, lo, hi) in ranged {
            if let Some(v) = t.get(k) {
                match v.f64() {
                    Some(x) if (lo..=hi).contains(&x) => *slot = x,
                    Some(_) => {
                        v.err(format!("must be in [{lo}, {hi}]"));
                        ok = false;
                    }
                    None => ok = false,
                }
            }
        }
        if let Some(v) = t.get("window") {
            match v.int() {
                Some(n) if (1..=16).contains(&n) => g.window = n as usize,
                Some(_) => {
                    v.err("must be in 1..=16 samples");
                    ok = false;
                }
                None => ok = false,
            }
        }
        if ok && g.keep_margin_deg < g.take_margin_deg {
            t.err(
                "keep_margin_deg",
                "must be at least take_margin_deg (hysteresis keeps more than it takes)",
            );
            ok = false;
        }
        if ok && g.recal_bound_deg < g.drift_bound_deg {
            t.err(
                "recal_bound_deg",
                "must be at least drift_bound_deg (a prompted recalibration is trusted at least as far as a press)",
            );
            ok = false;
        }
        ok.then_some(g)
    }
}

impl Default for GazeRobust {
    fn default() -> Self {
        GazeRobust::OFF
    }
}
