//! `dgui run` (the real binary, FCI engine) with the robot and the glasses unreachable at
//! start, then the robot appearing, being lost mid-run and coming back: the service stays
//! up and says so, reconnects by itself, and never resumes motion without re-arming.

mod service_common;

use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

use service_common::Service;

use dgui::sim::panda::{SimConfig, SimPanda};

const ROBOT: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 111);
const GLASSES: &str = "127.0.0.112";
const START: [f64; 7] = dgui_rt::kinematics::CAGE_MIDDLE;

fn sim() -> dgui::sim::panda::SimHandle {
    SimPanda::spawn(SimConfig {
        listen: IpAddr::V4(ROBOT),
        initial_q: START,
        ..SimConfig::default()
    })
    .expect("sim")
}

/// Arming waits for 100 good robot states on a new motion (the success-rate rule); a
/// loaded machine may not have delivered them yet, so the caregiver asks again.
fn arm_when_ready(svc: &Service) {
    let t = std::time::Instant::now();
    loop {
        let a = svc.ctl("arm").unwrap();
        if a["mode"] == "armed" {
            return;
        }
        assert!(t.elapsed() < Duration::from_secs(5), "never armed: {a}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn service_survives_unreachable_and_lost_robot_and_glasses_and_requires_rearming() {
    let svc = Service::start("service-links", &ROBOT.to_string(), GLASSES, |c| c, &[]);
    // Nothing to talk to: the service is up, its loop beats, and it says what is missing.
    let s = svc.status_until("status with the robot down", 20_000, |s| {
        s["robot_link"] == false && s["ok"] == true
    });
    let hb = s["heartbeat"].as_u64().unwrap();
    let s = svc.status_until("the heartbeat to advance", 5000, |s| {
        s["heartbeat"].as_u64().unwrap() > hb + 2
    });
    assert_eq!(s["mode"], "disarmed");
    assert_eq!(s["glasses_link"], false);
    assert_eq!(
        svc.ctl("arm").unwrap()["mode"],
        "disarmed",
        "cannot arm without a robot"
    );

    // The robot appears: the service connects by itself.
    let robot = sim();
    svc.status_until("robot link up", 15_000, |s| s["robot_link"] == true);
    arm_when_ready(&svc);

    // Lost mid-run: latched e-stop.
    robot.shutdown();
    let s = svc.status_until("link-loss e-stop", 5000, |s| s["mode"] == "e-stop");
    assert_eq!(s["estop"], "link-loss", "{s}");

    // It comes back: reconnected, but still in e-stop until a deliberate reset and re-arm.
    let robot = sim();
    svc.status_until("robot link back", 15_000, |s| s["robot_link"] == true);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        svc.ctl("status").unwrap()["mode"],
        "e-stop",
        "never resumes by itself"
    );
    assert_eq!(svc.ctl("reset-estop").unwrap()["mode"], "disarmed");
    arm_when_ready(&svc);
    assert!(robot.world().errors == 0 || robot.is_running());

    // SIGTERM: clean exit 0.
    let mut svc = svc;
    // SAFETY: plain kill(2) on our child's pid.
    unsafe { libc::kill(svc.child.id() as i32, libc::SIGTERM) };
    let t = Instant::now();
    let status = loop {
        if let Some(st) = svc.child.try_wait().unwrap() {
            break st;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "did not stop within 10 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "exit status {status:?}");
    robot.shutdown();
}
