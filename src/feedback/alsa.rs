//! Playback through alsa-lib (the `alsa` crate): one PCM opened by name (`default`,
//! `plughw:0`, `null`), S16 native-endian (S16_LE on every target dgui runs on), mono.
//! Writes go in period-sized chunks on a non-blocking PCM so an e-stop alarm can cut a
//! tone short; an underrun
//! (EPIPE) or a suspend (ESTRPIPE) is recovered with `snd_pcm_recover`.

use std::fmt;

use alsa::pcm::{Access, Format, HwParams, State, PCM};
use alsa::{Direction, ValueOr};
use dgui_rt::time::{Clock, Duration, MonotonicClock};

/// What was being done when ALSA said no.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Stage {
    /// The name cannot be handed to alsa-lib (empty, or holds a NUL).
    Name,
    Open,
    /// The device refused S16 mono at (near) the rate.
    Params,
    Write,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AlsaError {
    pub stage: Stage,
    pub device: String,
    /// Positive errno from alsa-lib (0 for `Stage::Name`).
    pub errno: i32,
}

impl fmt::Display for AlsaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.stage {
            Stage::Name => return write!(f, "{:?} is not a valid ALSA PCM name", self.device),
            Stage::Open => "cannot open",
            Stage::Params => "refused S16 mono",
            Stage::Write => "write failed",
        };
        let why = std::io::Error::from_raw_os_error(self.errno);
        write!(f, "ALSA PCM \"{}\": {what}: {why}", self.device)
    }
}

impl std::error::Error for AlsaError {}

/// Whether a play ran to its end.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Played {
    Done,
    /// `stop` turned true: the rest was discarded (queued frames too).
    Interrupted,
}

/// Short buffer: an interrupting alarm waits at most this long behind what is queued.
const BUFFER_US: u32 = 100_000;
const PERIOD_US: u32 = 20_000;
/// Recoveries in a row without progress before the write is given up.
const MAX_RECOVERIES: u32 = 4;

pub struct AlsaPcm {
    pcm: PCM,
    device: String,
    rate: u32,
    period: usize,
    underruns: u64,
}

/// Lines alsa-lib wanted to print and dgui swallowed (they say the same as the `AlsaError`
/// that dgui logs itself, once per failure streak).
pub static ALSA_LIB_MESSAGES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// alsa-lib writes `ALSA lib pcm.c:…` lines straight to stderr on a machine without a sound
/// card, bypassing the journal's priorities and repeating on every reopen. A thread-local
/// handler (`snd_lib_error_set_local`, non-variadic, unlike the global one) only counts
/// them; the error itself still reaches dgui as the open's return code.
fn quiet_alsa_lib() {
    unsafe extern "C" fn count(
        _file: *const std::os::raw::c_char,
        _line: std::os::raw::c_int,
        _func: *const std::os::raw::c_char,
        _err: std::os::raw::c_int,
        _fmt: *const std::os::raw::c_char,
        _args: *mut alsa_sys::__va_list_tag,
    ) {
        ALSA_LIB_MESSAGES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
    // SAFETY: installs a handler for this thread only; `count` matches
    // snd_local_error_handler_t and touches nothing but an atomic.
    unsafe {
        alsa_sys::snd_lib_error_set_local(Some(count));
    }
}

impl AlsaPcm {
    /// Opens `device` for playback at (near) `rate` Hz; `rate()` tells what was granted.
    pub fn open(device: &str, rate: u32) -> Result<Self, AlsaError> {
        let err = |stage, e: alsa::Error| AlsaError {
            stage,
            device: device.to_string(),
            errno: e.errno(),
        };
        if device.is_empty() || device.contains('\0') {
            return Err(AlsaError {
                stage: Stage::Name,
                device: device.to_string(),
                errno: 0,
            });
        }
        quiet_alsa_lib();
        // Non-blocking: a busy hw device would otherwise block the open until it is free.
        let pcm = PCM::new(device, Direction::Playback, true).map_err(|e| err(Stage::Open, e))?;
        let (rate, period) = {
            let hw = HwParams::any(&pcm).map_err(|e| err(Stage::Params, e))?;
            let set = || -> alsa::Result<(u32, usize)> {
                hw.set_access(Access::RWInterleaved)?;
                hw.set_format(Format::s16())?;
                hw.set_channels(1)?;
                hw.set_rate(rate, ValueOr::Nearest)?;
                hw.set_buffer_time_near(BUFFER_US, ValueOr::Nearest)?;
                hw.set_period_time_near(PERIOD_US, ValueOr::Nearest)?;
                pcm.hw_params(&hw)?;
                let cur = pcm.hw_params_current()?;
                Ok((cur.get_rate()?, cur.get_period_size()?.max(1) as usize))
            };
            set().map_err(|e| err(Stage::Params, e))?
        };
        Ok(AlsaPcm {
            pcm,
            device: device.to_string(),
            rate,
            period,
            underruns: 0,
        })
    }

    pub fn rate(&self) -> u32 {
        self.rate
    }
    pub fn device(&self) -> &str {
        &self.device
    }
    /// Underruns and suspends recovered so far.
    pub fn underruns(&self) -> u64 {
        self.underruns
    }

    /// Plays `samples` to the end, unless `stop()` turns true between two periods (then
    /// what is queued is dropped). The PCM is non-blocking: waits are bounded polls, so a
    /// stop is seen within one period even while the device's buffer is full or draining.
    pub fn play(&mut self, samples: &[i16], stop: &dyn Fn() -> bool) -> Result<Played, AlsaError> {
        self.play_on(samples, stop, &MonotonicClock)
    }

    /// [`AlsaPcm::play`] with the wait for the final drain timed on `clock`.
    pub fn play_on<C: Clock + ?Sized>(
        &mut self,
        samples: &[i16],
        stop: &dyn Fn() -> bool,
        clock: &C,
    ) -> Result<Played, AlsaError> {
        let device = self.device.clone();
        let err = |e: alsa::Error| AlsaError {
            stage: Stage::Write,
            device: device.clone(),
            errno: e.errno(),
        };
        let period_ms = (self.period as u64 * 1000 / u64::from(self.rate.max(1))).max(1);
        if !matches!(self.pcm.state(), State::Prepared | State::Running) {
            self.pcm.prepare().map_err(err)?;
        }
        let mut failures = 0;
        let mut underruns = 0;
        let outcome = {
            let io = self.pcm.io_i16().map_err(err)?;
            let mut rest = samples;
            let mut outcome = Played::Done;
            while !rest.is_empty() {
                if stop() {
                    outcome = Played::Interrupted;
                    break;
                }
                let chunk = &rest[..rest.len().min(self.period)];
                match io.writei(chunk) {
                    Ok(n) => {
                        rest = &rest[n.min(rest.len())..];
                        failures = 0;
                    }
                    Err(e) if e.errno() == libc::EAGAIN => {
                        // Buffer full: wait for room, at most two periods at a time.
                        if let Err(e) = self.pcm.wait(Some(2 * period_ms as u32)) {
                            self.recover(e, &mut failures, &mut underruns)
                                .map_err(err)?;
                        }
                    }
                    Err(e) => self
                        .recover(e, &mut failures, &mut underruns)
                        .map_err(err)?,
                }
            }
            outcome
        };
        self.underruns += underruns;
        if outcome == Played::Done {
            match self.pcm.drain() {
                Ok(()) => {}
                Err(e) if e.errno() == libc::EAGAIN => {
                    // Draining in the background; its length is bounded by the buffer.
                    let limit = Duration::from_micros(u64::from(BUFFER_US) * 3);
                    let t0 = clock.now();
                    while self.pcm.state() == State::Draining {
                        if stop() || clock.since(t0) > limit {
                            self.pcm.drop().map_err(err)?;
                            return Ok(if stop() {
                                Played::Interrupted
                            } else {
                                Played::Done
                            });
                        }
                        clock.sleep(Duration::from_millis(period_ms.min(5)));
                    }
                }
                Err(e) => {
                    // Underrun at the very end: the tone was written, nothing lost.
                    self.pcm.try_recover(e, true).map_err(|_| err(e))?;
                }
            }
            return Ok(Played::Done);
        }
        self.pcm.drop().map_err(err)?;
        Ok(outcome)
    }

    /// EPIPE (underrun) and ESTRPIPE (suspend) recover through `snd_pcm_recover`; anything
    /// else (ENODEV: the device was unplugged) or too many in a row is returned.
    fn recover(
        &self,
        e: alsa::Error,
        failures: &mut u32,
        underruns: &mut u64,
    ) -> Result<(), alsa::Error> {
        *failures += 1;
        if *failures > MAX_RECOVERIES {
            return Err(e);
        }
        self.pcm.try_recover(e, true).map_err(|_| e)?;
        *underruns += 1;
        Ok(())
    }
}
