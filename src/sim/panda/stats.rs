//! Link figures the simulated robot measures from its side of the wire.

/// Counters of the robot's UDP/TCP link, monotonic over the simulator's life.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct LinkStats {
    pub states_sent: u64,
    /// Fresh commands used by the controller.
    pub commands: u64,
    /// Motion cycles that had no fresh command (extrapolated by the robot).
    pub missed_cycles: u64,
    /// Command datagrams from the client that did not decode (size, bool bytes) or
    /// echoed a message_id the robot never sent.
    pub malformed: u64,
    /// Datagrams from anyone but the connected client's UDP address.
    pub foreign: u64,
    /// Commands older than one already used (reordered or duplicated).
    pub stale: u64,
    /// Commands that answered a state older than the newest one sent: the cycle they
    /// were for is over, so, as on the real FCI, they count as lost.
    pub late: u64,
    /// Times the simulator itself woke late, and the robot milliseconds no state went out
    /// for because of it: message_id skips them (it is the clock), the arm extrapolates
    /// through up to 20 of them, none counts as a lost command.
    pub sim_overruns: u64,
    pub skipped_ticks: u64,
    pub robot_connections: u64,
    pub gripper_connections: u64,
    /// Connect requests refused for their version.
    pub rejected_connects: u64,
    /// TCP sessions dropped for unparsable requests.
    pub tcp_protocol_errors: u64,
    /// Reflexes so far and the error bits of the newest: the state's own error fields
    /// clear on recovery, so a test that looks afterwards would not see them.
    pub reflexes: u64,
    pub last_reflex: u64,
}

/// State-sent → command-received round trips, 1 µs bins up to 100 ms.
#[derive(Clone, Debug)]
pub struct RttHistogram {
    bins: Vec<u64>,
    overflow: u64,
    count: u64,
    max_us: u64,
}

const BINS: usize = 100_000;

impl Default for RttHistogram {
    fn default() -> Self {
        RttHistogram {
            bins: vec![0; BINS],
            overflow: 0,
            count: 0,
            max_us: 0,
        }
    }
}

impl RttHistogram {
    pub fn record(&mut self, us: u64) {
        match self.bins.get_mut(us as usize) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
        self.count += 1;
        self.max_us = self.max_us.max(us);
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn max_us(&self) -> u64 {
        self.max_us
    }

    /// Smallest value with at least `p` (0..1) of the samples at or below it.
    pub fn percentile_us(&self, p: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (us, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return us as u64;
            }
        }
        self.max_us
    }

    /// Adds another histogram's samples.
    pub fn merge(&mut self, other: &RttHistogram) {
        for (a, b) in self.bins.iter_mut().zip(&other.bins) {
            *a += b;
        }
        self.overflow += other.overflow;
        self.count += other.count;
        self.max_us = self.max_us.max(other.max_us);
    }

    pub fn clear(&mut self) {
        self.bins.iter_mut().for_each(|b| *b = 0);
        self.overflow = 0;
        self.count = 0;
        self.max_us = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = RttHistogram::default();
        for us in 1..=1000 {
            h.record(us);
        }
        assert_eq!(h.percentile_us(0.5), 500);
        assert_eq!(h.percentile_us(0.99), 990);
        assert_eq!(h.percentile_us(1.0), 1000);
        h.record(250_000);
        assert_eq!(h.max_us(), 250_000);
        assert_eq!(h.percentile_us(1.0), 250_000);
    }
}
