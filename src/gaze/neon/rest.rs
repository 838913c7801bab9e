//! The Companion app's REST status (`GET http://ADDR:8080/api/status`): where the DIRECT
//! gaze and world RTSP streams are, the phone's battery and the hardware version. One
//! bounded request (connect, write, read: each timed out; the body capped at 1 MiB).

use std::io::{Read, Write};
use std::net::{IpAddr, SocketAddr, TcpStream};
use std::time::Duration;

use anyhow::{bail, Context};

const MAX_RESPONSE: u64 = 1 << 20;

/// One DIRECT sensor's stream, as the status names it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SensorStream {
    pub connected: bool,
    pub port: u16,
    /// The query, e.g. `camera=gaze`.
    pub params: String,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NeonStatus {
    pub device_name: String,
    pub battery_level: Option<u64>,
    pub hardware_version: Option<String>,
    pub gaze: Option<SensorStream>,
    pub world: Option<SensorStream>,
}

pub fn get_status(address: IpAddr, port: u16, timeout: Duration) -> anyhow::Result<NeonStatus> {
    let to = SocketAddr::new(address, port);
    let mut c =
        TcpStream::connect_timeout(&to, timeout).with_context(|| format!("connecting to {to}"))?;
    c.set_read_timeout(Some(timeout))?;
    c.set_write_timeout(Some(timeout))?;
    write!(
        c,
        "GET /api/status HTTP/1.1\r\nHost: {to}\r\nAccept: application/json\r\nConnection: close\r\n\r\n"
    )?;
    let mut raw = Vec::new();
    c.take(MAX_RESPONSE)
        .read_to_end(&mut raw)
        .context("reading the status")?;
    let body = http_body(&raw)?;
    parse_status(&body)
}

/// The body of an HTTP/1.1 200 response (plain or chunked).
fn http_body(raw: &[u8]) -> anyhow::Result<Vec<u8>> {
    let end = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .context("no end of HTTP head")?;
    let head = String::from_utf8_lossy(&raw[..end]).to_ascii_lowercase();
    let status = head.split_whitespace().nth(1).unwrap_or("");
    if status != "200" {
        bail!("status request answered {status}");
    }
    let body = &raw[end + 4..];
    if !head.contains("transfer-encoding: chunked") {
        return Ok(body.to_vec());
    }
    let (mut out, mut rest) = (Vec::new(), body);
    loop {
        let nl = rest
            .windows(2)
            .position(|w| w == b"\r\n")
            .context("bad chunk")?;
        let size_txt = String::from_utf8_lossy(&rest[..nl]);
        let size = usize::from_str_radix(size_txt.split(';').next().unwrap_or("").trim(), 16)
            .context("bad chunk size")?;
        rest = &rest[nl + 2..];
        if size == 0 {
            return Ok(out);
        }
        out.extend_from_slice(rest.get(..size).context("chunk cut short")?);
        rest = rest.get(size + 2..).unwrap_or(&[]);
    }
}

/// `{"message", "result": [{"model": "Phone" | "Hardware" | "Sensor" | …, "data": {…}}]}`;
/// unknown models and fields are ignored, as the vendor client does.
pub fn parse_status(body: &[u8]) -> anyhow::Result<NeonStatus> {
    let v: serde_json::Value = serde_json::from_slice(body).context("status is not JSON")?;
    let items = v["result"]
        .as_array()
        .context("status has no result list")?;
    let mut st = NeonStatus {
        device_name: String::new(),
        battery_level: None,
        hardware_version: None,
        gaze: None,
        world: None,
    };
    let mut phone = false;
    for it in items {
        let d = &it["data"];
        match it["model"].as_str() {
            Some("Phone") => {
                phone = true;
                st.device_name = d["device_name"].as_str().unwrap_or("").to_string();
                st.battery_level = d["battery_level"].as_u64();
            }
            Some("Hardware") => st.hardware_version = d["version"].as_str().map(String::from),
            Some("Sensor") if d["conn_type"] == "DIRECT" => {
                let s = SensorStream {
                    connected: d["connected"].as_bool().unwrap_or(false),
                    port: d["port"]
                        .as_u64()
                        .and_then(|p| u16::try_from(p).ok())
                        .unwrap_or(0),
                    params: d["params"].as_str().unwrap_or("").to_string(),
                };
                match d["sensor"].as_str() {
                    Some("gaze") => st.gaze = Some(s),
                    Some("world") => st.world = Some(s),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    anyhow::ensure!(phone, "status has no Phone component");
    Ok(st)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_names_the_direct_streams() {
        let body = br#"{"message":"ok","result":[
          {"model":"Phone","data":{"device_name":"OnePlus","battery_level":55}},
          {"model":"Hardware","data":{"version":"2"}},
          {"model":"Sensor","data":{"sensor":"gaze","conn_type":"WEBSOCKET","connected":true,"port":8686,"params":"x"}},
          {"model":"Sensor","data":{"sensor":"gaze","conn_type":"DIRECT","connected":true,"port":8086,"params":"camera=gaze"}},
          {"model":"Sensor","data":{"sensor":"world","conn_type":"DIRECT","connected":false,"port":8086,"params":"camera=world"}},
          {"model":"Recording","data":{}}]}"#;
        let s = parse_status(body).unwrap();
        assert_eq!(s.device_name, "OnePlus");
        assert_eq!(s.battery_level, Some(55));
        assert_eq!(s.gaze.unwrap().params, "camera=gaze");
        assert!(!s.world.unwrap().connected);
        assert!(parse_status(b"{\"result\":[]}").is_err());
        assert!(parse_status(b"nope").is_err());
    }

    #[test]
    fn chunked_bodies_are_joined() {
        let raw = b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n3\r\nabc\r\n2\r\nde\r\n0\r\n\r\n";
        assert_eq!(http_body(raw).unwrap(), b"abcde");
        assert!(http_body(b"HTTP/1.1 404 Not Found\r\n\r\n{}").is_err());
    }
}
