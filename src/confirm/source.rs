//! The switch, read on its own thread: opens the device, waits in `poll` (so it notices a
//! stop request within [`POLL_MS`]), turns records into presses and hands each press to the
//! consumer as an [`Instant`] on the executive's timeline (`monotonic_now()` at receipt —
//! the kernel's own stamps are on another clock). A device that disappears (USB unplug,
//! EOF, ENODEV) is reopened every [`REOPEN_MS`], with one warning per outage.

use std::io;
use std::os::fd::{AsRawFd, OwnedFd};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;

use dgui_rt::runner::monotonic_now;
use dgui_rt::time::{Duration, Instant};

use super::evdev::{self, KeyEvent};
use super::gpio::{self, LineDecoder, LineOutcome, LineSettings};

/// How long the reader waits in `poll` before checking for a stop request.
pub const POLL_MS: i32 = 100;
/// How often a missing device is retried.
pub const REOPEN_MS: u64 = 500;
/// Presses waiting for the consumer; more than this means nobody is polling, and dropping
/// a press is the safe way to fail (it can only cause an action not to happen).
pub const CHANNEL_DEPTH: usize = 8;

/// What the reader saw, readable from any thread.
#[derive(Debug, Default)]
pub struct SourceStats {
    pub presses: AtomicU64,
    pub releases: AtomicU64,
    /// Autorepeat (evdev) or bounces and unreleased presses (GPIO).
    pub repeats: AtomicU64,
    /// Other keys, non-key events.
    pub other: AtomicU64,
    /// Records that could not be decoded or carry impossible values.
    pub malformed: AtomicU64,
    /// Reads whose length was not a whole number of records (the tail is dropped).
    pub short_reads: AtomicU64,
    /// The kernel reported lost events (evdev SYN_DROPPED).
    pub kernel_dropped: AtomicU64,
    /// Presses lost because the consumer's channel was full.
    pub channel_full: AtomicU64,
    /// Successful opens (1 after start; each reconnect adds one).
    pub opens: AtomicU64,
}

/// A plain copy of [`SourceStats`].
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct StatsSnapshot {
    pub presses: u64,
    pub releases: u64,
    pub repeats: u64,
    pub other: u64,
    pub malformed: u64,
    pub short_reads: u64,
    pub kernel_dropped: u64,
    pub channel_full: u64,
    pub opens: u64,
}

impl SourceStats {
    pub fn snapshot(&self) -> StatsSnapshot {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        StatsSnapshot {
            presses: g(&self.presses),
            releases: g(&self.releases),
            repeats: g(&self.repeats),
            other: g(&self.other),
            malformed: g(&self.malformed),
            short_reads: g(&self.short_reads),
            kernel_dropped: g(&self.kernel_dropped),
            channel_full: g(&self.channel_full),
            opens: g(&self.opens),
        }
    }
}

fn bump(a: &AtomicU64) {
    a.fetch_add(1, Ordering::Relaxed);
}

/// Turns one fixed-size record into "press or not", counting the rest.
pub trait RecordDecoder: Send + 'static {
    fn record_len(&self) -> usize;
    fn on_record(&mut self, rec: &[u8], stats: &SourceStats) -> bool;
}

/// Presses of one key on an input device.
pub struct EvdevDecoder {
    pub key: u16,
}

impl RecordDecoder for EvdevDecoder {
    fn record_len(&self) -> usize {
        evdev::RECORD
    }
    fn on_record(&mut self, rec: &[u8], stats: &SourceStats) -> bool {
        let Ok(ev) = evdev::decode(rec) else {
            bump(&stats.malformed);
            return false;
        };
        match evdev::classify(&ev, self.key) {
            KeyEvent::Press => return true,
            KeyEvent::Release => bump(&stats.releases),
            KeyEvent::Repeat => bump(&stats.repeats),
            KeyEvent::Other => bump(&stats.other),
            KeyEvent::Dropped => bump(&stats.kernel_dropped),
            KeyEvent::Malformed => bump(&stats.malformed),
        }
        false
    }
}

impl RecordDecoder for LineDecoder {
    fn record_len(&self) -> usize {
        gpio::RECORD
    }
    fn on_record(&mut self, rec: &[u8], stats: &SourceStats) -> bool {
        match LineDecoder::on_record(self, rec) {
            LineOutcome::Press => return true,
            LineOutcome::Release => bump(&stats.releases),
            LineOutcome::Bounce => bump(&stats.repeats),
            LineOutcome::Malformed => bump(&stats.malformed),
        }
        false
    }
}

/// Opens (or reopens) the device; called on the reader thread.
pub type Opener = Box<dyn FnMut() -> io::Result<OwnedFd> + Send>;

/// Where presses come from, as the service configures it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SwitchSpec {
    Evdev {
        device: PathBuf,
        key: u16,
        grab: bool,
    },
    Gpio {
        chip: PathBuf,
        line: LineSettings,
        debounce: Duration,
    },
}

/// The reader thread and the receiving end of its presses. Dropping it stops the thread.
pub struct SwitchSource {
    rx: Receiver<Instant>,
    stats: Arc<SourceStats>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl SwitchSource {
    pub fn open(spec: &SwitchSpec) -> io::Result<Self> {
        match spec.clone() {
            SwitchSpec::Evdev { device, key, grab } => {
                let label = device.display().to_string();
                Self::spawn(
                    label,
                    Box::new(move || evdev::open(&device, grab)),
                    EvdevDecoder { key },
                )
            }
            SwitchSpec::Gpio {
                chip,
                line,
                debounce,
            } => {
                let label = format!("{} line {}", chip.display(), line.offset);
                let dec = LineDecoder::new(line.offset, line.edge, debounce);
                Self::spawn(label, Box::new(move || gpio::open(&chip, &line)), dec)
            }
        }
    }

    /// Runs `decoder` over whatever `opener` yields (tests hand in a socketpair).
    pub fn spawn(label: String, opener: Opener, decoder: impl RecordDecoder) -> io::Result<Self> {
        let (tx, rx) = sync_channel(CHANNEL_DEPTH);
        let stats = Arc::new(SourceStats::default());
        let stop = Arc::new(AtomicBool::new(false));
        let reader = Reader {
            label,
            opener,
            decoder: Box::new(decoder),
            tx,
            stats: stats.clone(),
            stop: stop.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("dgui-confirm".into())
            .spawn(move || reader.run())?;
        Ok(SwitchSource {
            rx,
            stats,
            stop,
            thread: Some(thread),
        })
    }

    /// The next press, if one is waiting.
    pub fn try_recv(&self) -> Option<Instant> {
        self.rx.try_recv().ok()
    }

    /// Waits up to `timeout` for a press.
    pub fn recv_timeout(&self, timeout: std::time::Duration) -> Option<Instant> {
        self.rx.recv_timeout(timeout).ok()
    }

    pub fn stats(&self) -> StatsSnapshot {
        self.stats.snapshot()
    }
}

impl Drop for SwitchSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Reader {
    label: String,
    opener: Opener,
    decoder: Box<dyn RecordDecoder>,
    tx: SyncSender<Instant>,
    stats: Arc<SourceStats>,
    stop: Arc<AtomicBool>,
}

enum Ended {
    Stopped,
    Gone(String),
}

impl Reader {
    fn run(mut self) {
        // One warning per outage: set when the device is lost or first fails to open.
        let mut down = false;
        while !self.stopping() {
            match (self.opener)() {
                Ok(fd) => {
                    if down {
                        tracing::info!("confirm switch {}: reopened", self.label);
                    }
                    bump(&self.stats.opens);
                    match self.read_until_gone(&fd) {
                        Ended::Stopped => return,
                        Ended::Gone(why) => {
                            tracing::warn!(
                                "confirm switch {}: lost ({why}); actions that need a press cannot be confirmed until it is back",
                                self.label
                            );
                            down = true;
                        }
                    }
                }
                Err(e) => {
                    if !down {
                        tracing::warn!(
                            "confirm switch {}: cannot open ({e}); retrying every {REOPEN_MS} ms",
                            self.label
                        );
                        down = true;
                    }
                }
            }
            self.sleep_ms(REOPEN_MS);
        }
    }

    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    fn sleep_ms(&self, ms: u64) {
        let step = 50;
        let mut left = ms;
        while left > 0 && !self.stopping() {
            let d = left.min(step);
            std::thread::sleep(std::time::Duration::from_millis(d));
            left -= d;
        }
    }

    fn read_until_gone(&mut self, fd: &OwnedFd) -> Ended {
        let rec = self.decoder.record_len();
        // Whole records only: the kernel never splits one across reads.
        let mut buf = vec![0u8; rec * 64];
        loop {
            if self.stopping() {
                return Ended::Stopped;
            }
            let mut p = libc::pollfd {
                fd: fd.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd.
            let r = unsafe { libc::poll(&mut p, 1, POLL_MS) };
            if r < 0 {
                let e = io::Error::last_os_error();
                if e.kind() == io::ErrorKind::Interrupted {
                    continue;
                }
                return Ended::Gone(format!("poll: {e}"));
            }
            if r == 0 {
                continue;
            }
            if p.revents & libc::POLLIN == 0 {
                return Ended::Gone(format!("poll revents {:#x}", p.revents));
            }
            // SAFETY: buf is valid for buf.len() bytes.
            let n = unsafe { libc::read(fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
            if n < 0 {
                let e = io::Error::last_os_error();
                match e.kind() {
                    io::ErrorKind::Interrupted | io::ErrorKind::WouldBlock => continue,
                    _ => return Ended::Gone(format!("read: {e}")),
                }
            }
            if n == 0 {
                return Ended::Gone("end of file".into());
            }
            let now = monotonic_now();
            let got = &buf[..n as usize];
            let chunks = got.chunks_exact(rec);
            if !chunks.remainder().is_empty() {
                bump(&self.stats.short_reads);
            }
            for c in chunks {
                if self.decoder.on_record(c, &self.stats) {
                    bump(&self.stats.presses);
                    match self.tx.try_send(now) {
                        Ok(()) => {}
                        Err(TrySendError::Full(_)) => bump(&self.stats.channel_full),
                        Err(TrySendError::Disconnected(_)) => return Ended::Stopped,
                    }
                }
            }
        }
    }
}

/// The reader polls before it reads; non-blocking keeps a spurious wake-up from stalling it.
pub(crate) fn set_nonblocking(fd: &OwnedFd) -> io::Result<()> {
    // SAFETY: F_GETFL/F_SETFL on a descriptor we own, no pointers involved.
    let fl = unsafe { libc::fcntl(fd.as_raw_fd(), libc::F_GETFL) };
    if fl < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: as above.
    if unsafe { libc::fcntl(fd.as_raw_fd(), libc::F_SETFL, fl | libc::O_NONBLOCK) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}
