//! The Tobii Pro Glasses 2 REST API (HTTP on :80 of the glasses, JSON): system status,
//! battery and storage (`/api/system/status`), configuration (`/api/system/conf`, where
//! `sys_et_freq` is the gaze rate, 50 or 100 Hz), and the calibration flow (project →
//! participant → calibration → start → poll status, [`calibration`]).
//!
//! Every call is blocking with a bounded timeout, so it runs on a thread of its own
//! ([`monitor`]), never on the RT thread or the vision loop. Field names are the ones the
//! glasses' firmware uses; anything we do not read is ignored, anything we read and find
//! malformed is an error naming the field.

pub mod calibration;
pub mod http;
pub mod monitor;

use std::net::{IpAddr, SocketAddr};
use std::time::Duration;

use serde::Serialize;
use serde_json::{json, Value};

pub use http::HttpError;

/// The glasses' HTTP port.
pub const REST_PORT: u16 = 80;
/// Longest any one connect, write or read may take.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(2);

/// What `/api/system/status` says, reduced to what a caregiver needs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SystemStatus {
    /// `sys_status`: "ok" when the glasses are ready.
    pub status: String,
    /// `sys_battery.level`, percent.
    pub battery_level: Option<f64>,
    /// `sys_battery.remaining_time`, seconds.
    pub battery_remaining_s: Option<f64>,
    /// `sys_battery.state` (e.g. "charging", "full", "ok").
    pub battery_state: Option<String>,
    /// `sys_storage.remaining_time`, seconds of recording the SD card holds.
    pub storage_remaining_s: Option<f64>,
    /// `sys_storage.state` (e.g. "available", "full", "nocard").
    pub storage_state: Option<String>,
    /// `sys_et.frequencies`: gaze rates this unit offers.
    pub et_frequencies: Vec<u32>,
}

impl SystemStatus {
    pub fn from_json(v: &Value) -> Result<Self, String> {
        let status = v
            .get("sys_status")
            .and_then(Value::as_str)
            .ok_or("/api/system/status: no string field sys_status")?
            .to_string();
        let num = |obj: &str, k: &str| v.get(obj).and_then(|o| o.get(k)).and_then(Value::as_f64);
        let text = |obj: &str, k: &str| {
            v.get(obj)
                .and_then(|o| o.get(k))
                .and_then(Value::as_str)
                .map(str::to_string)
        };
        let et_frequencies = v
            .get("sys_et")
            .and_then(|e| e.get("frequencies"))
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(Value::as_u64)
                    .map(|f| f as u32)
                    .collect()
            })
            .unwrap_or_default();
        Ok(SystemStatus {
            status,
            battery_level: num("sys_battery", "level"),
            battery_remaining_s: num("sys_battery", "remaining_time"),
            battery_state: text("sys_battery", "state"),
            storage_remaining_s: num("sys_storage", "remaining_time"),
            storage_state: text("sys_storage", "state"),
            et_frequencies,
        })
    }
}

/// The part of `/api/system/conf` dgui uses.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct SystemConf {
    pub et_freq: u32,
    /// `sys_sc_fps`, the scene camera rate (25 or 50).
    pub sc_fps: Option<u32>,
}

impl SystemConf {
    pub fn from_json(v: &Value) -> Result<Self, String> {
        let et_freq = v
            .get("sys_et_freq")
            .and_then(Value::as_u64)
            .ok_or("/api/system/conf: no integer field sys_et_freq")?;
        Ok(SystemConf {
            et_freq: et_freq as u32,
            sc_fps: v
                .get("sys_sc_fps")
                .and_then(Value::as_u64)
                .map(|f| f as u32),
        })
    }
}

/// One REST call, as the sans-IO calibration flow asks for it.
#[derive(Clone, Debug, PartialEq)]
pub struct Call {
    pub method: &'static str,
    pub path: String,
    pub body: Option<Value>,
}

impl Call {
    pub fn get(path: impl Into<String>) -> Self {
        Call {
            method: "GET",
            path: path.into(),
            body: None,
        }
    }
    pub fn post(path: impl Into<String>, body: Value) -> Self {
        Call {
            method: "POST",
            path: path.into(),
            body: Some(body),
        }
    }
}

/// A client for one pair of glasses.
#[derive(Clone, Debug)]
pub struct TobiiRest {
    pub addr: SocketAddr,
    pub timeout: Duration,
}

impl TobiiRest {
    pub fn new(ip: IpAddr, port: u16) -> Self {
        TobiiRest {
            addr: SocketAddr::new(ip, port),
            timeout: DEFAULT_TIMEOUT,
        }
    }

    pub fn call(&self, c: &Call) -> Result<Value, HttpError> {
        http::json_request(self.addr, self.timeout, c.method, &c.path, c.body.as_ref())
    }

    pub fn status(&self) -> anyhow::Result<SystemStatus> {
        let v = self.call(&Call::get("/api/system/status"))?;
        SystemStatus::from_json(&v).map_err(anyhow::Error::msg)
    }

    pub fn conf(&self) -> anyhow::Result<SystemConf> {
        let v = self.call(&Call::get("/api/system/conf"))?;
        SystemConf::from_json(&v).map_err(anyhow::Error::msg)
    }

    /// Set the gaze rate, then read the configuration back: the glasses answer a rate they
    /// do not offer by keeping the old one, and only the read-back tells.
    pub fn set_et_freq(&self, hz: u32) -> anyhow::Result<SystemConf> {
        self.call(&Call::post(
            "/api/system/conf",
            json!({ "sys_et_freq": hz }),
        ))?;
        let conf = self.conf()?;
        anyhow::ensure!(
            conf.et_freq == hz,
            "the glasses at {} kept sys_et_freq {} Hz after being asked for {hz} Hz",
            self.addr,
            conf.et_freq
        );
        Ok(conf)
    }
}
