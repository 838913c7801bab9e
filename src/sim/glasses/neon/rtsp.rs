//! The simulated Neon's RTSP server (RFC 2326): OPTIONS, DESCRIBE, SETUP, PLAY,
//! GET_PARAMETER, TEARDOWN for `/?camera=gaze` and `/?camera=world`. RTP goes over UDP to
//! the client's `client_port` pair, or interleaved on the connection when the client asks
//! for `RTP/AVP/TCP`. Sender reports go on the RTCP channel of the same transport.

use std::io::{BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use dgui_wire::rtp::{self, SenderReport};
use dgui_wire::rtsp::base64_encode;

use super::super::rtsp::read_request;
use super::{Item, Shared, RTP_CLOCK_HZ};

const PT_GAZE: u8 = 99;
const PT_H264: u8 = 96;
const MTU: usize = 1400;
/// A sender report at least this often, in stream time.
const SR_EVERY_US: u64 = 1_000_000;

pub(super) fn serve(l: TcpListener, s: Arc<Shared>) {
    let _ = l.set_nonblocking(true);
    let mut sessions: Vec<std::thread::JoinHandle<()>> = Vec::new();
    while !s.stop.load(Ordering::Relaxed) {
        match l.accept() {
            Ok((c, peer)) => {
                s.stats().rtsp_sessions += 1;
                let s2 = s.clone();
                if let Ok(h) = std::thread::Builder::new()
                    .name("neon-sim-rtsp-conn".into())
                    .spawn(move || {
                        if let Err(e) = session(c, peer, &s2) {
                            tracing::debug!("simulated Neon RTSP {peer}: {e}");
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

#[derive(Copy, Clone, PartialEq, Eq, Debug)]
enum Camera {
    Gaze,
    World,
}

fn camera_of(url: &str) -> Option<Camera> {
    if url.contains("camera=gaze") {
        Some(Camera::Gaze)
    } else if url.contains("camera=world") {
        Some(Camera::World)
    } else {
        None
    }
}

/// Where a session's RTP and RTCP go.
enum Sink {
    /// Replies and frames share the connection: one writer at a time, whole messages.
    Tcp {
        w: Arc<Mutex<TcpStream>>,
        rtp_ch: u8,
    },
    Udp {
        rtp: UdpSocket,
        rtcp: UdpSocket,
        to_rtp: SocketAddr,
        to_rtcp: SocketAddr,
    },
}

impl Sink {
    fn send(&mut self, rtcp: bool, b: &[u8]) -> std::io::Result<()> {
        match self {
            Sink::Tcp { w, rtp_ch } => {
                let mut f = Vec::with_capacity(b.len() + 4);
                f.extend_from_slice(&[b'$', *rtp_ch + u8::from(rtcp)]);
                f.extend_from_slice(&(b.len() as u16).to_be_bytes());
                f.extend_from_slice(b);
                w.lock().unwrap_or_else(|e| e.into_inner()).write_all(&f)
            }
            Sink::Udp {
                rtp,
                rtcp: c,
                to_rtp,
                to_rtcp,
            } => {
                // Loopback UDP never blocks for long; a lost datagram is a lost packet.
                let _ = if rtcp {
                    c.send_to(b, *to_rtcp)
                } else {
                    rtp.send_to(b, *to_rtp)
                };
                Ok(())
            }
        }
    }
}

fn sdp(s: &Shared, cam: Camera, ip: &str) -> Option<String> {
    let head = format!(
        "v=0\r\no=- 0 0 IN IP4 {ip}\r\ns=Neon Companion (simulated)\r\nc=IN IP4 {ip}\r\nt=0 0\r\n"
    );
    Some(match cam {
        Camera::Gaze => format!(
            "{head}m=application 0 RTP/AVP {PT_GAZE}\r\na=rtpmap:{PT_GAZE} com.pupillabs.gaze1/{RTP_CLOCK_HZ}\r\n"
        ),
        Camera::World => {
            // Like the app: the parameter sets the decoder needs are in the SDP.
            let mut params = None;
            for _ in 0..100 {
                params = s.params.lock().unwrap_or_else(|e| e.into_inner()).clone();
                if params.is_some() || s.stop.load(Ordering::Relaxed) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            let (sps, pps) = params?;
            format!(
                "{head}m=video 0 RTP/AVP {PT_H264}\r\na=rtpmap:{PT_H264} H264/{RTP_CLOCK_HZ}\r\n\
                 a=fmtp:{PT_H264} packetization-mode=1;sprop-parameter-sets={},{}\r\n",
                base64_encode(&sps),
                base64_encode(&pps)
            )
        }
    })
}

fn field<'a>(transport: &'a str, key: &str) -> Option<&'a str> {
    transport
        .split(';')
        .find_map(|f| f.trim().strip_prefix(key)?.strip_prefix('='))
}

fn ports(v: &str) -> Option<(u16, u16)> {
    let (a, b) = v.split_once('-')?;
    Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
}

fn session(conn: TcpStream, peer: SocketAddr, s: &Arc<Shared>) -> std::io::Result<()> {
    conn.set_read_timeout(Some(Duration::from_millis(200)))?;
    let out = Arc::new(Mutex::new(conn.try_clone()?));
    let write = |b: &[u8]| out.lock().unwrap_or_else(|e| e.into_inner()).write_all(b);
    let local = conn.local_addr()?;
    let ip = local.ip().to_string();
    let mut r = BufReader::new(conn);
    let id = format!("{:08X}", rand::random::<u32>());
    let mut cam: Option<Camera> = None;
    let mut sink: Option<Sink> = None;
    let mut streaming: Option<(std::thread::JoinHandle<()>, Arc<AtomicBool>)> = None;
    while !s.stop.load(Ordering::Relaxed) {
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
                    break;
                }
                continue;
            }
            Err(e) => return Err(e),
        };
        let cseq = &req.cseq;
        let ok = |extra: &str| format!("RTSP/1.0 200 OK\r\nCSeq: {cseq}\r\n{extra}\r\n");
        let status = |code: &str| format!("RTSP/1.0 {code}\r\nCSeq: {cseq}\r\n\r\n");
        let reply = match req.method.as_str() {
            "OPTIONS" => ok("Public: OPTIONS, DESCRIBE, SETUP, PLAY, GET_PARAMETER, TEARDOWN\r\n"),
            "DESCRIBE" => match camera_of(&req.url).and_then(|c| Some((c, sdp(s, c, &ip)?))) {
                Some((c, body)) => {
                    cam = Some(c);
                    format!(
                        "RTSP/1.0 200 OK\r\nCSeq: {cseq}\r\nContent-Base: {}\r\nContent-Type: application/sdp\r\n\
                         Content-Length: {}\r\n\r\n{body}",
                        req.url,
                        body.len()
                    )
                }
                None if camera_of(&req.url).is_some() => status("503 Service Unavailable"),
                None => status("404 Not Found"),
            },
            "SETUP" => {
                cam = cam.or(camera_of(&req.url));
                let t = req.transport.clone().unwrap_or_default();
                if cam.is_none() {
                    status("404 Not Found")
                } else if t.contains("RTP/AVP/TCP") {
                    let (a, b) = field(&t, "interleaved").and_then(ports).unwrap_or((0, 1));
                    sink = Some(Sink::Tcp {
                        w: out.clone(),
                        rtp_ch: a as u8,
                    });
                    ok(&format!(
                        "Transport: RTP/AVP/TCP;unicast;interleaved={a}-{b}\r\nSession: {id};timeout=60\r\n"
                    ))
                } else if let Some((a, b)) = field(&t, "client_port").and_then(ports) {
                    let rtp = UdpSocket::bind((local.ip(), 0))?;
                    let rtcp = UdpSocket::bind((local.ip(), 0))?;
                    let (sa, sb) = (rtp.local_addr()?.port(), rtcp.local_addr()?.port());
                    sink = Some(Sink::Udp {
                        rtp,
                        rtcp,
                        to_rtp: SocketAddr::new(peer.ip(), a),
                        to_rtcp: SocketAddr::new(peer.ip(), b),
                    });
                    ok(&format!(
                        "Transport: RTP/AVP;unicast;client_port={a}-{b};server_port={sa}-{sb}\r\n\
                         Session: {id};timeout=60\r\n"
                    ))
                } else {
                    status("461 Unsupported Transport")
                }
            }
            "PLAY" => match (cam, sink.take()) {
                (Some(c), Some(k)) if streaming.is_none() => {
                    // The reply goes out before the first packet.
                    write(ok(&format!("Session: {id}\r\nRange: npt=0.000-\r\n")).as_bytes())?;
                    let rx = match c {
                        Camera::Gaze => s.gaze_subs.subscribe(256),
                        Camera::World => s.video_subs.subscribe(16),
                    };
                    let quit = Arc::new(AtomicBool::new(false));
                    let (q, s2) = (quit.clone(), s.clone());
                    let h = std::thread::Builder::new()
                        .name("neon-sim-rtp".into())
                        .spawn(move || send_loop(k, rx, &q, &s2))?;
                    streaming = Some((h, quit));
                    continue;
                }
                (_, k) => {
                    sink = k;
                    status("455 Method Not Valid in This State")
                }
            },
            "GET_PARAMETER" => ok(&format!("Session: {id}\r\n")),
            "TEARDOWN" => {
                write(ok(&format!("Session: {id}\r\n")).as_bytes())?;
                break;
            }
            _ => status("501 Not Implemented"),
        };
        write(reply.as_bytes())?;
    }
    if let Some((h, quit)) = streaming {
        quit.store(true, Ordering::Relaxed);
        let _ = r.get_ref().shutdown(std::net::Shutdown::Both);
        let _ = h.join();
    }
    Ok(())
}

fn send_loop(mut sink: Sink, rx: Receiver<Arc<Item>>, quit: &AtomicBool, s: &Shared) {
    let ssrc: u32 = rand::random();
    let mut seq: u16 = rand::random();
    let (mut packets, mut octets) = (0u32, 0u32);
    let mut last_sr: Option<u64> = None;
    let mut started = false;
    let mut buf = Vec::with_capacity(MTU + 32);
    while !quit.load(Ordering::Relaxed) && !s.stop.load(Ordering::Relaxed) {
        let Ok(item) = rx.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        let (device_us, ts, payloads): (u64, u32, Vec<(Vec<u8>, bool)>) = match &*item {
            Item::Gaze {
                device_us,
                rtp_ts,
                payload,
            } => (*device_us, *rtp_ts, vec![(payload.to_vec(), true)]),
            Item::Video {
                device_us,
                rtp_ts,
                keyframe,
                data,
            } => {
                // A viewer joins at an IDR picture.
                started |= *keyframe;
                if !started {
                    continue;
                }
                (*device_us, *rtp_ts, rtp::packetize_h264(data, MTU))
            }
        };
        let pt = if matches!(&*item, Item::Gaze { .. }) {
            PT_GAZE
        } else {
            PT_H264
        };
        if last_sr.is_none_or(|t| device_us >= t + SR_EVERY_US) {
            let sr = SenderReport {
                ssrc,
                ntp: rtp::unix_us_to_ntp(device_us),
                rtp_ts: ts,
                packets,
                octets,
            };
            if sink.send(true, &rtp::encode_sender_report(&sr)).is_err() {
                return;
            }
            last_sr = Some(device_us);
            s.stats().sender_reports += 1;
        }
        for (p, marker) in payloads {
            buf.clear();
            rtp::encode_rtp(&mut buf, pt, marker, seq, ts, ssrc, &p);
            seq = seq.wrapping_add(1);
            packets = packets.wrapping_add(1);
            octets = octets.wrapping_add(p.len() as u32);
            if sink.send(false, &buf).is_err() {
                return;
            }
            s.stats().rtp_sent += 1;
        }
    }
}
