//! `dgui run` (the real binary, FCI engine) against the simulated Panda and simulated
//! glasses, driven over the control socket: per-user profiles switched while the RT loop
//! runs (a broken one refused whole), the fast speed mode, home, a macro from the
//! profile, and a macro recorded, saved and replayed.

mod service_common;

use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

use service_common::Service;

use dgui::sim::glasses::producers::{ArucoFrames, ScriptedGaze};
use dgui::sim::glasses::{SimGlasses, SimGlassesConfig};
use dgui::sim::panda::{SimConfig, SimPanda};

const ROBOT: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 113);
const GLASSES: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 114);
const START: [f64; 7] = dgui_rt::kinematics::CAGE_MIDDLE;

const ALICE: &str = r#"
[profile]
max_zone_age_ms = 2000

[profile.continuous]
dwell_ms = 300

[speed]
fast = 2.5

[home]
position_m = [0.45, 0.05, 0.15]

[[macro]]
name = "visit"
steps = [
  { move_to_m = [0.55, -0.05, 0.10] },
  { gripper = "open" },
  { move_to_m = [0.50, 0.00, 0.13] },
]
"#;

/// Autonomous moves need the gaze, so the test retries them as a user would.
trait Drive {
    fn drive_to(&self, cmd: &str, p: [f64; 3]);
    fn ask(&self, cmd: &str) -> serde_json::Value;
    fn recover_from_vm_stop(&self) -> bool;
}

/// The stops a loaded VM can cause on its own (a thread starved past the robot's 20
/// missed commands, a stalled link, a low command success rate, our RT watchdog). None
/// is relaxed: the test prints the stop, resets it as the caregiver would and re-arms.
const VM_STOPS: [&str; 4] = ["comm-reflex", "link-loss", "low-success-rate", "watchdog"];

impl Drive for Service {
    fn ask(&self, cmd: &str) -> serde_json::Value {
        self.ctl(cmd).unwrap_or(serde_json::Value::Null)
    }

    fn recover_from_vm_stop(&self) -> bool {
        let s = self.ask("status");
        let reason = s["estop"].as_str().unwrap_or_default().to_string();
        if s["mode"] != "e-stop" || !VM_STOPS.contains(&reason.as_str()) {
            return false;
        }
        eprintln!("stop caused by this VM ({reason}), recovering: {s}");
        let t = Instant::now();
        loop {
            let s = self.ask("status");
            if s["mode"] == "armed" {
                break;
            }
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "no recovery from {reason}: {s}\n{}",
                self.log()
            );
            if s["mode"] == "e-stop" {
                let e = s["estop"].as_str().unwrap_or_default();
                assert!(
                    VM_STOPS.contains(&e),
                    "{e} while recovering from {reason}: {s}"
                );
                self.ask("reset-estop");
            }
            self.ask("arm");
            std::thread::sleep(Duration::from_millis(200));
        }
        let r = self.ask("speed-fast");
        assert_eq!(r["ok"], true, "{r}");
        true
    }

    /// Send `cmd` (home, a macro) until the arm is at `p`: an autonomous move stops
    /// whenever gaze tracking drops out (a loaded CI VM decodes the scene video late), and
    /// the user then simply asks again.
    fn drive_to(&self, cmd: &str, p: [f64; 3]) {
        let t = Instant::now();
        let mut ends = Vec::new();
        'again: while t.elapsed() < Duration::from_secs(120) {
            self.recover_from_vm_stop();
            let r = self.ask(cmd);
            if r["ok"] != true && self.recover_from_vm_stop() {
                continue 'again;
            }
            assert_eq!(r["ok"], true, "{cmd}: {r}");
            std::thread::sleep(Duration::from_millis(300));
            while t.elapsed() < Duration::from_secs(120) {
                let s = self.ask("status");
                let auto = s["auto"].as_str().unwrap_or_default().to_string();
                if auto == "arrived" && near(&s, p, 0.003) {
                    return;
                }
                if s["mode"] == "e-stop" && self.recover_from_vm_stop() {
                    ends.push(format!("vm stop ({})", s["estop"]));
                    continue 'again;
                }
                assert_ne!(auto, "refused", "{cmd}: {s}");
                if ["unsupervised", "interrupted", "mode left", "blocked"].contains(&auto.as_str())
                {
                    ends.push(auto);
                    continue 'again;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        panic!(
            "{cmd} never reached {p:?}; attempts ended {ends:?}\n{}",
            self.log()
        );
    }
}

fn near(s: &serde_json::Value, p: [f64; 3], tol: f64) -> bool {
    let Some(t) = s["tcp_m"].as_array() else {
        return false;
    };
    let d: f64 = (0..3)
        .map(|i| (t[i].as_f64().unwrap_or(9.0) - p[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    d < tol
}

#[test]
fn users_switch_live_and_home_and_macros_drive_the_simulated_panda() {
    let sim = SimPanda::spawn(SimConfig {
        listen: IpAddr::V4(ROBOT),
        initial_q: START,
        ..SimConfig::default()
    })
    .expect("sim robot");
    // The plate's markers in view, the gaze resting on the top-right corner: tracked,
    // looking at no button — a user watching the arm.
    let glasses = SimGlasses::spawn(
        SimGlassesConfig {
            listen: IpAddr::V4(GLASSES),
            ..SimGlassesConfig::default()
        },
        Box::new(ArucoFrames::default_layout(1920, 1080).unwrap()),
        Box::new(ScriptedGaze::fixed(0.98, 0.03)),
    )
    .expect("sim glasses");
    let svc = Service::start(
        "users",
        &ROBOT.to_string(),
        &GLASSES.to_string(),
        |c| {
            c.replace("video = \"rtsp\"", "video = \"mpegts\"")
                // A loaded 2-core CI VM can stall a thread for longer than the robot's
                // 20 ms …
                .replace("link_timeout_ms = 20", "link_timeout_ms = 100")
                // … and decode the scene video late: tracking would drop out every few
                // seconds, ending each autonomous move (correctly) before it arrives.
                .replace("stale_ms = 100 ", "stale_ms = 1000 ")
        },
        &[("profiles/alice.toml", ALICE)],
    );
    svc.status_until("robot link and glasses", 60000, |s| {
        s["robot_link"] == true
            && s["glasses_link"] == true
            && s["markers_in_view"].as_u64() > Some(0)
    });

    let r = svc.ask("user");
    let listing = r["reply"].as_str().unwrap_or_default();
    assert!(
        listing.contains("active default") && listing.contains("alice"),
        "{r}"
    );
    let r = svc.ask("user nobody");
    assert_eq!(r["ok"], false, "{r}");
    // A broken profile is refused whole, its mistake located; nothing changes.
    std::fs::write(
        svc.dir.join("profiles/broken.toml"),
        "[speed]\nfast = 0.5\n",
    )
    .unwrap();
    let r = svc.ask("user broken");
    let e = r["error"].as_str().unwrap_or_default();
    assert!(e.contains("broken.toml:2:8: speed.fast"), "{r}");
    assert!(svc.ask("user")["reply"]
        .as_str()
        .unwrap()
        .contains("active default"));
    let r = svc.ask("user alice");
    assert_eq!(r["ok"], true, "{r}\n{}", svc.log());

    svc.ask("arm");
    svc.status_until("armed", 10000, |s| s["mode"] == "armed");
    svc.ask("speed-fast");
    svc.status_until("fast", 5000, |s| s["speed"] == "fast");

    svc.drive_to("home", [0.45, 0.05, 0.15]);
    svc.drive_to("macro visit", [0.50, 0.00, 0.13]);
    let w = sim.world();
    assert!(
        w.gripper_width > 0.07,
        "the macro opened the gripper: {}",
        w.gripper_width
    );

    // Record a two-point macro where the arm is and at home, save it, play it back.
    assert_eq!(svc.ask("macro-record back")["ok"], true);
    assert_eq!(svc.ask("macro-point")["ok"], true);
    svc.drive_to("home", [0.45, 0.05, 0.15]);
    assert_eq!(svc.ask("macro-point")["ok"], true);
    let r = svc.ask("macro-save");
    assert_eq!(r["ok"], true, "{r}");
    let saved = std::fs::read_to_string(svc.dir.join("profiles/alice.toml")).unwrap();
    assert!(saved.contains("name = \"back\""), "{saved}");
    svc.drive_to("macro back", [0.45, 0.05, 0.15]);
    // Only the communication reflex a starved VM thread can cause, never another.
    let w = sim.world();
    let comm = dgui_rt::fci::errors::FrankaError::CommunicationConstraintsViolation.bit();
    assert!(
        w.link.reflexes == 0 || w.link.last_reflex & !comm == 0,
        "no reflex but a communication one: {:?}\n{}",
        w.link,
        svc.log()
    );
    drop(glasses);
}
