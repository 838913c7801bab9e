//! The Tobii Pro Glasses 2 REST side: the stock PyPI client `tobiiglassesctrl` against
//! `dgui sim-glasses` (status, battery, live gaze/pts/vts, gaze rate, calibration); the
//! service's own client through `dgui ctl status` / `dgui ctl calibrate`, with
//! `[glasses] gaze_hz` applied at connect; and `"op":"stop"` when a stream ends.
//! Addresses 127.0.5.2–127.0.5.9 (this suite's range).

mod peers;
mod service_common;

use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpStream, UdpSocket};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dgui::gaze::tobii::{TobiiConfig, TobiiGlasses, VideoTransport};
use dgui::sim::glasses::{ScriptedGaze, SimGlasses, SimGlassesConfig, SimVideo};

fn wait_for_tcp(addr: SocketAddr, ms: u64) {
    let t = Instant::now();
    while TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
        assert!(t.elapsed() < Duration::from_millis(ms), "nothing on {addr}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

struct Kill(std::process::Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn stock_tobii_client_reads_status_gaze_pts_vts_and_calibrates_against_sim_glasses() {
    let Some(py) = peers::python("eyes") else {
        return;
    };
    let ip = "127.0.5.2";
    let _sim = Kill(
        Command::new(env!("CARGO_BIN_EXE_dgui"))
            .args([
                "sim-glasses",
                "--listen",
                ip,
                "--width",
                "320",
                "--height",
                "240",
            ])
            .args(["--duration", "120", "--calibration-ms", "1200"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    wait_for_tcp(SocketAddr::new(ip.parse().unwrap(), 80), 20_000);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/tobii/stock_client.py");
    let out = Command::new(py).arg(script).arg(ip).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "stock client failed:\n{stdout}\n{stderr}"
    );
    let seen: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(seen["status"], "ok", "{seen}");
    let level = seen["battery"]["level"].as_f64().unwrap();
    assert!((0.0..=100.0).contains(&level), "{seen}");
    assert!(seen["storage"]["remaining_time"].as_f64().unwrap() > 0.0);
    assert_eq!(seen["et_frequencies"], serde_json::json!([50, 100]));
    // Live data as the stock client keeps it: newest valid gaze, pts and vts.
    let gp = &seen["gp"];
    assert_eq!(gp["s"], 0, "{seen}");
    let [x, y] = [gp["gp"][0].as_f64().unwrap(), gp["gp"][1].as_f64().unwrap()];
    assert!((0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y), "{gp}");
    assert!(seen["pts"]["pts"].as_u64().is_some(), "{seen}");
    assert!(seen["vts"]["vts"].as_u64().is_some(), "{seen}");
    // pts and vts packets pair the same device time with the same frame.
    assert_eq!(seen["pts"]["ts"], seen["vts"]["ts"], "{seen}");
    assert_eq!(seen["pc_left"]["eye"], "left");
    // Scene video as MPEG-TS to the stock client's own video keep-alive.
    assert_eq!(seen["video_datagrams"], 20);
    assert_eq!(seen["video_ts_packets_ok"], true, "{seen}");
    assert_eq!(seen["et_freq_after_set"], 100);
    assert_eq!(seen["calibrated"], true, "{seen}\n{stderr}");
    assert_eq!(seen["project_listed"], true);
}

#[test]
fn ctl_status_shows_battery_and_gaze_rate_applied_at_connect_and_ctl_calibrate_calibrates() {
    let ip = Ipv4Addr::new(127, 0, 5, 4);
    let sim = SimGlasses::spawn(
        SimGlassesConfig {
            listen: IpAddr::V4(ip),
            video: SimVideo::None,
            rest_port: Some(80),
            rest: dgui::sim::glasses::rest::RestSettings {
                calibration_ms: 1000,
                calibration_fails: false,
            },
            ..SimGlassesConfig::default()
        },
        Box::new(dgui::sim::glasses::ArucoFrames::default_layout(640, 360).unwrap()),
        Box::new(ScriptedGaze::tour()),
    )
    .unwrap();
    assert_eq!(sim.gaze_hz(), 50);
    // No robot at 127.0.5.5: the REST side does not need one.
    let svc = service_common::Service::start(
        "tobii-rest",
        "127.0.5.5",
        &ip.to_string(),
        |c| c.replace("gaze_hz = 50 ", "gaze_hz = 100 "),
        &[],
    );
    let s = svc.status_until("the glasses' REST side with 100 Hz", 30_000, |s| {
        s["glasses_rest"]["reachable"] == true && s["glasses_rest"]["et_freq"] == 100
    });
    let rest = &s["glasses_rest"];
    assert_eq!(rest["status"]["status"], "ok", "{rest}");
    assert!(
        rest["status"]["battery_level"].as_f64().unwrap() > 0.0,
        "{rest}"
    );
    assert_eq!(rest["status"]["storage_state"], "available");
    assert_eq!(rest["et_freq_wanted"], 100);
    assert_eq!(rest["error"], serde_json::Value::Null, "{rest}");
    assert_eq!(sim.gaze_hz(), 100, "the glasses were switched to 100 Hz");

    let c = svc.ctl("calibrate").expect("a reply to calibrate");
    assert_eq!(c["ok"], true, "{c}\n{}", svc.log());
    assert_eq!(c["calibration"]["verdict"], "calibrated");
    assert!(c["calibration"]["polls"].as_u64().unwrap() >= 1, "{c}");
    let st = sim.rest_stats().unwrap();
    assert_eq!(st.calibrations_started, 1);
    assert_eq!((st.bad_requests, st.not_found), (0, 0), "{st:?}");
    let s = svc.ctl("status").unwrap();
    assert_eq!(
        s["glasses_rest"]["last_calibration"]["verdict"],
        "calibrated"
    );
    let log = svc.log();
    assert!(log.contains("calibration started"), "{log}");
    assert!(log.contains("calibrated after"), "{log}");

    // The glasses vanish: status says so instead of showing old battery figures.
    sim.shutdown();
    let s = svc.status_until("the REST side to go unreachable", 30_000, |s| {
        s["glasses_rest"]["reachable"] == false
    });
    assert!(s["glasses_rest"]["error"].as_str().is_some(), "{s}");
    let c = svc.ctl("calibrate").unwrap();
    assert_eq!(c["ok"], false, "{c}");
    assert_eq!(c["calibration"]["verdict"], "error");
}

/// Reads keep-alives until `n` distinct (key, op, type) have arrived.
fn keepalives(
    sock: &UdpSocket,
    want: impl Fn(&[serde_json::Value]) -> bool,
) -> Vec<serde_json::Value> {
    let mut seen = Vec::new();
    let mut buf = [0u8; 2048];
    let t = Instant::now();
    while !want(&seen) {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "keep-alives so far: {seen:?}"
        );
        if let Ok((n, _)) = sock.recv_from(&mut buf) {
            seen.push(serde_json::from_slice(&buf[..n]).unwrap());
        }
    }
    seen
}

#[test]
fn ending_a_stream_sends_op_stop_for_each_keepalive() {
    let glasses = UdpSocket::bind("127.0.5.6:49152").unwrap();
    glasses
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let client = TobiiGlasses::connect(&TobiiConfig {
        address: "127.0.5.6".parse().unwrap(),
        video: VideoTransport::Mpegts,
        width: 64,
        height: 64,
        ..TobiiConfig::default()
    })
    .unwrap();
    let key = client.key().to_string();
    let kinds = ["live.data.unicast", "live.video.unicast"];
    let has = |seen: &[serde_json::Value], op: &str| {
        kinds
            .iter()
            .all(|k| seen.iter().any(|v| v["type"] == *k && v["op"] == op))
    };
    let started = keepalives(&glasses, |s| has(s, "start"));
    assert!(
        started.iter().all(|v| v["key"] == key.as_str()),
        "{started:?}"
    );
    drop(client);
    let ended = keepalives(&glasses, |s| has(s, "stop"));
    for k in kinds {
        let stops: Vec<_> = ended
            .iter()
            .filter(|v| v["type"] == k && v["op"] == "stop")
            .collect();
        assert_eq!(stops.len(), 1, "{k}: {ended:?}");
        assert_eq!(stops[0]["key"], key.as_str());
    }
    // Nothing after the stops: the client's sockets are gone.
    let mut buf = [0u8; 2048];
    std::thread::sleep(Duration::from_millis(1200));
    let mut late = Vec::new();
    while let Ok((n, _)) = glasses.recv_from(&mut buf) {
        late.push(String::from_utf8_lossy(&buf[..n]).to_string());
    }
    assert!(late.iter().all(|l| !l.contains("\"start\"")), "{late:?}");
}

fn sim_glasses_cli(ip: &str, extra: &[&str]) -> Kill {
    let k = Kill(
        Command::new(env!("CARGO_BIN_EXE_dgui"))
            .args(["sim-glasses", "--listen", ip, "--video", "none"])
            .args(["--duration", "120", "--calibration-ms", "600"])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    wait_for_tcp(SocketAddr::new(ip.parse().unwrap(), 80), 20_000);
    k
}

fn dgui_tobii(ip: &str, args: &[&str]) -> (Option<i32>, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args(["tobii", "--address", ip])
        .args(args)
        .output()
        .unwrap();
    let v = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out.status.code(), v)
}

#[test]
fn dgui_tobii_cli_reports_status_sets_rate_and_tells_calibrated_from_failed() {
    let _good = sim_glasses_cli("127.0.5.8", &[]);
    let _bad = sim_glasses_cli("127.0.5.3", &["--calibration-fails"]);
    let (code, v) = dgui_tobii("127.0.5.8", &["status"]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["status"]["status"], "ok");
    assert_eq!(v["conf"]["et_freq"], 50);
    let (code, v) = dgui_tobii("127.0.5.8", &["rate", "100"]);
    assert_eq!(
        (code, &v["conf"]["et_freq"]),
        (Some(0), &serde_json::json!(100))
    );
    assert_eq!(
        dgui_tobii("127.0.5.8", &["status"]).1["conf"]["et_freq"],
        100
    );
    let (code, v) = dgui_tobii("127.0.5.8", &["calibrate"]);
    assert_eq!(
        (code, &v["calibration"]["verdict"]),
        (Some(0), &serde_json::json!("calibrated")),
        "{v}"
    );
    let (code, v) = dgui_tobii("127.0.5.3", &["calibrate"]);
    assert_eq!(
        (code, &v["calibration"]["verdict"]),
        (Some(1), &serde_json::json!("failed")),
        "{v}"
    );
    assert_eq!(v["calibration"]["detail"], "failed");
    // Nothing at 127.0.5.9: unreachable is its own exit status.
    assert_eq!(dgui_tobii("127.0.5.9", &["status"]).0, Some(3));
    assert_eq!(dgui_tobii("127.0.5.9", &["calibrate"]).0, Some(3));
}

#[test]
fn gaze_rate_set_over_rest_changes_the_stream_dgui_receives() {
    use dgui::gaze::tobii_rest::TobiiRest;
    use dgui::gaze::{GazeEvent, GazeSource, Next};
    let ip = IpAddr::V4(Ipv4Addr::new(127, 0, 5, 10));
    let _sim = SimGlasses::spawn(
        SimGlassesConfig {
            listen: ip,
            video: SimVideo::None,
            rest_port: Some(80),
            extras: false,
            ..SimGlassesConfig::default()
        },
        Box::new(dgui::sim::glasses::ArucoFrames::default_layout(640, 360).unwrap()),
        Box::new(ScriptedGaze::fixed(0.5, 0.5)),
    )
    .unwrap();
    let rest = TobiiRest::new(ip, 80);
    assert_eq!(rest.conf().unwrap().et_freq, 50);
    assert!(rest.set_et_freq(75).is_err(), "75 Hz is not offered");
    assert_eq!(rest.set_et_freq(100).unwrap().et_freq, 100);
    let mut client = TobiiGlasses::connect(&TobiiConfig {
        address: ip,
        video: VideoTransport::None,
        ..TobiiConfig::default()
    })
    .unwrap();
    let mut ts = Vec::new();
    let end = Instant::now() + Duration::from_secs(20);
    while ts.len() < 100 && Instant::now() < end {
        if let Next::Event(GazeEvent::Gaze(g)) = client.next_event(Duration::from_millis(100)) {
            ts.push(g.device_ts);
        }
    }
    assert_eq!(ts.len(), 100);
    // On the device clock, so exact whatever the load: samples every 10 ms (a sample the
    // simulator had to skip leaves a gap of whole periods).
    let gaps: Vec<u64> = ts.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(gaps.iter().all(|g| g % 10_000 == 0 && *g > 0), "{gaps:?}");
    let mut sorted = gaps.clone();
    sorted.sort();
    assert_eq!(sorted[sorted.len() / 2], 10_000, "{gaps:?}");
}
