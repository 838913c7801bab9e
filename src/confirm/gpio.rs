//! A switch on a GPIO line through the Linux GPIO character device, uAPI v2
//! (`/dev/gpiochipN`, `GPIO_V2_GET_LINE_IOCTL`). The request asks for edge events on one
//! input line; the line fd then yields `struct gpio_v2_line_event` records of 48 bytes.
//! Layouts and numbers are those of linux/gpio.h (checked against the installed header:
//! request 592 bytes, config 272, event 48, ioctl 0xC250B407).
//!
//! With `active_low` the kernel inverts the line, and edges are reported on the logical
//! value: "rising" is then the line going low — a switch to ground reads as rising on press.
//! Both edges are requested, so a contact bouncing on *release* cannot pass for a press:
//! debounce is done here, in software, on the kernel's event timestamps (CLOCK_MONOTONIC by
//! default) — an edge of either kind within `debounce` of the previously accepted one is a
//! bounce — and a press edge counts only after an accepted release (or as the first edge).

use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;

use dgui_rt::time::Duration;

/// `sizeof(struct gpio_v2_line_event)`.
pub const RECORD: usize = 48;
pub const GPIO_V2_LINES_MAX: usize = 64;
pub const GPIO_MAX_NAME_SIZE: usize = 32;
pub const GPIO_V2_LINE_NUM_ATTRS_MAX: usize = 10;
/// `_IOWR(0xB4, 0x07, struct gpio_v2_line_request)`.
pub const GPIO_V2_GET_LINE_IOCTL: libc::c_ulong =
    ioc(3, 0xB4, 0x07, std::mem::size_of::<LineRequest>());

pub const FLAG_ACTIVE_LOW: u64 = 1 << 1;
pub const FLAG_INPUT: u64 = 1 << 2;
pub const FLAG_EDGE_RISING: u64 = 1 << 4;
pub const FLAG_EDGE_FALLING: u64 = 1 << 5;
pub const FLAG_BIAS_PULL_UP: u64 = 1 << 8;
pub const FLAG_BIAS_PULL_DOWN: u64 = 1 << 9;
pub const FLAG_BIAS_DISABLED: u64 = 1 << 10;

pub const EVENT_RISING_EDGE: u32 = 1;
pub const EVENT_FALLING_EDGE: u32 = 2;

const fn ioc(dir: u64, ty: u64, nr: u64, size: usize) -> libc::c_ulong {
    ((dir << 30) | ((size as u64) << 16) | (ty << 8) | nr) as libc::c_ulong
}

/// `struct gpio_v2_line_attribute`; the union is read as its widest member (u64).
#[repr(C)]
#[derive(Copy, Clone, Default)]
pub struct LineAttribute {
    pub id: u32,
    pub padding: u32,
    pub value: u64,
}

/// `struct gpio_v2_line_config_attribute`.
#[repr(C)]
#[derive(Copy, Clone, Default)]
pub struct LineConfigAttribute {
    pub attr: LineAttribute,
    pub mask: u64,
}

/// `struct gpio_v2_line_config`.
#[repr(C)]
#[derive(Copy, Clone, Default)]
pub struct LineConfig {
    pub flags: u64,
    pub num_attrs: u32,
    pub padding: [u32; 5],
    pub attrs: [LineConfigAttribute; GPIO_V2_LINE_NUM_ATTRS_MAX],
}

/// `struct gpio_v2_line_request`.
#[repr(C)]
#[derive(Copy, Clone)]
pub struct LineRequest {
    pub offsets: [u32; GPIO_V2_LINES_MAX],
    pub consumer: [u8; GPIO_MAX_NAME_SIZE],
    pub config: LineConfig,
    pub num_lines: u32,
    pub event_buffer_size: u32,
    pub padding: [u32; 5],
    /// Filled in by the kernel: the line's fd.
    pub fd: i32,
}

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
    fn flag(self) -> u64 {
        match self {
            Bias::AsIs => 0,
            Bias::PullUp => FLAG_BIAS_PULL_UP,
            Bias::PullDown => FLAG_BIAS_PULL_DOWN,
            Bias::Disabled => FLAG_BIAS_DISABLED,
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
    pub fn flags(&self) -> u64 {
        let al = if self.active_low { FLAG_ACTIVE_LOW } else { 0 };
        FLAG_INPUT | al | FLAG_EDGE_RISING | FLAG_EDGE_FALLING | self.bias.flag()
    }

    pub fn request(&self, consumer: &str) -> LineRequest {
        let mut r = LineRequest {
            offsets: [0; GPIO_V2_LINES_MAX],
            consumer: [0; GPIO_MAX_NAME_SIZE],
            config: LineConfig {
                flags: self.flags(),
                ..LineConfig::default()
            },
            num_lines: 1,
            // 0 = the kernel's default (16 events per line).
            event_buffer_size: 0,
            padding: [0; 5],
            fd: -1,
        };
        r.offsets[0] = self.offset;
        let n = consumer.len().min(GPIO_MAX_NAME_SIZE - 1);
        r.consumer[..n].copy_from_slice(&consumer.as_bytes()[..n]);
        r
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
/// chip fd is closed again: the line fd keeps the request alive.
pub fn open(chip: &Path, line: &LineSettings) -> io::Result<OwnedFd> {
    let c = CString::new(chip.as_os_str().as_bytes())
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "path holds a NUL byte"))?;
    // SAFETY: c is NUL-terminated; the fd is owned right below.
    let raw = unsafe { libc::open(c.as_ptr(), libc::O_RDWR | libc::O_CLOEXEC) };
    if raw < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: raw was just opened and is owned by nobody else.
    let chip_fd = unsafe { OwnedFd::from_raw_fd(raw) };
    let mut req = line.request("dgui-confirm");
    // SAFETY: req is a properly laid out gpio_v2_line_request the kernel reads and writes.
    let r = unsafe {
        libc::ioctl(
            chip_fd.as_raw_fd(),
            GPIO_V2_GET_LINE_IOCTL as _,
            &mut req as *mut LineRequest,
        )
    };
    if r < 0 {
        let e = io::Error::last_os_error();
        return Err(io::Error::new(
            e.kind(),
            format!("GPIO_V2_GET_LINE_IOCTL line {}: {e}", line.offset),
        ));
    }
    if req.fd < 0 {
        return Err(io::Error::other("the kernel returned no line fd"));
    }
    // SAFETY: the kernel handed us this fd in req.fd.
    let fd = unsafe { OwnedFd::from_raw_fd(req.fd) };
    // SAFETY: F_GETFL/F_SETFL on an open fd.
    unsafe {
        let fl = libc::fcntl(fd.as_raw_fd(), libc::F_GETFL);
        if fl >= 0 {
            libc::fcntl(fd.as_raw_fd(), libc::F_SETFL, fl | libc::O_NONBLOCK);
        }
    }
    Ok(fd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    #[test]
    fn struct_layouts_match_linux_gpio_h() {
        assert_eq!(size_of::<LineAttribute>(), 16);
        assert_eq!(size_of::<LineConfigAttribute>(), 24);
        assert_eq!(size_of::<LineConfig>(), 272);
        assert_eq!(offset_of!(LineConfig, attrs), 32);
        assert_eq!(size_of::<LineRequest>(), 592);
        assert_eq!(offset_of!(LineRequest, consumer), 256);
        assert_eq!(offset_of!(LineRequest, config), 288);
        assert_eq!(offset_of!(LineRequest, num_lines), 560);
        assert_eq!(offset_of!(LineRequest, event_buffer_size), 564);
        assert_eq!(offset_of!(LineRequest, fd), 588);
        assert_eq!(GPIO_V2_GET_LINE_IOCTL, 0xC250_B407);
    }

    #[test]
    fn request_carries_flags_offset_and_consumer() {
        let s = LineSettings {
            offset: 17,
            active_low: true,
            edge: Edge::Rising,
            bias: Bias::PullUp,
        };
        let r = s.request("dgui-confirm");
        assert_eq!(r.offsets[0], 17);
        assert_eq!(r.num_lines, 1);
        assert_eq!(r.config.flags, 0x4 | 0x2 | 0x10 | 0x20 | 0x100);
        assert_eq!(&r.consumer[..12], b"dgui-confirm");
        assert_eq!(r.consumer[12], 0);
        let long = s.request(&"x".repeat(40));
        assert_eq!(long.consumer[31], 0, "consumer stays NUL-terminated");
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
