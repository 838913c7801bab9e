//! The client side of RTSP 1.0 (RFC 2326) over one TCP connection, sans-IO: responses and
//! `$`-interleaved RTP/RTCP frames (§10.12) split out of the byte stream, the response
//! headers dgui reads, and the SDP fields it needs (rtpmap, fmtp sprop-parameter-sets,
//! control). Bounded: a head over 8 KiB, a body over 64 KiB or bytes that are neither a
//! response nor a frame are an error, and the caller drops the connection.

/// Longest response head kept.
pub const MAX_HEAD: usize = 8192;
/// Longest response body (SDP) kept.
pub const MAX_BODY: usize = 65536;

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum RtspReject {
    /// Neither `$` nor `RTSP/1.0` where a message must start.
    Garbage,
    /// Head or body over the limits.
    TooLong,
    /// The status line or a header does not parse.
    BadHead,
}

impl RtspReject {
    pub fn as_str(self) -> &'static str {
        match self {
            RtspReject::Garbage => "garbage",
            RtspReject::TooLong => "too_long",
            RtspReject::BadHead => "bad_head",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Response {
    pub status: u16,
    /// (lower-case name, value)
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Response {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    pub fn cseq(&self) -> Option<u32> {
        self.header("cseq")?.trim().parse().ok()
    }

    /// The session id, without `;timeout=`.
    pub fn session(&self) -> Option<&str> {
        self.header("session")?.split(';').next().map(str::trim)
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Chunk {
    /// An interleaved frame: channel and payload.
    Frame {
        channel: u8,
        data: Vec<u8>,
    },
    Response(Response),
}

/// Splits the bytes of an RTSP connection into responses and interleaved frames.
#[derive(Debug, Default)]
pub struct Interleaved {
    buf: Vec<u8>,
}

impl Interleaved {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete chunk, `Ok(None)` when more bytes are needed.
    pub fn next_chunk(&mut self) -> Result<Option<Chunk>, RtspReject> {
        let Some(&first) = self.buf.first() else {
            return Ok(None);
        };
        if first == b'$' {
            if self.buf.len() < 4 {
                return Ok(None);
            }
            let n = usize::from(u16::from_be_bytes([self.buf[2], self.buf[3]]));
            if self.buf.len() < 4 + n {
                return Ok(None);
            }
            let channel = self.buf[1];
            let data = self.buf[4..4 + n].to_vec();
            self.buf.drain(..4 + n);
            return Ok(Some(Chunk::Frame { channel, data }));
        }
        const PREFIX: &[u8] = b"RTSP/1.0 ";
        let k = self.buf.len().min(PREFIX.len());
        if self.buf[..k] != PREFIX[..k] {
            return Err(RtspReject::Garbage);
        }
        let Some(end) = find(&self.buf, b"\r\n\r\n") else {
            if self.buf.len() > MAX_HEAD {
                return Err(RtspReject::TooLong);
            }
            return Ok(None);
        };
        if end > MAX_HEAD {
            return Err(RtspReject::TooLong);
        }
        let (status, headers) = parse_head(&self.buf[..end])?;
        let len = match headers.iter().find(|(k, _)| k == "content-length") {
            Some((_, v)) => v.trim().parse::<usize>().map_err(|_| RtspReject::BadHead)?,
            None => 0,
        };
        if len > MAX_BODY {
            return Err(RtspReject::TooLong);
        }
        let total = end + 4 + len;
        if self.buf.len() < total {
            return Ok(None);
        }
        let body = self.buf[end + 4..total].to_vec();
        self.buf.drain(..total);
        Ok(Some(Chunk::Response(Response {
            status,
            headers,
            body,
        })))
    }
}

fn find(h: &[u8], n: &[u8]) -> Option<usize> {
    h.windows(n.len()).position(|w| w == n)
}

type Head = (u16, Vec<(String, String)>);

fn parse_head(head: &[u8]) -> Result<Head, RtspReject> {
    let text = std::str::from_utf8(head).map_err(|_| RtspReject::BadHead)?;
    let mut lines = text.split("\r\n");
    let status_line = lines.next().ok_or(RtspReject::BadHead)?;
    let mut parts = status_line.splitn(3, ' ');
    let (Some("RTSP/1.0"), Some(code)) = (parts.next(), parts.next()) else {
        return Err(RtspReject::BadHead);
    };
    let status: u16 = code.parse().map_err(|_| RtspReject::BadHead)?;
    if !(100..=999).contains(&status) {
        return Err(RtspReject::BadHead);
    }
    let mut headers = Vec::new();
    for l in lines {
        let (k, v) = l.split_once(':').ok_or(RtspReject::BadHead)?;
        headers.push((k.trim().to_ascii_lowercase(), v.trim().to_string()));
    }
    Ok((status, headers))
}

/// One `m=` section of an SDP, the fields dgui reads.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SdpMedia {
    /// `video`, `application`, …
    pub kind: String,
    pub pt: Option<u8>,
    /// From `a=rtpmap`: encoding name and clock rate.
    pub encoding: String,
    pub clock_rate: u32,
    pub control: Option<String>,
    /// From `a=fmtp … sprop-parameter-sets=`: SPS/PPS NAL units.
    pub sprop: Vec<Vec<u8>>,
}

/// The media sections of an SDP; lines that do not parse are skipped.
pub fn parse_sdp(text: &str) -> Vec<SdpMedia> {
    let mut out: Vec<SdpMedia> = Vec::new();
    for line in text.lines().map(str::trim) {
        if let Some(m) = line.strip_prefix("m=") {
            let mut f = m.split_whitespace();
            let kind = f.next().unwrap_or("").to_string();
            let pt = f.nth(2).and_then(|p| p.parse().ok());
            out.push(SdpMedia {
                kind,
                pt,
                ..SdpMedia::default()
            });
            continue;
        }
        let Some(media) = out.last_mut() else {
            continue;
        };
        if let Some(r) = line.strip_prefix("a=rtpmap:") {
            let mut f = r.split_whitespace();
            let _pt = f.next();
            if let Some(enc) = f.next() {
                let mut e = enc.split('/');
                media.encoding = e.next().unwrap_or("").to_string();
                media.clock_rate = e.next().and_then(|c| c.parse().ok()).unwrap_or(0);
            }
        } else if let Some(r) = line.strip_prefix("a=fmtp:") {
            let opts = r.split_once(' ').map_or("", |(_, o)| o);
            for o in opts.split(';') {
                if let Some(v) = o.trim().strip_prefix("sprop-parameter-sets=") {
                    media.sprop = v.split(',').filter_map(base64_decode).collect();
                }
            }
        } else if let Some(c) = line.strip_prefix("a=control:") {
            media.control = Some(c.to_string());
        }
    }
    out
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

pub fn base64_encode(b: &[u8]) -> String {
    let mut s = String::with_capacity(b.len().div_ceil(3) * 4);
    for c in b.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for i in 0..4 {
            if i <= c.len() {
                s.push(B64[((n >> (18 - 6 * i)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Standard base64 with optional padding; `None` on any other character.
pub fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let s = s.trim().trim_end_matches('=');
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for ch in s.bytes() {
        let v = B64.iter().position(|&c| c == ch)? as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn responses_and_frames_split_at_any_boundary() {
        let sdp = "v=0\r\nm=application 0 RTP/AVP 99\r\na=rtpmap:99 com.pupillabs.gaze1/90000\r\n";
        let mut bytes = format!(
            "RTSP/1.0 200 OK\r\nCSeq: 2\r\nSession: AB12;timeout=60\r\nContent-Length: {}\r\n\r\n{sdp}",
            sdp.len()
        )
        .into_bytes();
        bytes.extend_from_slice(&[b'$', 1, 0, 3, 7, 8, 9]);
        for cut in 0..bytes.len() {
            let mut il = Interleaved::new();
            let mut got = Vec::new();
            for part in [&bytes[..cut], &bytes[cut..]] {
                il.push(part);
                while let Some(c) = il.next_chunk().unwrap() {
                    got.push(c);
                }
            }
            assert_eq!(got.len(), 2, "cut at {cut}");
            let Chunk::Response(r) = &got[0] else {
                panic!("response first")
            };
            assert_eq!(
                (r.status, r.cseq(), r.session()),
                (200, Some(2), Some("AB12"))
            );
            let m = parse_sdp(std::str::from_utf8(&r.body).unwrap());
            assert_eq!(m[0].encoding, "com.pupillabs.gaze1");
            assert_eq!(m[0].clock_rate, 90_000);
            assert_eq!(
                got[1],
                Chunk::Frame {
                    channel: 1,
                    data: vec![7, 8, 9]
                }
            );
        }
    }

    #[test]
    fn garbage_and_oversize_are_errors() {
        let mut il = Interleaved::new();
        il.push(b"HTTP/1.1 200 OK\r\n\r\n");
        assert_eq!(il.next_chunk(), Err(RtspReject::Garbage));
        let mut il = Interleaved::new();
        il.push(b"RTSP/1.0 200 OK\r\n");
        il.push(&vec![b'a'; MAX_HEAD + 10]);
        assert_eq!(il.next_chunk(), Err(RtspReject::TooLong));
        let mut il = Interleaved::new();
        il.push(b"RTSP/1.0 200 OK\r\nContent-Length: 99999999\r\n\r\n");
        assert_eq!(il.next_chunk(), Err(RtspReject::TooLong));
    }

    #[test]
    fn base64_round_trip() {
        for n in 0..20u8 {
            let v: Vec<u8> = (0..n).map(|i| i.wrapping_mul(37)).collect();
            assert_eq!(base64_decode(&base64_encode(&v)), Some(v));
        }
        assert_eq!(base64_decode("Z0IAH5Y1QHgCJ+A=").map(|v| v[0]), Some(0x67));
        assert_eq!(base64_decode("a*b"), None);
    }
}
