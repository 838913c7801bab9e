//! `dgui sim-robot` held to stock libfranka clients from PyPI: pylibfranka 0.21.3 (FCI v10,
//! gripper v3) and panda-python 1.1.1's libfranka 0.9.2 (FCI v5). Each runs
//! tests/peers/libfranka_flow.py — connect (v10: GetRobotModel answered with a URDF the
//! client's Pinocchio accepts), read the state, set collision behaviour, a joint-velocity
//! motion (v10), the gripper — and a client of the other version is refused, as a real
//! controller refuses it.

mod peers;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn sim_robot(ip: &str, version: u16) -> Sim {
    let child = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args([
            "sim-robot",
            "--listen",
            ip,
            "--version",
            &version.to_string(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start dgui sim-robot");
    // Ready once the command port accepts.
    let deadline = Instant::now() + Duration::from_secs(20);
    while std::net::TcpStream::connect((ip, 1337)).is_err() {
        assert!(
            Instant::now() < deadline,
            "sim-robot on {ip} never listened"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    Sim(child)
}

fn run_flow(py: &Path, ip: &str, flavour: &str) -> (bool, String) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/libfranka_flow.py");
    let out = Command::new(py)
        .arg(script)
        .args([ip, flavour])
        .output()
        .expect("run the python client");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

fn line<'a>(text: &'a str, step: &str) -> &'a str {
    text.lines()
        .find(|l| l.starts_with(&format!("OK {step}")))
        .unwrap_or_else(|| panic!("no `OK {step}` in:\n{text}"))
}

#[test]
fn stock_libfranka_clients_drive_sim_robot_at_v10_and_v5() {
    let (Some(fr3), Some(fci5)) = (peers::python("fr3"), peers::python("fci5")) else {
        return;
    };
    let _v10 = sim_robot("127.0.7.1", 10);
    let _v5 = sim_robot("127.0.7.2", 5);

    let (ok, text) = run_flow(&fr3, "127.0.7.1", "pylibfranka");
    println!("pylibfranka ⇄ sim-robot v10:\n{text}");
    assert!(ok, "pylibfranka session failed:\n{text}");
    line(&text, "collision");
    let motion = line(&text, "motion");
    let moved: f64 = motion
        .split("moved=")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .expect("moved=");
    // ∫ 0.1·sin²(πt/0.6 s) dt over 0.6 s = 0.03 rad (float32 state: ~1e-6 rad).
    assert!((moved - 0.03).abs() < 2e-3, "{motion}");
    assert!(line(&text, "gripper").contains("width=0.0400"));

    let (ok, text) = run_flow(&fci5, "127.0.7.2", "panda_py");
    println!("panda-python (libfranka 0.9.2) ⇄ sim-robot v5:\n{text}");
    assert!(ok, "panda-python session failed:\n{text}");
    line(&text, "collision");
    line(&text, "torque-refused");
    assert!(line(&text, "gripper").contains("width=0.0400"));

    // Crossed versions: each robot refuses the other version's client at Connect.
    let (ok, text) = run_flow(&fci5, "127.0.7.1", "panda_py");
    assert!(!ok, "a v5 client was accepted by a v10 robot:\n{text}");
    assert!(text.contains("ncompatible"), "{text}");
    let (ok, text) = run_flow(&fr3, "127.0.7.2", "pylibfranka");
    assert!(!ok, "a v10 client was accepted by a v5 robot:\n{text}");
    assert!(text.contains("ncompatible"), "{text}");
}
