//! Fast-path safety checks, run every robot tick (1 kHz) on the RT thread.
//!
//! Force e-stop filter: the contact force is the norm of the first three components of
//! `O_F_ext_hat_K`. The e-stop latches when it exceeds the threshold on `samples`
//! consecutive ticks. One noisy sample never trips it; a real contact trips it after
//! `samples − 1` ms extra delay (2 ms with the default 3). A non-finite reading counts as
//! over the threshold: we cannot prove it is safe.

/// Robot `robot_mode` values (FCI).
pub const ROBOT_MODE_REFLEX: u8 = 4;
/// FCI `robot_mode` Move: a motion runs and the robot counts our commands.
pub const ROBOT_MODE_MOVE: u8 = 2;
pub const ROBOT_MODE_USER_STOPPED: u8 = 5;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ForceConfig {
    pub threshold_n: f64,
    pub samples: u8,
}

impl ForceConfig {
    pub const PAPER: ForceConfig = ForceConfig {
        threshold_n: 30.0,
        samples: 3,
    };

    /// Extra delay the filter adds to a sustained contact, in robot ticks (ms).
    pub fn delay_ticks(&self) -> u32 {
        self.samples.max(1) as u32 - 1
    }
}

#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct ForceMonitor {
    over: u8,
}

impl ForceMonitor {
    pub const fn new() -> Self {
        ForceMonitor { over: 0 }
    }

    pub fn magnitude(f_ext: &[f64; 6]) -> f64 {
        (f_ext[0] * f_ext[0] + f_ext[1] * f_ext[1] + f_ext[2] * f_ext[2]).sqrt()
    }

    /// One tick; true when the e-stop must latch.
    pub fn step(&mut self, cfg: &ForceConfig, f_ext: &[f64; 6]) -> bool {
        let f = Self::magnitude(f_ext);
        if f.is_nan() || f > cfg.threshold_n {
            self.over = self.over.saturating_add(1);
        } else {
            self.over = 0;
        }
        self.over >= cfg.samples.max(1)
    }

    /// The cause is gone: force below threshold right now.
    pub fn clear(&self) -> bool {
        self.over == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn f(z: f64) -> [f64; 6] {
        [0.0, 0.0, z, 0.0, 0.0, 0.0]
    }

    #[test]
    fn single_sample_spike_is_rejected() {
        let cfg = ForceConfig::PAPER;
        let mut m = ForceMonitor::new();
        for k in 0..100 {
            let z = if k % 2 == 0 { 80.0 } else { 5.0 };
            assert!(!m.step(&cfg, &f(z)));
        }
    }

    #[test]
    fn non_finite_force_counts_as_over() {
        let cfg = ForceConfig::PAPER;
        let mut m = ForceMonitor::new();
        let trips: Vec<bool> = (0..3).map(|_| m.step(&cfg, &f(f64::NAN))).collect();
        assert_eq!(trips, [false, false, true]);
    }

    proptest! {
        /// Requirement (design §4.1): any force above 30 N sustained past the filter delay
        /// latches the e-stop, whatever came before.
        #[test]
        fn sustained_force_over_30n_always_trips_within_filter_delay(
            before in proptest::collection::vec(0.0f64..100.0, 0..50),
            over in 30.0001f64..1000.0,
            dir in proptest::array::uniform3(-1.0f64..1.0),
        ) {
            let cfg = ForceConfig::PAPER;
            let mut m = ForceMonitor::new();
            for z in before { m.step(&cfg, &f(z)); }
            let n = (dir[0]*dir[0] + dir[1]*dir[1] + dir[2]*dir[2]).sqrt().max(1e-3);
            let v = [over*dir[0]/n, over*dir[1]/n, over*dir[2]/n, 0.0, 0.0, 0.0];
            let v = if n <= 1e-3 { f(over) } else { v };
            let mut tripped = false;
            for _ in 0..=cfg.delay_ticks() { tripped |= m.step(&cfg, &v); }
            prop_assert!(tripped);
        }

        #[test]
        fn force_below_threshold_never_trips(zs in proptest::collection::vec(-30.0f64..30.0, 1..500)) {
            let cfg = ForceConfig::PAPER;
            let mut m = ForceMonitor::new();
            for z in zs { prop_assert!(!m.step(&cfg, &f(z))); }
        }
    }
}
