//! `dgui run` under a fake systemd: the notify protocol as systemd sees it.

#[path = "appliance_common/mod.rs"]
mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use common::*;
use dgui::exec::engine::LinkFactory;
use dgui_rt::health::Health;
use dgui_rt::runner::{LinkError, RobotLink};

const WATCHDOG_USEC: u64 = 1_000_000; // pings every 500 ms
const PERIOD: Duration = Duration::from_millis(500);
const LONG: Duration = Duration::from_secs(20);

fn watchdogs(notes: &[Note]) -> Vec<&Note> {
    notes
        .iter()
        .filter(|n| has(&n.text, "WATCHDOG=1"))
        .collect()
}

#[test]
fn ready_then_watchdog_at_half_the_interval_then_stopping_on_sigterm_exit_0() {
    let dir = Scratch::new("notify");
    let sd = FakeSystemd::bind(&dir);
    let mut svc = Service::spawn(&dir, &sd, WATCHDOG_USEC, &[]);

    let (before, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready, "no READY=1; got {before:?}\n{}", svc.stderr());
    assert!(
        watchdogs(&before).is_empty(),
        "WATCHDOG before READY: {before:?}"
    );
    assert!(
        before.last().unwrap().text.contains("STATUS=mode disarmed"),
        "{before:?}"
    );
    assert!(
        before.iter().any(|n| n.text.starts_with("STATUS=")),
        "STATUS before READY"
    );

    // Six pings: keep coming, never closer together than the configured period allows.
    let mut pings = Vec::new();
    let (notes, _) = sd.until(LONG, |t| {
        if has(t, "WATCHDOG=1") {
            pings.push(());
        }
        pings.len() >= 6
    });
    let w = watchdogs(&notes);
    assert_eq!(w.len(), 6, "{notes:?}");
    assert!(
        !notes.iter().any(|n| has(&n.text, "READY=1")),
        "READY twice"
    );
    for pair in w.windows(2) {
        let gap = pair[1].kernel_time.saturating_sub(pair[0].kernel_time);
        // Half a period of slack for scheduling between the gate and sendto.
        assert!(gap >= PERIOD / 2, "pings {gap:?} apart, period {PERIOD:?}");
    }

    svc.signal(libc::SIGTERM);
    let (tail, stopping) = sd.until(LONG, |t| has(t, "STOPPING=1"));
    assert!(stopping, "no STOPPING=1: {tail:?}");
    let st = svc.wait(LONG).expect("service did not exit after SIGTERM");
    assert_eq!(st.code(), Some(0), "{}", svc.stderr());
    assert!(!svc.control.exists(), "control socket left behind");
}

#[test]
fn status_follows_the_mode_and_says_sched_other() {
    let dir = Scratch::new("status");
    let sd = FakeSystemd::bind(&dir);
    let mut svc = Service::spawn(&dir, &sd, WATCHDOG_USEC, &[]);
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready, "{}", svc.stderr());
    assert!(json(&svc.ctl("debug estop"))["ok"].as_bool().unwrap());
    let (notes, seen) = sd.until(LONG, |t| {
        t.contains("STATUS=") && t.contains("mode E-STOP (operator)")
    });
    assert!(seen, "{notes:?}");
    let line = &notes.last().unwrap().text;
    assert!(line.contains("e-stop: operator"), "{line}");
    assert!(line.contains("SCHED_OTHER (no FIFO)"), "{line}");
    assert!(
        line.contains("robot link down") && line.contains("glasses down"),
        "{line}"
    );
    assert!(line.contains("markers in view"), "{line}");
    svc.signal(libc::SIGINT);
    assert_eq!(svc.wait(LONG).and_then(|s| s.code()), Some(0));
}

#[test]
fn watchdog_stops_when_the_vision_pipeline_dies() {
    let dir = Scratch::new("vision");
    let sd = FakeSystemd::bind(&dir);
    let mut svc = Service::spawn(&dir, &sd, WATCHDOG_USEC, &[]);
    let (_, ok) = sd.until(LONG, |t| has(t, "WATCHDOG=1"));
    assert!(ok, "{}", svc.stderr());
    assert!(json(&svc.ctl("debug stall-vision"))["ok"]
        .as_bool()
        .unwrap());
    let (notes, stalled) = sd.until(LONG, |t| t.contains("STATUS=VISION PIPELINE STALLED"));
    assert!(stalled, "{notes:?}");
    let (quiet, _) = sd.until(PERIOD * 3, |_| false);
    assert!(
        watchdogs(&quiet).is_empty(),
        "pinged with a dead pipeline: {quiet:?}"
    );
    svc.signal(libc::SIGTERM);
    assert_eq!(svc.wait(LONG).and_then(|s| s.code()), Some(0));
}

#[test]
fn ready_waits_until_the_rt_loop_runs() {
    let dir = Scratch::new("startstall");
    let sd = FakeSystemd::bind(&dir);
    let mut svc = Service::spawn(
        &dir,
        &sd,
        WATCHDOG_USEC,
        &[("DGUI_TEST_HOOK_START_STALLED", "1")],
    );
    assert!(
        eventually(LONG, || svc.control.exists()),
        "{}",
        svc.stderr()
    );
    let (early, _) = sd.until(PERIOD * 3, |_| false);
    assert!(
        !early.iter().any(|n| has(&n.text, "READY=1")),
        "READY before the loop ran: {early:?}"
    );
    assert!(watchdogs(&early).is_empty());
    assert!(
        early
            .iter()
            .any(|n| n.text.contains("starting: waiting for the RT loop")),
        "{early:?}"
    );
    assert_eq!(json(&svc.ctl("status"))["heartbeat"].as_u64(), Some(0));

    assert!(json(&svc.ctl("debug resume-rt"))["ok"].as_bool().unwrap());
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready);
    svc.signal(libc::SIGTERM);
    assert_eq!(svc.wait(LONG).and_then(|s| s.code()), Some(0));
}

#[test]
fn a_dead_rt_loop_ends_the_service_with_failure() {
    let dir = Scratch::new("rtexit");
    let sd = FakeSystemd::bind(&dir);
    let mut svc = Service::spawn(&dir, &sd, WATCHDOG_USEC, &[]);
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready);
    assert!(json(&svc.ctl("debug exit-rt"))["ok"].as_bool().unwrap());
    let (notes, stopping) = sd.until(LONG, |t| has(t, "STOPPING=1"));
    assert!(stopping, "{notes:?}");
    let st = svc
        .wait(LONG)
        .expect("service kept running without its RT loop");
    assert_eq!(
        st.code(),
        Some(1),
        "Restart=on-failure needs a failure exit\n{}",
        svc.stderr()
    );
    assert!(svc.stderr().contains("RT loop stopped"), "{}", svc.stderr());
}

#[test]
fn shutdown_is_bounded_even_when_the_rt_loop_ignores_the_stop_request() {
    let dir = Scratch::new("hang");
    let sd = FakeSystemd::bind(&dir);
    let mut svc = Service::spawn(&dir, &sd, WATCHDOG_USEC, &[]);
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready);
    assert!(json(&svc.ctl("debug ignore-stop"))["ok"].as_bool().unwrap());
    svc.signal(libc::SIGTERM);
    let (_, stopping) = sd.until(LONG, |t| has(t, "STOPPING=1"));
    assert!(stopping);
    let st = svc.wait(LONG).expect("shutdown hung with the RT thread");
    assert_eq!(
        st.code(),
        Some(1),
        "an unclean stop is not reported as success\n{}",
        svc.stderr()
    );
    assert!(
        svc.stderr().contains("did not stop within"),
        "{}",
        svc.stderr()
    );
}

#[test]
fn logs_carry_syslog_priorities_and_no_timestamps_under_journald() {
    use std::os::unix::fs::MetadataExt;
    let dir = Scratch::new("journal");
    let sd = FakeSystemd::bind(&dir);
    // Stand in for journald's stream: JOURNAL_STREAM names the file stderr goes to.
    let log = dir.path("stderr.log");
    std::fs::write(&log, "").unwrap();
    let m = std::fs::metadata(&log).unwrap();
    let stream = format!("{}:{}", m.dev(), m.ino());
    let mut svc = Service::spawn(&dir, &sd, WATCHDOG_USEC, &[("JOURNAL_STREAM", &stream)]);
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready);
    svc.signal(libc::SIGTERM);
    assert_eq!(svc.wait(LONG).and_then(|s| s.code()), Some(0));
    let text = svc.stderr();
    let lines: Vec<&str> = text.lines().collect();
    assert!(!lines.is_empty());
    for l in &lines {
        assert!(
            l.starts_with("<6>")
                || l.starts_with("<4>")
                || l.starts_with("<3>")
                || l.starts_with("<7>"),
            "{l}"
        );
        assert!(!l.contains('\x1b'), "colour codes in the journal: {l:?}");
        assert!(!l.contains("Z "), "timestamp in the journal: {l}");
    }
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("<4>") && l.contains("SCHED_OTHER")),
        "{text}"
    );
}

// ---- The real RT engine (`--engine loopback`: the executive on its RT thread). ----

/// `dgui run --engine loopback` under a fake systemd: the production engine and hooks
/// with the self-clocked loopback robot. `no_rt` takes the right to real-time away from
/// the service (RLIMIT_RTPRIO 0, CAP_SYS_NICE out of the bounding set) before exec.
fn spawn_loopback(dir: &Scratch, sd: &FakeSystemd, no_rt: bool) -> Service {
    use std::os::unix::process::CommandExt;
    let config = dir.valid_config();
    let log = dir.path("stderr.log");
    let mut cmd = std::process::Command::new(DGUI);
    cmd.args(["run", "--engine", "loopback", "--config"])
        .arg(&config)
        .env("NOTIFY_SOCKET", &sd.path)
        .env("WATCHDOG_USEC", WATCHDOG_USEC.to_string())
        .env_remove("WATCHDOG_PID")
        .env_remove("JOURNAL_STREAM")
        .env("RUST_LOG", "info")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap());
    if no_rt {
        // SAFETY: only async-signal-safe calls between fork and exec. Without CAP_SETPCAP
        // the bounding-set drop fails; the test then sees FIFO granted and says so.
        unsafe {
            cmd.pre_exec(|| {
                let zero = libc::rlimit {
                    rlim_cur: 0,
                    rlim_max: 0,
                };
                if libc::setrlimit(libc::RLIMIT_RTPRIO, &zero) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                libc::prctl(libc::PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0);
                // A thread already on SCHED_FIFO may stay on it without any right to it
                // (sched(7)): the child starts on SCHED_OTHER whatever forked it.
                let other = libc::sched_param { sched_priority: 0 };
                if libc::sched_setscheduler(0, libc::SCHED_OTHER, &other) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    Service {
        child: cmd.spawn().unwrap(),
        config,
        control: dir.path("run/control"),
        log,
    }
}

/// capability(7) number; the libc crate does not export the CAP_ constants.
const CAP_SYS_NICE: libc::c_ulong = 23;

/// Whether a process with `status` (/proc/PID/status) may take SCHED_FIFO at `prio`.
fn may_have_fifo(pid: u32, prio: u64) -> bool {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let cap_eff = status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .map(|h| u64::from_str_radix(h.trim(), 16).unwrap())
        .unwrap();
    let limits = std::fs::read_to_string(format!("/proc/{pid}/limits")).unwrap();
    let rtprio = limits
        .lines()
        .find(|l| l.starts_with("Max realtime priority"))
        .and_then(|l| l.split_whitespace().nth(3))
        .map(|s| s.parse::<u64>().unwrap_or(u64::MAX))
        .unwrap();
    cap_eff & (1 << CAP_SYS_NICE) != 0 || rtprio >= prio
}

/// The thread of `pid` named `name` (its comm), once it exists.
fn thread_named(pid: u32, name: &str) -> i32 {
    let mut found = None;
    assert!(
        eventually(LONG, || {
            found = std::fs::read_dir(format!("/proc/{pid}/task"))
                .into_iter()
                .flatten()
                .flatten()
                .find(|e| {
                    std::fs::read_to_string(e.path().join("comm"))
                        .is_ok_and(|c| c.trim_end() == name)
                })
                .and_then(|e| e.file_name().to_str()?.parse().ok());
            found.is_some()
        }),
        "no thread {name} in {pid}"
    );
    found.unwrap()
}

/// (policy, rt_priority) of thread `tid` of `pid`, from its /proc stat (proc(5) fields
/// 41 and 40).
fn sched_of(pid: u32, tid: i32) -> (u64, u64) {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/stat")).unwrap();
    let after_comm: Vec<&str> = stat
        .rsplit_once(')')
        .unwrap()
        .1
        .split_whitespace()
        .collect();
    // after_comm[0] is field 3 (state).
    let field = |n: usize| after_comm[n - 3].parse::<u64>().unwrap();
    (field(41), field(40))
}

#[test]
fn status_and_ctl_say_sched_fifo_at_the_configured_priority_or_report_the_fallback() {
    const PRIORITY: u64 = 80; // [rt] priority in the shipped config
    for no_rt in [false, true] {
        let dir = Scratch::new(if no_rt { "nofifo" } else { "fifo" });
        let sd = FakeSystemd::bind(&dir);
        let mut svc = spawn_loopback(&dir, &sd, no_rt);
        let (notes, ready) = sd.until(LONG, |t| has(t, "READY=1"));
        assert!(ready, "no READY=1: {notes:?}\n{}", svc.stderr());
        let pid = svc.child.id();
        let allowed = may_have_fifo(pid, PRIORITY);
        let (policy, prio) = sched_of(pid, thread_named(pid, "dgui-rt"));
        let line = &notes.last().unwrap().text;
        let st = json(&svc.ctl("status"));
        if allowed {
            if no_rt {
                eprintln!("SKIP (fallback half): could not take real-time away from the child");
            }
            assert_eq!(
                (policy, prio),
                (libc::SCHED_FIFO as u64, PRIORITY),
                "dgui-rt"
            );
            assert!(line.contains("| SCHED_FIFO"), "{line}");
            assert_eq!(st["fifo"], true, "{st}");
            assert_eq!(st["sched"], "SCHED_FIFO", "{st}");
        } else {
            assert_eq!(
                policy,
                libc::SCHED_OTHER as u64,
                "dgui-rt runs anyway, on SCHED_OTHER"
            );
            assert!(line.contains("SCHED_OTHER (no FIFO)"), "{line}");
            assert_eq!(st["fifo"], false, "{st}");
            assert_eq!(st["sched"], "SCHED_OTHER (no FIFO)", "{st}");
            assert!(
                svc.stderr().contains("SCHED_FIFO refused (errno 1)"),
                "{}",
                svc.stderr()
            );
            // Refused FIFO still runs the loop: the watchdog is fed.
            let (_, pinged) = sd.until(LONG, |t| has(t, "WATCHDOG=1"));
            assert!(pinged);
        }
        svc.signal(libc::SIGTERM);
        assert_eq!(
            svc.wait(LONG).and_then(|s| s.code()),
            Some(0),
            "{}",
            svc.stderr()
        );
    }
}

/// A thread of another process, stopped with ptrace (PTRACE_SEIZE + PTRACE_INTERRUPT stop
/// that one thread only): to the rest of the process it is a thread that stopped running,
/// exactly what a stuck RT loop is. Dropping it lets the thread run again.
struct Frozen(i32);

impl Frozen {
    fn freeze(tid: i32) -> Frozen {
        // SAFETY: ptrace/waitpid on a thread of our own child; no memory is shared.
        unsafe {
            let r = libc::ptrace(libc::PTRACE_SEIZE, tid, 0, 0);
            assert_eq!(
                r,
                0,
                "PTRACE_SEIZE {tid}: {}",
                std::io::Error::last_os_error()
            );
            let r = libc::ptrace(libc::PTRACE_INTERRUPT, tid, 0, 0);
            assert_eq!(
                r,
                0,
                "PTRACE_INTERRUPT: {}",
                std::io::Error::last_os_error()
            );
            let mut st = 0;
            let r = libc::waitpid(tid, &mut st, libc::__WALL);
            assert_eq!(r, tid, "waitpid: {}", std::io::Error::last_os_error());
            assert!(libc::WIFSTOPPED(st), "thread {tid} not stopped: {st:#x}");
        }
        Frozen(tid)
    }
}

impl Drop for Frozen {
    fn drop(&mut self) {
        // SAFETY: as above; detaching resumes the stopped thread.
        unsafe {
            libc::ptrace(libc::PTRACE_DETACH, self.0, 0, 0);
        }
    }
}

/// Pings that keep coming: `n` of them, no two closer than half the period.
fn pings_keep_coming(sd: &FakeSystemd, n: usize) -> Vec<Note> {
    let mut k = 0;
    let (notes, _) = sd.until(LONG, |t| {
        k += has(t, "WATCHDOG=1") as usize;
        k >= n
    });
    let w = watchdogs(&notes);
    assert_eq!(w.len(), n, "{notes:?}");
    for pair in w.windows(2) {
        let gap = pair[1].kernel_time.saturating_sub(pair[0].kernel_time);
        assert!(gap >= PERIOD / 2, "pings {gap:?} apart, period {PERIOD:?}");
    }
    notes
}

#[test]
fn watchdog_stops_while_the_real_rt_thread_is_stuck_and_resumes_with_it() {
    let dir = Scratch::new("rtstall");
    let sd = FakeSystemd::bind(&dir);
    let mut svc = spawn_loopback(&dir, &sd, false);
    let (_, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready, "{}", svc.stderr());
    // A healthy RT engine keeps the pings coming.
    pings_keep_coming(&sd, 4);

    let rt = thread_named(svc.child.id(), "dgui-rt");
    let frozen = Frozen::freeze(rt);
    let (notes, stalled) = sd.until(LONG, |t| t.contains("STATUS=RT LOOP STALLED"));
    assert!(stalled, "{notes:?}\n{}", svc.stderr());
    // From the verdict on, no ping while the thread stays stopped: three full periods.
    let (quiet, _) = sd.until(PERIOD * 3, |_| false);
    assert!(
        watchdogs(&quiet).is_empty(),
        "pinged while stuck: {quiet:?}"
    );
    let hb = json(&svc.ctl("status"))["heartbeat"].as_u64().unwrap();
    assert_eq!(
        json(&svc.ctl("status"))["heartbeat"].as_u64().unwrap(),
        hb,
        "heartbeat moved while the RT thread was stopped"
    );

    drop(frozen);
    let back = pings_keep_coming(&sd, 3);
    assert!(
        back.iter().any(|n| n.text.starts_with("STATUS=mode")),
        "STATUS not back to normal: {back:?}"
    );

    svc.signal(libc::SIGTERM);
    let (_, stopping) = sd.until(LONG, |t| has(t, "STOPPING=1"));
    assert!(stopping);
    assert_eq!(
        svc.wait(LONG).and_then(|s| s.code()),
        Some(0),
        "{}",
        svc.stderr()
    );
}

/// A loopback robot whose `recv` panics once `panic` is set: the RT thread dies by
/// unwinding out of its loop, as a bug in the loop would make it.
struct PanickingLink {
    inner: dgui_rt::runner::LoopbackLink,
    panic: Arc<AtomicBool>,
}

impl RobotLink for PanickingLink {
    fn recv(&mut self) -> Result<dgui_rt::executive::RobotInput, LinkError> {
        if self.panic.load(Ordering::Acquire) {
            panic!("injected: the RT loop panics");
        }
        self.inner.recv()
    }
    fn send(&mut self, id: u64, dq: &[f64; 7]) -> Result<(), LinkError> {
        self.inner.send(id, dq)
    }
    fn finish(&mut self) -> Result<(), LinkError> {
        self.inner.finish()
    }
    fn restore(&mut self, r: dgui_rt::estop_policy::Recovery) -> Result<[f64; 7], LinkError> {
        self.inner.restore(r)
    }
}

struct PanickingFactory(Arc<AtomicBool>);

impl LinkFactory for PanickingFactory {
    fn name(&self) -> &'static str {
        "loopback that panics on request"
    }
    fn connect(
        &mut self,
        _cfg: &dgui::config::Config,
        _h: &Health,
        _s: &AtomicBool,
    ) -> anyhow::Result<Box<dyn RobotLink>> {
        Ok(Box::new(PanickingLink {
            inner: dgui_rt::runner::LoopbackLink::new(dgui_rt::kinematics::READY),
            panic: self.0.clone(),
        }))
    }
}

/// Runs `f` on its own thread and gives up after `limit`: a regression that hangs fails
/// the test instead of hanging the suite.
fn within<T: Send + 'static>(
    limit: Duration,
    what: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("{what} did not finish within {limit:?}"))
}

/// The production engine (`ExecEngine`, the RT thread and its drop guard) under the
/// service's supervisor, in this process: a panic on the RT thread must read as "RT loop
/// stopped" — the supervisor ends with `RtStopped`, STATUS says so — never as a stall,
/// and joining the dead engine returns its panic instead of hanging.
#[test]
fn an_rt_thread_panic_reports_rt_stopped_through_the_drop_guard_not_a_stall() {
    use dgui::appliance::notify::Notifier;
    use dgui::appliance::supervisor::{Supervisor, SupervisorExit};
    use dgui::appliance::watchdog_gate::GateSettings;
    use dgui::contract::engine::RtEngine;
    use dgui::contract::vision_health::VisionHealth;
    let dir = Scratch::new("rtpanic");
    let sd = FakeSystemd::bind(&dir);
    let cfg = dgui::config::load(&dir.valid_config()).unwrap().config;
    let panic = Arc::new(AtomicBool::new(false));
    let (mut engine, _ends) =
        dgui::exec::engine::engine(Box::new(PanickingFactory(panic.clone())), None);
    let health = Arc::new(Health::new());
    let (_cmd_tx, cmd_rx) = std::sync::mpsc::sync_channel(16);
    let rt = engine.start(&cfg, health.clone(), cmd_rx).unwrap();
    let vision = Arc::new(VisionHealth::new());
    vision.set_idle(true);
    let ms = dgui_rt::time::Duration::from_millis;
    let sup = Supervisor {
        notifier: Some(Arc::new(
            Notifier::connect(sd.path.to_str().unwrap()).unwrap(),
        )),
        health: health.clone(),
        vision,
        gate: GateSettings {
            rt_stale: ms(500),
            vision_stale: ms(2000),
            ping_period: Some(ms(WATCHDOG_USEC / 2000)),
        },
        startup_timeout: Duration::from_secs(15),
        status_every: Duration::from_secs(1),
        clock: Arc::new(dgui_rt::time::MonotonicClock),
    };
    let exit = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let (_keep, shutdown) = tokio::sync::watch::channel(false);
        rt.block_on(sup.run(shutdown))
    });
    // Healthy first: READY and pings.
    let (notes, ready) = sd.until(LONG, |t| has(t, "READY=1"));
    assert!(ready, "{notes:?}");
    pings_keep_coming(&sd, 2);

    panic.store(true, Ordering::Release);
    let (notes, stopped) = sd.until(LONG, |t| t.contains("STATUS=RT LOOP STOPPED"));
    assert!(stopped, "no RT LOOP STOPPED: {notes:?}");
    assert!(
        !notes.iter().any(|n| n.text.contains("STALLED")),
        "a dead RT thread read as a stall: {notes:?}"
    );
    assert!(health.stopped.load(Ordering::Acquire), "Health::stopped");
    let exit = within(LONG, "the supervisor", move || exit.join().unwrap());
    assert_eq!(exit, SupervisorExit::RtStopped);
    let (after, _) = sd.until(PERIOD * 2, |_| false);
    assert!(
        watchdogs(&after).is_empty(),
        "pinged a dead loop: {after:?}"
    );
    // Joined as a dead engine is: no stop request first (nobody asked it to stop).
    let joined = within(
        Duration::from_secs(10),
        "joining the panicked engine",
        move || rt.join(),
    );
    let err = joined.expect_err("a panicked RT thread joins as an error");
    assert!(format!("{err:#}").contains("panicked"), "{err:#}");
}
