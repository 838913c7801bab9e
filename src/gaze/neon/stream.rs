//! One Neon RTSP stream (`?camera=gaze` or `?camera=world`) on its own thread: DESCRIBE,
//! SETUP with RTP interleaved on the RTSP connection (one TCP connection to the glasses'
//! own address, so nothing else on the network can inject into it), PLAY, then frames
//! until silence or a malformed byte stream, then reconnect.
//!
//! What reaches the caller's thread is what the Tobii sockets send it: gaze as
//! `Datagram::Gaze` on the device clock (the Neon's is Unix time, µs, from the stream's
//! RTCP sender reports), each world sender report as a sync pair (device time ↔ 90 kHz
//! RTP timestamp, the Tobii `pts` packet's meaning; `Internal::SyncPair`, which skips the
//! arrival check: an SR queued behind video on its TCP connection arrives late without
//! being wrong), and decoded frames by their RTP timestamp. So the clock map, the
//! stale-sample drop, the frame sync and the merging are the ones the Tobii samples go
//! through.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};

use anyhow::{bail, Context};
use dgui_rt::time::Duration;
use dgui_wire::mpegts::PTS_MASK;
use dgui_wire::rtp::{self, H264Depacketizer, RtpClock};
use dgui_wire::rtsp::{Chunk, Interleaved, Response, SdpMedia};
use dgui_wire::tobii::Datagram;

use crate::gaze::clock::monotonic_now;
use crate::gaze::decoder::{DecodeGate, GateDecision, H264Decoder};
use crate::gaze::link::{Link, LinkStatus};
use crate::gaze::live_core::Internal;
use crate::gaze::{GazeCounters, Stream};

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(crate) enum Camera {
    Gaze,
    World,
}

pub(crate) struct StreamParams {
    pub rtsp: SocketAddr,
    /// The query the status named (`camera=gaze`).
    pub params: String,
    pub camera: Camera,
    /// Gaze pixels are in this image (the Neon's scene camera, 1600×1200).
    pub scene: (f64, f64),
    pub link_timeout: Duration,
    pub step_timeout: std::time::Duration,
}

const RECV_SLICE: std::time::Duration = std::time::Duration::from_millis(50);
/// GET_PARAMETER this often: the session's timeout is 60 s.
const KEEPALIVE: Duration = Duration::from_secs(20);

pub(crate) fn run(
    p: StreamParams,
    decoder: Option<H264Decoder>,
    tx: Sender<Internal>,
    counters: Arc<Mutex<GazeCounters>>,
    stop: Arc<AtomicBool>,
) {
    let stream = match p.camera {
        Camera::Gaze => Stream::Gaze,
        Camera::World => Stream::Video,
    };
    let mut gidx = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let r = session(&p, decoder.as_ref(), &tx, &counters, &stop, &mut gidx);
        let _ = tx.send(Internal::Link {
            stream,
            status: LinkStatus::Down,
        });
        if let Err(e) = r {
            tracing::debug!("neon {:?} stream: {e:#}", p.camera);
            counters
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .recv_errors += 1;
        }
        // Bounded back-off; the glasses may be rebooting.
        for _ in 0..10 {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
}

struct Conn {
    sock: TcpStream,
    il: Interleaved,
    cseq: u32,
    buf: Vec<u8>,
}

impl Conn {
    fn request(
        &mut self,
        method: &str,
        url: &str,
        extra: &str,
        timeout: std::time::Duration,
    ) -> anyhow::Result<Response> {
        self.cseq += 1;
        let msg = format!(
            "{method} {url} RTSP/1.0\r\nCSeq: {}\r\nUser-Agent: dgui\r\n{extra}\r\n",
            self.cseq
        );
        self.sock.write_all(msg.as_bytes())?;
        let deadline = monotonic_now() + Duration::from_micros(timeout.as_micros() as u64);
        loop {
            while let Some(c) = self
                .il
                .next_chunk()
                .map_err(|e| anyhow::anyhow!("{}", e.as_str()))?
            {
                if let Chunk::Response(r) = c {
                    if r.cseq() == Some(self.cseq) {
                        if r.status != 200 {
                            bail!("{method} answered {}", r.status);
                        }
                        return Ok(r);
                    }
                }
            }
            if monotonic_now() >= deadline {
                bail!("{method}: no answer");
            }
            self.read_some()?;
        }
    }

    fn read_some(&mut self) -> anyhow::Result<bool> {
        match self.sock.read(&mut self.buf) {
            Ok(0) => bail!("connection closed"),
            Ok(n) => {
                self.il.push(&self.buf[..n]);
                Ok(true)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(false)
            }
            Err(e) => Err(e.into()),
        }
    }
}

fn pick_media(p: &StreamParams, sdp: &[SdpMedia]) -> anyhow::Result<SdpMedia> {
    let want = match p.camera {
        Camera::Gaze => |m: &SdpMedia| m.encoding.eq_ignore_ascii_case("com.pupillabs.gaze1"),
        Camera::World => {
            |m: &SdpMedia| m.kind == "video" && m.encoding.eq_ignore_ascii_case("H264")
        }
    };
    let m = sdp
        .iter()
        .find(|m| want(m))
        .cloned()
        .context("SDP has no such stream")?;
    anyhow::ensure!(m.clock_rate > 0, "SDP gives no clock rate");
    Ok(m)
}

fn session(
    p: &StreamParams,
    decoder: Option<&H264Decoder>,
    tx: &Sender<Internal>,
    counters: &Mutex<GazeCounters>,
    stop: &AtomicBool,
    gidx: &mut u64,
) -> anyhow::Result<()> {
    let sock = TcpStream::connect_timeout(&p.rtsp, p.step_timeout)
        .with_context(|| format!("connecting to {}", p.rtsp))?;
    sock.set_read_timeout(Some(RECV_SLICE))?;
    sock.set_write_timeout(Some(p.step_timeout))?;
    sock.set_nodelay(true)?;
    let mut c = Conn {
        sock,
        il: Interleaved::new(),
        cseq: 0,
        buf: vec![0u8; 65536],
    };
    let url = format!("rtsp://{}/?{}", p.rtsp, p.params);
    let d = c.request(
        "DESCRIBE",
        &url,
        "Accept: application/sdp\r\n",
        p.step_timeout,
    )?;
    let media = pick_media(
        p,
        &dgui_wire::rtsp::parse_sdp(&String::from_utf8_lossy(&d.body)),
    )?;
    let base = d.header("content-base").unwrap_or(&url).to_string();
    let setup_url = match media.control.as_deref() {
        None | Some("*") => base.clone(),
        Some(c) if c.starts_with("rtsp://") => c.to_string(),
        Some(c) => format!("{}/{c}", base.trim_end_matches('/')),
    };
    let s = c.request(
        "SETUP",
        &setup_url,
        "Transport: RTP/AVP/TCP;unicast;interleaved=0-1\r\n",
        p.step_timeout,
    )?;
    let session = s.session().context("SETUP gave no session")?.to_string();
    c.request(
        "PLAY",
        &base,
        &format!("Session: {session}\r\nRange: npt=now-\r\n"),
        p.step_timeout,
    )?;

    let stream = if p.camera == Camera::Gaze {
        Stream::Gaze
    } else {
        Stream::Video
    };
    let mut clock = RtpClock::new(media.clock_rate);
    let mut depack = H264Depacketizer::new();
    let mut gate = DecodeGate::default();
    let mut aus = Vec::new();
    let played = monotonic_now();
    let mut link = Link::new(played, KEEPALIVE, p.link_timeout);
    // The first poll would send a keep-alive at once; PLAY just went out.
    let _ = link.poll(monotonic_now());
    let mut last_seq: Option<u16> = None;
    while !stop.load(Ordering::Relaxed) {
        let now = monotonic_now();
        let lp = link.poll(now);
        if lp.send_keepalive {
            c.cseq += 1;
            let ka = format!(
                "GET_PARAMETER {base} RTSP/1.0\r\nCSeq: {}\r\nSession: {session}\r\n\r\n",
                c.cseq
            );
            c.sock.write_all(ka.as_bytes())?;
        }
        if lp.changed == Some(LinkStatus::Down) {
            bail!("silent for {} ms", p.link_timeout.as_micros() / 1000);
        }
        // Playing but nothing ever came: start over rather than wait forever.
        if link.status() != LinkStatus::Up && now - played > p.link_timeout {
            bail!(
                "PLAY answered, but no RTP within {} ms",
                p.link_timeout.as_micros() / 1000
            );
        }
        c.read_some()?;
        loop {
            let chunk = match c.il.next_chunk() {
                Ok(Some(ch)) => ch,
                Ok(None) => break,
                Err(e) => {
                    lock(counters).rtp.rtsp_bad += 1;
                    bail!("malformed RTSP stream ({})", e.as_str());
                }
            };
            let Chunk::Frame { channel, data } = chunk else {
                continue; // keep-alive answers
            };
            let rx = monotonic_now();
            match channel {
                1 => match rtp::parse_rtcp(&data) {
                    Ok(Some(sr)) => {
                        lock(counters).rtp.rtcp_sender_reports += 1;
                        if !clock.on_sender_report(&sr) {
                            continue;
                        }
                        if p.camera == Camera::World {
                            let ext = clock.extend(sr.rtp_ts);
                            let Some(ts) = clock.unix_us(ext) else {
                                continue;
                            };
                            let pair = Internal::SyncPair {
                                ts,
                                pts: ext & PTS_MASK,
                            };
                            if tx.send(pair).is_err() {
                                return Ok(());
                            }
                        }
                    }
                    Ok(None) => {}
                    Err(_) => lock(counters).rtp.rtcp_bad += 1,
                },
                0 => {
                    let pkt = match rtp::parse_rtp(&data) {
                        Ok(pk) => pk,
                        Err(_) => {
                            lock(counters).rtp.rtp_bad += 1;
                            continue;
                        }
                    };
                    if media.pt.is_some_and(|pt| pt != pkt.pt) {
                        lock(counters).rtp.rtp_bad += 1;
                        continue;
                    }
                    if let Some(status) = link.on_rx(rx) {
                        let _ = tx.send(Internal::Link { stream, status });
                    }
                    match p.camera {
                        Camera::Gaze => {
                            let mut cn = lock(counters);
                            cn.rtp.rtp_packets += 1;
                            if let Some(l) = last_seq {
                                let gap = pkt.seq.wrapping_sub(l);
                                if gap > 1 && gap < 0x8000 {
                                    cn.rtp.seq_gaps += u64::from(gap - 1);
                                }
                            }
                            last_seq = Some(pkt.seq);
                            let g = match rtp::parse_neon_gaze(pkt.payload) {
                                Ok(g) => g,
                                Err(_) => {
                                    cn.rtp.gaze_bad += 1;
                                    continue;
                                }
                            };
                            let ext = clock.extend(pkt.ts);
                            let Some(ts) = clock.unix_us(ext) else {
                                cn.rtp.unanchored += 1;
                                continue;
                            };
                            cn.rtp.gaze += 1;
                            cn.rtp.gaze_not_worn += u64::from(!g.worn);
                            let d = gaze_datagram(ts, *gidx, &g, p.scene);
                            *gidx += 1;
                            cn.datagrams.record(&Ok(d));
                            drop(cn);
                            if tx.send(Internal::Datagram { d, rx }).is_err() {
                                return Ok(());
                            }
                        }
                        Camera::World => {
                            let Some(dec) = decoder else { continue };
                            // The gaze stream counts into the same fields: add what this
                            // packet changed.
                            let before = depack.counters;
                            depack.push(&pkt, &mut aus);
                            let (a, b) = (&depack.counters, &before);
                            let mut cn = lock(counters);
                            cn.rtp.rtp_packets += a.rtp_packets - b.rtp_packets;
                            cn.rtp.rtp_bad += a.rtp_bad - b.rtp_bad;
                            cn.rtp.seq_gaps += a.seq_gaps - b.seq_gaps;
                            cn.rtp.nal_unsupported += a.nal_unsupported - b.nal_unsupported;
                            cn.rtp.access_units += a.access_units - b.access_units;
                            for mut au in aus.drain(..) {
                                if au.keyframe && !has_sps(&au.data) {
                                    au.data = with_params(&media.sprop, au.data);
                                }
                                match gate.decide(&au) {
                                    GateDecision::Feed => {
                                        if dec.feed(&au, false) {
                                            cn.au_fed += 1;
                                        } else {
                                            gate.lost();
                                            cn.au_decoder_full += 1;
                                        }
                                    }
                                    GateDecision::SkipUntilIdr => cn.au_skipped_until_idr += 1,
                                    GateDecision::Damaged => cn.au_damaged += 1,
                                }
                            }
                        }
                    }
                }
                _ => lock(counters).rtp.rtp_bad += 1,
            }
        }
    }
    let teardown = format!(
        "TEARDOWN {base} RTSP/1.0\r\nCSeq: {}\r\nSession: {session}\r\n\r\n",
        c.cseq + 1
    );
    let _ = c.sock.write_all(teardown.as_bytes());
    Ok(())
}

fn lock(c: &Mutex<GazeCounters>) -> std::sync::MutexGuard<'_, GazeCounters> {
    c.lock().unwrap_or_else(|e| e.into_inner())
}

/// A Neon gaze datum as the Tobii parser would have reported the same look: valid only
/// when worn and on the scene image, `off_scene` for a finite point outside it.
pub fn gaze_datagram(ts: u64, gidx: u64, g: &rtp::NeonGaze, scene: (f64, f64)) -> Datagram {
    let p = [f64::from(g.x) / scene.0, f64::from(g.y) / scene.1];
    let on = p.iter().all(|v| (0.0..=1.0).contains(v));
    let valid = g.worn && on;
    Datagram::Gaze {
        ts,
        gidx,
        gp: valid.then_some(p),
        valid,
        off_scene: g.worn && !on,
    }
}

fn has_sps(au: &[u8]) -> bool {
    dgui_wire::mpegts::nal_units(au).any(|(t, _)| t == 7)
}

/// The SDP's parameter sets in front of an IDR that came without them in-band.
fn with_params(sprop: &[Vec<u8>], au: Vec<u8>) -> Vec<u8> {
    let mut v = Vec::with_capacity(au.len() + 64);
    for n in sprop {
        v.extend_from_slice(&[0, 0, 0, 1]);
        v.extend_from_slice(n);
    }
    v.extend_from_slice(&au);
    v
}
