//! A key or button on a Linux input device (`/dev/input/eventN`, `/dev/input/by-id/…`):
//! the kernel's `struct input_event` as 64-bit Linux delivers it (24 bytes, native
//! endian: `struct timeval` as two i64, then `type` u16, `code` u16, `value` i32). The
//! device only ever returns whole records; anything else (a pipe standing in for it, a
//! truncated read) is counted and dropped.
//!
//! The event's own timestamp is on CLOCK_REALTIME (or whatever the device was set to) and
//! is not used: presses are stamped on the executive's clock when they are read.
//!
//! Records are decoded here from bytes, not by the `evdev` crate, so the reader thread can
//! be fed by anything that delivers them (a socketpair or FIFO in the tests). The crate
//! does the EVIOCGRAB; opening stays plain because the crate's open queries the device's
//! capabilities first, which a FIFO standing in for the device cannot answer.

use std::io;
use std::os::fd::{AsFd, OwnedFd};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// `sizeof(struct input_event)` on 64-bit Linux.
pub const RECORD: usize = 24;
pub const EV_SYN: u16 = 0x00;
pub const EV_KEY: u16 = 0x01;
/// The kernel's buffer overflowed: events were lost.
pub const SYN_DROPPED: u16 = 3;
/// `KEY_MAX` from input-event-codes.h.
pub const KEY_MAX: u16 = 0x2ff;

/// Names accepted for `evdev.key`, with their codes from linux/input-event-codes.h.
pub const KEY_NAMES: [(&str, u16); 20] = [
    ("KEY_ESC", 1),
    ("KEY_ENTER", 28),
    ("KEY_A", 30),
    ("KEY_SPACE", 57),
    ("KEY_F1", 59),
    ("KEY_F12", 88),
    ("KEY_KPENTER", 96),
    ("KEY_PLAYPAUSE", 164),
    ("KEY_OK", 0x160),
    ("KEY_SELECT", 0x161),
    ("BTN_0", 0x100),
    ("BTN_1", 0x101),
    ("BTN_2", 0x102),
    ("BTN_3", 0x103),
    ("BTN_LEFT", 0x110),
    ("BTN_RIGHT", 0x111),
    ("BTN_MIDDLE", 0x112),
    ("BTN_TRIGGER", 0x120),
    ("BTN_SOUTH", 0x130),
    ("BTN_EAST", 0x131),
];

/// A key code from a name in [`KEY_NAMES`] or a number (decimal or `0x…`) up to `KEY_MAX`.
pub fn key_from_name(s: &str) -> Option<u16> {
    if let Some((_, c)) = KEY_NAMES.iter().find(|(n, _)| *n == s) {
        return Some(*c);
    }
    let n = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u16::from_str_radix(hex, 16).ok()?,
        None => s.parse::<u16>().ok()?,
    };
    (n <= KEY_MAX).then_some(n)
}

pub fn key_name(code: u16) -> Option<&'static str> {
    KEY_NAMES.iter().find(|(_, c)| *c == code).map(|(n, _)| *n)
}

/// One decoded `struct input_event`.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct InputEvent {
    pub tv_sec: i64,
    pub tv_usec: i64,
    pub kind: u16,
    pub code: u16,
    pub value: i32,
}

impl InputEvent {
    pub fn key(code: u16, value: i32) -> Self {
        InputEvent {
            tv_sec: 0,
            tv_usec: 0,
            kind: EV_KEY,
            code,
            value,
        }
    }

    /// The 24 bytes the kernel would deliver.
    pub fn encode(&self) -> [u8; RECORD] {
        let mut b = [0u8; RECORD];
        b[0..8].copy_from_slice(&self.tv_sec.to_ne_bytes());
        b[8..16].copy_from_slice(&self.tv_usec.to_ne_bytes());
        b[16..18].copy_from_slice(&self.kind.to_ne_bytes());
        b[18..20].copy_from_slice(&self.code.to_ne_bytes());
        b[20..24].copy_from_slice(&self.value.to_ne_bytes());
        b
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// Not exactly one record.
    Length(usize),
}

pub fn decode(b: &[u8]) -> Result<InputEvent, DecodeError> {
    let b: &[u8; RECORD] = b.try_into().map_err(|_| DecodeError::Length(b.len()))?;
    let i64_at = |o: usize| i64::from_ne_bytes(b[o..o + 8].try_into().unwrap_or([0; 8]));
    Ok(InputEvent {
        tv_sec: i64_at(0),
        tv_usec: i64_at(8),
        kind: u16::from_ne_bytes([b[16], b[17]]),
        code: u16::from_ne_bytes([b[18], b[19]]),
        value: i32::from_ne_bytes([b[20], b[21], b[22], b[23]]),
    })
}

/// What one event means for the configured key.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum KeyEvent {
    Press,
    Release,
    /// Autorepeat while held: never a new press.
    Repeat,
    /// Another key, or not a key event.
    Other,
    /// The kernel dropped events (SYN_DROPPED).
    Dropped,
    /// EV_KEY for our key with a value the kernel never sends.
    Malformed,
}

pub fn classify(ev: &InputEvent, key: u16) -> KeyEvent {
    match (ev.kind, ev.code, ev.value) {
        (EV_SYN, SYN_DROPPED, _) => KeyEvent::Dropped,
        (EV_KEY, c, v) if c == key => match v {
            1 => KeyEvent::Press,
            0 => KeyEvent::Release,
            2 => KeyEvent::Repeat,
            _ => KeyEvent::Malformed,
        },
        _ => KeyEvent::Other,
    }
}

/// Opens an input device non-blocking (the source waits in `poll`). With `grab`, EVIOCGRAB
/// makes this the device's only reader, so the press does not also reach the console or a
/// desktop session; a device that refuses (not an evdev node, or grabbed by another
/// process) is reported in the error.
pub fn open(path: &Path, grab: bool) -> io::Result<OwnedFd> {
    let fd: OwnedFd = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC)
        .open(path)?
        .into();
    if grab {
        // The grab belongs to the open file, which our fd keeps open after the crate's
        // handle (a duplicate, with no ungrab on drop) is gone.
        evdev::raw_stream::RawDevice::from_fd(fd.as_fd().try_clone_to_owned()?)
            .and_then(|mut d| d.grab())
            .map_err(|e| io::Error::new(e.kind(), format!("EVIOCGRAB: {e}")))?;
    }
    Ok(fd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_round_trips_and_wrong_lengths_are_errors() {
        let ev = InputEvent {
            tv_sec: 1_700_000_000,
            tv_usec: 123_456,
            kind: EV_KEY,
            code: 28,
            value: 1,
        };
        assert_eq!(decode(&ev.encode()), Ok(ev));
        assert_eq!(decode(&[0u8; 23]), Err(DecodeError::Length(23)));
        assert_eq!(decode(&[0u8; 25]), Err(DecodeError::Length(25)));
        assert_eq!(decode(&[]), Err(DecodeError::Length(0)));
    }

    #[test]
    fn layout_matches_the_kernel_on_this_host() {
        // type at 16, code at 18, value at 20 (after the 16-byte timeval).
        let b = InputEvent::key(0x0102, 0x0304_0506).encode();
        assert_eq!(&b[16..18], &EV_KEY.to_ne_bytes());
        assert_eq!(&b[18..20], &0x0102u16.to_ne_bytes());
        assert_eq!(&b[20..24], &0x0304_0506i32.to_ne_bytes());
        assert_eq!(std::mem::size_of::<libc::input_event>(), RECORD);
    }

    #[test]
    fn key_names_and_numbers() {
        assert_eq!(key_from_name("KEY_ENTER"), Some(28));
        assert_eq!(key_from_name("BTN_0"), Some(0x100));
        assert_eq!(key_from_name("BTN_LEFT"), Some(0x110));
        assert_eq!(key_from_name("KEY_SPACE"), Some(57));
        assert_eq!(key_from_name("0x100"), Some(256));
        assert_eq!(key_from_name("28"), Some(28));
        assert_eq!(key_from_name("KEY_ENTR"), None);
        assert_eq!(key_from_name("0x300"), None);
        assert_eq!(key_name(28), Some("KEY_ENTER"));
    }

    #[test]
    fn repeats_releases_and_other_keys_are_not_presses() {
        let k = 28;
        assert_eq!(classify(&InputEvent::key(k, 1), k), KeyEvent::Press);
        assert_eq!(classify(&InputEvent::key(k, 0), k), KeyEvent::Release);
        assert_eq!(classify(&InputEvent::key(k, 2), k), KeyEvent::Repeat);
        assert_eq!(classify(&InputEvent::key(k, 7), k), KeyEvent::Malformed);
        assert_eq!(classify(&InputEvent::key(57, 1), k), KeyEvent::Other);
        let syn = InputEvent {
            kind: EV_SYN,
            code: SYN_DROPPED,
            ..InputEvent::key(0, 0)
        };
        assert_eq!(classify(&syn, k), KeyEvent::Dropped);
    }
}
