//! A switch on a GPIO line through the Linux GPIO character device, uAPI v2
//! (`/dev/gpiochipN`). The `gpiocdev` crate makes the line request (input, both edges,
//! bias, active-low); the line fd then yields `struct gpio_v2_line_event` records of 48
//! bytes, decoded here from bytes rather than by the crate, because the crate decodes only
//! through a live `Request` and the reader thread is also fed fake records (a socketpair
//! in the tests) where no chip exists.
//!
//! With `active_low` the kernel inverts the line, and edges are reported on the logical
//! value: "rising" is then the line going low — a switch to ground reads as rising on press.
//! Both edges are requested, so a contact bouncing on *release* cannot pass for a press:
//! debounce is done here, in software, on the kernel's event timestamps (CLOCK_MONOTONIC by
//! default) — an edge of either kind within `debounce` of the previously accepted one is a
//! bounce — and a press edge counts only after an accepted release (or as the first edge).
//! The kernel's own debounce (`with_debounce_period`) is not used: it filters each edge on
//! line level only and would not give the "press only after a release" rule.

use std::io;
use std::os::fd::{AsFd, OwnedFd};
use std::path::Path;

use dgui_rt::time::Duration;

/// `sizeof(struct gpio_v2_line_event)`.
pub const RECORD: usize = 48;
/// `enum gpio_v2_line_event_id`.
pub const EVENT_RISING_EDGE: u32 = 1;
pub const EVENT_FALLING_EDGE: u32 = 2;

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Edge {
    Rising,
    Falling,
}

impl Edge {
    pub const NAMES: [&'static str; 2] = ["rising", "falling"];
    pub fn name(self) -> &'static str {
        match self {
            Edge::Rising => "rising",
            Edge::Falling => "falling",
        }
    }
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "rising" => Some(Edge::Rising),
            "falling" => Some(Edge::Falling),
            _ => None,
        }
    }
    fn event_id(self) -> u32 {
        match self {
            Edge::Rising => EVENT_RISING_EDGE,
            Edge::Falling => EVENT_FALLING_EDGE,
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Bias {
    /// Leave the line's bias as the board set it.
    AsIs,
    PullUp,
    PullDown,
    Disabled,
}

impl Bias {
    pub const NAMES: [&'static str; 4] = ["as-is", "pull-up", "pull-down", "disabled"];
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
    pub fn from_name(s: &str) -> Option<Self> {
        const ALL: [Bias; 4] = [Bias::AsIs, Bias::PullUp, Bias::PullDown, Bias::Disabled];
        Self::NAMES.iter().position(|n| *n == s).map(|i| ALL[i])
    }
    fn cdev(self) -> Option<gpiocdev::line::Bias> {
        use gpiocdev::line::Bias as B;
        match self {
            Bias::AsIs => None,
            Bias::PullUp => Some(B::PullUp),
            Bias::PullDown => Some(B::PullDown),
            Bias::Disabled => Some(B::Disabled),
        }
    }
}

/// How the line is requested.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct LineSettings {
    pub offset: u32,
    pub active_low: bool,
    /// The (logical) edge that is a press.
    pub edge: Edge,
    pub bias: Bias,
}

impl LineSettings {
    /// The request as the crate will send it (both edges: see the module comment).
    pub fn builder(&self, chip: &Path, consumer: &str) -> gpiocdev::request::Builder {
        let mut b = gpiocdev::Request::builder();
        b.on_chip(chip)
            .with_consumer(consumer)
            .with_line(self.offset)
            .as_input()
            .with_edge_detection(gpiocdev::line::EdgeDetection::BothEdges)
            .with_bias(self.bias.cdev());
        if self.active_low {
            b.as_active_low();
        }
        b
    }
}

/// One `struct gpio_v2_line_event`.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct LineEvent {
    pub timestamp_ns: u64,
    pub id: u32,
    pub offset: u32,
    pub seqno: u32,
    pub line_seqno: u32,
}

impl LineEvent {
    pub fn encode(&self) -> [u8; RECORD] {
        let mut b = [0u8; RECORD];
        b[0..8].copy_from_slice(&self.timestamp_ns.to_ne_bytes());
        b[8..12].copy_from_slice(&self.id.to_ne_bytes());
        b[12..16].copy_from_slice(&self.offset.to_ne_bytes());
        b[16..20].copy_from_slice(&self.seqno.to_ne_bytes());
        b[20..24].copy_from_slice(&self.line_seqno.to_ne_bytes());
        b
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// Not exactly one record.
    Length(usize),
    /// Neither rising (1) nor falling (2).
    EventId(u32),
}

pub fn decode(b: &[u8]) -> Result<LineEvent, DecodeError> {
    let b: &[u8; RECORD] = b.try_into().map_err(|_| DecodeError::Length(b.len()))?;
    let u32_at = |o: usize| u32::from_ne_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let mut ts = [0u8; 8];
    ts.copy_from_slice(&b[0..8]);
    let ev = LineEvent {
        timestamp_ns: u64::from_ne_bytes(ts),
        id: u32_at(8),
        offset: u32_at(12),
        seqno: u32_at(16),
        line_seqno: u32_at(20),
    };
    match ev.id {
        EVENT_RISING_EDGE | EVENT_FALLING_EDGE => Ok(ev),
        id => Err(DecodeError::EventId(id)),
    }
}

/// Software debounce on event timestamps (sans-IO).
#[derive(Copy, Clone, Debug, Default)]
pub struct Debounce {
    period_ns: u64,
    last: Option<u64>,
}

impl Debounce {
    pub fn new(period: Duration) -> Self {
        Debounce {
            period_ns: period.as_micros().saturating_mul(1000),
            last: None,
        }
    }

    /// Whether an edge at `t_ns` counts; accepted edges restart the quiet period. A stamp
    /// older than the last accepted one (the line was re-requested) starts afresh.
    pub fn accept(&mut self, t_ns: u64) -> bool {
        let ok = match self.last {
            None => true,
            Some(last) => t_ns < last || t_ns - last >= self.period_ns,
        };
        if ok {
            self.last = Some(t_ns);
        }
        ok
    }
}

/// What one record means.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LineOutcome {
    Press,
    /// The other edge: the switch let go.
    Release,
    /// Within the debounce period of the previously accepted edge, or a press edge with no
    /// release since the last press (a lost or bounced release).
    Bounce,
    /// Undecodable, or an event for a line we did not request.
    Malformed,
}

/// Turns line-event records into presses.
#[derive(Copy, Clone, Debug)]
pub struct LineDecoder {
    pub offset: u32,
    pub edge: Edge,
    debounce: Debounce,
    /// The last accepted edge was a press: the next press edge needs a release first.
    held: bool,
}

impl LineDecoder {
    pub fn new(offset: u32, edge: Edge, debounce: Duration) -> Self {
        LineDecoder {
            offset,
            edge,
            debounce: Debounce::new(debounce),
            held: false,
        }
    }

    pub fn on_record(&mut self, b: &[u8]) -> LineOutcome {
        let ev = match decode(b) {
            Ok(ev) if ev.offset == self.offset => ev,
            _ => return LineOutcome::Malformed,
        };
        if !self.debounce.accept(ev.timestamp_ns) {
            return LineOutcome::Bounce;
        }
        let press = ev.id == self.edge.event_id();
        let was_held = std::mem::replace(&mut self.held, press);
        match (press, was_held) {
            (true, false) => LineOutcome::Press,
            (true, true) => LineOutcome::Bounce,
            (false, _) => LineOutcome::Release,
        }
    }
}

/// Requests `line` on `chip` for edge events; returns the line's fd (non-blocking). The
/// fd is a duplicate: dropping the crate's `Request` closes its own copy only, and the
/// line stays requested for as long as the reader holds the duplicate.
pub fn open(chip: &Path, line: &LineSettings) -> io::Result<OwnedFd> {
    let req = line.builder(chip, "dgui-confirm").request().map_err(|e| {
        io::Error::other(format!(
            "GPIO line {} on {}: {e}",
            line.offset,
            chip.display()
        ))
    })?;
    let fd = req.as_fd().try_clone_to_owned()?;
    super::source::set_nonblocking(&fd)?;
    Ok(fd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_asks_for_both_edges_bias_and_active_low() {
        use gpiocdev::line::{Bias as B, Direction, EdgeDetection};
        let s = LineSettings {
            offset: 17,
            active_low: true,
            edge: Edge::Rising,
            bias: Bias::PullUp,
        };
        let cfg = s
            .builder(Path::new("/dev/gpiochip0"), "dgui-confirm")
            .config();
        let lc = cfg.line_config(17).expect("line 17 requested");
        assert_eq!(lc.direction, Some(Direction::Input));
        assert_eq!(lc.edge_detection, Some(EdgeDetection::BothEdges));
        assert_eq!(lc.bias, Some(B::PullUp));
        assert!(lc.active_low);
        let as_is = LineSettings {
            bias: Bias::AsIs,
            active_low: false,
            ..s
        };
        let cfg = as_is.builder(Path::new("/dev/gpiochip0"), "x").config();
        let lc = cfg.line_config(17).unwrap();
        assert_eq!(lc.bias, None);
        assert!(!lc.active_low);
    }

    #[test]
    fn event_decodes_and_bad_ids_or_lengths_are_errors() {
        let ev = LineEvent {
            timestamp_ns: 123_456_789_000,
            id: EVENT_FALLING_EDGE,
            offset: 4,
            seqno: 9,
            line_seqno: 3,
        };
        assert_eq!(decode(&ev.encode()), Ok(ev));
        assert_eq!(decode(&[0u8; 47]), Err(DecodeError::Length(47)));
        let bad = LineEvent { id: 3, ..ev }.encode();
        assert_eq!(decode(&bad), Err(DecodeError::EventId(3)));
    }

    #[test]
    fn debounce_ignores_edges_inside_the_period() {
        let mut d = Debounce::new(Duration::from_millis(20));
        let ms = 1_000_000u64;
        assert!(d.accept(100 * ms));
        assert!(!d.accept(105 * ms));
        assert!(!d.accept(119 * ms));
        assert!(d.accept(120 * ms));
        assert!(d.accept(5 * ms), "an older stamp starts afresh");
        let mut off = Debounce::new(Duration::ZERO);
        assert!(off.accept(1) && off.accept(1));
    }

    #[test]
    fn release_bounce_is_not_a_press() {
        let ms = 1_000_000u64;
        let ev = |t: u64, id: u32| {
            LineEvent {
                timestamp_ns: t * ms,
                id,
                offset: 5,
                seqno: 0,
                line_seqno: 0,
            }
            .encode()
        };
        let (r, f) = (EVENT_RISING_EDGE, EVENT_FALLING_EDGE);
        let mut d = LineDecoder::new(5, Edge::Rising, Duration::from_millis(10));
        let got: Vec<LineOutcome> = [
            ev(100, r), // press
            ev(102, f), // press bounce
            ev(103, r),
            ev(600, f), // release after holding
            ev(601, r), // release bounce
            ev(604, f),
            ev(900, r), // next press
            ev(950, r), // a lost release: not a second press
        ]
        .iter()
        .map(|b| d.on_record(b))
        .collect();
        use LineOutcome::*;
        assert_eq!(
            got,
            [Press, Bounce, Bounce, Release, Bounce, Bounce, Press, Bounce]
        );
        let other_line = LineEvent {
            offset: 6,
            ..decode(&ev(1000, f)).unwrap()
        };
        assert_eq!(d.on_record(&other_line.encode()), Malformed);
        assert_eq!(d.on_record(&[1, 2, 3]), Malformed);
    }
}
