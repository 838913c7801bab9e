//! The evdev switch end to end: real 24-byte `input_event` records written into a socketpair
//! (whole records per message, like the device) or a named pipe reach the reader thread,
//! and only presses of the configured key come out — repeats, releases, other keys and
//! garbage are counted, never delivered, never a panic. The device going away is survived.

use std::io::Write;
use std::os::fd::{FromRawFd, OwnedFd};
use std::sync::mpsc;
use std::time::{Duration as StdDuration, Instant as StdInstant};

use dgui::confirm::evdev::{InputEvent, EV_KEY, EV_SYN, SYN_DROPPED};
use dgui::confirm::gate::GateConfig;
use dgui::confirm::source::{EvdevDecoder, StatsSnapshot, SwitchSource};
use dgui::confirm::{Confirm, SwitchSpec};
use dgui_rt::intent::Action;
use dgui_rt::runner::monotonic_now;

const KEY_ENTER: u16 = 28;
const KEY_SPACE: u16 = 57;
/// Bounded waits: only a hang fails them.
const PATIENCE: StdDuration = StdDuration::from_secs(10);

/// A SOCK_SEQPACKET pair: message boundaries are kept, as the device keeps records whole.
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
    assert_eq!(r, 0, "socketpair: {}", std::io::Error::last_os_error());
    // SAFETY: both fds were just created and are owned by nobody else.
    unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) }
}

fn send(fd: &OwnedFd, bytes: &[u8]) {
    use std::os::fd::AsRawFd;
    // SAFETY: bytes is valid for its length.
    let n = unsafe { libc::send(fd.as_raw_fd(), bytes.as_ptr().cast(), bytes.len(), 0) };
    assert_eq!(
        n as usize,
        bytes.len(),
        "{}",
        std::io::Error::last_os_error()
    );
}

/// A source whose every (re)open hands out the read end of a fresh pair; the test gets the
/// write ends in order.
fn source_over_pairs() -> (SwitchSource, mpsc::Receiver<OwnedFd>) {
    let (tx, rx) = mpsc::channel();
    let opener = Box::new(move || {
        let (ours, theirs) = seqpacket_pair();
        tx.send(theirs)
            .map_err(|_| std::io::Error::other("test ended"))?;
        Ok(ours)
    });
    let src =
        SwitchSource::spawn("test pair".into(), opener, EvdevDecoder { key: KEY_ENTER }).unwrap();
    (src, rx)
}

fn wait_stats(src: &SwitchSource, done: impl Fn(&StatsSnapshot) -> bool) -> StatsSnapshot {
    let start = StdInstant::now();
    loop {
        let s = src.stats();
        if done(&s) {
            return s;
        }
        assert!(start.elapsed() < PATIENCE, "timed out; stats {s:?}");
        std::thread::sleep(StdDuration::from_millis(5));
    }
}

#[test]
fn only_presses_of_the_configured_key_are_delivered() {
    let (src, writers) = source_over_pairs();
    let w = writers.recv_timeout(PATIENCE).unwrap();
    let before = monotonic_now();
    let key = |code, value| InputEvent::key(code, value).encode();
    let syn = |code| {
        InputEvent {
            kind: EV_SYN,
            code,
            value: 0,
            ..InputEvent::key(0, 0)
        }
        .encode()
    };
    // Press, held (autorepeat ×3), released; another key pressed and released; a SYN report.
    let mut burst = Vec::new();
    for rec in [
        key(KEY_ENTER, 1),
        syn(0),
        key(KEY_ENTER, 2),
        key(KEY_ENTER, 2),
        key(KEY_ENTER, 2),
        key(KEY_ENTER, 0),
        key(KEY_SPACE, 1),
        key(KEY_SPACE, 0),
    ] {
        burst.extend_from_slice(&rec);
    }
    send(&w, &burst);
    let t = src.recv_timeout(PATIENCE).expect("the press");
    assert!(t >= before, "stamped on the executive's clock at receipt");
    // Garbage: a truncated record, an impossible key value, a kernel overflow report.
    send(&w, &key(KEY_ENTER, 1)[..13]);
    send(&w, &key(KEY_ENTER, 7));
    send(&w, &syn(SYN_DROPPED));
    // A second real press after all that still arrives.
    send(&w, &key(KEY_ENTER, 1));
    src.recv_timeout(PATIENCE).expect("the second press");
    let s = wait_stats(&src, |s| s.kernel_dropped == 1);
    assert_eq!(s.presses, 2);
    assert_eq!(s.repeats, 3);
    assert_eq!(s.releases, 1);
    assert_eq!(s.other, 3, "space ×2 and the SYN_REPORT");
    assert_eq!(s.short_reads, 1);
    assert_eq!(s.malformed, 1);
    assert_eq!(src.try_recv(), None, "nothing else was a press");
}

#[test]
fn a_record_split_off_its_end_drops_the_tail_only() {
    let (src, writers) = source_over_pairs();
    let w = writers.recv_timeout(PATIENCE).unwrap();
    let mut b = InputEvent::key(KEY_ENTER, 1).encode().to_vec();
    b.extend_from_slice(&[0xAB; 10]);
    send(&w, &b);
    src.recv_timeout(PATIENCE)
        .expect("the whole record before the tail");
    let s = wait_stats(&src, |s| s.short_reads == 1);
    assert_eq!(s.presses, 1);
}

#[test]
fn an_unplugged_device_is_reopened_and_presses_flow_again() {
    let (src, writers) = source_over_pairs();
    let w1 = writers.recv_timeout(PATIENCE).unwrap();
    send(&w1, &InputEvent::key(KEY_ENTER, 1).encode());
    src.recv_timeout(PATIENCE).expect("press before the unplug");
    drop(w1); // the reader sees end of file, as after a USB unplug
    let w2 = writers.recv_timeout(PATIENCE).expect("reopened");
    send(&w2, &InputEvent::key(KEY_ENTER, 1).encode());
    src.recv_timeout(PATIENCE).expect("press after the reopen");
    assert_eq!(src.stats().opens, 2);
}

#[test]
fn a_named_pipe_device_path_is_read_like_the_device() {
    let dir = std::env::temp_dir().join(format!("dgui-confirm-fifo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("event-switch");
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: c is a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    // Held open read-write so the pipe always has a writer, as a device always has events.
    let mut w = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)
        .unwrap();
    let spec = SwitchSpec::Evdev {
        device: path.clone(),
        key: 0x100, // BTN_0
        grab: false,
    };
    let src = SwitchSource::open(&spec).unwrap();
    wait_stats(&src, |s| s.opens == 1);
    w.write_all(&InputEvent::key(0x100, 1).encode()).unwrap();
    w.write_all(&InputEvent::key(0x100, 0).encode()).unwrap();
    src.recv_timeout(PATIENCE)
        .expect("BTN_0 press through the fifo");
    wait_stats(&src, |s| s.releases == 1);
    drop(src);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn grab_on_something_that_is_not_an_input_device_is_an_error() {
    let f = std::env::temp_dir().join(format!("dgui-confirm-notdev-{}", std::process::id()));
    std::fs::write(&f, b"").unwrap();
    let e = dgui::confirm::evdev::open(&f, true).unwrap_err();
    assert!(e.to_string().contains("EVIOCGRAB"), "{e}");
    assert!(dgui::confirm::evdev::open(&f, false).is_ok());
    let _ = std::fs::remove_file(&f);
}

#[test]
fn a_press_after_the_look_releases_the_action_through_confirm() {
    let (src, writers) = source_over_pairs();
    let w = writers.recv_timeout(PATIENCE).unwrap();
    let mut c = Confirm::new(GateConfig::default(), src);
    // A press before any look: nothing happens, ever.
    send(&w, &InputEvent::key(KEY_ENTER, 1).encode());
    wait_until(|| c.switch_stats().presses == 1);
    assert_eq!(c.poll(monotonic_now()), None);
    // The look, then two presses: one release only.
    assert_eq!(c.filter(Action::GripperClose, monotonic_now()), None);
    assert_eq!(
        c.filter(Action::Pause, monotonic_now()),
        Some(Action::Pause)
    );
    assert_eq!(c.filter(Action::GripperClose, monotonic_now()), None);
    std::thread::sleep(StdDuration::from_millis(2)); // the press must come strictly after
    send(&w, &InputEvent::key(KEY_ENTER, 1).encode());
    send(&w, &InputEvent::key(KEY_ENTER, 1).encode());
    wait_until(|| c.switch_stats().presses == 3);
    assert_eq!(c.poll(monotonic_now()), Some(Action::GripperClose));
    assert_eq!(c.poll(monotonic_now()), None);
    let g = c.gate().counters();
    assert_eq!((g.confirmed, g.stray_presses, g.cancelled), (1, 2, 1));
    assert_eq!(EV_KEY, 1);
}

fn wait_until(f: impl Fn() -> bool) {
    let start = StdInstant::now();
    while !f() {
        assert!(start.elapsed() < PATIENCE, "timed out");
        std::thread::sleep(StdDuration::from_millis(5));
    }
}

#[test]
fn disabled_confirm_builds_nothing_and_a_missing_device_is_not_fatal() {
    let mut cfg = dgui::config::ConfirmConfig::default();
    assert!(Confirm::from_config(&cfg).unwrap().is_none());
    cfg.enabled = true;
    assert!(Confirm::from_config(&cfg).is_err(), "no device named");
    cfg.evdev.device = Some("/nonexistent/dgui-switch".into());
    let c = Confirm::from_config(&cfg).unwrap().expect("enabled");
    // The reader keeps retrying in the background; nothing is released meanwhile.
    let mut c = c;
    assert_eq!(c.filter(Action::Arm, monotonic_now()), None);
    assert_eq!(c.poll(monotonic_now()), None);
    assert_eq!(c.switch_stats().opens, 0);
}
