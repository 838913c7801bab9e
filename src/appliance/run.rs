//! `dgui run`: the service's start-up and shutdown order.
//!
//! 1. (caller) signals blocked, config loaded and validated — nothing has connected yet;
//! 2. the control socket is bound (a second instance stops here, before touching the robot);
//! 3. the RT engine starts, before any runtime thread exists, so it can lock memory and take
//!    SCHED_FIFO for its own thread alone;
//! 4. a tokio runtime at normal priority runs the control socket, the vision/gripper hooks
//!    and the supervisor, which sends READY=1 once the RT heartbeat moves;
//! 5. on SIGTERM/SIGINT: STOPPING=1, hooks and control socket stop, then the RT loop is asked
//!    to bring the arm to rest and is joined — all within a bounded budget — exit 0.

use std::process::ExitCode;
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::health::Health;
use dgui_rt::time::{Clock, Instant, MonotonicClock, SharedClock};
use tokio::sync::watch;

use super::control::{ControlServer, ControlState};
use super::notify::{self, Notifier};
use super::supervisor::{Supervisor, SupervisorExit};
use super::watchdog_gate::GateSettings;
use crate::config::Loaded;
use crate::contract::engine::{CommandSink, RtEngine, RtHandle, COMMAND_QUEUE_DEPTH};
use crate::contract::service_hook::{HookContext, Hooks};
use crate::contract::vision_health::VisionHealth;

/// Exit status for a configuration the service refuses (sysexits EX_CONFIG); the unit's
/// `RestartPreventExitStatus=` keeps systemd from restarting into the same mistake.
pub const EXIT_CONFIG: u8 = 78;

#[derive(Clone)]
pub struct RunOptions {
    /// The RT heartbeat must move within this time after start.
    pub startup_timeout: Duration,
    /// Everything after the stop request — hooks, control socket, RT join — fits in this.
    pub stop_budget: Duration,
    pub rt_stale: Duration,
    pub vision_stale: Duration,
    pub status_every: Duration,
    /// The one clock of the service: the supervisor, the control socket and the stop
    /// budget read time on it. CLOCK_MONOTONIC unless a simulation or a test owns time.
    pub clock: SharedClock,
}

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("startup_timeout", &self.startup_timeout)
            .field("stop_budget", &self.stop_budget)
            .field("rt_stale", &self.rt_stale)
            .field("vision_stale", &self.vision_stale)
            .field("status_every", &self.status_every)
            .field("clock", &self.clock.now())
            .finish()
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            startup_timeout: Duration::from_secs(15),
            stop_budget: Duration::from_secs(4),
            rt_stale: Duration::from_millis(500),
            vision_stale: Duration::from_millis(2000),
            status_every: Duration::from_secs(1),
            clock: Arc::new(MonotonicClock),
        }
    }
}

#[derive(Debug, PartialEq, Eq)]
enum End {
    Signal(i32),
    Supervisor(SupervisorExit),
    Failed(String),
}

fn rt_dur(d: Duration) -> dgui_rt::time::Duration {
    dgui_rt::time::Duration::from_micros(d.as_micros() as u64)
}

pub fn run(
    loaded: Loaded,
    mut engine: Box<dyn RtEngine>,
    hooks: Hooks,
    signals: watch::Receiver<Option<i32>>,
    opts: RunOptions,
) -> anyhow::Result<ExitCode> {
    let cfg = Arc::new(loaded.config);
    for w in &loaded.warnings {
        tracing::warn!("{w}");
    }
    let notifier = match Notifier::from_env() {
        Ok(n) => n.map(Arc::new),
        Err(e) => {
            tracing::error!("NOTIFY_SOCKET unusable ({e}): systemd will not hear READY=1");
            None
        }
    };
    let ping = notify::watchdog_ping_period_from_env()
        .map_err(|e| anyhow::anyhow!("WATCHDOG_USEC/WATCHDOG_PID malformed: {e:?}"))?;
    let say = |s: &str| {
        if let Some(n) = &notifier {
            let _ = n.send(s);
        }
    };
    tracing::info!(
        "dgui run: engine {}, config {}, watchdog {}",
        engine.name(),
        loaded.file.display(),
        ping.map_or("off".to_string(), |p| format!(
            "ping every {} ms",
            p.as_millis()
        ))
    );
    // Before the engine: a second instance (socket answered) must not reach the robot.
    let control = ControlServer::bind(&cfg.control).map_err(|e| {
        say(&notify::status_assignment(&format!(
            "failed: control socket: {e}"
        )));
        anyhow::anyhow!("control socket {}: {e}", cfg.control.socket.display())
    })?;
    tracing::info!("control socket {}", control.path().display());
    let web = super::console::ConsoleServer::bind(&cfg.web).map_err(|e| {
        say(&notify::status_assignment(&format!("failed: {e:#}")));
        e
    })?;
    let console_feed = Arc::new(crate::contract::console_feed::ConsoleFeed::new(
        cfg.web.max_fps,
    ));
    say(&notify::status_assignment("starting the RT loop"));

    let health = Arc::new(Health::new());
    let vision = Arc::new(VisionHealth::new());
    let (cmd_tx, cmd_rx) = mpsc::sync_channel(COMMAND_QUEUE_DEPTH);
    let commands: Arc<dyn CommandSink> = Arc::new(cmd_tx);
    let debug = engine.debug();
    let rt = match engine.start(&cfg, health.clone(), cmd_rx) {
        Ok(h) => h,
        Err(e) => {
            say(&notify::status_assignment(&format!(
                "failed: RT engine did not start: {e:#}"
            )));
            return Err(e.context(format!("starting the {} RT engine", engine.name())));
        }
    };

    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("dgui-svc")
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            stop_rt(rt, opts.stop_budget);
            return Err(anyhow::anyhow!("tokio runtime: {e}"));
        }
    };
    let gate = GateSettings {
        rt_stale: rt_dur(opts.rt_stale),
        vision_stale: rt_dur(opts.vision_stale),
        ping_period: ping.map(rt_dur),
    };
    let t_stop = std::cell::Cell::new(None::<Instant>);
    let glasses_rest = super::glasses_rest::start(&cfg);
    let end = runtime.block_on(async {
        let (sd_tx, sd_rx) = watch::channel(false);
        let host = Arc::new(crate::contract::host_requests::HostRequests::default());
        let state = ControlState {
            health: health.clone(),
            vision: vision.clone(),
            commands: commands.clone(),
            host: host.clone(),
            debug,
            clock: opts.clock.clone(),
            glasses: glasses_rest.clone(),
        };
        let web_state = state.clone();
        let mut tasks = vec![(
            "control",
            tokio::spawn({
                let sd = sd_rx.clone();
                async move {
                    control.serve(state, sd).await;
                    Ok(())
                }
            }),
        )];
        let ctx = HookContext {
            config: cfg.clone(),
            health: health.clone(),
            vision: vision.clone(),
            commands: commands.clone(),
            host,
            console: console_feed.clone(),
            shutdown: sd_rx.clone(),
        };
        if let Some(web) = web {
            let parts = super::console::ConsoleParts {
                feed: console_feed.clone(),
                gripper_enabled: cfg.gripper.enabled,
            };
            let sd = sd_rx.clone();
            tasks.push((
                "web console",
                tokio::spawn(super::console::serve(web, web_state, parts, sd)),
            ));
        }
        let Hooks {
            vision: vision_hook,
            gripper,
            extra,
        } = hooks;
        if vision_hook.is_none() {
            tracing::warn!("no vision pipeline wired: marked idle, the watchdog does not watch it");
            vision.set_idle(true);
        }
        for h in vision_hook.into_iter().chain(gripper).chain(extra) {
            let name = h.name();
            tracing::info!("starting {name}");
            tasks.push((name, h.spawn(ctx.clone())));
        }

        let sup = Supervisor {
            notifier: notifier.clone(),
            health: health.clone(),
            vision: vision.clone(),
            gate,
            startup_timeout: opts.startup_timeout,
            status_every: opts.status_every,
            clock: opts.clock.clone(),
        };
        let mut sup_task = tokio::spawn(sup.run(sd_rx.clone()));

        let mut sig = signals.clone();
        let mut sup_done = false;
        let end = tokio::select! {
            s = sig.wait_for(|s| s.is_some()) => match s {
                Ok(v) => End::Signal(v.unwrap_or(0)),
                Err(_) => End::Failed("signal thread gone".into()),
            },
            e = &mut sup_task => {
                sup_done = true;
                match e {
                    Ok(x) => End::Supervisor(x),
                    Err(e) => End::Failed(format!("supervisor task: {e}")),
                }
            }
        };
        t_stop.set(Some(opts.clock.now()));
        say("STOPPING=1");
        say(&notify::status_assignment(&format!(
            "stopping: {}",
            describe(&end)
        )));
        match &end {
            End::Signal(s) => tracing::info!("{}: stopping", super::signals::name(*s)),
            other => tracing::error!("stopping: {}", describe(other)),
        }
        let _ = sd_tx.send(true);
        let hooks_budget = opts.stop_budget / 3;
        let wait_all = async {
            if !sup_done {
                let _ = sup_task.await;
            }
            for (name, t) in tasks {
                match t.await {
                    Ok(Ok(())) => {}
                    Ok(Err(e)) => tracing::warn!("{name} ended with: {e:#}"),
                    Err(e) => tracing::warn!("{name} task: {e}"),
                }
            }
        };
        let hooks_by = opts.clock.deadline(hooks_budget.into());
        let waited = super::clock_wait::timeout_at(&*opts.clock, hooks_by, wait_all).await;
        if waited.is_none() {
            tracing::warn!(
                "service tasks did not finish within {} ms",
                hooks_budget.as_millis()
            );
        }
        end
    });
    if t_stop.get().is_none() {
        t_stop.set(Some(opts.clock.now()));
        say("STOPPING=1");
    }
    let used = t_stop
        .get()
        .map_or(Duration::ZERO, |t| opts.clock.since(t).as_std());
    let rt_clean = stop_rt(rt, opts.stop_budget.saturating_sub(used));
    runtime.shutdown_timeout(Duration::from_millis(200));
    // A hook that missed its budget may still own a child (ffmpeg): none outlives us.
    let left = crate::sys::children::kill_service_children();
    if left > 0 {
        tracing::warn!("{left} child process(es) still running at exit: killed");
    }
    match (&end, rt_clean) {
        (End::Signal(_), true) => {
            tracing::info!("stopped");
            Ok(ExitCode::SUCCESS)
        }
        (End::Signal(_), false) => Ok(ExitCode::FAILURE),
        (other, _) => {
            tracing::error!("exiting: {}", describe(other));
            Ok(ExitCode::FAILURE)
        }
    }
}

fn describe(e: &End) -> String {
    match e {
        End::Signal(s) => format!("{} received", super::signals::name(*s)),
        End::Supervisor(SupervisorExit::StartupTimeout) => "the RT loop never started".into(),
        End::Supervisor(SupervisorExit::RtStopped) => "the RT loop stopped on its own".into(),
        End::Supervisor(SupervisorExit::Shutdown) => "shutdown".into(),
        End::Failed(m) => m.clone(),
    }
}

/// Stops and joins the RT thread within `budget`; false when it did not finish cleanly.
fn stop_rt(rt: Box<dyn RtHandle>, budget: Duration) -> bool {
    rt.request_stop();
    let (tx, rx) = mpsc::channel();
    let joiner = std::thread::Builder::new()
        .name("dgui-rt-join".into())
        .spawn(move || {
            let _ = tx.send(rt.join());
        });
    if joiner.is_err() {
        tracing::error!("could not spawn the RT joiner thread");
        return false;
    }
    match rx.recv_timeout(budget.max(Duration::from_millis(100))) {
        Ok(Ok(())) => true,
        Ok(Err(e)) => {
            tracing::error!("RT thread: {e:#}");
            false
        }
        Err(_) => {
            tracing::error!("RT thread did not stop within {} ms", budget.as_millis());
            false
        }
    }
}
