//! The gaze drift estimate as the vision side last published it, for `dgui ctl status`:
//! lock-free (f64 bits in atomics), written every gaze sample, read by anyone.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use serde::Serialize;

#[derive(Debug, Default)]
pub struct DriftHealth {
    enabled: AtomicBool,
    recalibrating: AtomicBool,
    x_bits: AtomicU64,
    y_bits: AtomicU64,
    observations: AtomicU64,
    slips: AtomicU64,
}

/// `gaze_drift` in the status reply: the tracker offset the correction removes, in the
/// scene camera's angles (degrees; + is right and down).
#[derive(Copy, Clone, Debug, Default, PartialEq, Serialize)]
pub struct DriftReply {
    pub enabled: bool,
    pub recalibrating: bool,
    pub x_deg: f64,
    pub y_deg: f64,
    pub magnitude_deg: f64,
    pub observations: u64,
    /// Slips of the frame followed from agreeing presses (no recalibration asked).
    pub slips: u64,
}

impl DriftHealth {
    pub fn set(
        &self,
        estimate: Option<[f64; 2]>,
        recalibrating: bool,
        observations: u64,
        slips: u64,
    ) {
        let [x, y] = estimate.unwrap_or([0.0; 2]);
        self.enabled.store(estimate.is_some(), Ordering::Relaxed);
        self.recalibrating.store(recalibrating, Ordering::Relaxed);
        self.x_bits.store(x.to_bits(), Ordering::Relaxed);
        self.y_bits.store(y.to_bits(), Ordering::Relaxed);
        self.observations.store(observations, Ordering::Relaxed);
        self.slips.store(slips, Ordering::Relaxed);
    }

    pub fn read(&self) -> DriftReply {
        let x = f64::from_bits(self.x_bits.load(Ordering::Relaxed));
        let y = f64::from_bits(self.y_bits.load(Ordering::Relaxed));
        DriftReply {
            enabled: self.enabled.load(Ordering::Relaxed),
            recalibrating: self.recalibrating.load(Ordering::Relaxed),
            x_deg: x,
            y_deg: y,
            magnitude_deg: x.hypot(y),
            observations: self.observations.load(Ordering::Relaxed),
            slips: self.slips.load(Ordering::Relaxed),
        }
    }
}
