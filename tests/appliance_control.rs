//! The caregiver's control socket against `dgui run --engine test-hook`.

#[path = "appliance_common/mod.rs"]
mod common;

use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::UnixStream;
use std::process::Command;
use std::time::Duration;

use common::*;

const LONG: Duration = Duration::from_secs(20);

fn start(tag: &str) -> (Scratch, FakeSystemd, Service) {
    let dir = Scratch::new(tag);
    let sd = FakeSystemd::bind(&dir);
    let svc = Service::spawn(&dir, &sd, 1_000_000, &[]);
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready, "{}", svc.stderr());
    (dir, sd, svc)
}

fn stop(mut svc: Service) {
    svc.signal(libc::SIGTERM);
    assert_eq!(
        svc.wait(LONG).and_then(|s| s.code()),
        Some(0),
        "{}",
        svc.stderr()
    );
}

#[test]
fn control_round_trip_status_arm_pause_resume_disarm() {
    let (_dir, _sd, svc) = start("ctl-rt");
    let s = json(&svc.ctl("status"));
    assert_eq!(s["ok"], true);
    assert_eq!(s["mode"], "disarmed", "the arm never moves at boot");
    assert_eq!(s["sched"], "SCHED_OTHER (no FIFO)");
    assert_eq!(s["estop"], serde_json::Value::Null);
    assert!(s["heartbeat"].as_u64().unwrap() > 0);

    for (cmd, before, after) in [
        ("arm", "disarmed", "armed"),
        ("pause", "armed", "paused"),
        ("resume", "paused", "armed"),
        ("disarm", "armed", "disarmed"),
    ] {
        let r = json(&svc.ctl(cmd));
        assert_eq!(r["ok"], true, "{r}");
        assert_eq!(r["command"], cmd);
        assert_eq!(r["mode_before"], before, "{r}");
        assert_eq!(r["mode"], after, "{r}");
        assert_eq!(r["changed"], true);
        assert_eq!(json(&svc.ctl("status"))["mode"], after);
    }
    // Resume does not arm a disarmed robot.
    let r = json(&svc.ctl("resume"));
    assert_eq!(
        (r["mode"].as_str(), r["changed"].as_bool()),
        (Some("disarmed"), Some(false))
    );

    let meta = std::fs::metadata(&svc.control).unwrap();
    assert_eq!(meta.permissions().mode() & 0o777, 0o660);
    stop(svc);
}

#[test]
fn an_estop_is_reset_only_by_reset_estop_and_leaves_the_arm_disarmed() {
    let (_dir, _sd, svc) = start("ctl-estop");
    assert_eq!(json(&svc.ctl("arm"))["mode"], "armed");
    svc.ctl("debug estop");
    assert!(eventually(LONG, || json(&svc.ctl("status"))["mode"] == "e-stop"));
    assert_eq!(json(&svc.ctl("status"))["estop"], "operator");
    for cmd in ["arm", "resume"] {
        let r = json(&svc.ctl(cmd));
        assert_eq!(
            (r["mode"].as_str(), r["changed"].as_bool()),
            (Some("e-stop"), Some(false)),
            "{cmd}: {r}"
        );
    }
    let r = json(&svc.ctl("reset-estop"));
    assert_eq!(r["mode"], "disarmed", "{r}");
    stop(svc);
}

#[test]
fn bad_requests_get_an_error_reply_and_never_reach_the_executive() {
    let (_dir, _sd, svc) = start("ctl-bad");
    let r = json(&svc.ctl("launch"));
    assert_eq!(r["ok"], false);
    assert!(
        r["error"].as_str().unwrap().contains("unknown command"),
        "{r}"
    );
    assert_eq!(json(&svc.ctl("arm please"))["ok"], false);
    assert_eq!(json(&svc.ctl("status"))["mode"], "disarmed");

    // Oversized request: refused, connection closed.
    let mut s = UnixStream::connect(&svc.control).unwrap();
    s.set_read_timeout(Some(LONG)).unwrap();
    s.write_all(&vec![b'a'; 4096]).unwrap();
    // The service may have refused and closed on the 4096 bytes already: the newline then
    // meets a closed socket (EPIPE, seen under two busy loops), which is the refusal too.
    let _ = s.write_all(b"\n");
    let mut rd = BufReader::new(&s);
    let mut line = String::new();
    rd.read_line(&mut line).unwrap();
    assert!(
        json(&line)["error"]
            .as_str()
            .unwrap()
            .contains("longer than"),
        "{line}"
    );
    line.clear();
    assert_eq!(
        rd.read_line(&mut line).unwrap_or(0),
        0,
        "connection should be closed"
    );

    // Several requests on one connection.
    let mut s = UnixStream::connect(&svc.control).unwrap();
    s.set_read_timeout(Some(LONG)).unwrap();
    s.write_all(b"status\nstatus\n").unwrap();
    let mut rd = BufReader::new(&s);
    for _ in 0..2 {
        let mut l = String::new();
        rd.read_line(&mut l).unwrap();
        assert_eq!(json(&l)["ok"], true);
    }
    stop(svc);
}

#[test]
fn a_stuck_rt_loop_fills_the_bounded_queue_instead_of_hanging_the_socket() {
    let (_dir, _sd, svc) = start("ctl-full");
    svc.ctl("debug stall-rt");
    let mut full = false;
    for _ in 0..40 {
        let r = json(&svc.ctl("disarm"));
        if r["ok"] == false {
            assert!(r["error"].as_str().unwrap().contains("queue full"), "{r}");
            full = true;
            break;
        }
    }
    assert!(full, "queue never reported full");
    svc.ctl("debug resume-rt");
    assert!(eventually(LONG, || json(&svc.ctl("arm"))["ok"] == true));
    stop(svc);
}

#[test]
fn dgui_ctl_speaks_the_protocol_and_reports_by_exit_code() {
    let (_dir, _sd, svc) = start("ctl-cli");
    let ctl = |args: &[&str]| {
        let out = Command::new(DGUI)
            .arg("ctl")
            .arg("--socket")
            .arg(&svc.control)
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    let (code, out) = ctl(&["status"]);
    assert_eq!(code, Some(0));
    assert_eq!(json(&out)["mode"], "disarmed");
    let (code, out) = ctl(&["arm"]);
    assert_eq!(code, Some(0));
    assert_eq!(json(&out)["mode"], "armed");
    let (code, out) = ctl(&["-H", "pause"]);
    assert_eq!(code, Some(0));
    assert!(out.lines().any(|l| l == "mode: paused"), "{out}");
    let (code, _) = ctl(&["fly"]);
    assert_eq!(code, Some(2), "refused before sending");
    // --config finds the socket.
    let out = Command::new(DGUI)
        .args(["ctl", "--config"])
        .arg(&svc.config)
        .arg("status")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    stop(svc);
    let out = Command::new(DGUI)
        .args(["ctl", "--socket", "/tmp/dgui-no-such-socket", "status"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
}

#[test]
fn a_second_instance_on_the_same_socket_refuses_to_start() {
    let (dir, _sd, svc) = start("ctl-twice");
    let sd2 = FakeSystemd {
        sock: std::os::unix::net::UnixDatagram::bind(dir.path("n2.sock")).unwrap(),
        path: dir.path("n2.sock"),
    };
    let out = Command::new(DGUI)
        .args(["run", "--engine", "test-hook", "--config"])
        .arg(&svc.config)
        .env("NOTIFY_SOCKET", &sd2.path)
        .env_remove("WATCHDOG_USEC")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("another running instance"), "{err}");
    let (notes, _) = sd2.until(Duration::from_millis(300), |_| false);
    assert!(!notes.iter().any(|n| has(&n.text, "READY=1")), "{notes:?}");
    assert!(
        !notes
            .iter()
            .any(|n| n.text.contains("starting the RT loop")),
        "RT engine started: {notes:?}"
    );
    assert_eq!(
        json(&svc.ctl("status"))["ok"],
        true,
        "the first instance is unharmed"
    );
    stop(svc);
}

#[test]
fn the_socket_belongs_to_the_configured_group() {
    use std::os::unix::fs::MetadataExt;
    // Handing the socket to a group we are not in needs root (the service user is in its
    // group; a test runner usually is not in `daemon`).
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("SKIP: needs root to chown to another group");
        return;
    }
    // Any group other than ours will do; `daemon` is on every Debian system.
    let Some(gid) = Command::new("getent")
        .args(["group", "daemon"])
        .output()
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout)
                .split(':')
                .nth(2)
                .and_then(|g| g.trim().parse::<u32>().ok())
        })
    else {
        eprintln!("SKIP: no group 'daemon' on this host");
        return;
    };
    let dir = Scratch::new("ctl-group");
    let sd = FakeSystemd::bind(&dir);
    let cfg = dir.valid_config();
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("# group = \"dgui\"", "group = \"daemon\"");
    std::fs::write(&cfg, text).unwrap();
    let mut cmd = Command::new(DGUI);
    cmd.args(["run", "--engine", "test-hook", "--config"])
        .arg(&cfg)
        .env("NOTIFY_SOCKET", &sd.path);
    let mut child = cmd.stderr(std::process::Stdio::null()).spawn().unwrap();
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    let meta = std::fs::metadata(dir.path("run/control"));
    // SAFETY: plain kill(2) on our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let status = child.wait().unwrap();
    assert!(ready);
    let meta = meta.unwrap();
    assert_eq!(meta.gid(), gid);
    assert_eq!(meta.mode() & 0o777, 0o660);
    assert_eq!(status.code(), Some(0));
}

/// A caregiver must always be able to stop the arm: 200 local connections that send
/// nothing (or half a request) neither lock out `dgui ctl disarm` nor delay it past the
/// time a person would notice.
#[test]
fn two_hundred_idle_clients_do_not_lock_out_a_disarm() {
    let (_dir, _sd, svc) = start("ctl-flood");
    assert_eq!(json(&svc.ctl("arm"))["mode"], "armed");
    let mut idle: Vec<UnixStream> = (0..200)
        .map(|_| UnixStream::connect(&svc.control).expect("connect never refused"))
        .collect();
    // Some of them start a request and never finish it (those the service already closed
    // to make room refuse the write; that is fine).
    for s in idle.iter_mut().step_by(3) {
        let _ = s.write_all(b"arm");
    }
    std::thread::sleep(Duration::from_millis(200));
    let t0 = std::time::Instant::now();
    let out = Command::new(DGUI)
        .args(["ctl", "--socket"])
        .arg(&svc.control)
        .arg("disarm")
        .output()
        .unwrap();
    let took = t0.elapsed();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = json(&stdout);
    assert_eq!(
        (r["mode_before"].as_str(), r["mode"].as_str()),
        (Some("armed"), Some("disarmed"))
    );
    eprintln!("disarm answered in {took:?} with 200 idle clients open");
    // A lock-out shows as the 30 s idle timeout or a refused connect; a loaded 2-core VM
    // may add scheduling delay to the process start, not seconds.
    assert!(took < Duration::from_secs(3), "disarm took {took:?}");
    // The oldest idle ones were closed to make room; the service says so once in a while.
    let mut closed = 0;
    for s in idle.iter_mut() {
        s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        let mut b = [0u8; 1];
        // EOF, or a reset for those whose half request the service never read.
        match std::io::Read::read(s, &mut b) {
            Ok(0) => closed += 1,
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => closed += 1,
            _ => {}
        }
    }
    assert!(closed >= 200 - 32, "only {closed} idle clients were closed");
    drop(idle);
    stop(svc);
}

/// `dgui ctl` says what actually went wrong, not a raw errno.
#[test]
fn ctl_errors_say_what_happened() {
    let out = Command::new(DGUI)
        .args(["ctl", "--socket", "/tmp/dgui-no-such-socket", "disarm"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the service is not running"), "{err}");
    // A socket file nobody listens on (left by a crash).
    let dir = std::env::temp_dir().join(format!("dgui-ctl-stale-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("control");
    drop(std::os::unix::net::UnixListener::bind(&path).unwrap());
    let out = Command::new(DGUI)
        .args(["ctl", "--socket"])
        .arg(&path)
        .arg("status")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no service listens on it"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A client that sends requests and hangs up without reading the replies makes the
/// service's writes hit a closed socket (EPIPE). That must cost the client its replies,
/// never the service its life: with SIGPIPE at its default action the kernel would kill
/// the service (and the arm's controller with it) on the second reply.
#[test]
fn a_client_that_hangs_up_before_its_replies_never_kills_the_service() {
    let (_dir, _sd, mut svc) = start("ctl-hangup");
    for _ in 0..20 {
        let mut s = UnixStream::connect(&svc.control).unwrap();
        let _ = s.write_all(b"status\nstatus\nstatus\nstatus\n");
        drop(s);
    }
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        svc.wait(Duration::from_millis(10)).is_none(),
        "the service died: {}",
        svc.stderr()
    );
    assert_eq!(json(&svc.ctl("status"))["ok"], true, "{}", svc.stderr());
    stop(svc);
}
