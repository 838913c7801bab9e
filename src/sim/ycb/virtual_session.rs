//! A YCB session in simulated time (`dgui sim --clock virtual`): the whole closed loop
//! stepped in lockstep on one thread, one robot millisecond at a time, so a session runs
//! as fast as the host computes it and the same seed gives the same report and the same
//! session log, bit for bit.
//!
//! Each millisecond k (local time `T0 + k ms`, session time `k ms`):
//! 1. the robot decodes the RobotCommand datagram the executive encoded at k−1 and
//!    steps its core (arm, world, hand) — `sim::panda::lockstep`;
//! 2. its TCP responses (a Move's end, a recovery) are framed and decoded by the
//!    controller's link ([`super::virtual_link`]), and the hand's by the gripper task,
//!    which then starts the executive's next open/close request
//!    ([`super::virtual_gripper`]);
//! 3. if a gaze sample or a scene frame is due, the synthetic user and the camera read
//!    the world straight from the core and the glasses produce their datagrams and the
//!    rendered frame, fed to the controller's live client (`LiveCore`: clock map, PTS
//!    sync, gaze/frame merging) — `sim::glasses::lockstep`;
//! 4. the vision side takes every event out of the live client through the same
//!    per-event code as the service's vision hook (`exec::vision_side`: detection,
//!    pipeline, confirm gate, cues, intent with seq and stamp, pushed on the intent queue);
//! 5. the robot's encoded RobotState is decoded and the executive runs one
//!    `runner::loop_once` (the RT thread's loop body), whose command is encoded for step 1;
//!    after a link failure the loop's failure path runs and the link is restored as
//!    `FciLink::restore` does (back-off, recovery, collision thresholds, Move);
//! 6. the session log records are drained, and every 20 ms the session watches the world
//!    for grasps and releases, as the real-time session does.
//!
//! Exercised as in real time: FCI Connect/SetCollisionBehavior/Move/recovery through the
//! simulator's request handler, every RobotState and RobotCommand through the wire
//! codecs, the gripper codec and handler, gaze as JSON datagrams through the parser, the
//! clock map and sync, rendering and ArUco detection of every frame, the executive.
//! Not exercised: sockets, threads, tokio, the service shell (supervisor, watchdog,
//! control socket, telemetry and feedback hooks), link supervision, network delay and
//! scheduling jitter, and H.264: the rendered frame is handed to detection as decoded,
//! one frame period (40 ms) after capture.

// The stage stopwatches use std::time::Instant on purpose: ns resolution (see
// tools/check-time.py); simulated time itself comes only from the lockstep driver.
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::Context;
use dgui_rt::executive::Executive;
use dgui_rt::fci::{AutomaticErrorRecoveryStatus, RobotMode};
use dgui_rt::health::Health;
use dgui_rt::intent::Action;
use dgui_rt::mode::Mode;
use dgui_rt::record::{encode_config, Record, MAGIC, RECORD_SIZE};
use dgui_rt::runner::{self, LoopStats, RtIo};
use dgui_rt::time::{Duration, Instant};
use serde::Serialize;

use super::camera::{CameraSetup, OverlayOpts, SceneCamera};
use super::config_gen;
use super::policy::Event;
use super::session::{Fault, SessionOptions, SessionResult, Timeline};
use super::table::{self, START_Q, TABLE_Z};
use super::user::{SyntheticUser, UserSetup, UserShared};
use super::virtual_gripper::VirtualGripper;
use super::virtual_link::{to_input, Motion, VirtualLink};
use crate::config;
use crate::contract::engine::CommandError;
use crate::contract::vision_health::VisionHealth;
use crate::exec::user_side::{vision_config_for, UserSide};
use crate::exec::vision_side::{Unhandled, VisionSide};
use crate::gaze::live_core::LiveCore;
use crate::interface::{CameraModel, Interface};
use crate::sim::glasses::lockstep::{LockstepGlasses, LockstepGlassesConfig};
use crate::sim::panda::lockstep::LockstepPanda;
use crate::sim::panda::view::{fill_from_core, SharedSnapshot};
use crate::sim::panda::{SimConfig, WorldSnapshot};
use crate::vision::detect::DetectorOptions;
use crate::vision::pipeline::Vision;

/// Local monotonic time at robot millisecond 0: any fixed value does.
const T0_US: u64 = 1_000_000_000;
/// The experimenter's "go", once the video has reached the pipeline (as in real time).
const GO_MS: u64 = 1500;
/// `FciLink::restore`'s first back-off.
const RESTORE_BACKOFF_MS: u64 = 50;
/// Longest the executive may take to bring the arm to rest at the end.
const STOP_LIMIT_MS: u64 = 3000;

/// Wall time per stage of the loop (s), for finding what bounds the speed.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageTimes {
    pub robot_s: f64,
    pub executive_s: f64,
    pub user_s: f64,
    pub render_s: f64,
    pub datagrams_s: f64,
    pub detect_s: f64,
    pub gaze_pipeline_s: f64,
    pub other_s: f64,
    pub frames: u64,
    pub gaze_samples: u64,
}

pub struct VirtualRun {
    pub result: SessionResult,
    /// The session log as `dgui replay` reads it: magic, config block, records.
    pub log: Vec<u8>,
    pub records: u64,
    pub sim_s: f64,
    pub wall_s: f64,
    pub stages: StageTimes,
    /// Unintended activations and the drift estimate's error (the gaze sweep's figures).
    pub gaze: super::gaze_watch::GazeStats,
    /// What the 3D gaze gate judged (all zero when it is off).
    pub gate3d: crate::contract::gate3d_health::Gate3dReply,
}

fn say(o: &SessionOptions, msg: &str) {
    if !o.progress {
        return;
    }
    if o.progress_stderr {
        eprintln!("{msg}");
    } else {
        println!("{msg}");
    }
}

fn push_record(io: &mut RtIo, r: Record) {
    if let Some(tx) = io.record.as_mut() {
        let mut buf = [0u8; RECORD_SIZE];
        r.encode(&mut buf);
        tx.push(buf);
    }
}

/// A [`Fault`] as it unfolds in the simulated world.
struct InjectedFault {
    fault: Fault,
    phase: FaultPhase,
}

enum FaultPhase {
    Armed,
    Rising { base_z: f64, ms: u64 },
    Raised { base_z: f64 },
    Over,
}

impl InjectedFault {
    fn new(fault: Fault) -> Self {
        InjectedFault {
            fault,
            phase: FaultPhase::Armed,
        }
    }

    /// Before each robot millisecond; says what it just did, if anything.
    fn step(&mut self, robot: &mut LockstepPanda) -> Option<String> {
        let Fault::PressIntoTable {
            block,
            depth_m,
            ramp_ms,
        } = self.fault;
        let pressed = robot.core.wrench()[2] > 0.0;
        let world = &mut robot.core.world;
        match self.phase {
            FaultPhase::Armed if world.held_block() == Some(block) => {
                self.phase = FaultPhase::Rising {
                    base_z: world.table_z,
                    ms: 0,
                };
                Some(format!(
                    "block {} pressed {:.1} mm into the table",
                    block + 1,
                    depth_m * 1e3
                ))
            }
            FaultPhase::Rising { base_z, ms } => {
                let ms = ms + 1;
                world.table_z = base_z + depth_m * (ms as f64 / ramp_ms.max(1) as f64).min(1.0);
                self.phase = if ms >= ramp_ms {
                    FaultPhase::Raised { base_z }
                } else {
                    FaultPhase::Rising { base_z, ms }
                };
                None
            }
            FaultPhase::Raised { base_z } if !pressed => {
                world.table_z = base_z;
                self.phase = FaultPhase::Over;
                Some("the block is off the table again: surface back".into())
            }
            _ => None,
        }
    }
}

/// Where `FciLink::restore` is after a failure.
enum Restore {
    Waiting { until_ms: u64 },
    Recovering,
}

pub fn run_virtual(o: &SessionOptions, record: Option<&Path>) -> anyhow::Result<VirtualRun> {
    anyhow::ensure!(
        (1..=8).contains(&o.blocks),
        "--blocks must be 1..=8 (the stencil has 8 squares)"
    );
    static RUN: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir().join(format!(
        "dgui-ycb-virtual-{}-{}-{}",
        std::process::id(),
        RUN.fetch_add(1, Ordering::Relaxed),
        o.seed
    ));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let r = run_in(o, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    let r = r?;
    if let Some(p) = record {
        std::fs::write(p, &r.log).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(r)
}

fn run_in(o: &SessionOptions, dir: &Path) -> anyhow::Result<VirtualRun> {
    let wall0 = std::time::Instant::now();
    let cam = CameraModel::tobii_g2_1080p().scaled_to(o.width, o.height);
    let generated = config_gen::write_for(
        dir,
        o.robot,
        o.glasses,
        &cam,
        &super::env_card::layout_text(o.env_card),
        o.arm,
    )?;
    let loaded = config::load(&generated.config)
        .map_err(|e| anyhow::anyhow!("generated configuration refused:\n{e}"))?;
    let cfg = loaded.config;
    let iface = Interface::load(&generated.layout)
        .map_err(|e| anyhow::anyhow!("{}", e.into_messages().join("\n")))?;
    let mut profile = crate::exec::vision_hook::profile(&cfg);
    // The user knows what the controller offers (a recalibration with the correction).
    profile.gaze = o.robust;
    let stencil = table::stencil();
    let squares: Vec<[f64; 2]> = stencil.squares[..o.blocks]
        .iter()
        .map(|s| [s.cx, s.cy])
        .collect();

    // The simulated world.
    let mut robot = LockstepPanda::new(&SimConfig {
        server_version: o.arm.default_fci_version(),
        table_z: TABLE_Z,
        blocks: table::start_row(o.blocks),
        initial_q: START_Q,
        ..SimConfig::default()
    });
    let view = Arc::new(SharedSnapshot::default());
    view.set_from(&robot.core);
    let shared = Arc::new(UserShared::default());
    let mut user = SyntheticUser::new(UserSetup {
        sim: view.clone(),
        iface: iface.clone(),
        profile,
        cam: cam.clone(),
        params: o.user,
        seed: o.seed,
        squares,
        shared: shared.clone(),
    })?;
    let mut camera = SceneCamera::new(CameraSetup {
        sim: view.clone(),
        iface: iface.clone(),
        cam: cam.clone(),
        stencil: stencil.clone(),
        shared: shared.clone(),
        overlay: o.overlay.as_ref().map(|d| OverlayOpts {
            dir: d.clone(),
            every_s: 8.0,
            max: 12,
        }),
        noise: if o.user.noise_deg > 0.0 { 2.0 } else { 0.0 },
        seed: o.seed,
    })?;
    let mut glasses = LockstepGlasses::new(LockstepGlassesConfig {
        fps: o.fps,
        ..LockstepGlassesConfig::default()
    });

    // The controller, as `dgui run` configures it.
    let exec_cfg = crate::config::rt_map::exec_config(&cfg);
    let mut exec = Executive::new(exec_cfg);
    let health = Arc::new(Health::new());
    health.set_mode(Mode::Disarmed);
    let (mut io, mut host) = runner::queues(health.clone(), true);
    let mut log = Vec::with_capacity(1 << 20);
    log.extend_from_slice(MAGIC);
    log.extend_from_slice(&encode_config(&exec_cfg));
    let mut records = 0u64;
    let mut lstats = LoopStats::default();
    let base = crate::exec::vision_hook::vision_config(&cfg)?;
    let mut users = UserSide::new(&cfg, host.settings);
    let mut vc = vision_config_for(&cfg, None, &base).map_err(anyhow::Error::msg)?;
    vc.profile.gaze = o.robust;
    let mut vision = Vision::new(&vc, DetectorOptions::default())?;
    let (cues, mut cue_rx) = crate::feedback::channel(crate::exec::feedback_hook::CUE_QUEUE);
    let mut side = VisionSide::new(crate::confirm::Confirm::from_config(&cfg.confirm)?, cues);
    side.still_deg = o.gaze_hold_still_deg;
    let vh = VisionHealth::new();
    let actions = Mutex::new(host.actions);
    let commands = |a: Action| -> Result<(), CommandError> {
        let mut tx = actions.lock().unwrap_or_else(|e| e.into_inner());
        if tx.push(a) {
            Ok(())
        } else {
            Err(CommandError::QueueFull)
        }
    };
    let tcfg = crate::gaze::TobiiConfig::default();
    let mut live = LiveCore::new(
        Duration::from_millis(tcfg.max_gaze_hold_ms),
        Duration::from_millis(tcfg.rtsp_latency_ms),
    );
    let mut link = VirtualLink::new(crate::exec::fci_link::collision_from_config(
        &cfg.robot.collision,
    ))
    .with_version(robot.protocol());
    link.connect(&mut robot)?;
    link.prepare(&mut robot)?;
    health.robot_link.store(true, Ordering::Release);
    let mut gripper = if cfg.gripper.enabled {
        Some(VirtualGripper::connect(cfg.gripper.clone(), &mut robot)?)
    } else {
        None
    };

    let mut st = StageTimes::default();
    let mut restore: Option<Restore> = None;
    let mut w = WorldSnapshot::default();
    let mut tl = Timeline::new(o.blocks);
    let n = o.blocks;
    let (mut t0, mut last_release) = (0u64, 0u64);
    let mut pick_start = vec![0u64; n];
    let (mut rearms, mut gave_up) = (0, 0);
    let mut reflexes = Vec::new();
    let mut reflexes_seen = 0;
    let mut done_at: Option<u64> = None;
    // When the session was over (robot ms) and the world then, for scoring.
    let mut stopping: Option<(u64, WorldSnapshot)> = None;
    let mut timed_out = false;
    let mut go = false;
    let timeout_ms = GO_MS + (o.timeout_s * 1000.0) as u64;
    let secs = |t0: u64, ms: u64| ms.saturating_sub(t0) as f64 * 1e-3;
    let mut fault = o.fault.map(InjectedFault::new);
    let mut k: u64 = 0;
    let mut gaze_watch = super::gaze_watch::GazeWatch::default();
    loop {
        k += 1;
        let now = Instant::from_micros(T0_US + k * 1000);
        let elapsed_us = k * 1000;

        let c0 = std::time::Instant::now();
        if let Some(f) = fault.as_mut() {
            if let Some(msg) = f.step(&mut robot) {
                say(
                    o,
                    &format!("  fault: {msg} at {:.1} s", secs(t0, robot.core.now_ms)),
                );
            }
        }
        if let Some(cmd) = link.take_command() {
            robot.command(cmd);
        }
        let got_state = robot.tick().map(|b| link.decode_state(b)).transpose()?;
        link.poll(&mut robot)?;
        if let Some(g) = gripper.as_mut() {
            g.poll(&mut robot, &mut host.gripper, &health, now)?;
        }
        let c1 = std::time::Instant::now();
        st.robot_s += (c1 - c0).as_secs_f64();

        if glasses.capture_due(elapsed_us) {
            view.set_from(&robot.core);
            glasses.step(elapsed_us, now, &mut user, &mut camera, &mut live)?;
        }
        side.poll(&mut vision, &mut users, &health, &commands, now);
        live.poll(now);
        while let Some(e) = live.pop() {
            let frame = matches!(e, crate::gaze::GazeEvent::Frame { .. });
            let e0 = std::time::Instant::now();
            let un = side.on_event(e, &mut vision, &mut users, &mut host.intents, &vh);
            let dt = e0.elapsed().as_secs_f64();
            if frame {
                st.detect_s += dt;
                if let Some(until) = side.take_still(&vision, now) {
                    live.set_still(until, now);
                }
            } else {
                st.gaze_pipeline_s += dt;
            }
            if let Some(Unhandled::Link { stream, status }) = un {
                tracing::debug!("glasses {stream:?} link {status:?}");
            }
        }

        if go {
            let truth = shared.truth.lock().unwrap_or_else(|e| e.into_inner());
            let fired = gaze_watch.step(k as f64 * 1e-3, &mut vision.pipeline, &truth);
            // The cues the appliance plays: the user hears a pause and each button's
            // activation.
            shared
                .heard
                .store(super::user::heard_for(exec.mode()), Ordering::Relaxed);
            shared.clicks.fetch_or(fired, Ordering::Relaxed);
            if k.is_multiple_of(500) {
                tracing::debug!(target: "dgui::gaze_watch", "t {:7.1} mode {:?}", k as f64 * 1e-3, exec.mode());
            }
        }

        let x0 = std::time::Instant::now();
        if let Some(state) = got_state {
            let input = to_input(&state);
            // As `runner::run`: every state goes through the loop body, also while the
            // link is being restored (its send then fails), so the user's reset and arm
            // dwells reach the executive while the motion is stopped.
            let r = runner::loop_once(
                &mut link,
                &mut exec,
                &mut io,
                &mut lstats,
                &input,
                now,
                &|| now,
            );
            if stopping.is_some() && r.as_ref().map_or(true, |out| out.at_rest) {
                // At rest, or stopping with a broken link: nothing left to bring to rest.
                break;
            }
            if r.is_err() && restore.is_none() {
                // runner::run's failure path.
                lstats.link_errors += 1;
                health.robot_link.store(false, Ordering::Relaxed);
                if !matches!(exec.mode(), Mode::EStop(_)) {
                    push_record(&mut io, Record::LinkLost);
                    exec.on_link_lost();
                }
                health.set_mode(exec.mode());
                restore = Some(Restore::Waiting {
                    until_ms: k + RESTORE_BACKOFF_MS,
                });
            }
            match restore {
                Some(Restore::Waiting { until_ms }) if k >= until_ms => {
                    // The e-stop policy decides which reflexes may be recovered; one it
                    // refuses stays until a reset (`FciLink::prepare` answers NotMoving and
                    // the loop tries again after the longest back-off).
                    let class = dgui_rt::fci::errors::ReflexClass::classify(
                        state.error_mask() | state.reflex_mask(),
                    );
                    if state.robot_mode != RobotMode::Reflex as u8 {
                        restore = None;
                    } else if exec.recovery().allows(class) {
                        link.start_recovery(&mut robot)?;
                        restore = Some(Restore::Recovering);
                    } else {
                        restore = Some(Restore::Waiting {
                            until_ms: k + 4 * RESTORE_BACKOFF_MS,
                        });
                    }
                }
                Some(Restore::Recovering) => match link.recovery {
                    Some((_, Some(AutomaticErrorRecoveryStatus::Success))) => restore = None,
                    Some((_, Some(_))) => {
                        restore = Some(Restore::Waiting {
                            until_ms: k + 4 * RESTORE_BACKOFF_MS,
                        })
                    }
                    _ => {}
                },
                _ => {}
            }
            if restore.is_none() && !matches!(link.motion, Motion::Running { .. }) {
                link.prepare(&mut robot)?;
                push_record(&mut io, Record::MotionStart { dq: state.dq });
                exec.on_motion_start(&state.dq);
                health.robot_link.store(true, Ordering::Relaxed);
            }
        }
        if let Some(rx) = host.record.as_mut() {
            while let Some(r) = rx.pop() {
                log.extend_from_slice(&r);
                records += 1;
            }
        }
        while cue_rx.try_recv().is_some() {}
        let x1 = std::time::Instant::now();
        st.executive_s += (x1 - x0).as_secs_f64();

        if k == GO_MS {
            go = true;
            t0 = robot.core.now_ms;
            last_release = t0;
            pick_start.fill(t0);
            reflexes_seen = robot.stats.reflexes;
            shared.go.store(true, Ordering::Release);
            say(
                o,
                &format!(
                    "session started (seed {}, {n} blocks, {}x{} scene video, virtual clock: lockstep, simulated time)",
                    o.seed, o.width, o.height
                ),
            );
        }
        if go && k.is_multiple_of(20) {
            fill_from_core(&robot.core, &mut w);
            if robot.stats.reflexes != reflexes_seen {
                reflexes_seen = robot.stats.reflexes;
                let what = dgui_rt::fci::ErrorMask(robot.stats.last_reflex).to_string();
                say(
                    o,
                    &format!("  robot: REFLEX at {:.1} s: {what}", secs(t0, w.message_id)),
                );
                reflexes.push(what);
            }
            for (i, picked) in tl.update(&w) {
                let t = secs(t0, w.message_id);
                if picked {
                    pick_start[i] = last_release;
                    say(
                        o,
                        &format!(
                            "  block {}/{n}  picked   at {t:7.1} s  (pick {:.1} s)",
                            i + 1,
                            (w.message_id - last_release) as f64 * 1e-3
                        ),
                    );
                } else {
                    last_release = w.message_id;
                    let g = tl.grasped[i].unwrap_or(w.message_id);
                    say(
                        o,
                        &format!(
                            "  block {}/{n}  released at {t:7.1} s  (place {:.1} s)",
                            i + 1,
                            (w.message_id - g) as f64 * 1e-3
                        ),
                    );
                }
            }
            let events: Vec<_> =
                std::mem::take(&mut *shared.events.lock().unwrap_or_else(|e| e.into_inner()));
            for (e, _) in events {
                match e {
                    Event::Rearm { .. } => {
                        rearms += 1;
                        say(o, "  user: the arm does not respond; re-arming (ARM dwell)");
                    }
                    Event::GaveUp { block, why, .. } => {
                        gave_up += 1;
                        say(o, &format!("  user: gave up block {} ({why})", block + 1));
                    }
                    // What `dgui ctl recalibrate` does, asked for by the user.
                    Event::Recalibrate { .. } => {
                        gaze_watch.recalibrated();
                        let r = crate::exec::recalibrate::start(&mut vision.pipeline, now);
                        say(
                            o,
                            &format!(
                                "  user: asks for a recalibration: {}",
                                r.unwrap_or_else(|e| e)
                            ),
                        );
                    }
                    Event::Unwanted { what, .. } => {
                        say(
                            o,
                            &format!("  user: the robot did not do as asked ({what})"),
                        );
                    }
                    Event::Step { step, t } if o.verbose => {
                        let p = w.hand_tcp.translation.vector;
                        let block = step
                            .block()
                            .map_or(String::new(), |b| format!("block {}:", b + 1));
                        say(
                            o,
                            &format!(
                                "    [{t:6.1} s] {block} {}  tcp ({:.3}, {:.3}, {:.3}) width {:.3}",
                                step.name(),
                                p.x,
                                p.y,
                                p.z,
                                w.gripper_width
                            ),
                        );
                    }
                    Event::Step { .. } => {}
                }
            }
            if done_at.is_none() && shared.done.load(Ordering::Acquire) {
                done_at = Some(k);
            }
        }
        st.other_s += x1.elapsed().as_secs_f64();
        // Let dropped blocks land before scoring, as the real-time session does; then
        // stop the controller as the service stops (a recorded Disarm, decelerate to
        // rest), so the session log ends as a real one does.
        let over = done_at.is_some_and(|d| k >= d + 300);
        if stopping.is_none() && (over || k >= timeout_ms) {
            timed_out = !over;
            fill_from_core(&robot.core, &mut w);
            tl.update(&w);
            stopping = Some((k, w.clone()));
            push_record(
                &mut io,
                Record::Action {
                    action: Action::Disarm,
                },
            );
            exec.request_stop();
        }
        if stopping
            .as_ref()
            .is_some_and(|(s, _)| k >= s + STOP_LIMIT_MS)
        {
            break;
        }
    }
    if let Some(rx) = host.record.as_mut() {
        while let Some(r) = rx.pop() {
            log.extend_from_slice(&r);
            records += 1;
        }
    }
    let (_, w) = stopping.unwrap_or((k, w));
    st.user_s = glasses.times.gaze_producer.as_secs_f64();
    st.render_s = glasses.times.render.as_secs_f64();
    st.datagrams_s = glasses.times.datagrams.as_secs_f64();
    st.frames = glasses.times.frames;
    st.gaze_samples = glasses.times.samples;

    let completed = shared.done.load(Ordering::Acquire);
    let end = if completed {
        last_release.max(t0)
    } else {
        w.message_id
    };
    let mut result = super::session::session_result(
        o,
        &w,
        super::session::Watched {
            tl: &tl,
            pick_start: &pick_start,
            t0,
            end,
            completed,
            timed_out,
            rearms,
            gave_up,
            reflexes,
            missed_commands: robot.stats.missed_cycles,
            late_commands: robot.stats.late,
            sim_paused_ms: 0,
        },
    );
    let lamp = super::env_card::EnvCard::from_interface(&iface, 0.0).map(|c| c.button());
    let fired = lamp.map(|b| vision.pipeline.fired_count(b as u16));
    result.environment = super::env_card::presses(&shared, fired);
    let g = vh.gate3d.read();
    if g.enabled {
        say(
            o,
            &format!(
                "3D gaze gate: {} selections gated, {} near, {} without a usable gp3",
                g.gated, g.near, g.unknown
            ),
        );
    }
    Ok(VirtualRun {
        result,
        log,
        records,
        sim_s: k as f64 * 1e-3,
        wall_s: wall0.elapsed().as_secs_f64(),
        stages: st,
        gaze: gaze_watch.finish(),
        gate3d: g,
    })
}

/// Per-stage wall time as a table, with each stage's share of the simulated time.
pub fn print_stages(r: &VirtualRun) {
    let s = &r.stages;
    let per = |x: f64| x / r.sim_s.max(1e-9) * 1000.0;
    eprintln!(
        "virtual clock: {:.1} s simulated in {:.1} s wall ({:.1}× real time); {} frames, {} gaze samples, {} log records",
        r.sim_s,
        r.wall_s,
        r.sim_s / r.wall_s.max(1e-9),
        s.frames,
        s.gaze_samples,
        r.records
    );
    eprintln!("  stage               wall s   ms per simulated s");
    for (name, v) in [
        ("robot (sim + codec)", s.robot_s),
        ("executive loop", s.executive_s),
        ("synthetic user", s.user_s),
        ("render", s.render_s),
        ("datagrams", s.datagrams_s),
        ("detect (on_image)", s.detect_s),
        ("gaze pipeline", s.gaze_pipeline_s),
        ("watch + rest", s.other_s),
    ] {
        eprintln!("  {name:<20} {v:7.2}   {:7.1}", per(v));
    }
}
