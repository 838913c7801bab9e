//! The GPIO switch on bytes: 48-byte `gpio_v2_line_event` records through the reader thread
//! (a socketpair stands in for the line fd), with software debounce and release-bounce
//! rejection. The GPIO_V2_GET_LINE_IOCTL request itself needs a real chip or gpio-sim and is
//! not exercised here beyond its layout.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::mpsc;
use std::time::{Duration as StdDuration, Instant as StdInstant};

use dgui::confirm::gpio::{Bias, Edge};
use dgui::confirm::gpio::{
    LineDecoder, LineEvent, LineSettings, EVENT_FALLING_EDGE, EVENT_RISING_EDGE,
};
use dgui::confirm::source::SwitchSource;
use dgui::confirm::SwitchSpec;
use dgui_rt::time::Duration;

const PATIENCE: StdDuration = StdDuration::from_secs(10);
const LINE: u32 = 17;

fn seqpacket_pair() -> (OwnedFd, OwnedFd) {
    let mut fds = [0; 2];
    // SAFETY: fds has room for two descriptors.
    let r = unsafe {
        libc::socketpair(
            libc::AF_UNIX,
            libc::SOCK_SEQPACKET | libc::SOCK_CLOEXEC,
            0,
            fds.as_mut_ptr(),
        )
    };
    assert_eq!(r, 0);
    // SAFETY: both fds were just created and are owned by nobody else.
    unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) }
}

fn send(fd: &OwnedFd, bytes: &[u8]) {
    // SAFETY: bytes is valid for its length.
    let n = unsafe { libc::send(fd.as_raw_fd(), bytes.as_ptr().cast(), bytes.len(), 0) };
    assert_eq!(n as usize, bytes.len());
}

fn edge(ms: u64, id: u32, seq: u32) -> [u8; 48] {
    LineEvent {
        timestamp_ns: ms * 1_000_000,
        id,
        offset: LINE,
        seqno: seq,
        line_seqno: seq,
    }
    .encode()
}

#[test]
fn a_bouncing_switch_gives_one_press_per_push() {
    let (tx, rx) = mpsc::channel();
    let opener = Box::new(move || {
        let (ours, theirs) = seqpacket_pair();
        tx.send(theirs)
            .map_err(|_| std::io::Error::other("test ended"))?;
        Ok(ours)
    });
    let dec = LineDecoder::new(LINE, Edge::Falling, Duration::from_millis(15));
    let src = SwitchSource::spawn("test line".into(), opener, dec).unwrap();
    let w = rx.recv_timeout(PATIENCE).unwrap();
    let (r, f) = (EVENT_RISING_EDGE, EVENT_FALLING_EDGE);
    // Push 1 (falling = press here) with bounce, held, released with bounce.
    let mut b = Vec::new();
    for (i, (t, id)) in [
        (1000, f),
        (1002, r),
        (1004, f),
        (1400, r),
        (1401, f),
        (1409, r),
    ]
    .into_iter()
    .enumerate()
    {
        b.extend_from_slice(&edge(t, id, i as u32));
    }
    send(&w, &b);
    src.recv_timeout(PATIENCE).expect("push 1");
    // Push 2, clean; then a record for another line and a truncated one.
    send(&w, &edge(2000, f, 7));
    src.recv_timeout(PATIENCE).expect("push 2");
    let mut other = LineEvent {
        timestamp_ns: 2100,
        id: r,
        offset: LINE + 1,
        seqno: 8,
        line_seqno: 1,
    }
    .encode()
    .to_vec();
    send(&w, &other);
    other.truncate(20);
    send(&w, &other);
    let start = StdInstant::now();
    let s = loop {
        let s = src.stats();
        if s.short_reads == 1 {
            break s;
        }
        assert!(start.elapsed() < PATIENCE, "{s:?}");
        std::thread::sleep(StdDuration::from_millis(5));
    };
    assert_eq!(s.presses, 2);
    assert_eq!(s.releases, 1);
    assert_eq!(s.repeats, 4, "four bounces");
    assert_eq!(s.malformed, 1, "the other line's event");
    assert_eq!(src.try_recv(), None);
}

#[test]
fn a_missing_chip_is_retried_not_fatal() {
    let spec = SwitchSpec::Gpio {
        chip: "/nonexistent/gpiochip9".into(),
        line: LineSettings {
            offset: 3,
            active_low: true,
            edge: Edge::Rising,
            bias: Bias::PullUp,
        },
        debounce: Duration::from_millis(20),
    };
    let src = SwitchSource::open(&spec).unwrap();
    assert_eq!(src.try_recv(), None);
    assert_eq!(src.stats().opens, 0);
}

#[test]
fn a_chip_path_that_is_not_a_gpio_chip_is_refused() {
    // /dev/null opens read-write but is no GPIO chip: the request must fail, not hang.
    let line = LineSettings {
        offset: 0,
        active_low: false,
        edge: Edge::Rising,
        bias: Bias::AsIs,
    };
    let e = dgui::confirm::gpio::open(std::path::Path::new("/dev/null"), &line).unwrap_err();
    assert!(e.to_string().contains("GPIO line 0 on /dev/null"), "{e}");
}
