//! The service's REST side of the glasses, on a thread of its own: polls system status
//! (battery, storage) every `poll_every`, applies the configured gaze rate each time the
//! glasses (re)appear, and runs calibrations on request. Every call is bounded by the
//! client's timeout, so a vanished pair of glasses costs this thread a few seconds and
//! nobody else anything.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use dgui_rt::time::{monotonic_now, Duration};
use serde::Serialize;

use super::calibration::{self, Outcome, Verdict};
use super::{SystemStatus, TobiiRest};

/// What `ctl status` shows of the glasses' REST side.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RestReport {
    pub address: String,
    /// The last status poll got an answer.
    pub reachable: bool,
    pub status: Option<SystemStatus>,
    /// `sys_et_freq` as last read back.
    pub et_freq: Option<u32>,
    pub et_freq_wanted: Option<u32>,
    /// The last thing that went wrong (cleared by the next good poll).
    pub error: Option<String>,
    pub last_calibration: Option<Outcome>,
}

struct Shared {
    client: TobiiRest,
    want_hz: Option<u32>,
    report: Mutex<RestReport>,
    calibrating: Mutex<()>,
    stop: AtomicBool,
}

pub struct RestMonitor {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

/// How long a calibration may take in all, and how often its status is polled.
pub const CALIBRATION_LIMIT: Duration = Duration::from_secs(30);
pub const CALIBRATION_POLL: Duration = Duration::from_millis(500);

impl RestMonitor {
    pub fn spawn(
        client: TobiiRest,
        want_hz: Option<u32>,
        poll_every: Duration,
    ) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            report: Mutex::new(RestReport {
                address: client.addr.to_string(),
                et_freq_wanted: want_hz,
                ..RestReport::default()
            }),
            client,
            want_hz,
            calibrating: Mutex::new(()),
            stop: AtomicBool::new(false),
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("tobii-rest".into())
            .spawn(move || poll_loop(&s, poll_every))?;
        Ok(RestMonitor {
            shared,
            thread: Some(thread),
        })
    }

    pub fn report(&self) -> RestReport {
        self.shared
            .report
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Run one calibration (blocking, at most [`CALIBRATION_LIMIT`] plus one timeout).
    /// A second request while one runs is refused rather than queued.
    pub fn calibrate(&self) -> Outcome {
        let Ok(_one) = self.shared.calibrating.try_lock() else {
            return Outcome {
                verdict: Verdict::Error,
                detail: "a calibration is already running".into(),
                calibration_id: None,
                polls: 0,
            };
        };
        let addr = self.shared.client.addr;
        tracing::info!("glasses {addr}: calibration started (look at the calibration target)");
        let o = calibration::run(&self.shared.client, CALIBRATION_LIMIT, CALIBRATION_POLL);
        match o.verdict {
            Verdict::Calibrated => tracing::info!(
                "glasses {addr}: calibration {} calibrated after {} polls",
                o.calibration_id.as_deref().unwrap_or("?"),
                o.polls
            ),
            _ => tracing::warn!(
                "glasses {addr}: calibration {}: {} ({})",
                o.calibration_id.as_deref().unwrap_or("-"),
                o.verdict.name(),
                o.detail
            ),
        }
        self.shared
            .report
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .last_calibration = Some(o.clone());
        o
    }
}

impl Drop for RestMonitor {
    /// Tells the thread to stop but does not wait: a request in flight may take its whole
    /// timeout, and a stopping service must not wait on its glasses.
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        drop(self.thread.take());
    }
}

fn poll_loop(s: &Shared, every: Duration) {
    let addr = s.client.addr;
    let mut reachable = false;
    let mut last_error: Option<String> = None;
    while !s.stop.load(Ordering::Relaxed) {
        let polled = s.client.status();
        let mut et = None;
        let mut error = None;
        match &polled {
            Ok(st) => {
                if !reachable {
                    tracing::info!(
                        "glasses {addr}: REST up, status {}, battery {}",
                        st.status,
                        st.battery_level
                            .map_or("unknown".into(), |l| format!("{l:.0} %"))
                    );
                    // (Re)connected: the glasses forget nothing on their own, but they may
                    // have been reconfigured by other software meanwhile.
                    let have = s.client.conf().ok().map(|c| c.et_freq);
                    if let Some(hz) = s.want_hz.filter(|hz| have != Some(*hz)) {
                        match s.client.set_et_freq(hz) {
                            Ok(c) => {
                                tracing::info!("glasses {addr}: sys_et_freq {} Hz", c.et_freq);
                                et = Some(c.et_freq);
                            }
                            Err(e) => error = Some(format!("setting sys_et_freq {hz}: {e:#}")),
                        }
                    } else {
                        et = have;
                    }
                }
                if et.is_none() {
                    match s.client.conf() {
                        Ok(c) => et = Some(c.et_freq),
                        Err(e) => error = error.or(Some(format!("{e:#}"))),
                    }
                }
                if let (Some(want), Some(have)) = (s.want_hz, et) {
                    if want != have && error.is_none() {
                        error = Some(format!("gaze rate {have} Hz, configured {want} Hz"));
                    }
                }
                reachable = true;
            }
            Err(e) => {
                if reachable {
                    tracing::warn!("glasses {addr}: REST down: {e:#}");
                }
                reachable = false;
                error = Some(format!("{e:#}"));
            }
        }
        if error != last_error {
            if let Some(e) = &error {
                tracing::warn!("glasses {addr}: {e}");
            }
            last_error = error.clone();
        }
        {
            let mut r = s.report.lock().unwrap_or_else(|e| e.into_inner());
            r.reachable = reachable;
            r.status = polled.ok();
            if et.is_some() || !reachable {
                r.et_freq = et;
            }
            r.error = error;
        }
        let until = monotonic_now() + every;
        while !s.stop.load(Ordering::Relaxed) && monotonic_now() < until {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
}
