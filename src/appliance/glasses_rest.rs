//! The service's Tobii REST client: one [`RestMonitor`] for `[glasses] address`, started
//! with the service, that applies `[glasses] gaze_hz` whenever the glasses appear and
//! answers `ctl status` (battery, storage, gaze rate) and `ctl calibrate`.
//!
//! The configured rate is always applied: the stale-input limits are validated against
//! it (`config::validate`), so glasses left at another rate by other software would make
//! those checks wrong.

use std::net::ToSocketAddrs;
use std::sync::Arc;

use dgui_rt::time::Duration;
use serde_json::json;

use crate::config::Config;
use crate::gaze::tobii_rest::calibration::{Outcome, Verdict};
use crate::gaze::tobii_rest::monitor::RestMonitor;
use crate::gaze::tobii_rest::{TobiiRest, REST_PORT};

/// How often battery and storage are read.
pub const STATUS_POLL: Duration = Duration::from_secs(10);

pub fn start(cfg: &Config) -> Option<Arc<RestMonitor>> {
    // Neon glasses have their own REST status (read by their client); this API is Tobii's.
    if cfg.glasses.kind != crate::gaze::kind::GlassesKind::Tobii {
        return None;
    }
    let ip = match (cfg.glasses.address.as_str(), 0).to_socket_addrs() {
        Ok(mut a) => a.next()?.ip(),
        Err(e) => {
            tracing::warn!(
                "glasses.address {:?}: {e}; no REST status or calibration",
                cfg.glasses.address
            );
            return None;
        }
    };
    match RestMonitor::spawn(
        TobiiRest::new(ip, REST_PORT),
        Some(cfg.glasses.gaze_hz),
        STATUS_POLL,
    ) {
        Ok(m) => Some(Arc::new(m)),
        Err(e) => {
            tracing::warn!("glasses REST thread: {e}");
            None
        }
    }
}

/// `ctl calibrate`'s reply: ok only when the glasses say `calibrated`.
pub fn calibrate_reply(o: &Outcome) -> String {
    let ok = o.verdict == Verdict::Calibrated;
    let mut v = json!({ "ok": ok, "calibration": o });
    if !ok {
        v["error"] = json!(format!("calibration {}: {}", o.verdict.name(), o.detail));
    }
    v.to_string()
}
