//! Simulated Pupil Labs Neon (its Companion app's Real-Time API) on loopback.
//!
//! - HTTP on `listen:http_port` (8080): `GET /api/status` answers the Companion's status
//!   (Phone, Hardware, and the DIRECT `gaze` and `world` sensors with their RTSP URLs);
//!   anything else is 404 with a JSON message, as the app does.
//! - RTSP on `listen:rtsp_port` (8086): `rtsp://listen:8086/?camera=gaze` (RTP payload
//!   `com.pupillabs.gaze1`, 9 bytes: x, y in scene pixels, worn byte) and `?camera=world`
//!   (H.264, RFC 6184 single NAL / FU-A, SPS/PPS in the SDP's sprop-parameter-sets). RTP
//!   over UDP (what the vendor client asks for) or interleaved on the RTSP connection
//!   (what dgui asks for). Each stream sends an RTCP sender report before its first packet
//!   and then every second of stream time, pairing an NTP time with an RTP timestamp.
//!
//! The device clock is Unix time in µs (the Neon stamps everything in Unix-epoch NTP
//! time): `device_clock_start_us` is the epoch instant the stream starts at, so each
//! sample's and frame's true time is known to the tests. The same producers as the Tobii
//! simulator draw the scene and move the eye; a gaze producer's `None` (eyes not tracked)
//! and [`NeonSim::set_worn`]`(false)` both send `worn = 0`, the only validity flag the
//! Neon payload has.

mod http;
mod rtsp;
mod streams;

use std::collections::VecDeque;
use std::net::{IpAddr, SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use anyhow::Context;
use dgui_rt::time::{monotonic_now, Instant};

use super::{FrameProducer, FrameTruth, GazeProducer};

/// The Companion app's default REST port.
pub const NEON_HTTP_PORT: u16 = 8080;
/// The Companion app's RTSP port.
pub const NEON_RTSP_PORT: u16 = 8086;
/// 2026-01-01T00:00:00Z in µs: where the simulated device clock starts by default.
pub const DEFAULT_EPOCH_US: u64 = 1_767_225_600_000_000;
/// RTP clock of both streams.
pub const RTP_CLOCK_HZ: u32 = 90_000;

#[derive(Clone, Debug)]
pub struct NeonSimConfig {
    pub listen: IpAddr,
    pub http_port: u16,
    pub rtsp_port: u16,
    /// Neon gaze runs at 200 Hz.
    pub gaze_hz: u32,
    /// Neon's scene camera: 1600×1200 at 30 fps.
    pub fps: u32,
    pub width: i32,
    pub height: i32,
    /// Serve the scene camera (needs ffmpeg with libx264).
    pub video: bool,
    pub device_clock_start_us: u64,
}

impl Default for NeonSimConfig {
    fn default() -> Self {
        NeonSimConfig {
            listen: IpAddr::from([127, 0, 0, 1]),
            http_port: NEON_HTTP_PORT,
            rtsp_port: NEON_RTSP_PORT,
            gaze_hz: 200,
            fps: 30,
            width: 1600,
            height: 1200,
            video: true,
            device_clock_start_us: DEFAULT_EPOCH_US,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct NeonSimStats {
    pub status_requests: u64,
    pub http_other: u64,
    pub rtsp_sessions: u64,
    pub gaze_samples: u64,
    pub gaze_not_worn: u64,
    pub rtp_sent: u64,
    pub sender_reports: u64,
    pub frames_encoded: u64,
    /// Most recent frames (bounded): index, capture time (device clock), 90 kHz PTS.
    pub truth: VecDeque<FrameTruth>,
}

const TRUTH_KEEP: usize = 20_000;

/// One unit a stream publishes: a gaze payload or a scene access unit, with its capture
/// time on the device clock and its RTP timestamp.
pub(crate) enum Item {
    Gaze {
        device_us: u64,
        rtp_ts: u32,
        payload: [u8; 9],
    },
    Video {
        device_us: u64,
        rtp_ts: u32,
        keyframe: bool,
        data: Vec<u8>,
    },
}

pub(crate) struct Shared {
    cfg: NeonSimConfig,
    stats: Mutex<NeonSimStats>,
    stop: AtomicBool,
    worn: AtomicBool,
    t0: Instant,
    gaze_subs: streams::Fanout,
    video_subs: streams::Fanout,
    /// SPS and PPS of the scene stream, once the encoder has produced them.
    params: Mutex<Option<(Vec<u8>, Vec<u8>)>>,
}

impl Shared {
    fn stats(&self) -> std::sync::MutexGuard<'_, NeonSimStats> {
        self.stats.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A running simulated Neon. Dropping it shuts it down.
pub struct NeonSim {
    shared: Arc<Shared>,
    http_addr: SocketAddr,
    rtsp_addr: SocketAddr,
    threads: Vec<JoinHandle<()>>,
}

impl NeonSim {
    pub fn spawn(
        cfg: NeonSimConfig,
        frames: Box<dyn FrameProducer>,
        gaze: Box<dyn GazeProducer>,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(
            cfg.gaze_hz > 0 && cfg.gaze_hz <= 1000 && cfg.fps > 0,
            "bad gaze rate or frame rate"
        );
        let http = TcpListener::bind((cfg.listen, cfg.http_port))
            .with_context(|| format!("binding HTTP {}:{}", cfg.listen, cfg.http_port))?;
        let rtsp_l = TcpListener::bind((cfg.listen, cfg.rtsp_port))
            .with_context(|| format!("binding RTSP {}:{}", cfg.listen, cfg.rtsp_port))?;
        let (http_addr, rtsp_addr) = (http.local_addr()?, rtsp_l.local_addr()?);
        let video = cfg.video;
        let shared = Arc::new(Shared {
            cfg,
            stats: Mutex::default(),
            stop: AtomicBool::new(false),
            worn: AtomicBool::new(true),
            t0: monotonic_now(),
            gaze_subs: streams::Fanout::default(),
            video_subs: streams::Fanout::default(),
            params: Mutex::new(None),
        });
        let mut threads = Vec::new();
        let spawn = |name: &str, f: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new().name(name.into()).spawn(f)
        };
        let s = shared.clone();
        let rtsp_port = rtsp_addr.port();
        threads.push(spawn(
            "neon-sim-http",
            Box::new(move || http::serve(http, &s, rtsp_port)),
        )?);
        let s = shared.clone();
        threads.push(spawn(
            "neon-sim-rtsp",
            Box::new(move || rtsp::serve(rtsp_l, s)),
        )?);
        let s = shared.clone();
        threads.push(spawn(
            "neon-sim-gaze",
            Box::new(move || streams::gaze_loop(&s, gaze)),
        )?);
        if video {
            let s = shared.clone();
            let (enc, queue) = streams::start_encoder(s.clone())?;
            threads.push(spawn(
                "neon-sim-cam",
                Box::new(move || streams::camera_loop(&s, frames, enc, queue)),
            )?);
        }
        Ok(NeonSim {
            shared,
            http_addr,
            rtsp_addr,
            threads,
        })
    }

    pub fn http_addr(&self) -> SocketAddr {
        self.http_addr
    }

    pub fn rtsp_addr(&self) -> SocketAddr {
        self.rtsp_addr
    }

    /// RTSP sessions playing (gaze, world).
    pub fn viewers(&self) -> (usize, usize) {
        (self.shared.gaze_subs.len(), self.shared.video_subs.len())
    }

    /// Glasses on the head (`true`, the default) or taken off: every sample says so.
    pub fn set_worn(&self, worn: bool) {
        self.shared.worn.store(worn, Ordering::Relaxed);
    }

    pub fn stats(&self) -> NeonSimStats {
        self.shared.stats().clone()
    }

    pub fn shutdown(mut self) {
        self.stop_threads();
    }

    fn stop_threads(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for NeonSim {
    fn drop(&mut self) {
        self.stop_threads();
    }
}
