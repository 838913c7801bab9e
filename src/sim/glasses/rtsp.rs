//! A minimal RTSP server for the simulated scene camera: `rtsp://IP:8554/live/scene`.
//!
//! RTSP 1.0 (RFC 2326) OPTIONS / DESCRIBE / SETUP / PLAY / GET_PARAMETER / TEARDOWN, one
//! H.264 track (RFC 6184: single NAL unit packets, FU-A above the MTU), RTP interleaved
//! on the RTSP TCP connection. A SETUP asking for RTP over UDP gets
//! `461 Unsupported Transport`, after which FFmpeg's client (and so OpenCV's) retries with
//! TCP. The RTP timestamp of a picture is its MPEG-TS PTS (low 32 bits), the clock the
//! `pts` sync packets use.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use dgui_wire::mpegts::{nal_units, AccessUnit};

const MTU_PAYLOAD: usize = 1400;
const PT: u8 = 96;

/// Subscribers to the camera's access units.
#[derive(Default)]
pub struct Fanout {
    subs: Mutex<Vec<SyncSender<Arc<AccessUnit>>>>,
}

impl Fanout {
    pub fn publish(&self, au: &Arc<AccessUnit>) {
        let mut subs = self.subs.lock().unwrap_or_else(|e| e.into_inner());
        // A slow viewer loses pictures (as over a real network); a gone one is removed.
        subs.retain(|s| !matches!(s.try_send(au.clone()), Err(TrySendError::Disconnected(_))));
    }

    fn subscribe(&self) -> Receiver<Arc<AccessUnit>> {
        let (tx, rx) = mpsc::sync_channel(16);
        self.subs.lock().unwrap_or_else(|e| e.into_inner()).push(tx);
        rx
    }

    pub fn is_empty(&self) -> bool {
        self.subs
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_empty()
    }
}

/// Accept connections until `stop`.
pub fn serve(
    listener: TcpListener,
    fanout: Arc<Fanout>,
    stop: Arc<AtomicBool>,
    vanished: Arc<AtomicBool>,
) {
    let _ = listener.set_nonblocking(true);
    let mut sessions: Vec<std::thread::JoinHandle<()>> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((conn, peer)) => {
                if vanished.load(Ordering::Relaxed) {
                    continue; // dropped: the glasses are not there
                }
                let (f, st, v) = (fanout.clone(), stop.clone(), vanished.clone());
                if let Ok(h) =
                    std::thread::Builder::new()
                        .name("sim-rtsp".into())
                        .spawn(move || {
                            if let Err(e) = session(conn, peer, &f, &st, &v) {
                                tracing::debug!("rtsp session {peer}: {e}");
                            }
                        })
                {
                    sessions.push(h);
                }
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
        sessions.retain(|h| !h.is_finished());
    }
    for h in sessions {
        let _ = h.join();
    }
}

/// One RTSP request as both simulated glasses' servers (Tobii, Neon) read it.
pub(super) struct Request {
    pub(super) method: String,
    pub(super) url: String,
    pub(super) cseq: String,
    pub(super) transport: Option<String>,
}

/// Read one request, skipping interleaved `$` frames (the client's RTCP).
pub(super) fn read_request(r: &mut BufReader<TcpStream>) -> std::io::Result<Option<Request>> {
    loop {
        let buf = r.fill_buf()?;
        if buf.is_empty() {
            return Ok(None);
        }
        if buf[0] == b'$' {
            let mut hdr = [0u8; 4];
            std::io::Read::read_exact(r, &mut hdr)?;
            let mut skip = vec![0u8; usize::from(u16::from_be_bytes([hdr[2], hdr[3]]))];
            std::io::Read::read_exact(r, &mut skip)?;
            continue;
        }
        let mut line = String::new();
        if r.read_line(&mut line)? == 0 {
            return Ok(None);
        }
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let method = parts.next().unwrap_or("").to_string();
        let url = parts.next().unwrap_or("").to_string();
        let (mut cseq, mut transport, mut length) = (String::from("0"), None, 0usize);
        loop {
            let mut h = String::new();
            if r.read_line(&mut h)? == 0 {
                return Ok(None);
            }
            let h = h.trim_end();
            if h.is_empty() {
                break;
            }
            if let Some((k, v)) = h.split_once(':') {
                match k.trim().to_ascii_lowercase().as_str() {
                    "cseq" => cseq = v.trim().to_string(),
                    "transport" => transport = Some(v.trim().to_string()),
                    "content-length" => length = v.trim().parse().unwrap_or(0).min(65536),
                    _ => {}
                }
            }
        }
        let mut body = vec![0u8; length];
        std::io::Read::read_exact(r, &mut body)?;
        return Ok(Some(Request {
            method,
            url,
            cseq,
            transport,
        }));
    }
}

fn session(
    conn: TcpStream,
    peer: SocketAddr,
    fanout: &Fanout,
    stop: &AtomicBool,
    vanished: &AtomicBool,
) -> std::io::Result<()> {
    conn.set_read_timeout(Some(Duration::from_millis(200)))?;
    let mut out = conn.try_clone()?;
    let mut r = BufReader::new(conn);
    let session_id = format!("{:08X}", rand::random::<u32>());
    let mut streaming: Option<(std::thread::JoinHandle<()>, Arc<AtomicBool>)> = None;
    let local = out.local_addr()?;
    while !stop.load(Ordering::Relaxed) && !vanished.load(Ordering::Relaxed) {
        let req = match read_request(&mut r) {
            Ok(Some(q)) => q,
            Ok(None) => break,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                if streaming.as_ref().is_some_and(|(h, _)| h.is_finished()) {
                    break; // the viewer's socket failed
                }
                continue;
            }
            Err(e) => return Err(e),
        };
        let ok = |extra: &str| format!("RTSP/1.0 200 OK\r\nCSeq: {}\r\n{extra}\r\n", req.cseq);
        let reply = match req.method.as_str() {
            "OPTIONS" => ok("Public: OPTIONS, DESCRIBE, SETUP, PLAY, GET_PARAMETER, TEARDOWN\r\n"),
            "DESCRIBE" if req.url.ends_with("/live/scene") => {
                let sdp = format!(
                    "v=0\r\no=- 0 0 IN IP4 {ip}\r\ns=Tobii Pro Glasses 2 scene camera (simulated)\r\n\
                     c=IN IP4 0.0.0.0\r\nt=0 0\r\nm=video 0 RTP/AVP {PT}\r\na=rtpmap:{PT} H264/90000\r\n\
                     a=fmtp:{PT} packetization-mode=1\r\na=control:trackID=0\r\n",
                    ip = local.ip()
                );
                format!(
                    "RTSP/1.0 200 OK\r\nCSeq: {}\r\nContent-Base: {}/\r\nContent-Type: application/sdp\r\n\
                     Content-Length: {}\r\n\r\n{sdp}",
                    req.cseq,
                    req.url,
                    sdp.len()
                )
            }
            "DESCRIBE" => format!("RTSP/1.0 404 Not Found\r\nCSeq: {}\r\n\r\n", req.cseq),
            "SETUP" => match req.transport.as_deref() {
                Some(t) if t.contains("RTP/AVP/TCP") => {
                    ok(&format!("Transport: RTP/AVP/TCP;unicast;interleaved=0-1\r\nSession: {session_id};timeout=60\r\n"))
                }
                _ => format!("RTSP/1.0 461 Unsupported Transport\r\nCSeq: {}\r\n\r\n", req.cseq),
            },
            "PLAY" => {
                if streaming.is_none() {
                    let rx = fanout.subscribe();
                    let w = out.try_clone()?;
                    let quit = Arc::new(AtomicBool::new(false));
                    let q = quit.clone();
                    let h = std::thread::Builder::new().name("sim-rtsp-rtp".into()).spawn(move || rtp_loop(w, rx, &q))?;
                    streaming = Some((h, quit));
                }
                ok(&format!("Session: {session_id}\r\nRange: npt=0.000-\r\n"))
            }
            "GET_PARAMETER" => ok(&format!("Session: {session_id}\r\n")),
            "TEARDOWN" => {
                out.write_all(ok(&format!("Session: {session_id}\r\n")).as_bytes())?;
                break;
            }
            _ => format!("RTSP/1.0 501 Not Implemented\r\nCSeq: {}\r\n\r\n", req.cseq),
        };
        // Replies and RTP frames share the socket: write each reply in one call.
        out.write_all(reply.as_bytes())?;
    }
    if let Some((h, quit)) = streaming {
        quit.store(true, Ordering::Relaxed);
        let _ = out.shutdown(std::net::Shutdown::Both);
        let _ = h.join();
    }
    tracing::debug!("rtsp session {peer} closed");
    Ok(())
}

fn rtp_loop(mut w: TcpStream, rx: Receiver<Arc<AccessUnit>>, quit: &AtomicBool) {
    let ssrc: u32 = rand::random();
    let mut seq: u16 = rand::random();
    let mut frame = Vec::with_capacity(MTU_PAYLOAD + 32);
    let mut started = false;
    while !quit.load(Ordering::Relaxed) {
        let Ok(au) = rx.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        // A viewer joins at an IDR picture, as a camera's streamer does.
        started |= au.keyframe;
        if !started {
            continue;
        }
        let ts = au.pts as u32;
        let nals: Vec<&[u8]> = nal_units(&au.data)
            .filter(|(t, _)| *t != 9)
            .map(|(_, n)| n)
            .collect();
        for (k, nal) in nals.iter().enumerate() {
            let last_nal = k + 1 == nals.len();
            for (payload_head, chunk, last) in packetize(nal) {
                frame.clear();
                let marker = last_nal && last;
                frame.extend_from_slice(&[b'$', 0, 0, 0]);
                frame.extend_from_slice(&[0x80, PT | if marker { 0x80 } else { 0 }]);
                frame.extend_from_slice(&seq.to_be_bytes());
                frame.extend_from_slice(&ts.to_be_bytes());
                frame.extend_from_slice(&ssrc.to_be_bytes());
                frame.extend_from_slice(&payload_head);
                frame.extend_from_slice(chunk);
                let len = (frame.len() - 4) as u16;
                frame[2..4].copy_from_slice(&len.to_be_bytes());
                seq = seq.wrapping_add(1);
                if w.write_all(&frame).is_err() {
                    return;
                }
            }
        }
    }
}

/// RFC 6184 packets for one NAL unit: (header bytes, payload chunk, last fragment).
fn packetize(nal: &[u8]) -> Vec<(Vec<u8>, &[u8], bool)> {
    if nal.len() <= MTU_PAYLOAD {
        return vec![(Vec::new(), nal, true)];
    }
    let (hdr, body) = (nal[0], &nal[1..]);
    let indicator = (hdr & 0xE0) | 28; // FU-A
    let chunks: Vec<&[u8]> = body.chunks(MTU_PAYLOAD - 2).collect();
    let n = chunks.len();
    chunks
        .into_iter()
        .enumerate()
        .map(|(i, c)| {
            let start = if i == 0 { 0x80 } else { 0 };
            let end = if i + 1 == n { 0x40 } else { 0 };
            (vec![indicator, start | end | (hdr & 0x1F)], c, i + 1 == n)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fu_a_fragments_reassemble_to_the_nal() {
        let nal: Vec<u8> = std::iter::once(0x65)
            .chain((0..5000u32).map(|i| i as u8))
            .collect();
        let pk = packetize(&nal);
        assert!(pk.len() > 3);
        assert_eq!(pk[0].0[1] & 0x80, 0x80);
        assert_eq!(pk.last().unwrap().0[1] & 0x40, 0x40);
        let mut re = vec![(pk[0].0[0] & 0xE0) | (pk[0].0[1] & 0x1F)];
        for (_, c, _) in &pk {
            re.extend_from_slice(c);
        }
        assert_eq!(re, nal);
    }
}
