//! The button-light program: run without a shell with the cue as its arguments, never
//! waited on, killed when it hangs, and a missing program is not fatal.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dgui::feedback::lights::Lights;
use dgui::feedback::{ActivationKind, Cue};
use dgui_rt::mode::{EStopReason, Mode};
use dgui_rt::time::monotonic_now;

fn scratch(tag: &str) -> PathBuf {
    let p = PathBuf::from(format!("/tmp/dgui-t-lights-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

fn script(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("lights.sh");
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// Calls `reap` until `done` holds; fails only after a generous bound.
fn reap_until(l: &mut Lights, done: impl Fn(&Lights) -> bool) {
    let t0 = Instant::now();
    while !done(l) {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "timed out: {:?}",
            l.stats
        );
        l.reap(monotonic_now());
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn each_cue_runs_the_program_with_its_arguments() {
    let dir = scratch("args");
    let out = dir.join("log");
    // Arguments containing shell syntax would show here if a shell were involved.
    let prog = script(&dir, &format!("echo \"$*\" >> {}", out.display()));
    let mut l = Lights::new(&prog, Duration::from_secs(5));
    let cues = [
        Cue::Activation {
            button: 7,
            kind: ActivationKind::Discrete,
        },
        Cue::ModeChanged {
            from: Mode::Disarmed,
            to: Mode::Armed,
        },
        Cue::EStop(EStopReason::Force),
        Cue::Refused,
        Cue::ConfirmPending,
    ];
    for c in &cues {
        l.fire(c, monotonic_now());
        // One at a time, so the file's line order is the cue order.
        reap_until(&mut l, |l| l.running() == 0);
    }
    assert_eq!(l.stats.started, 5);
    assert_eq!(l.stats.exited_ok, 5);
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines,
        vec![
            "activation 7 discrete",
            "mode armed disarmed",
            "estop force",
            "refused",
            "confirm pending"
        ]
    );
}

#[test]
fn fire_returns_without_waiting_and_a_hanging_program_is_killed() {
    let dir = scratch("hang");
    let prog = script(&dir, "exec sleep 30");
    let mut l = Lights::new(&prog, Duration::from_millis(200));
    let t0 = Instant::now();
    l.fire(&Cue::Refused, monotonic_now());
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "fire waited for the child"
    );
    assert_eq!(l.running(), 1);
    reap_until(&mut l, |l| l.stats.killed == 1);
    assert_eq!(l.running(), 0);
}

#[test]
fn runs_that_pile_up_are_capped() {
    let dir = scratch("cap");
    let prog = script(&dir, "exec sleep 30");
    let mut l = Lights::new(&prog, Duration::from_secs(60));
    let now = monotonic_now();
    for _ in 0..(dgui::feedback::lights::MAX_RUNNING + 3) {
        l.fire(&Cue::Refused, now);
    }
    assert_eq!(l.running(), dgui::feedback::lights::MAX_RUNNING);
    assert_eq!(l.stats.skipped, 3);
    l.shutdown();
    assert_eq!(l.running(), 0);
    assert_eq!(l.stats.killed, dgui::feedback::lights::MAX_RUNNING as u64);
}

#[test]
fn a_missing_program_is_skipped_and_the_loop_goes_on() {
    let mut l = Lights::new(
        Path::new("/nonexistent/dgui-lights"),
        Duration::from_secs(1),
    );
    for _ in 0..3 {
        l.fire(&Cue::Refused, monotonic_now());
    }
    assert_eq!((l.stats.started, l.stats.skipped), (0, 3));
    assert_eq!(l.running(), 0);
}

#[test]
fn a_failing_program_is_counted() {
    let dir = scratch("fail");
    let prog = script(&dir, "exit 3");
    let mut l = Lights::new(&prog, Duration::from_secs(5));
    l.fire(&Cue::Confirmed, monotonic_now());
    reap_until(&mut l, |l| l.running() == 0);
    assert_eq!(l.stats.exited_failed, 1);
}
