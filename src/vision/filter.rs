//! Fixation filter on the raw gaze stream, sans-IO: within a fixation it averages the last
//! few samples; a jump beyond the saccade threshold is held for one sample and then either
//! confirmed (the next sample lands near it: a saccade, the average restarts there) or
//! dropped (the next sample is back: a single-sample outlier). So a real saccade reaches
//! the output one sample late at most, and a lone spike never does.
//!
//! Works in scene-camera pixels; the threshold comes in degrees and is turned into pixels
//! with the camera's focal length.

/// At most this many samples are averaged.
pub const MAX_WINDOW: usize = 16;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Filtered {
    pub px: [f64; 2],
    /// Samples averaged into `px` (1 right after a saccade).
    pub samples: usize,
}

#[derive(Clone, Debug)]
pub struct FixationFilter {
    window: usize,
    saccade_px: f64,
    buf: [[f64; 2]; MAX_WINDOW],
    len: usize,
    next: usize,
    pending: Option<[f64; 2]>,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

impl FixationFilter {
    pub fn new(window: usize, saccade_px: f64) -> Self {
        FixationFilter {
            window: window.clamp(1, MAX_WINDOW),
            saccade_px: saccade_px.max(0.0),
            buf: [[0.0; 2]; MAX_WINDOW],
            len: 0,
            next: 0,
            pending: None,
        }
    }

    pub fn reset(&mut self) {
        self.len = 0;
        self.next = 0;
        self.pending = None;
    }

    fn push(&mut self, p: [f64; 2]) {
        self.buf[self.next] = p;
        self.next = (self.next + 1) % self.window;
        self.len = (self.len + 1).min(self.window);
    }

    fn restart(&mut self, pts: &[[f64; 2]]) {
        self.len = 0;
        self.next = 0;
        for &p in pts {
            self.push(p);
        }
    }

    fn mean(&self) -> [f64; 2] {
        let n = self.len.max(1) as f64;
        let (x, y) = self.buf[..self.len]
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
        [x / n, y / n]
    }

    fn out(&self) -> Filtered {
        Filtered {
            px: self.mean(),
            samples: self.len,
        }
    }

    /// One sample (`None`: invalid, a blink). A blink keeps the fixation: after it the eye
    /// is usually where it was, and if not, the next sample starts a saccade as usual.
    pub fn step(&mut self, px: Option<[f64; 2]>) -> Option<Filtered> {
        let p = px.filter(|p| p[0].is_finite() && p[1].is_finite());
        let Some(p) = p else {
            self.pending = None;
            return None;
        };
        if self.len == 0 {
            self.push(p);
            return Some(self.out());
        }
        if dist(p, self.mean()) <= self.saccade_px {
            // A held spike that the eye came back from is dropped.
            self.pending = None;
            self.push(p);
            return Some(self.out());
        }
        match self.pending.take() {
            None => {
                // Hold one sample: saccade or spike?
                self.pending = Some(p);
                Some(self.out())
            }
            Some(q) if dist(p, q) <= self.saccade_px => {
                self.restart(&[q, p]);
                Some(self.out())
            }
            Some(_) => {
                // Scattered: never hold more than one sample, start over at the newest.
                self.restart(&[p]);
                Some(self.out())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spike_is_dropped_and_a_saccade_follows_one_sample_late() {
        let mut f = FixationFilter::new(5, 20.0);
        for _ in 0..5 {
            f.step(Some([100.0, 100.0]));
        }
        assert_eq!(f.step(Some([300.0, 100.0])).unwrap().px, [100.0, 100.0]);
        assert_eq!(f.step(Some([101.0, 100.0])).unwrap().samples, 5);
        assert_eq!(f.step(Some([300.0, 100.0])).unwrap().px, [100.2, 100.0]);
        let o = f.step(Some([302.0, 100.0])).unwrap();
        assert_eq!((o.px, o.samples), ([301.0, 100.0], 2));
    }
}
