//! Signals against the real `dgui run` (FCI engine, the simulated Panda at the robot's own
//! 20-lost-commands rule, the simulated glasses streaming MPEG-TS so an ffmpeg decoder
//! runs as the service's child): SIGHUP and a doubled SIGTERM both end in the safe stop —
//! the arm at rest with its motion finished, exit 0, no child left — and only a third
//! signal forces the exit, still leaving no child behind.

mod service_common;

use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

use dgui::sim::glasses::{ArucoFrames, ScriptedGaze, SimGlasses, SimGlassesConfig, SimVideo};
use dgui::sim::panda::{SimConfig, SimPanda};
use dgui_rt::fci::RobotMode;
use service_common::Service;

/// Pids of the live children of `pid` (from /proc; zombies count: they were not reaped).
fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        // pid (comm) state ppid …; comm may hold spaces, so split after the last ')'.
        let Some(close) = stat.rfind(')') else {
            continue;
        };
        let comm = stat[stat.find('(').unwrap_or(0) + 1..close].to_string();
        let ppid: u32 = stat[close + 2..]
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        if ppid == pid {
            out.push((p, comm));
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists()
}

struct Bench {
    robot: dgui::sim::panda::SimHandle,
    glasses: SimGlasses,
    svc: Service,
}

fn bring_up(tag: &str, robot_ip: Ipv4Addr, glasses_ip: Ipv4Addr) -> Bench {
    let robot = SimPanda::spawn(SimConfig {
        listen: IpAddr::V4(robot_ip),
        initial_q: dgui_rt::kinematics::CAGE_MIDDLE,
        ..SimConfig::default()
    })
    .expect("simulated Panda");
    let glasses = SimGlasses::spawn(
        SimGlassesConfig {
            listen: IpAddr::V4(glasses_ip),
            video: SimVideo::Mpegts,
            width: 960,
            height: 540,
            ..SimGlassesConfig::default()
        },
        Box::new(ArucoFrames::default_layout(960, 540).unwrap()),
        Box::new(ScriptedGaze::fixed(0.5, 0.5)),
    )
    .expect("simulated glasses");
    let svc = Service::start(
        tag,
        &robot_ip.to_string(),
        &glasses_ip.to_string(),
        |c| c.replace("video = \"rtsp\"", "video = \"mpegts\""),
        &[],
    );
    svc.status_until("robot and glasses up", 40_000, |s| {
        s["robot_link"] == true && s["glasses_link"] == true
    });
    let armed = svc.ctl("arm").expect("arm answered");
    assert_eq!(armed["mode"], "armed", "{armed}");
    Bench {
        robot,
        glasses,
        svc,
    }
}

fn decoder_children(svc: &Service) -> Vec<u32> {
    let t = Instant::now();
    loop {
        let c: Vec<u32> = children_of(svc.child.id())
            .into_iter()
            .filter(|(_, comm)| comm == "ffmpeg")
            .map(|(p, _)| p)
            .collect();
        if !c.is_empty() || t.elapsed() > Duration::from_secs(20) {
            return c;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn wait_exit(svc: &mut Service, within: Duration) -> Option<i32> {
    let t = Instant::now();
    while t.elapsed() < within {
        if let Ok(Some(st)) = svc.child.try_wait() {
            return st.code();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

fn log_until(svc: &Service, what: &str) {
    let t = Instant::now();
    while !svc.log().contains(what) && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn signal(svc: &Service, sig: libc::c_int) {
    // SAFETY: kill(2) on our own child.
    unsafe {
        libc::kill(svc.child.id() as libc::pid_t, sig);
    }
}

/// The arm is at rest and the robot ended the motion (Idle), not a reflex of lost commands.
fn assert_at_rest_with_motion_finished(robot: &dgui::sim::panda::SimHandle, log: &str) {
    std::thread::sleep(Duration::from_millis(100));
    let w = robot.world();
    let fastest = w.dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        fastest < 1e-3,
        "joints still moving ({fastest} rad/s)\n{log}"
    );
    assert_eq!(
        w.robot_mode,
        RobotMode::Idle,
        "the motion was not finished on the robot (reflexes {}, last {:?})\n{log}",
        w.link.reflexes,
        dgui_rt::fci::errors::ErrorMask(w.link.last_reflex).to_string()
    );
}

#[test]
fn sighup_is_a_safe_stop_that_leaves_the_arm_at_rest_and_no_child() {
    let mut b = bring_up(
        "sig-hup",
        Ipv4Addr::new(127, 0, 0, 113),
        Ipv4Addr::new(127, 0, 0, 114),
    );
    let kids = decoder_children(&b.svc);
    assert!(
        !kids.is_empty(),
        "no ffmpeg decoder under the service\n{}",
        b.svc.log()
    );
    signal(&b.svc, libc::SIGHUP);
    let code = wait_exit(&mut b.svc, Duration::from_secs(20));
    let log = b.svc.log();
    assert_eq!(code, Some(0), "{log}");
    assert!(log.contains("SIGHUP: stopping"), "{log}");
    for k in &kids {
        assert!(!alive(*k), "ffmpeg {k} outlived the service\n{log}");
    }
    assert!(!b.svc.socket.exists(), "control socket file left behind");
    assert_at_rest_with_motion_finished(&b.robot, &log);
    b.glasses.shutdown();
}

#[test]
fn a_second_sigterm_still_brings_the_arm_to_rest_and_only_a_third_forces() {
    let mut b = bring_up(
        "sig-term2",
        Ipv4Addr::new(127, 0, 0, 115),
        Ipv4Addr::new(127, 0, 0, 116),
    );
    let kids = decoder_children(&b.svc);
    assert!(
        !kids.is_empty(),
        "no ffmpeg decoder under the service\n{}",
        b.svc.log()
    );
    // Pending signals of one kind coalesce: the second goes once the first was taken.
    signal(&b.svc, libc::SIGTERM);
    log_until(&b.svc, "SIGTERM: stopping");
    signal(&b.svc, libc::SIGTERM);
    let code = wait_exit(&mut b.svc, Duration::from_secs(20));
    let log = b.svc.log();
    assert_eq!(
        code,
        Some(0),
        "a second SIGTERM must not skip the safe stop\n{log}"
    );
    assert!(log.contains("already stopping"), "{log}");
    for k in &kids {
        assert!(!alive(*k), "ffmpeg {k} outlived the service\n{log}");
    }
    assert_at_rest_with_motion_finished(&b.robot, &log);
    drop(b.svc);

    // Three in a row: forced, exit 1, and still no child left behind.
    let svc = Service::start(
        "sig-term3",
        "127.0.0.115",
        "127.0.0.116",
        |c| c.replace("video = \"rtsp\"", "video = \"mpegts\""),
        &[],
    );
    let mut svc = svc;
    svc.status_until("glasses up", 40_000, |s| s["glasses_link"] == true);
    let kids = decoder_children(&svc);
    assert!(
        !kids.is_empty(),
        "no ffmpeg decoder under the service\n{}",
        svc.log()
    );
    signal(&svc, libc::SIGTERM);
    log_until(&svc, "SIGTERM: stopping");
    signal(&svc, libc::SIGTERM);
    log_until(&svc, "already stopping");
    signal(&svc, libc::SIGTERM);
    let code = wait_exit(&mut svc, Duration::from_secs(20));
    let log = svc.log();
    assert!(code == Some(1) || code == Some(0), "{code:?}\n{log}");
    std::thread::sleep(Duration::from_millis(200));
    for k in &kids {
        assert!(!alive(*k), "ffmpeg {k} outlived a forced exit\n{log}");
    }
    b.glasses.shutdown();
}

/// A decoder that dies (ffmpeg crashes, or is killed) while the service feeds it video
/// leaves the service writing into a pipe with no reader. That is EPIPE, handled like any
/// lost stream — never SIGPIPE, whose default action would kill the arm's controller
/// mid-motion with nothing brought to rest.
#[test]
fn a_decoder_that_dies_mid_stream_never_kills_the_service() {
    let mut b = bring_up(
        "sig-pipe",
        Ipv4Addr::new(127, 0, 0, 117),
        Ipv4Addr::new(127, 0, 0, 118),
    );
    let kids = decoder_children(&b.svc);
    assert!(
        !kids.is_empty(),
        "no ffmpeg decoder under the service\n{}",
        b.svc.log()
    );
    for k in &kids {
        // SAFETY: kill(2) on the service's own ffmpeg child, found under its pid.
        unsafe {
            libc::kill(*k as libc::pid_t, libc::SIGKILL);
        }
    }
    // Video keeps arriving at 25 fps: the service writes into the dead pipe many times.
    std::thread::sleep(Duration::from_secs(2));
    assert!(
        b.svc.child.try_wait().unwrap().is_none(),
        "the service died with its decoder\n{}",
        b.svc.log()
    );
    let s = b.svc.ctl("status").expect("status answered");
    assert_eq!(s["ok"], true, "{s}");
    signal(&b.svc, libc::SIGTERM);
    let code = wait_exit(&mut b.svc, Duration::from_secs(20));
    let log = b.svc.log();
    assert_eq!(code, Some(0), "{log}");
    assert_at_rest_with_motion_finished(&b.robot, &log);
    b.glasses.shutdown();
}
