//! One closed-loop YCB Block Pick-and-Place session, in real time: the simulated Panda
//! (FCI on loopback), the simulated glasses (Tobii protocol on loopback) whose camera shows
//! the bench from the user's head and whose eye is the synthetic user, and the controller
//! exactly as `dgui run` starts it (RT engine over FCI, vision hook, gripper hook,
//! telemetry) from a generated dgui.toml. The session only watches the simulated world to
//! time and score what the user achieved.

use dgui_rt::fci::errors::ErrorMask;
use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::time::monotonic_now;

use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;

use super::camera::{CameraSetup, OverlayOpts, SceneCamera};
use super::config_gen;
use super::params::UserParams;
use super::policy::Event;
use super::scoring::{self, Outcome, Score};
use super::table::{self, START_Q, TABLE_Z};
use super::user::{SyntheticUser, UserSetup, UserShared};
use crate::appliance::run::{run, RunOptions};
use crate::config;
use crate::exec::engine::Wiring;
use crate::interface::{CameraModel, Interface};
use crate::sim::glasses::{SimGlasses, SimGlassesConfig, SimVideo};
use crate::sim::panda::world::BLOCK_SIZE;
use crate::sim::panda::{SimConfig, SimHandle, SimPanda, WorldSnapshot};

/// A progress line, on stdout or (benches, whose stdout is JSON) stderr.
macro_rules! say {
    ($o:expr, $($arg:tt)*) => {
        if $o.progress_stderr {
            eprintln!($($arg)*)
        } else {
            println!($($arg)*)
        }
    };
}

/// The simulated glasses of a real-time session.
enum Glasses {
    Tobii(SimGlasses),
    Neon(crate::sim::glasses::neon::NeonSim),
}

impl Glasses {
    /// (gaze, video) reach the controller.
    fn streaming(&self) -> (bool, bool) {
        match self {
            Glasses::Tobii(g) => {
                let st = g.stats();
                (st.data_peers > 0, st.video_peers > 0)
            }
            Glasses::Neon(g) => super::neon_glasses::streaming(g),
        }
    }

    fn shutdown(self) {
        match self {
            Glasses::Tobii(g) => g.shutdown(),
            Glasses::Neon(g) => g.shutdown(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct SessionOptions {
    pub seed: u64,
    pub blocks: usize,
    /// Wall-clock limit for the trial itself (s).
    pub timeout_s: f64,
    pub width: u32,
    pub height: u32,
    pub fps: u32,
    pub user: UserParams,
    pub robot: IpAddr,
    pub glasses: IpAddr,
    pub overlay: Option<PathBuf>,
    /// Print a line per pick and place.
    pub progress: bool,
    /// Also print every step of the user's task.
    pub verbose: bool,
    /// Progress goes to stderr instead of stdout.
    pub progress_stderr: bool,
    /// A fault injected into the simulated world (virtual clock only).
    pub fault: Option<Fault>,
    /// An MQTT broker (`host[:port]`) the environment buttons' activations go to.
    pub mqtt: Option<String>,
    /// Which simulated glasses (real clock only; the virtual clock runs the Tobii path).
    pub glasses_kind: crate::gaze::kind::GlassesKind,
    /// Add the environment card's lamp button, pressed once by the user (`env_card`).
    pub env_card: bool,
    /// The simulated arm: a Panda at FCI v5 or an FR3 at v10 (the controller's config
    /// names the same model and version).
    pub arm: dgui_rt::arm_model::Arm,
    /// Serve the caregiver web console here (loopback, no token) while the session runs.
    pub web: Option<std::net::SocketAddr>,
    /// Robust selection in the controller's profile (`[profile.gaze]`; off: the paper's).
    pub robust: crate::interface::GazeRobust,
    /// `[glasses] gaze_hold_still_deg` of the controller under test (virtual clock).
    pub gaze_hold_still_deg: f64,
}

/// Faults the virtual-clock session can inject, to reproduce a situation seen in the field
/// deterministically.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Fault {
    /// As soon as block `block` (0-based) is held, the surface under it rises by `depth_m`
    /// over `ramp_ms`, pressing the held block into it (the seed-7 fresh-clone failure
    /// ended with the block 2 mm into the table: 4 corners × 5000 N/m × 2 mm = 40 N, over
    /// the robot's 35 N collision threshold). The surface drops back once the block is off
    /// it again.
    PressIntoTable {
        block: usize,
        depth_m: f64,
        ramp_ms: u64,
    },
}

impl Default for SessionOptions {
    fn default() -> Self {
        SessionOptions {
            seed: 1,
            blocks: 8,
            timeout_s: 900.0,
            width: 960,
            height: 540,
            fps: 25,
            user: UserParams::default(),
            robot: IpAddr::from([127, 0, 0, 120]),
            glasses: IpAddr::from([127, 0, 0, 121]),
            overlay: None,
            progress: true,
            verbose: false,
            web: None,
            progress_stderr: false,
            fault: None,
            mqtt: None,
            glasses_kind: crate::gaze::kind::GlassesKind::Tobii,
            env_card: false,
            arm: dgui_rt::arm_model::Arm::Panda,
            robust: crate::interface::GazeRobust::OFF,
            gaze_hold_still_deg: crate::gaze::config::GAZE_HOLD_STILL_DEG,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct BlockResult {
    pub block: usize,
    /// Session time (s) when it was grasped / let go on its last attempt.
    pub picked_at_s: Option<f64>,
    pub placed_at_s: Option<f64>,
    /// From the previous block's release (or the start) to the grasp; grasp to release.
    pub pick_s: Option<f64>,
    pub place_s: Option<f64>,
    pub outcome: &'static str,
    pub points: i32,
    pub position: [f64; 3],
}

#[derive(Clone, Debug, Serialize)]
pub struct SessionResult {
    pub seed: u64,
    pub blocks: Vec<BlockResult>,
    pub score: i32,
    pub max_score: i32,
    pub counts: [usize; 5],
    pub total_s: f64,
    pub mean_pick_s: Option<f64>,
    pub mean_place_s: Option<f64>,
    /// The user went through every block (successfully or not).
    pub completed: bool,
    pub timed_out: bool,
    pub rearms: usize,
    pub gave_up: usize,
    pub user: UserParams,
    pub width: u32,
    pub height: u32,
    /// Reflexes the simulated robot raised (each names its error bits), and what the
    /// link looked like from the robot's side: these tell a flaky host from a bug.
    pub robot_reflexes: Vec<String>,
    pub missed_commands: u64,
    pub late_commands: u64,
    pub sim_paused_ms: u64,
    /// Environment buttons the user pressed (`--env-card`); absent without the card.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub environment: Vec<super::env_card::EnvPress>,
}

pub const OUTCOMES: [Outcome; 5] = [
    Outcome::EntirelyOn,
    Outcome::PartiallyOn,
    Outcome::OnStencil,
    Outcome::PartiallyOff,
    Outcome::EntirelyOff,
];

pub(super) fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Per-block grasp/release times from the world, on the robot's clock (ms).
#[derive(Default, Clone)]
pub(super) struct Timeline {
    pub(super) grasped: Vec<Option<u64>>,
    pub(super) released: Vec<Option<u64>>,
    holding: Vec<bool>,
}

impl Timeline {
    pub(super) fn new(n: usize) -> Self {
        Timeline {
            grasped: vec![None; n],
            released: vec![None; n],
            holding: vec![false; n],
        }
    }

    /// Returns (block, picked?) transitions.
    pub(super) fn update(&mut self, w: &WorldSnapshot) -> Vec<(usize, bool)> {
        let mut out = vec![];
        for (i, b) in w.blocks.iter().enumerate().take(self.holding.len()) {
            if b.grasped && !self.holding[i] {
                self.grasped[i] = Some(w.message_id);
                self.released[i] = None;
                out.push((i, true));
            } else if !b.grasped && self.holding[i] {
                self.released[i] = Some(w.message_id);
                out.push((i, false));
            }
            self.holding[i] = b.grasped;
        }
        out
    }
}

pub(super) fn score_world(w: &WorldSnapshot, n: usize) -> (Score, Vec<[f64; 3]>) {
    let stencil = table::stencil();
    let poses: Vec<scoring::BlockPose> = w
        .blocks
        .iter()
        .take(n)
        .map(|b| {
            let x = b.pose.rotation * Vector3::x();
            scoring::BlockPose {
                x: b.pose.translation.x,
                y: b.pose.translation.y,
                yaw: x.y.atan2(x.x),
                size: BLOCK_SIZE,
                on_table: !b.grasped,
            }
        })
        .collect();
    let sq = scoring::Stencil {
        outline: stencil.outline,
        squares: stencil.squares[..n].to_vec(),
    };
    let pos = w
        .blocks
        .iter()
        .take(n)
        .map(|b| b.pose.translation.vector.into())
        .collect();
    (scoring::score(&poses, &sq), pos)
}

/// `wiring` builds the controller exactly as `dgui run --engine fci` does
/// (`cli::wiring::production`).
pub fn run_session(o: &SessionOptions, wiring: Wiring) -> anyhow::Result<SessionResult> {
    anyhow::ensure!(
        (1..=8).contains(&o.blocks),
        "--blocks must be 1..=8 (the stencil has 8 squares)"
    );
    anyhow::ensure!(
        o.fault.is_none(),
        "fault injection needs the virtual clock (--clock virtual)"
    );
    let dir = std::env::temp_dir().join(format!(
        "dgui-ycb-{}-{}-{}",
        std::process::id(),
        o.robot,
        o.seed
    ));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let r = run_in(o, &dir, wiring);
    let _ = std::fs::remove_dir_all(&dir);
    r
}

fn run_in(
    o: &SessionOptions,
    dir: &std::path::Path,
    wiring: Wiring,
) -> anyhow::Result<SessionResult> {
    let cam = CameraModel::tobii_g2_1080p().scaled_to(o.width, o.height);
    let generated = config_gen::write_for(
        dir,
        o.robot,
        o.glasses,
        &cam,
        &super::env_card::layout_text(o.env_card),
        o.arm,
    )?;
    if let Some(broker) = &o.mqtt {
        config_gen::append_mqtt(&generated.config, broker)?;
    }
    config_gen::append_user_gaze(&generated.config, &o.robust)?;
    if o.glasses_kind == crate::gaze::kind::GlassesKind::Neon {
        super::neon_glasses::configure(&generated.config)?;
    }
    let mut loaded = config::load(&generated.config)
        .map_err(|e| anyhow::anyhow!("generated configuration refused:\n{e}"))?;
    if let Some(a) = o.web {
        loaded.config.web = crate::config::web::WebConfig::open_on(a);
    }
    let iface = Interface::load(&generated.layout)
        .map_err(|e| anyhow::anyhow!("{}", e.into_messages().join("\n")))?;
    // The user was trained on the same dwell profile the controller runs with.
    let mut profile = crate::exec::vision_hook::profile(&loaded.config);
    profile.gaze = o.robust;
    let stencil = table::stencil();
    let squares: Vec<[f64; 2]> = stencil.squares[..o.blocks]
        .iter()
        .map(|s| [s.cx, s.cy])
        .collect();

    let sim = Arc::new(
        SimPanda::spawn(SimConfig {
            listen: o.robot,
            table_z: TABLE_Z,
            blocks: table::start_row(o.blocks),
            initial_q: START_Q,
            server_version: o.arm.default_fci_version(),
            // The robot keeps its 1 kHz on its own controller; on a shared machine the
            // simulator needs the priority to stay the hardware it stands in for.
            fifo_priority: Some(85),
            ..SimConfig::default()
        })
        .with_context(|| format!("simulated Panda on {}", o.robot))?,
    );
    let shared = Arc::new(UserShared::default());
    let user = SyntheticUser::new(UserSetup {
        sim: sim.clone(),
        iface: iface.clone(),
        profile,
        cam: cam.clone(),
        params: o.user,
        seed: o.seed,
        squares,
        shared: shared.clone(),
    })?;
    let camera = SceneCamera::new(CameraSetup {
        sim: sim.clone(),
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
    let glasses = match o.glasses_kind {
        crate::gaze::kind::GlassesKind::Tobii => Glasses::Tobii(
            SimGlasses::spawn(
                SimGlassesConfig {
                    listen: o.glasses,
                    video: SimVideo::Mpegts,
                    width: o.width as i32,
                    height: o.height as i32,
                    fps: o.fps,
                    ..SimGlassesConfig::default()
                },
                Box::new(camera),
                Box::new(user),
            )
            .with_context(|| format!("simulated glasses on {}", o.glasses))?,
        ),
        crate::gaze::kind::GlassesKind::Neon => Glasses::Neon(
            super::neon_glasses::spawn(o, Box::new(camera), Box::new(user))
                .with_context(|| format!("simulated Neon on {}", o.glasses))?,
        ),
    };

    let (engine, hooks) = wiring(Box::new(crate::exec::fci_link::FciFactory), None);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(None);
    let ctl = std::thread::Builder::new()
        .name("ycb-controller".into())
        .spawn(move || run(loaded, engine, hooks, stop_rx, RunOptions::default()))?;

    let result = watch_session(o, &sim, &glasses, &shared, &ctl, &generated.control_socket);
    let _ = stop_tx.send(Some(libc::SIGTERM));
    let ctl_result = ctl.join();
    glasses.shutdown();
    let mut result = result?;
    result.environment = super::env_card::presses(&shared, None);
    match ctl_result {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => tracing::warn!("controller ended with: {e:#}"),
        Err(_) => anyhow::bail!("controller thread panicked"),
    }
    if let Ok(s) = Arc::try_unwrap(sim) {
        s.shutdown();
    }
    Ok(result)
}

fn watch_session(
    o: &SessionOptions,
    sim: &SimHandle,
    glasses: &Glasses,
    shared: &UserShared,
    ctl: &std::thread::JoinHandle<anyhow::Result<std::process::ExitCode>>,
    control_socket: &std::path::Path,
) -> anyhow::Result<SessionResult> {
    let n = o.blocks;
    // Wait for the controller: robot connected, glasses streaming to it.
    let up_by = monotonic_now() + Duration::from_secs(40).into();
    loop {
        anyhow::ensure!(!ctl.is_finished(), "the controller stopped during start-up");
        let (gaze_up, video_up) = glasses.streaming();
        let w = sim.world();
        if gaze_up && video_up && w.robot_client.is_some() {
            break;
        }
        anyhow::ensure!(
            monotonic_now() < up_by,
            "the controller did not come up within 40 s (robot client {:?}, glasses gaze/video streaming {gaze_up}/{video_up})",
            w.robot_client,
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // Let the video reach the pipeline before the user starts.
    std::thread::sleep(Duration::from_millis(1500));
    let w0 = sim.world();
    let t0 = w0.message_id;
    shared.go.store(true, Ordering::Release);
    let secs = |ms: u64| ms.saturating_sub(t0) as f64 * 1e-3;
    if o.progress {
        say!(
            o,
            "session started (seed {}, {} blocks, {}x{} scene video, real time: the FCI link runs at 1 kHz wall clock)",
            o.seed, n, o.width, o.height
        );
    }
    let mut tl = Timeline::new(n);
    let mut last_release = t0;
    let deadline = monotonic_now() + Duration::from_secs_f64(o.timeout_s).into();
    let (mut rearms, mut gave_up) = (0, 0);
    let mut reflexes = Vec::new();
    let mut reflexes_seen = w0.link.reflexes;
    let mut timed_out = false;
    let mut pick_start = vec![t0; n];
    loop {
        let w = sim.world();
        if w.link.reflexes != reflexes_seen {
            reflexes_seen = w.link.reflexes;
            let what = ErrorMask(w.link.last_reflex).to_string();
            if o.progress {
                say!(o, "  robot: REFLEX at {:.1} s: {what}", secs(w.message_id));
            }
            reflexes.push(what);
        }
        for (i, picked) in tl.update(&w) {
            let t = secs(w.message_id);
            if picked {
                pick_start[i] = last_release;
                if o.progress {
                    say!(
                        o,
                        "  block {}/{n}  picked   at {t:7.1} s  (pick {:.1} s)",
                        i + 1,
                        (w.message_id - last_release) as f64 * 1e-3
                    );
                }
            } else {
                last_release = w.message_id;
                if o.progress {
                    let g = tl.grasped[i].unwrap_or(w.message_id);
                    say!(
                        o,
                        "  block {}/{n}  released at {t:7.1} s  (place {:.1} s)",
                        i + 1,
                        (w.message_id - g) as f64 * 1e-3
                    );
                }
            }
        }
        let events: Vec<_> =
            std::mem::take(&mut *shared.events.lock().unwrap_or_else(|e| e.into_inner()));
        for (e, _) in events {
            match e {
                Event::Rearm { .. } => {
                    rearms += 1;
                    if o.progress {
                        say!(o, "  user: the arm does not respond; re-arming (ARM dwell)");
                    }
                }
                // As `dgui ctl recalibrate` asks it: the user (or a carer at their word)
                // over the controller's control socket.
                Event::Recalibrate { .. } => {
                    let reply = ask_control(control_socket, "recalibrate");
                    if o.progress {
                        say!(o, "  user: asks for a recalibration: {reply}");
                    }
                }
                Event::Unwanted { what, .. } => {
                    if o.progress {
                        say!(o, "  user: the robot did not do as asked ({what})");
                    }
                }
                Event::GaveUp { block, why, .. } => {
                    gave_up += 1;
                    if o.progress {
                        say!(o, "  user: gave up block {} ({why})", block + 1);
                    }
                }
                Event::Step { step, t } => {
                    if o.verbose {
                        let p = w.hand_tcp.translation.vector;
                        say!(
                            o,
                            "    [{t:6.1} s] {} {}  tcp ({:.3}, {:.3}, {:.3}) width {:.3}{}",
                            step.block()
                                .map_or(String::new(), |b| format!("block {}:", b + 1)),
                            step.name(),
                            p.x,
                            p.y,
                            p.z,
                            w.gripper_width,
                            step.block()
                                .and_then(|b| w.blocks.get(b))
                                .map_or(String::new(), |b| {
                                    let c = b.pose.translation.vector;
                                    format!("  block ({:.3}, {:.3}, {:.3})", c.x, c.y, c.z)
                                })
                        );
                    }
                }
            }
        }
        if shared.done.load(Ordering::Acquire) {
            break;
        }
        if monotonic_now() > deadline {
            timed_out = true;
            if o.progress {
                // Why nothing moved, for whoever reads a failed run: the controller's
                // own account (mode, e-stop, links, gaze) at the moment it ended.
                say!(
                    o,
                    "  timed out; controller status: {}",
                    ask_control(control_socket, "status")
                );
            }
            break;
        }
        anyhow::ensure!(
            !ctl.is_finished(),
            "the controller stopped during the session"
        );
        anyhow::ensure!(sim.is_running(), "the simulated Panda stopped");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Let dropped blocks land before scoring.
    std::thread::sleep(Duration::from_millis(300));
    let w = sim.world();
    let link = w.link;
    tl.update(&w);
    let completed = shared.done.load(Ordering::Acquire);
    let end = if completed {
        last_release.max(t0)
    } else {
        w.message_id
    };
    Ok(session_result(
        o,
        &w,
        Watched {
            tl: &tl,
            pick_start: &pick_start,
            t0,
            end,
            completed,
            timed_out,
            rearms,
            gave_up,
            reflexes,
            missed_commands: link.missed_cycles - w0.link.missed_cycles,
            late_commands: link.late - w0.link.late,
            sim_paused_ms: link.skipped_ticks - w0.link.skipped_ticks,
        },
    ))
}

/// What a session's watcher saw, whichever clock the session ran on.
pub(super) struct Watched<'a> {
    pub tl: &'a Timeline,
    pub pick_start: &'a [u64],
    /// Robot ms when the user started, and when the session ended.
    pub t0: u64,
    pub end: u64,
    pub completed: bool,
    pub timed_out: bool,
    pub rearms: usize,
    pub gave_up: usize,
    pub reflexes: Vec<String>,
    pub missed_commands: u64,
    pub late_commands: u64,
    pub sim_paused_ms: u64,
}

/// The YCB form for the final world `w`: scores, per-block times, the link figures.
pub(super) fn session_result(o: &SessionOptions, w: &WorldSnapshot, s: Watched) -> SessionResult {
    let n = o.blocks;
    let (score, positions) = score_world(w, n);
    let secs = |ms: u64| ms.saturating_sub(s.t0) as f64 * 1e-3;
    let blocks: Vec<BlockResult> = (0..n)
        .map(|i| {
            let g = s.tl.grasped[i];
            let r = s.tl.released[i];
            let oc = score.outcomes[i];
            BlockResult {
                block: i + 1,
                picked_at_s: g.map(secs),
                placed_at_s: r.map(secs),
                pick_s: g.map(|g| g.saturating_sub(s.pick_start[i]) as f64 * 1e-3),
                place_s: match (g, r) {
                    (Some(g), Some(r)) => Some(r.saturating_sub(g) as f64 * 1e-3),
                    _ => None,
                },
                outcome: oc.label(),
                points: oc.points(),
                position: positions[i],
            }
        })
        .collect();
    let picks: Vec<f64> = blocks.iter().filter_map(|b| b.pick_s).collect();
    let places: Vec<f64> = blocks.iter().filter_map(|b| b.place_s).collect();
    SessionResult {
        seed: o.seed,
        score: score.total,
        max_score: 2 * n as i32,
        counts: OUTCOMES.map(|oc| score.count(oc)),
        total_s: secs(s.end),
        mean_pick_s: mean(&picks),
        mean_place_s: mean(&places),
        completed: s.completed,
        timed_out: s.timed_out,
        rearms: s.rearms,
        gave_up: s.gave_up,
        user: o.user,
        width: o.width,
        height: o.height,
        robot_reflexes: s.reflexes,
        missed_commands: s.missed_commands,
        late_commands: s.late_commands,
        sim_paused_ms: s.sim_paused_ms,
        environment: vec![],
        blocks,
    }
}

/// One request on the controller's control socket, its reply line (or why none came),
/// trimmed. Bounded: the watch loop must not stall on a controller that hangs.
fn ask_control(socket: &std::path::Path, line: &str) -> String {
    use std::io::{BufRead, Write};
    let ask = || -> std::io::Result<String> {
        let mut s = std::os::unix::net::UnixStream::connect(socket)?;
        s.set_read_timeout(Some(std::time::Duration::from_secs(2)))?;
        s.set_write_timeout(Some(std::time::Duration::from_secs(2)))?;
        s.write_all(format!("{line}\n").as_bytes())?;
        let mut reply = String::new();
        std::io::BufReader::new(&s).read_line(&mut reply)?;
        Ok(reply.trim().to_string())
    };
    ask().unwrap_or_else(|e| format!("control socket {}: {e}", socket.display()))
}
