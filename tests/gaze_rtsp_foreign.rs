//! dgui's RTSP scene-video path (`gaze::rtsp_capture`, OpenCV + FFmpeg) against an RTSP
//! server that is not ours: GStreamer's gst-rtsp-server (Debian
//! gir1.2-gst-rtsp-server-1.0, driven by tests/tobii/gst_rtsp_server.py) serving H.264 at
//! rtsp://127.0.5.7:8554/live/scene, as the glasses do. Gaze (for the clock map) comes from
//! the simulated glasses on the same address. The server is killed and started again
//! mid-run: the capture notices and frames resume.

use std::net::IpAddr;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use dgui::gaze::{
    GazeEvent, GazeSource, LinkStatus, Next, Stream, TobiiConfig, TobiiGlasses, VideoTransport,
};
use dgui::sim::glasses::{ArucoFrames, ScriptedGaze, SimGlasses, SimGlassesConfig, SimVideo};
use opencv::prelude::*;

const PY: &str = "/usr/bin/python3";

struct Server(Child);

impl Server {
    fn start(ip: &str, w: i32, h: i32) -> Server {
        let script = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/tobii/gst_rtsp_server.py"
        );
        let mut c = Command::new(PY)
            .args([script, ip, "8554", &w.to_string(), &h.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        // It says so once it listens.
        let mut line = String::new();
        let out = c.stdout.take().unwrap();
        std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut line).unwrap();
        assert!(line.starts_with("serving"), "gst-rtsp-server: {line:?}");
        Server(c)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn gst_rtsp_server_present() -> bool {
    let probe = "import gi; gi.require_version('GstRtspServer', '1.0'); \
                 from gi.repository import Gst, GstRtspServer; Gst.init(None); \
                 assert Gst.ElementFactory.find('x264enc') and Gst.ElementFactory.find('rtph264pay')";
    let ok = Command::new(PY)
        .args(["-c", probe])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!(
            "SKIP: GStreamer's RTSP server is missing; install setup/apt-packages.txt \
             (gir1.2-gst-rtsp-server-1.0, gstreamer1.0-plugins-good/-ugly, python3-gi)"
        );
    }
    ok
}

/// Frames that arrive before `until` holds (or 40 s pass); the video link states seen.
fn pump(
    client: &mut TobiiGlasses,
    mut until: impl FnMut(usize, &[LinkStatus]) -> bool,
) -> (Vec<Mat>, Vec<LinkStatus>) {
    let (mut frames, mut links) = (Vec::new(), Vec::new());
    let end = Instant::now() + Duration::from_secs(40);
    while Instant::now() < end && !until(frames.len(), &links) {
        match client.next_event(Duration::from_millis(100)) {
            Next::Event(GazeEvent::Frame { image, .. }) => frames.push(image),
            Next::Event(GazeEvent::Link {
                stream: Stream::Video,
                status,
            }) => links.push(status),
            _ => {}
        }
    }
    (frames, links)
}

#[test]
fn rtsp_video_from_gstreamer_rtsp_server_decodes_and_resumes_after_the_server_restarts() {
    if !gst_rtsp_server_present() {
        return;
    }
    let ip = "127.0.5.7";
    let (w, h) = (320, 240);
    let gaze = SimGlasses::spawn(
        SimGlassesConfig {
            listen: ip.parse().unwrap(),
            video: SimVideo::None,
            ..SimGlassesConfig::default()
        },
        Box::new(ArucoFrames::default_layout(640, 360).unwrap()),
        Box::new(ScriptedGaze::fixed(0.5, 0.5)),
    )
    .unwrap();
    let server = Server::start(ip, w, h);
    let mut client = TobiiGlasses::connect(&TobiiConfig {
        address: ip.parse().unwrap(),
        bind: IpAddr::from([127, 0, 0, 1]),
        video: VideoTransport::Rtsp,
        width: w,
        height: h,
        ..TobiiConfig::default()
    })
    .unwrap();
    let (frames, links) = pump(&mut client, |n, _| n >= 50);
    assert!(
        frames.len() >= 50,
        "{} frames from gst-rtsp-server; links {links:?}; {:?}",
        frames.len(),
        client.counters()
    );
    assert_eq!(links.first(), Some(&LinkStatus::Up));
    for f in &frames {
        assert_eq!((f.cols(), f.rows()), (w, h));
    }
    // videotestsrc's ball moves: the frames are live pictures, not one repeated.
    let diff = opencv::core::norm2(
        &frames[0],
        &frames[frames.len() - 1],
        opencv::core::NORM_L1,
        &opencv::core::no_array(),
    )
    .unwrap();
    assert!(diff > 0.0);

    // The server goes away (killed, as a crashed or rebooted device): the link goes down.
    drop(server);
    let (_, links) = pump(&mut client, |_, l| l.contains(&LinkStatus::Down));
    assert!(links.contains(&LinkStatus::Down), "{links:?}");
    // A new server process on the same address: the capture reconnects by itself.
    let _server = Server::start(ip, w, h);
    let (frames, links) = pump(&mut client, |n, l| l.contains(&LinkStatus::Up) && n >= 25);
    assert!(
        links.contains(&LinkStatus::Up) && frames.len() >= 25,
        "after restart: {} frames, links {links:?}; {:?}",
        frames.len(),
        client.counters()
    );
    let c = client.counters();
    eprintln!(
        "gst-rtsp-server: frames decoded {}, capture reconnect attempts failed {}",
        c.frames_decoded, c.recv_errors
    );
    drop(client);
    gaze.shutdown();
}
