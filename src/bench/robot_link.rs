//! `dgui bench link`: the FCI client loop against the in-process simulated Panda at
//! 1 kHz. Prints one JSON line per window and a summary: state-sent → command-received
//! round trip as the robot side measures it (median, p99, p99.9, max µs), the client's
//! own state-in → command-out time, lost cycles, missed commands and reflexes.

use std::net::IpAddr;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::estop_policy::Recovery;
use dgui_rt::executive::{Executive, RobotInput};
use dgui_rt::fci::FrankaError;
use dgui_rt::health::Health;
use dgui_rt::intent::Action;
use dgui_rt::kinematics::Joints;
use dgui_rt::mode::Mode;
use dgui_rt::runner::{self, LinkError as RtLinkError, RobotLink};
use dgui_rt::time::{Clock, Duration as RtDuration, MonotonicClock};

use crate::exec::fci_link::{collision_from_config, FciLink};

use serde_json::json;

use dgui_rt::fci::{MoveControllerMode, MoveMotionGeneratorMode, RobotCommand, RobotMode};

use crate::robot::{ConnectOptions, FciClient, LinkError};
use crate::sim::panda::{RttHistogram, SimConfig, SimPanda};

#[derive(clap::Args, Debug)]
#[command(about = "Robot link round trip against the in-process simulated Panda")]
pub struct Args {
    /// Run time (s).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Loopback address for the in-process simulated robot.
    #[arg(long, default_value = "127.0.0.9")]
    listen: IpAddr,
    /// Seconds per progress line.
    #[arg(long, default_value_t = 5.0)]
    window: f64,
    /// Fault injector instead of the round trip: the RT loop (executive, FciLink) runs
    /// against the simulated Panda and stops answering for each of these stalls (ms) in
    /// turn; prints, per stall, the commands the robot lost, whether it reflexed, and how
    /// the link and the user's re-arm recovered. `0` is the no-fault control row.
    #[arg(long, value_delimiter = ',', num_args = 0..)]
    stalls: Option<Vec<u64>>,
    /// FCI versions to measure, one after the other (each against a simulated robot of
    /// that version on its own address: `listen`, `listen`+1, …); with two or more, a
    /// side-by-side table follows the JSON summaries. 5 = Panda, 10 = FR3.
    #[arg(long, value_delimiter = ',', default_value = "5")]
    version: Vec<u16>,
}

/// Tries SCHED_FIFO 80 for the calling thread; false (and SCHED_OTHER) if refused.
fn try_fifo() -> bool {
    let param = libc::sched_param { sched_priority: 80 };
    // SAFETY: plain syscall wrapper on the current thread with a valid param struct.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
}

fn hist_json(h: &RttHistogram) -> serde_json::Value {
    json!({
        "n": h.count(),
        "median": h.percentile_us(0.5),
        "p99": h.percentile_us(0.99),
        "p999": h.percentile_us(0.999),
        "max": h.max_us(),
    })
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    if let Some(stalls) = &a.stalls {
        let stalls = if stalls.is_empty() {
            vec![0, 5, 15, 30, 60]
        } else {
            stalls.clone()
        };
        return faults(a.listen, &stalls);
    }
    let mut summaries = Vec::new();
    for (i, &v) in a.version.iter().enumerate() {
        let version = dgui_rt::fci::ProtocolVersion::from_server_version(v).ok_or_else(|| {
            anyhow::anyhow!("--version {v}: not an implemented FCI version (5 or 10)")
        })?;
        let listen = super::link_versions::nth_address(a.listen, i)?;
        summaries.push((v, round_trip(&a, listen, version)?));
    }
    if summaries.len() > 1 {
        super::link_versions::print_side_by_side(&summaries);
    }
    Ok(ExitCode::SUCCESS)
}

/// One version's round-trip run; prints its window lines and summary, returns the summary.
fn round_trip(
    a: &Args,
    listen: IpAddr,
    version: dgui_rt::fci::ProtocolVersion,
) -> anyhow::Result<serde_json::Value> {
    let sim = SimPanda::spawn(SimConfig {
        listen,
        server_version: version.server_version(),
        ..SimConfig::default()
    })?;
    let opts = ConnectOptions {
        state_timeout: Duration::from_secs(1),
        version,
        ..ConnectOptions::default()
    };
    let mut c = FciClient::connect(listen, &opts)?;
    let fifo = try_fifo();
    if !fifo {
        eprintln!("bench link: SCHED_FIFO refused; client loop runs on SCHED_OTHER (figures include that)");
    }
    let start_motion = |c: &mut FciClient| {
        c.start_motion(
            MoveControllerMode::JointImpedance,
            MoveMotionGeneratorMode::JointVelocity,
        )
    };
    start_motion(&mut c)?;
    sim.clear_rtt();
    let mut client_us = RttHistogram::default();
    let mut total_client = RttHistogram::default();
    let mut total_rtt = RttHistogram::default();
    // Run length, windows and the client's own time per cycle, all on the client's clock.
    let clock = *c.clock();
    let t_end = clock.deadline(RtDuration::from_secs_f64(a.seconds));
    let mut t_window = clock.deadline(RtDuration::from_secs_f64(a.window));
    let (mut reflexes, mut cycles) = (0u64, 0u64);
    let base_counters = c.counters();
    let base_link = sim.world().link;
    let mut win_counters = base_counters;
    let mut win_link = base_link;
    let mut windows = 0u32;
    while clock.now() < t_end {
        let s = *c.recv_state()?;
        let t_in = clock.now();
        match c.send_command(&RobotCommand::joint_velocity(s.message_id, [0.0; 7])) {
            Ok(()) => {
                client_us.record(clock.since(t_in).as_micros());
                cycles += 1;
            }
            Err(LinkError::MotionAborted { .. })
                if s.robot_mode == RobotMode::Reflex as u8 || !c.is_moving() =>
            {
                reflexes += 1;
                eprintln!("bench link: robot reflex ({}); recovering", s.reflex_list());
                c.automatic_error_recovery()?;
                while c.recv_state()?.robot_mode != RobotMode::Idle as u8 {}
                start_motion(&mut c)?;
            }
            Err(e) => return Err(e.into()),
        }
        if clock.now() >= t_window {
            let rtt = sim.rtt();
            sim.clear_rtt();
            let k = c.counters();
            let link = sim.world().link;
            println!(
                "{}",
                json!({
                    "bench": "link", "window": windows, "seconds": a.window,
                    "rtt_us": hist_json(&rtt), "client_us": hist_json(&client_us),
                    "lost_cycles": k.lost_cycles - win_counters.lost_cycles,
                    "missed_commands": link.missed_cycles - win_link.missed_cycles,
                    "late_commands": link.late - win_link.late,
                    "sim_overruns": link.sim_overruns - win_link.sim_overruns,
                })
            );
            merge(&mut total_rtt, &rtt);
            merge(&mut total_client, &client_us);
            client_us.clear();
            win_counters = k;
            win_link = link;
            windows += 1;
            t_window += RtDuration::from_secs_f64(a.window);
        }
    }
    let rtt = sim.rtt();
    merge(&mut total_rtt, &rtt);
    merge(&mut total_client, &client_us);
    let _ = c.finish_motion();
    let k = c.counters();
    let link = sim.world().link;
    let summary = json!({
            "bench": "link", "summary": true, "seconds": a.seconds, "listen": listen.to_string(),
            "fci_version": version.server_version(),
            "sched_fifo": fifo, "cycles": cycles,
            "rtt_us": hist_json(&total_rtt), "client_us": hist_json(&total_client),
            "lost_cycles": k.lost_cycles - base_counters.lost_cycles,
            "missed_commands": link.missed_cycles - base_link.missed_cycles,
            "late_commands": link.late - base_link.late,
            "sim_overruns": link.sim_overruns - base_link.sim_overruns,
            "sim_paused_ms": link.skipped_ticks - base_link.skipped_ticks,
            "malformed": k.malformed, "reflexes": reflexes,
    });
    println!("{summary}");
    sim.shutdown();
    Ok(summary)
}

fn merge(into: &mut RttHistogram, from: &RttHistogram) {
    into.merge(from);
}

// ---------------------------------------------------------------------------------------
// Fault injector: the controller stops answering for a while.

/// The RT loop's own link with a stall injected on the controller side: the next `recv`
/// first sleeps for the requested time, so the loop neither reads nor answers meanwhile,
/// exactly as a descheduled or blocked RT thread would.
struct Stalling {
    inner: FciLink,
    stall_us: Arc<AtomicU64>,
    stalls_done: Arc<AtomicU64>,
}

impl RobotLink for Stalling {
    fn recv(&mut self) -> Result<RobotInput, RtLinkError> {
        let us = self.stall_us.swap(0, Ordering::AcqRel);
        if us > 0 {
            MonotonicClock.sleep(RtDuration::from_micros(us));
            self.stalls_done.fetch_add(1, Ordering::AcqRel);
        }
        self.inner.recv()
    }
    fn send(&mut self, id: u64, dq: &Joints) -> Result<(), RtLinkError> {
        self.inner.send(id, dq)
    }
    fn finish(&mut self) -> Result<(), RtLinkError> {
        self.inner.finish()
    }
    fn restore(&mut self, r: Recovery) -> Result<Joints, RtLinkError> {
        self.inner.restore(r)
    }
}

/// One stall's outcome.
struct FaultRow {
    stall_ms: u64,
    lost: u64,
    late: u64,
    reflexed: bool,
    comm_reflex: bool,
    recovered: bool,
    recovery_ms: Option<u64>,
    mode_after: Mode,
    rearmed: bool,
}

fn wait_for(clock: &MonotonicClock, ms: u64, mut f: impl FnMut() -> bool) -> Option<RtDuration> {
    let t0 = clock.now();
    let until = clock.deadline(RtDuration::from_millis(ms));
    while clock.now() < until {
        if f() {
            return Some(clock.since(t0));
        }
        clock.sleep(RtDuration::from_micros(500));
    }
    None
}

/// The motion runs on the robot and takes fresh commands.
fn streaming(sim: &crate::sim::panda::SimHandle) -> bool {
    let clock = MonotonicClock;
    let c0 = sim.world().link.commands;
    clock.sleep(RtDuration::from_millis(5));
    let w = sim.world();
    w.robot_mode == RobotMode::Move && w.link.commands >= c0 + 3
}

fn faults(listen: IpAddr, stalls: &[u64]) -> anyhow::Result<ExitCode> {
    let clock = MonotonicClock;
    let sim = SimPanda::spawn(SimConfig {
        listen,
        ..SimConfig::default()
    })?;
    let health = Arc::new(Health::new());
    let (mut io, host) = runner::queues(health.clone(), false);
    let mut actions = host.actions;
    let stop = Arc::new(AtomicBool::new(false));
    let stall_us = Arc::new(AtomicU64::new(0));
    let stalls_done = Arc::new(AtomicU64::new(0));
    let cfg = crate::config::Config::default();
    // The production link: its state timeout is the configured link timeout.
    let opts = ConnectOptions {
        state_timeout: Duration::from_millis(cfg.robot.link_timeout_ms),
        ..ConnectOptions::default()
    };
    let collision = collision_from_config(&cfg.robot.collision);
    let inner = FciLink::open(listen, &opts, collision)?;
    let (s2, h2, su, sd) = (
        stop.clone(),
        health.clone(),
        stall_us.clone(),
        stalls_done.clone(),
    );
    let fifo = Arc::new(AtomicBool::new(false));
    let f2 = fifo.clone();
    let rt = std::thread::Builder::new()
        .name("dgui-rt".into())
        .spawn(move || {
            f2.store(try_fifo(), Ordering::Release);
            let mut link = Stalling {
                inner,
                stall_us: su,
                stalls_done: sd,
            };
            let mut exec = Executive::new(crate::config::rt_map::exec_config(&cfg));
            h2.set_mode(Mode::Disarmed);
            runner::run(&mut link, &mut exec, &mut io, &s2);
        })?;
    let ready = wait_for(&clock, 5000, || streaming(&sim)).is_some();
    anyhow::ensure!(
        ready,
        "the RT loop never started the motion on the simulated Panda"
    );
    if !fifo.load(Ordering::Acquire) {
        eprintln!("bench link: SCHED_FIFO refused; the RT loop runs on SCHED_OTHER (figures include that)");
    }
    let arm = |actions: &mut dgui_rt::queue::Tx<Action>, health: &Health| {
        actions.push(Action::Arm);
        wait_for(&clock, 2000, || health.mode() == Mode::Armed).is_some()
    };
    anyhow::ensure!(arm(&mut actions, &health), "the loop did not arm");
    clock.sleep(RtDuration::from_millis(500));
    let mut rows = Vec::new();
    for &ms in stalls {
        let w0 = sim.world().link;
        let done0 = stalls_done.load(Ordering::Acquire);
        if ms > 0 {
            stall_us.store(ms * 1000, Ordering::Release);
            wait_for(&clock, 5000 + ms, || {
                stalls_done.load(Ordering::Acquire) > done0
            });
        } else {
            clock.sleep(RtDuration::from_millis(5));
        }
        // From the stall's end: the robot streams commands again (after its recovery,
        // if it reflexed).
        let back = wait_for(&clock, 5000, || streaming(&sim));
        clock.sleep(RtDuration::from_millis(300));
        let w1 = sim.world().link;
        let reflexed = w1.reflexes > w0.reflexes;
        let comm = FrankaError::CommunicationConstraintsViolation.bit();
        let mode_after = health.mode();
        let rearmed = match mode_after {
            Mode::Armed => true,
            _ => {
                let ok = arm(&mut actions, &health);
                clock.sleep(RtDuration::from_millis(200));
                ok
            }
        };
        rows.push(FaultRow {
            stall_ms: ms,
            lost: w1.missed_cycles - w0.missed_cycles,
            late: w1.late - w0.late,
            reflexed,
            comm_reflex: reflexed && w1.last_reflex & comm != 0,
            recovered: back.is_some(),
            recovery_ms: back.map(|d| d.as_micros() / 1000),
            mode_after,
            rearmed,
        });
    }
    stop.store(true, Ordering::Release);
    let _ = rt.join();
    let total = sim.world().link;
    sim.shutdown();
    let mode_name = |m: Mode| match m {
        Mode::EStop(r) => format!("e-stop ({})", r.name()),
        m => m.name().to_string(),
    };
    println!("| stall (ms) | lost commands (robot) | late commands | robot reflex | link recovered (ms after the stall) | mode after | user re-armed |");
    println!("|---|---|---|---|---|---|---|");
    for r in &rows {
        let reflex = match (r.reflexed, r.comm_reflex) {
            (false, _) => "none".to_string(),
            (true, true) => "communication_constraints_violation".to_string(),
            (true, false) => "other".to_string(),
        };
        let back = match (r.recovered, r.recovery_ms) {
            (true, Some(ms)) => format!("yes ({ms})"),
            _ => "no".to_string(),
        };
        println!(
            "| {} | {} | {} | {} | {} | {} | {} |",
            r.stall_ms,
            r.lost,
            r.late,
            reflex,
            back,
            mode_name(r.mode_after),
            if r.rearmed { "yes" } else { "no" }
        );
        println!(
            "{}",
            json!({
                "bench": "link", "fault": "stall", "stall_ms": r.stall_ms,
                "lost_commands": r.lost, "late_commands": r.late,
                "reflex": r.reflexed, "comm_reflex": r.comm_reflex,
                "recovered": r.recovered, "recovery_ms": r.recovery_ms,
                "mode_after": mode_name(r.mode_after), "rearmed": r.rearmed,
            })
        );
    }
    println!(
        "{}",
        json!({"bench": "link", "fault": "summary", "sim_overruns": total.sim_overruns,
               "sim_paused_ms": total.skipped_ticks, "reflexes": total.reflexes})
    );
    let ok = rows.iter().all(|r| r.recovered && r.rearmed);
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
