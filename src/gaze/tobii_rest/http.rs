//! Just enough HTTP/1.1 for the glasses' JSON API: one request per connection
//! (`Connection: close`), bodies by `Content-Length`, chunked, or to the end of the stream; every
//! step bounded by a timeout and a size cap. Parsing is pure and shared with the simulated
//! glasses' server.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// Longest response (or request) head or body accepted: the glasses' replies are a few kB.
pub const MAX_MESSAGE: usize = 1 << 20;

/// What went wrong, said for a caregiver's log (address, request, cause).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HttpError(pub String);

impl std::fmt::Display for HttpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for HttpError {}

/// A parsed message head: the start line's parts and the headers (names lower-cased).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Head {
    pub start: [String; 3],
    pub headers: Vec<(String, String)>,
}

impl Head {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    /// `Content-Length`, if present; an unparsable one is an error.
    pub fn content_length(&self) -> Result<Option<usize>, String> {
        match self.header("content-length") {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<usize>()
                .map(Some)
                .map_err(|_| format!("bad Content-Length {v:?}")),
        }
    }
}

/// Where the head ends (index just past `\r\n\r\n`), if it has arrived.
pub fn head_end(buf: &[u8]) -> Option<usize> {
    buf.windows(4).position(|w| w == b"\r\n\r\n").map(|i| i + 4)
}

/// Parse a request or status line plus headers (the bytes before `\r\n\r\n`).
pub fn parse_head(bytes: &[u8]) -> Result<Head, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "head is not UTF-8".to_string())?;
    let mut lines = text.split("\r\n").filter(|l| !l.is_empty());
    let first = lines.next().ok_or("empty head")?;
    let mut parts = first.splitn(3, ' ');
    let mut part = || parts.next().unwrap_or("").to_string();
    let start = [part(), part(), part()];
    if start[0].is_empty() || start[1].is_empty() {
        return Err(format!("bad start line {first:?}"));
    }
    let mut headers = Vec::new();
    for l in lines {
        let (n, v) = l
            .split_once(':')
            .ok_or_else(|| format!("bad header line {l:?}"))?;
        headers.push((n.trim().to_ascii_lowercase(), v.trim().to_string()));
    }
    Ok(Head { start, headers })
}

/// Read one whole message (head and body) from `r`. `to_eof` allows a body without
/// `Content-Length` that ends with the connection (responses only).
pub fn read_message(r: &mut impl Read, to_eof: bool) -> std::io::Result<(Head, Vec<u8>)> {
    let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
    let mut buf = Vec::with_capacity(4096);
    let mut chunk = [0u8; 4096];
    let end = loop {
        if let Some(e) = head_end(&buf) {
            break e;
        }
        if buf.len() > MAX_MESSAGE {
            return Err(bad("head too long".into()));
        }
        let n = r.read(&mut chunk)?;
        if n == 0 {
            return Err(bad("connection closed inside the head".into()));
        }
        buf.extend_from_slice(&chunk[..n]);
    };
    let head = parse_head(&buf[..end - 4]).map_err(bad)?;
    let mut body = buf.split_off(end);
    let len = head.content_length().map_err(bad)?;
    match head.header("transfer-encoding") {
        None => {}
        Some(v) if v.eq_ignore_ascii_case("identity") => {}
        Some(v) if v.eq_ignore_ascii_case("chunked") => {
            let body = read_chunked(r, body).map_err(bad)?;
            return Ok((head, body));
        }
        Some(v) => return Err(bad(format!("transfer encoding {v:?}"))),
    }
    match len {
        Some(n) if n > MAX_MESSAGE => return Err(bad(format!("body of {n} bytes"))),
        Some(n) => {
            while body.len() < n {
                let k = r.read(&mut chunk)?;
                if k == 0 {
                    return Err(bad("connection closed inside the body".into()));
                }
                body.extend_from_slice(&chunk[..k]);
            }
            body.truncate(n);
        }
        None if to_eof => loop {
            let k = r.read(&mut chunk)?;
            if k == 0 {
                break;
            }
            body.extend_from_slice(&chunk[..k]);
            if body.len() > MAX_MESSAGE {
                return Err(bad("body too long".into()));
            }
        },
        None => body.clear(),
    }
    Ok((head, body))
}

/// Decode a chunked body (`have` holds what was read past the head), capped at
/// [`MAX_MESSAGE`]; trailers are skipped.
fn read_chunked(r: &mut impl Read, mut have: Vec<u8>) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut chunk = [0u8; 4096];
    let mut more = |have: &mut Vec<u8>| -> Result<(), String> {
        let n = r.read(&mut chunk).map_err(|e| e.to_string())?;
        if n == 0 {
            return Err("connection closed inside a chunked body".into());
        }
        have.extend_from_slice(&chunk[..n]);
        if have.len() > MAX_MESSAGE + 64 {
            return Err("chunked body too long".into());
        }
        Ok(())
    };
    loop {
        let line_end = loop {
            if let Some(i) = have.windows(2).position(|w| w == b"\r\n") {
                break i;
            }
            more(&mut have)?;
        };
        let line = std::str::from_utf8(&have[..line_end]).map_err(|_| "bad chunk size")?;
        let size_hex = line.split(';').next().unwrap_or("").trim();
        let size = usize::from_str_radix(size_hex, 16)
            .map_err(|_| format!("bad chunk size {size_hex:?}"))?;
        if size > MAX_MESSAGE || out.len() + size > MAX_MESSAGE {
            return Err("chunked body too long".into());
        }
        have.drain(..line_end + 2);
        if size == 0 {
            return Ok(out);
        }
        while have.len() < size + 2 {
            more(&mut have)?;
        }
        if &have[size..size + 2] != b"\r\n" {
            return Err("chunk not followed by CRLF".into());
        }
        out.extend_from_slice(&have[..size]);
        have.drain(..size + 2);
    }
}

/// One JSON request to `addr`, at most `timeout` per connect, write and read.
pub fn json_request(
    addr: SocketAddr,
    timeout: Duration,
    method: &'static str,
    path: &str,
    body: Option<&serde_json::Value>,
) -> Result<serde_json::Value, HttpError> {
    let fail = |what: String| HttpError(format!("{method} http://{addr}{path}: {what}"));
    let mut s = TcpStream::connect_timeout(&addr, timeout).map_err(|e| fail(e.to_string()))?;
    let io = |e: std::io::Error| fail(e.to_string());
    s.set_read_timeout(Some(timeout)).map_err(io)?;
    s.set_write_timeout(Some(timeout)).map_err(io)?;
    let payload = body.map(|b| b.to_string()).unwrap_or_default();
    let host = match addr {
        SocketAddr::V4(a) => a.ip().to_string(),
        SocketAddr::V6(a) => format!("[{}]", a.ip()),
    };
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nAccept: application/json\r\nConnection: close\r\n"
    );
    if body.is_some() {
        req.push_str("Content-Type: application/json\r\n");
    }
    req.push_str(&format!("Content-Length: {}\r\n\r\n", payload.len()));
    req.push_str(&payload);
    s.write_all(req.as_bytes()).map_err(io)?;
    let (head, bytes) = read_message(&mut s, true).map_err(io)?;
    let status: u16 = head.start[1]
        .parse()
        .map_err(|_| fail(format!("bad status {:?}", head.start[1])))?;
    if !(200..300).contains(&status) {
        return Err(fail(format!("HTTP {status}")));
    }
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Ok(serde_json::Value::Null);
    }
    serde_json::from_slice(&bytes).map_err(|e| fail(format!("reply is not JSON: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Whatever the network sends, the reader answers (a message or an error) and
        /// never panics or reads past its cap.
        #[test]
        fn malformed_http_never_panics(
            head in proptest::collection::vec(any::<u8>(), 0..300),
            tail in proptest::collection::vec(any::<u8>(), 0..300),
            chunked in any::<bool>(),
        ) {
            let mut raw = b"HTTP/1.1 200 OK\r\n".to_vec();
            if chunked {
                raw.extend_from_slice(b"Transfer-Encoding: chunked\r\n");
            }
            raw.extend_from_slice(&head);
            raw.extend_from_slice(b"\r\n\r\n");
            raw.extend_from_slice(&tail);
            if let Ok((_, body)) = read_message(&mut &raw[..], true) {
                prop_assert!(body.len() <= raw.len());
            }
            let _ = read_message(&mut &head[..], false);
        }
    }

    #[test]
    fn reads_a_response_by_length_and_to_eof() {
        let raw = b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 7\r\n\r\n{\"a\":1}trailing";
        let (h, b) = read_message(&mut &raw[..], true).unwrap();
        assert_eq!(h.start[1], "200");
        assert_eq!(h.header("content-type"), Some("application/json"));
        assert_eq!(b, b"{\"a\":1}");
        let raw = b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n4;x=1\r\n{\"a\"\r\n3\r\n:1}\r\n0\r\n\r\n";
        let (_, b) = read_message(&mut &raw[..], true).unwrap();
        assert_eq!(b, b"{\"a\":1}");
        let raw = b"HTTP/1.0 200 OK\r\n\r\n[1,2]";
        let (_, b) = read_message(&mut &raw[..], true).unwrap();
        assert_eq!(b, b"[1,2]");
    }

    #[test]
    fn refuses_truncated_or_absurd_messages() {
        for raw in [
            &b"HTTP/1.1 200 OK\r\nContent-Length: 9\r\n\r\n{}"[..],
            b"HTTP/1.1 200 OK\r\nContent-Length: x\r\n\r\n{}",
            b"HTTP/1.1 200 OK\r\nContent-Length: 99999999999\r\n\r\n",
            b"HTTP/1.1 200 OK\r\nno colon\r\n\r\n",
            b"HTTP/1.1 200",
            b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n{}\r\n0\r\n\r\n",
            b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n2\r\n{}xx0\r\n\r\n",
            b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n2\r\n{}\r\n",
            b"HTTP/1.1 200 OK\r\nTransfer-Encoding: gzip\r\n\r\n",
        ] {
            assert!(read_message(&mut &raw[..], true).is_err(), "{raw:?}");
        }
    }
}
