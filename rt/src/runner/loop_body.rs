//! The RT loop itself: one pass ([`loop_once`]) and the run-until-stopped loop around it.

use core::sync::atomic::{AtomicBool, Ordering};

use crate::executive::{Executive, GripperOrder, GripperRequest, RobotInput, TickOutput};
use crate::intent::Action;
use crate::mode::Mode;
use crate::record::{gripper_code, Record};
use crate::time::{monotonic_now, Instant};

use super::io::{RtIo, Telemetry};
use super::links::{LinkError, RobotLink};
use super::ticker::Histogram;

/// Per-loop statistics kept on the RT thread.
#[derive(Copy, Clone, Debug, Default)]
pub struct LoopStats {
    pub ticks: u64,
    pub compute: Histogram,
    pub link_errors: u64,
    pub records_dropped: u64,
    /// Robot cycles the loop never saw a state for (message_id gaps).
    pub lost_cycles: u64,
    /// Commands sent too late for the robot's window ([`crate::health::LATE_US`]).
    pub late_commands: u64,
    /// message_id of the last state handled (0: none yet).
    pub last_message_id: u64,
}

/// Most intents drained per tick: bounded work, newest wins for motion, every action seen.
pub const MAX_INTENTS_PER_TICK: usize = 8;

fn record(io: &mut RtIo, stats: &mut LoopStats, r: Record) {
    if let Some(tx) = io.record.as_mut() {
        let mut buf = [0u8; crate::record::RECORD_SIZE];
        r.encode(&mut buf);
        if !tx.push(buf) {
            stats.records_dropped += 1;
        }
    }
}

/// One pass: drain queues, run the executive on `state`, answer the robot, publish.
/// Split out of [`run`] so tests can drive the exact loop body with a scripted clock.
pub fn loop_once(
    link: &mut dyn RobotLink,
    exec: &mut Executive,
    io: &mut RtIo,
    stats: &mut LoopStats,
    state: &RobotInput,
    now: Instant,
    t_compute: &dyn Fn() -> Instant,
) -> Result<TickOutput, LinkError> {
    let t0 = t_compute();
    let lost = if stats.last_message_id == 0 {
        0
    } else {
        state.message_id.saturating_sub(stats.last_message_id + 1)
    };
    stats.last_message_id = state.message_id;
    stats.lost_cycles += lost;
    for _ in 0..MAX_INTENTS_PER_TICK {
        let Some(i) = io.intents.pop() else { break };
        record(io, stats, Record::Intent { intent: i });
        exec.on_intent(&i);
    }
    while let Some(a) = io.actions.pop() {
        record(io, stats, Record::Action { action: a });
        exec.on_action(a);
    }
    while let Some(s) = io.settings.pop() {
        record(io, stats, Record::Settings { settings: s });
        if exec.apply_settings(&s).is_err() {
            io.health.settings_refused.fetch_add(1, Ordering::Relaxed);
        }
    }
    let before = exec.mode();
    let out = exec.tick(state, now);
    let sent = link.send(state.message_id, &out.dq_c);
    let sent_at = t_compute();
    let mode = out.mode.unwrap_or(Mode::Disarmed);
    record(
        io,
        stats,
        Record::Tick {
            now,
            robot: *state,
            dq_c: out.dq_c,
            mode: mode.code(),
            gripper: gripper_code(out.gripper),
        },
    );
    if out.gripper != GripperRequest::None {
        // Stamped only; the gripper task judges age and mode against `Health`.
        io.gripper.push(GripperOrder {
            request: out.gripper,
            made_at: now,
            mode_epoch: out.gripper_epoch,
        });
    }
    let h = &io.health;
    h.mode_epoch.store(out.mode_epoch, Ordering::Release);
    h.set_mode(mode);
    let refused = out
        .events
        .iter()
        .filter(|e| matches!(e, crate::executive::Event::Refused(_)))
        .count();
    if refused > 0 {
        h.actions_refused
            .fetch_add(refused as u64, Ordering::Relaxed);
    }
    h.speed.store(out.speed.code(), Ordering::Relaxed);
    h.set_tcp(&out.tcp);
    // Status before its sequence number: a reader that sees the new number sees it.
    h.auto.store(out.auto.code(), Ordering::Relaxed);
    h.auto_seq.store(out.auto_seq, Ordering::Release);
    h.robot_link.store(true, Ordering::Relaxed);
    h.robot_message_id
        .store(state.message_id, Ordering::Relaxed);
    h.intents_dropped
        .store(io.intents.dropped(), Ordering::Relaxed);
    let compute = t_compute().saturating_since(t0).as_micros();
    stats.compute.add(compute);
    if compute > crate::health::OVERRUN_US {
        h.overruns.fetch_add(1, Ordering::Relaxed);
    }
    h.max_late_us
        .fetch_max(compute.min(u32::MAX as u64) as u32, Ordering::Relaxed);
    // Late is judged from the state's arrival, not from the start of our work: the
    // robot's window started when it sent the state.
    let late = sent_at.saturating_since(now).as_micros() >= crate::health::LATE_US;
    if late {
        stats.late_commands += 1;
        h.late_commands.fetch_add(1, Ordering::Relaxed);
    }
    if lost > 0 {
        h.lost_cycles.fetch_add(lost, Ordering::Relaxed);
    }
    h.set_success_rate(state.success_rate);
    stats.ticks += 1;
    io.telemetry.push(Telemetry {
        now,
        message_id: state.message_id,
        mode: mode.code(),
        q: state.q,
        dq_c: out.dq_c,
        tcp: out.tcp,
        v_target: out.v_target,
        force_n: out.force_n,
        gripper: gripper_code(out.gripper),
        mode_changed_from: (before != mode).then(|| before.code()),
        compute_us: compute.min(u32::MAX as u64) as u32,
        lost_cycles: lost.min(u32::MAX as u64) as u32,
        late,
        success_rate: state.success_rate,
    });
    h.beat();
    sent.map(|_| out)
}

/// The RT loop. Runs until `stop` is set, then decelerates to rest and finishes the motion.
///
/// Link discipline: nothing here sleeps. A late state is simply the next one (the
/// executive continues from what the robot did); a send the robot refuses (its motion
/// ended in a reflex) keeps the loop reading and ticking the executive on every state
/// while `restore` is stepped, one short call per pass. Only a dead link (no state within
/// the link timeout, or the socket gone) is a link loss.
pub fn run(
    link: &mut dyn RobotLink,
    exec: &mut Executive,
    io: &mut RtIo,
    stop: &AtomicBool,
) -> LoopStats {
    let mut stats = LoopStats::default();
    let mut stopping = false;
    // No motion runs on the robot: states still tick the executive (their commands go
    // nowhere) and each pass steps `restore` until a new motion starts.
    let mut restoring = false;
    loop {
        if stop.load(Ordering::Relaxed) && !stopping {
            stopping = true;
            // A stop is an input like any other: recorded, so a replay ends the same way.
            record(
                io,
                &mut stats,
                Record::Action {
                    action: Action::Disarm,
                },
            );
            exec.request_stop();
        }
        let failed = match link.recv() {
            Ok(state) => {
                let now = monotonic_now();
                match loop_once(link, exec, io, &mut stats, &state, now, &monotonic_now) {
                    Ok(out) => {
                        // The robot took the command: its motion runs (it outlived a
                        // short silence, or it was just started), continuous with what
                        // the executive follows from the state.
                        restoring = false;
                        if stopping && out.at_rest {
                            let _ = link.finish();
                            break;
                        }
                        None
                    }
                    Err(e) => Some(e),
                }
            }
            Err(e) => Some(e),
        };
        if let Some(e) = failed {
            if !restoring {
                stats.link_errors += 1;
            }
            restoring = true;
            if matches!(e, LinkError::Timeout | LinkError::Disconnected) {
                io.health.robot_link.store(false, Ordering::Relaxed);
                if !matches!(exec.mode(), Mode::EStop(_)) {
                    record(io, &mut stats, Record::LinkLost);
                    exec.on_link_lost();
                }
                io.health.set_mode(exec.mode());
            }
            io.health.beat();
            // Stopping without a motion: nothing left to bring to rest.
            if stopping {
                break;
            }
        }
        if restoring {
            if let Ok(dq) = link.restore(exec.recovery()) {
                record(io, &mut stats, Record::MotionStart { dq });
                exec.on_motion_start(&dq);
                restoring = false;
            }
            io.health.beat();
        }
    }
    io.health.stopped.store(true, Ordering::Release);
    stats
}
