//! The vendor's own Neon client (PyPI `pupil-labs-realtime-api`, async API, address given:
//! no discovery) against `dgui sim-glasses --kind neon`: it reads the status over REST,
//! then receives gaze and scene frames over RTSP (RTP over UDP, as that client asks), each
//! stamped from RTCP sender reports. Every frame's stamp must be the true capture time of
//! the frame it shows, and have a gaze sample on the same clock next to it.

mod peers;

use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::Duration;

const ADDR: &str = "127.0.6.2";
/// `sim::glasses::neon::DEFAULT_EPOCH_US`, in seconds.
const EPOCH_S: f64 = 1_767_225_600.0;

#[test]
fn the_vendors_neon_client_reads_status_gaze_and_scene_frames_with_matching_timestamps() {
    let Some(py) = peers::python("eyes") else {
        return;
    };
    let mut sim = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args(["sim-glasses", "--kind", "neon", "--listen", ADDR])
        .args([
            "--width",
            "640",
            "--height",
            "480",
            "--stamp",
            "--duration",
            "60",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("dgui sim-glasses starts");
    let mut up = false;
    for _ in 0..100 {
        if TcpStream::connect((ADDR, 8080)).is_ok() {
            up = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(up, "the simulated Neon's REST port never opened");
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/peers/neon_vendor_client.py"
    );
    let out = Command::new(py)
        .args([script, ADDR, "8080", "5"])
        .output()
        .expect("the vendor client runs");
    let _ = sim.kill();
    let _ = sim.wait();
    assert!(
        out.status.success(),
        "vendor client failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["phone"], "Neon Companion (simulated)");
    assert_eq!(v["battery"], 87);
    assert_eq!(v["hardware_version"], "2");
    assert_eq!(v["gaze_url"], format!("rtsp://{ADDR}:8086/?camera=gaze"));
    assert_eq!(v["world_url"], format!("rtsp://{ADDR}:8086/?camera=world"));

    let samples = v["gaze"].as_array().unwrap();
    let gaze: Vec<f64> = samples.iter().map(|g| g[0].as_f64().unwrap()).collect();
    // The scripted eye blinks 200 ms in every 2.2 s: worn = 0 then, worn = 255 otherwise.
    let worn = samples.iter().filter(|g| g[3] == true).count();
    assert!(
        worn * 10 >= samples.len() * 8,
        "{worn} of {} worn",
        samples.len()
    );
    // Loose counts: this is a noisy 2-core VM. 200 Hz for 5 s would be 1000.
    assert!(gaze.len() >= 100, "only {} gaze samples", gaze.len());
    for &t in &gaze {
        let k = (t - EPOCH_S) * 200.0;
        assert!(
            (k - k.round()).abs() < 0.05,
            "gaze at {t} is off the 200 Hz grid"
        );
    }
    let frames = v["frames"].as_array().unwrap();
    assert!(frames.len() >= 10, "only {} scene frames", frames.len());
    let mut checked = 0;
    for f in frames {
        let t = f[0].as_f64().unwrap();
        let Some(index) = f[1].as_u64() else { continue };
        // The simulator's camera runs on a 33 333 µs grid from the epoch.
        let truth = EPOCH_S + index as f64 * 0.033_333;
        assert!(
            (t - truth).abs() < 0.001,
            "frame {index} stamped {t}, captured at {truth}"
        );
        let nearest = gaze.iter().map(|g| (g - t).abs()).fold(f64::MAX, f64::min);
        if t > gaze[0] && t < gaze[gaze.len() - 1] {
            assert!(
                nearest <= 0.0026,
                "frame {index}: nearest gaze {nearest} s away"
            );
        }
        checked += 1;
    }
    assert!(
        checked * 2 >= frames.len(),
        "most frames carry a readable stamp"
    );
}
