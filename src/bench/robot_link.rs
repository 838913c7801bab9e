//! `dgui bench link`: the FCI client loop against the in-process simulated Panda at
//! 1 kHz. Prints one JSON line per window and a summary: state-sent → command-received
//! round trip as the robot side measures it (median, p99, p99.9, max µs), the client's
//! own state-in → command-out time, lost cycles, missed commands and reflexes.

use std::net::IpAddr;
use std::process::ExitCode;
use std::time::Duration;

use dgui_rt::time::{Clock, Duration as RtDuration};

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
    let sim = SimPanda::spawn(SimConfig {
        listen: a.listen,
        ..SimConfig::default()
    })?;
    let opts = ConnectOptions {
        state_timeout: Duration::from_secs(1),
        ..ConnectOptions::default()
    };
    let mut c = FciClient::connect(a.listen, &opts)?;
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
    println!(
        "{}",
        json!({
            "bench": "link", "summary": true, "seconds": a.seconds, "listen": a.listen.to_string(),
            "sched_fifo": fifo, "cycles": cycles,
            "rtt_us": hist_json(&total_rtt), "client_us": hist_json(&total_client),
            "lost_cycles": k.lost_cycles - base_counters.lost_cycles,
            "missed_commands": link.missed_cycles - base_link.missed_cycles,
            "late_commands": link.late - base_link.late,
            "sim_overruns": link.sim_overruns - base_link.sim_overruns,
            "sim_paused_ms": link.skipped_ticks - base_link.skipped_ticks,
            "malformed": k.malformed, "reflexes": reflexes,
        })
    );
    sim.shutdown();
    Ok(ExitCode::SUCCESS)
}

fn merge(into: &mut RttHistogram, from: &RttHistogram) {
    into.merge(from);
}
