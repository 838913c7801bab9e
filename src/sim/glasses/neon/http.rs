//! The Companion app's REST API, as much of it as a client reading status needs:
//! `GET /api/status` → `{"message": …, "result": [ {"model": …, "data": …}, … ]}`.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::time::Duration;

use super::Shared;

pub(super) fn serve(l: TcpListener, s: &Shared, rtsp_port: u16) {
    let _ = l.set_nonblocking(true);
    while !s.stop.load(Ordering::Relaxed) {
        match l.accept() {
            Ok((c, _)) => {
                if let Err(e) = answer(c, s, rtsp_port) {
                    tracing::debug!("simulated Neon HTTP: {e}");
                }
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// The status body: phone, hardware and the DIRECT sensors.
pub(super) fn status_json(s: &Shared, rtsp_port: u16) -> serde_json::Value {
    let ip = s.cfg.listen.to_string();
    let sensor = |name: &str, connected: bool| {
        serde_json::json!({"model": "Sensor", "data": {
            "sensor": name, "conn_type": "DIRECT", "connected": connected, "ip": ip,
            "port": rtsp_port, "params": format!("camera={name}"), "protocol": "rtsp",
            "stream_error": false,
        }})
    };
    serde_json::json!({
        "message": "Success",
        "result": [
            {"model": "Phone", "data": {
                "battery_level": 87, "battery_state": "OK", "device_id": "d6c1a0b2e3f40001",
                "device_name": "Neon Companion (simulated)", "ip": ip,
                "memory": 96_000_000_000u64, "memory_state": "OK",
            }},
            {"model": "Hardware", "data": {
                "version": "2", "glasses_serial": "-1", "world_camera_serial": "-1",
                "module_serial": "sim-neon-0001",
            }},
            sensor("gaze", true),
            sensor("world", s.cfg.video),
        ],
    })
}

fn answer(c: TcpStream, s: &Shared, rtsp_port: u16) -> std::io::Result<()> {
    c.set_nonblocking(false)?;
    c.set_read_timeout(Some(Duration::from_secs(2)))?;
    let mut out = c.try_clone()?;
    let mut r = BufReader::new(c);
    let mut line = String::new();
    r.read_line(&mut line)?;
    let mut parts = line.split_whitespace();
    let (method, path) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    loop {
        let mut h = String::new();
        if r.read_line(&mut h)? == 0 || h.trim().is_empty() {
            break;
        }
    }
    let (code, body) = if method == "GET" && path == "/api/status" {
        s.stats().status_requests += 1;
        ("200 OK", status_json(s, rtsp_port))
    } else {
        s.stats().http_other += 1;
        (
            "404 Not Found",
            serde_json::json!({"message": format!("{method} {path}: not served by the simulator")}),
        )
    };
    let body = body.to_string();
    write!(
        out,
        "HTTP/1.1 {code}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )?;
    out.flush()
}
