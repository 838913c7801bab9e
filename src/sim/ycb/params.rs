//! The synthetic user's parameters: how their eyes and head behave. Every random effect is
//! drawn from the session seed; `zero_noise` gives a perfectly steady user.

use crate::sim::gaze_model::{GazeError, GazePreset};

#[derive(Copy, Clone, Debug, PartialEq, serde::Serialize)]
pub struct UserParams {
    /// Fixation noise, σ per gaze sample and axis (degrees).
    pub noise_deg: f64,
    /// Saccade latency: from deciding to look elsewhere to the eye landing there (ms).
    pub latency_ms: f64,
    /// Uniform jitter of that latency, ± (ms).
    pub latency_jitter_ms: f64,
    /// Slow calibration drift: stationary σ (degrees) and correlation time (s) of an
    /// Ornstein–Uhlenbeck offset added to every sample.
    pub drift_deg: f64,
    pub drift_tau_s: f64,
    /// Glances away from the task while waiting (per second), each 0.3–0.8 s.
    pub glance_rate_hz: f64,
    /// Blinks (per second), each ~150 ms without a gaze sample.
    pub blink_rate_hz: f64,
    /// Head sway amplitude (m) and nod amplitude (degrees) of someone sitting still.
    pub head_sway_m: f64,
    pub head_nod_deg: f64,
    /// "Close enough" for placing a block on its square (m, each horizontal axis).
    pub place_tolerance_m: f64,
    /// Offset, slippage, data loss and saccade flight of the measured error model
    /// (`--gaze`); all zero in the old model, which then behaves exactly as before.
    pub error: GazeError,
}

impl Default for UserParams {
    fn default() -> Self {
        UserParams {
            noise_deg: 1.0,
            latency_ms: 200.0,
            latency_jitter_ms: 40.0,
            drift_deg: 0.5,
            drift_tau_s: 60.0,
            glance_rate_hz: 0.05,
            blink_rate_hz: 0.1,
            head_sway_m: 0.01,
            head_nod_deg: 1.5,
            place_tolerance_m: 0.003,
            error: GazeError::default(),
        }
    }
}

impl UserParams {
    /// A user whose eyes follow one of the measured presets.
    pub fn preset(p: GazePreset) -> Self {
        let m = p.model();
        UserParams {
            noise_deg: m.noise_deg,
            latency_ms: m.latency_ms,
            latency_jitter_ms: m.latency_jitter_ms,
            drift_deg: m.drift_deg,
            drift_tau_s: m.drift_tau_s,
            blink_rate_hz: m.blink_rate_hz,
            error: m.error,
            ..UserParams::default()
        }
    }

    /// No noise, drift, glances, blinks or head motion; latency kept (it is behaviour, not
    /// noise) but without jitter.
    pub fn zero_noise() -> Self {
        UserParams {
            noise_deg: 0.0,
            latency_jitter_ms: 0.0,
            drift_deg: 0.0,
            glance_rate_hz: 0.0,
            blink_rate_hz: 0.0,
            head_sway_m: 0.0,
            head_nod_deg: 0.0,
            ..UserParams::default()
        }
    }
}
