//! The simulated glasses' REST API on TCP `listen:80` (HTTP/1.1, JSON, one request per
//! connection), with the firmware's field names: `/api/system/status` (battery drains,
//! storage), `/api/system/conf` (`sys_et_freq` 50/100 Hz changes the gaze stream's rate;
//! `sys_sc_fps` is kept but the camera stays at its configured rate), projects,
//! participants, and calibrations that go `uncalibrated` → `calibrating` (after `start`)
//! → `calibrated` (or `failed` when configured so) after `calibration_ms`.
//!
//! What the real firmware checks that this does not: that the user actually looked at the
//! calibration target (the outcome here is configured, not measured).

use std::io::Write;
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use dgui_rt::time::{monotonic_now, Duration as RtDuration, Instant};
use serde_json::{json, Value};

use crate::gaze::tobii_rest::http::read_message;

/// Offered gaze rates and scene-camera rates, as a Glasses 2 unit reports them.
pub const ET_FREQUENCIES: [u32; 2] = [50, 100];
pub const SC_FPS: [u32; 2] = [25, 50];

#[derive(Clone, Debug)]
pub struct RestSettings {
    /// How long a started calibration stays `calibrating`.
    pub calibration_ms: u64,
    /// End calibrations `failed` instead of `calibrated`.
    pub calibration_fails: bool,
}

impl Default for RestSettings {
    fn default() -> Self {
        RestSettings {
            calibration_ms: 1500,
            calibration_fails: false,
        }
    }
}

struct Calibration {
    id: String,
    project: Value,
    participant: Value,
    started: Option<Instant>,
}

#[derive(Default)]
struct Store {
    projects: Vec<Value>,
    participants: Vec<Value>,
    calibrations: Vec<Calibration>,
    sc_fps: u32,
    next_id: u64,
}

/// Counters a test can read.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RestStats {
    pub requests: u64,
    pub bad_requests: u64,
    pub not_found: u64,
    pub calibrations_started: u64,
}

pub struct RestState {
    settings: RestSettings,
    /// Shared with the gaze stream, which follows it.
    pub et_freq: Arc<AtomicU32>,
    store: Mutex<Store>,
    stats: Mutex<RestStats>,
    t0: Instant,
}

impl RestState {
    pub fn new(settings: RestSettings, et_freq: Arc<AtomicU32>, sc_fps: u32) -> Self {
        RestState {
            settings,
            et_freq,
            store: Mutex::new(Store {
                sc_fps,
                ..Store::default()
            }),
            stats: Mutex::default(),
            t0: monotonic_now(),
        }
    }

    pub fn stats(&self) -> RestStats {
        self.stats.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn store(&self) -> std::sync::MutexGuard<'_, Store> {
        self.store.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn status(&self, now: Instant) -> Value {
        // A full battery lasts about 90 minutes; the simulated one drains at that rate.
        let up_s = (now - self.t0).as_secs_f64();
        let remaining = (5400.0 - up_s).max(0.0);
        json!({
            "sys_status": "ok",
            "sys_battery": {"level": (remaining / 54.0).round(), "remaining_time": remaining.round(), "state": "ok"},
            "sys_storage": {"remaining_time": 21_600, "state": "available"},
            "sys_recording": {},
            "sys_et": {"frequencies": ET_FREQUENCIES},
            "sys_sc": {"fps": SC_FPS},
        })
    }

    fn conf(&self) -> Value {
        json!({
            "sys_et_freq": self.et_freq.load(Ordering::Relaxed),
            "sys_sc_fps": self.store().sc_fps,
            "sys_sc_preset": "Auto",
            "sys_ec_preset": "Indoor",
        })
    }

    fn set_conf(&self, body: &Value) -> Result<Value, String> {
        let obj = body.as_object().ok_or("configuration must be an object")?;
        let pick = |k: &str, allowed: &[u32]| -> Result<Option<u32>, String> {
            match obj.get(k) {
                None => Ok(None),
                Some(v) => v
                    .as_u64()
                    .map(|f| f as u32)
                    .filter(|f| allowed.contains(f))
                    .map(Some)
                    .ok_or_else(|| format!("{k}: {v} is not one of {allowed:?}")),
            }
        };
        // Validate all, then apply: nothing half-applied.
        let et = pick("sys_et_freq", &ET_FREQUENCIES)?;
        let sc = pick("sys_sc_fps", &SC_FPS)?;
        if let Some(f) = et {
            self.et_freq.store(f, Ordering::Relaxed);
        }
        if let Some(f) = sc {
            self.store().sc_fps = f;
        }
        Ok(self.conf())
    }

    fn new_id(st: &mut Store, prefix: &str) -> String {
        st.next_id += 1;
        format!(
            "{prefix}{:08x}-5ea1-4d00-9000-{:012x}",
            st.next_id, st.next_id
        )
    }

    fn ca_state(&self, c: &Calibration, now: Instant) -> &'static str {
        match c.started {
            None => "uncalibrated",
            Some(t) if now - t < RtDuration::from_millis(self.settings.calibration_ms) => {
                "calibrating"
            }
            Some(_) if self.settings.calibration_fails => "failed",
            Some(_) => "calibrated",
        }
    }

    fn calibration_json(&self, c: &Calibration, now: Instant) -> Value {
        json!({
            "ca_id": c.id, "ca_project": c.project, "ca_participant": c.participant,
            "ca_type": "default", "ca_state": self.ca_state(c, now),
        })
    }

    /// One request → (HTTP status, JSON body).
    pub fn handle(&self, method: &str, path: &str, body: &[u8], now: Instant) -> (u16, Value) {
        self.stats
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .requests += 1;
        let json_body = || -> Result<Value, String> {
            if body.iter().all(u8::is_ascii_whitespace) {
                return Ok(Value::Null);
            }
            serde_json::from_slice(body).map_err(|e| format!("body is not JSON: {e}"))
        };
        let path = path.split('?').next().unwrap_or("");
        let path = path.strip_suffix('/').unwrap_or(path);
        let parts: Vec<&str> = path.split('/').skip(1).collect();
        let r: Result<Value, (u16, String)> = match (method, parts.as_slice()) {
            ("GET", ["api", "system", "status"]) => Ok(self.status(now)),
            ("GET", ["api", "system", "conf"]) => Ok(self.conf()),
            ("POST", ["api", "system", "conf"]) => json_body()
                .and_then(|b| self.set_conf(&b))
                .map_err(|e| (400, e)),
            ("GET", ["api", "projects"]) => Ok(Value::from(self.store().projects.clone())),
            ("GET", ["api", "participants"]) => {
                Ok(Value::from(self.store().participants.clone()))
            }
            ("POST", ["api", "projects"]) => json_body().map_err(|e| (400, e)).map(|b| {
                let mut st = self.store();
                let id = Self::new_id(&mut st, "");
                let p = json!({"pr_id": id, "pr_info": b.get("pr_info").cloned().unwrap_or(json!({})), "pr_created": b.get("pr_created").cloned().unwrap_or(Value::Null)});
                st.projects.push(p.clone());
                p
            }),
            ("POST", ["api", "participants"]) => json_body()
                .map_err(|e| (400, e))
                .and_then(|b| {
                    let mut st = self.store();
                    let project = b.get("pa_project").cloned().unwrap_or(Value::Null);
                    if !st.projects.iter().any(|p| p["pr_id"] == project) {
                        return Err((400, format!("pa_project {project} does not exist")));
                    }
                    let id = Self::new_id(&mut st, "");
                    let p = json!({"pa_id": id, "pa_project": project, "pa_info": b.get("pa_info").cloned().unwrap_or(json!({}))});
                    st.participants.push(p.clone());
                    Ok(p)
                }),
            ("POST", ["api", "calibrations"]) => json_body()
                .map_err(|e| (400, e))
                .and_then(|b| {
                    let mut st = self.store();
                    let (project, participant) = (b["ca_project"].clone(), b["ca_participant"].clone());
                    if !st.participants.iter().any(|p| p["pa_id"] == participant && p["pa_project"] == project) {
                        return Err((400, format!("no participant {participant} in project {project}")));
                    }
                    let id = Self::new_id(&mut st, "");
                    let c = Calibration { id, project, participant, started: None };
                    let v = self.calibration_json(&c, now);
                    st.calibrations.push(c);
                    Ok(v)
                }),
            (m, ["api", "calibrations", id, rest @ ..]) => {
                let mut st = self.store();
                match (m, st.calibrations.iter_mut().find(|c| c.id == *id), rest) {
                    (_, None, _) => Err((404, format!("no calibration {id}"))),
                    ("POST", Some(c), ["start"]) => {
                        c.started = Some(now);
                        self.stats.lock().unwrap_or_else(|e| e.into_inner()).calibrations_started += 1;
                        Ok(self.calibration_json(c, now))
                    }
                    ("GET", Some(c), ["status"] | []) => Ok(self.calibration_json(c, now)),
                    _ => Err((404, format!("no such endpoint {method} {path}"))),
                }
            }
            _ => Err((404, format!("no such endpoint {method} {path}"))),
        };
        match r {
            Ok(v) => (200, v),
            Err((code, e)) => {
                let mut s = self.stats.lock().unwrap_or_else(|e| e.into_inner());
                if code == 404 {
                    s.not_found += 1;
                } else {
                    s.bad_requests += 1;
                }
                (code, json!({ "error": e }))
            }
        }
    }
}

fn reason(code: u16) -> &'static str {
    match code {
        200 => "OK",
        400 => "Bad Request",
        404 => "Not Found",
        _ => "Error",
    }
}

fn connection(state: &RestState, mut s: TcpStream) {
    let _ = s.set_read_timeout(Some(Duration::from_secs(2)));
    let _ = s.set_write_timeout(Some(Duration::from_secs(2)));
    let (code, body) = match read_message(&mut s, false) {
        Ok((head, body)) => state.handle(&head.start[0], &head.start[1], &body, monotonic_now()),
        Err(e) => {
            state
                .stats
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .bad_requests += 1;
            (400, json!({ "error": e.to_string() }))
        }
    };
    let text = body.to_string();
    let reply = format!(
        "HTTP/1.1 {code} {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{text}",
        reason(code),
        text.len()
    );
    let _ = s.write_all(reply.as_bytes());
}

/// Accept until `stop`; each connection on a short-lived thread of its own, so one slow
/// client cannot hold up the next.
pub fn serve(l: TcpListener, state: Arc<RestState>, stop: Arc<AtomicBool>, gone: Arc<AtomicBool>) {
    if l.set_nonblocking(true).is_err() {
        return;
    }
    while !stop.load(Ordering::Relaxed) {
        match l.accept() {
            Ok((s, _)) => {
                if gone.load(Ordering::Relaxed) {
                    continue; // off the network: the connection just drops
                }
                let _ = s.set_nonblocking(false);
                let st = state.clone();
                let _ = std::thread::Builder::new()
                    .name("sim-rest-conn".into())
                    .spawn(move || connection(&st, s));
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Any request gets an HTTP status and a JSON body, never a panic; the state stays
        /// answerable.
        #[test]
        fn any_request_gets_a_json_answer(
            method in prop_oneof![
                Just("GET".to_string()),
                Just("POST".to_string()),
                "[A-Z]{0,6}",
            ],
            path in prop_oneof![
                Just("/api/system/conf".to_string()),
                Just("/api/calibrations".to_string()),
                Just("/api/participants".to_string()),
                "/api/calibrations/[a-z0-9-]{0,12}/(start|status|x)",
                "/[ -~]{0,40}",
            ],
            body in proptest::collection::vec(any::<u8>(), 0..120),
        ) {
            let s = state();
            let t = Instant::from_millis(5);
            let (code, v) = s.handle(&method, &path, &body, t);
            prop_assert!([200, 400, 404].contains(&code));
            prop_assert!(code == 200 || v.get("error").is_some());
            prop_assert!(ET_FREQUENCIES.contains(&s.et_freq.load(Ordering::Relaxed)));
            prop_assert_eq!(s.handle("GET", "/api/system/status", b"", t).0, 200);
        }
    }

    fn state() -> RestState {
        RestState::new(RestSettings::default(), Arc::new(AtomicU32::new(50)), 25)
    }

    #[test]
    fn calibration_runs_through_its_states() {
        let s = state();
        let t = Instant::from_millis(1000);
        let (c, p) = s.handle("POST", "/api/projects", br#"{"pr_info":{"Name":"x"}}"#, t);
        assert_eq!(c, 200);
        let body = json!({"pa_project": p["pr_id"], "pa_info": {"Name": "u"}}).to_string();
        let (_, pa) = s.handle("POST", "/api/participants", body.as_bytes(), t);
        let body = json!({"ca_project": p["pr_id"], "ca_participant": pa["pa_id"]}).to_string();
        let (c, ca) = s.handle("POST", "/api/calibrations", body.as_bytes(), t);
        assert_eq!((c, ca["ca_state"].as_str()), (200, Some("uncalibrated")));
        let id = ca["ca_id"].as_str().unwrap();
        let (_, st) = s.handle("POST", &format!("/api/calibrations/{id}/start"), b"null", t);
        assert_eq!(st["ca_state"], "calibrating");
        let later = t + RtDuration::from_millis(1500);
        let (_, st) = s.handle("GET", &format!("/api/calibrations/{id}/status"), b"", later);
        assert_eq!(st["ca_state"], "calibrated");
        assert_eq!(
            s.handle("GET", "/api/calibrations/nope/status", b"", t).0,
            404
        );
        let bad = json!({"ca_project": "nope", "ca_participant": pa["pa_id"]}).to_string();
        assert_eq!(
            s.handle("POST", "/api/calibrations", bad.as_bytes(), t).0,
            400
        );
    }

    #[test]
    fn conf_changes_are_validated_whole_before_any_applies() {
        let s = state();
        let t = Instant::from_millis(0);
        let (c, _) = s.handle(
            "POST",
            "/api/system/conf",
            br#"{"sys_et_freq":100,"sys_sc_fps":30}"#,
            t,
        );
        assert_eq!(c, 400);
        assert_eq!(s.et_freq.load(Ordering::Relaxed), 50);
        let (c, v) = s.handle("POST", "/api/system/conf/", br#"{"sys_et_freq":100}"#, t);
        assert_eq!((c, v["sys_et_freq"].as_u64()), (200, Some(100)));
        assert_eq!(s.et_freq.load(Ordering::Relaxed), 100);
        assert_eq!(s.handle("POST", "/api/system/conf", b"{not json", t).0, 400);
    }
}
