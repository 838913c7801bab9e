//! The real RT engine for `dgui run`: creates the RT thread first, locks it, then runs the
//! executive against a robot link (FCI, or the self-clocked loopback robot for dry runs)
//! until asked to stop. Everything crosses to the rest of the program through
//! preallocated queues and `Health` atomics.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

use anyhow::Context;
use dgui_rt::executive::{Executive, GripperOrder};
use dgui_rt::health::Health;
use dgui_rt::intent::{Action, Intent};
use dgui_rt::mode::Mode;
use dgui_rt::queue::{channel, ring, RingRx, Rx, Tx};
use dgui_rt::record::RECORD_SIZE;
use dgui_rt::runner::{self, RobotLink, RtGrant, RtIo, RtSettings, Telemetry};
use dgui_rt::settings::Settings;

use crate::config::Config;
use crate::contract::engine::{CommandRx, RtEngine, RtHandle};

pub const INTENT_QUEUE: usize = 64;
pub const GRIPPER_QUEUE: usize = 16;
pub const RECORD_QUEUE: usize = 4096;

/// Makes the robot link on the RT thread (blocking connect is allowed there: the robot
/// socket is the one IO the RT thread does). Must keep `health` beating while it waits.
/// Sets `Health::stopped` when dropped, so a panic on the RT thread still reports itself.
struct StoppedOnExit(Arc<Health>);

impl Drop for StoppedOnExit {
    fn drop(&mut self) {
        self.0.stopped.store(true, Ordering::Release);
    }
}

pub trait LinkFactory: Send {
    fn name(&self) -> &'static str;
    fn connect(
        &mut self,
        cfg: &Config,
        health: &Health,
        stop: &AtomicBool,
    ) -> anyhow::Result<Box<dyn RobotLink>>;
}

/// The ends of the queues that the non-RT side owns.
pub struct HostEnds {
    pub intents: Tx<Intent>,
    /// Profile switches: the new user's speed modes, boost and home.
    pub settings: Tx<Settings>,
    pub gripper: Rx<GripperOrder>,
    pub telemetry: RingRx<Telemetry, 1024>,
}

/// The queue ends the RT thread takes when the engine starts.
type RtEnds = (
    Rx<Intent>,
    Rx<Settings>,
    Tx<GripperOrder>,
    dgui_rt::queue::RingTx<Telemetry, 1024>,
);

pub struct ExecEngine {
    factory: Option<Box<dyn LinkFactory>>,
    rt_ends: Option<RtEnds>,
    record: Option<PathBuf>,
}

/// Builds an engine and the host-side queue ends (give `intents` to the vision hook,
/// `gripper` to the gripper hook, `telemetry` to whoever logs/reports).
pub fn engine(factory: Box<dyn LinkFactory>, record: Option<PathBuf>) -> (ExecEngine, HostEnds) {
    let (itx, irx) = channel::<Intent, INTENT_QUEUE>();
    let (stx, srx) = channel::<Settings, 4>();
    let (gtx, grx) = channel::<GripperOrder, GRIPPER_QUEUE>();
    let (ttx, trx) = ring::<Telemetry, 1024>();
    (
        ExecEngine {
            factory: Some(factory),
            rt_ends: Some((irx, srx, gtx, ttx)),
            record,
        },
        HostEnds {
            intents: itx,
            settings: stx,
            gripper: grx,
            telemetry: trx,
        },
    )
}

struct Handle {
    stop: Arc<AtomicBool>,
    rt: Option<JoinHandle<anyhow::Result<()>>>,
    forwarder: Option<JoinHandle<()>>,
    log: Option<JoinHandle<anyhow::Result<u64>>>,
    log_stop: Arc<AtomicBool>,
}

impl RtHandle for Handle {
    fn request_stop(&self) {
        self.stop.store(true, Ordering::Release);
    }
    fn join(mut self: Box<Self>) -> anyhow::Result<()> {
        let r = self
            .rt
            .take()
            .map(|t| {
                t.join()
                    .map_err(|_| anyhow::anyhow!("RT thread panicked"))?
            })
            .unwrap_or(Ok(()));
        // The RT thread is gone (finished, failed or panicked): nothing reads its action
        // queue, so the forwarder must leave too even if nobody asked for a stop — it
        // waits for that flag, and joining it without would hang.
        self.stop.store(true, Ordering::Release);
        if let Some(f) = self.forwarder.take() {
            let _ = f.join();
        }
        self.log_stop.store(true, Ordering::Release);
        if let Some(l) = self.log.take() {
            match l.join() {
                Ok(Ok(n)) => tracing::info!("session log: {n} records"),
                Ok(Err(e)) => tracing::error!("session log: {e:#}"),
                Err(_) => tracing::error!("session log writer panicked"),
            }
        }
        r
    }
}

fn report_grant(g: &RtGrant, s: &RtSettings) {
    if g.fifo {
        tracing::info!("RT thread: SCHED_FIFO priority {}", s.priority);
    } else {
        tracing::error!(
            "RT thread: SCHED_FIFO refused (errno {}): running on SCHED_OTHER — timing is NOT real-time \
             (grant CAP_SYS_NICE / LimitRTPRIO=)",
            g.fifo_errno
        );
    }
    if s.mlock && !g.mlocked {
        tracing::error!("RT thread: mlockall refused (errno {}): pages may fault in the loop (LimitMEMLOCK=infinity)", g.mlock_errno);
    }
    if s.cpu.is_some() && !g.pinned {
        tracing::warn!("RT thread: could not pin to CPU {:?}", s.cpu);
    }
}

impl RtEngine for ExecEngine {
    fn name(&self) -> &'static str {
        self.factory.as_ref().map(|f| f.name()).unwrap_or("exec")
    }

    fn start(
        &mut self,
        cfg: &Config,
        health: Arc<Health>,
        commands: CommandRx,
    ) -> anyhow::Result<Box<dyn RtHandle>> {
        let mut factory = self.factory.take().context("engine already started")?;
        let (irx, srx, gtx, ttx) = self.rt_ends.take().context("engine already started")?;
        let exec_cfg = crate::config::rt_map::exec_config(cfg);
        let stop = Arc::new(AtomicBool::new(false));
        let log_stop = Arc::new(AtomicBool::new(false));

        // Operator commands arrive on a std channel; a small normal-priority thread moves
        // them into a preallocated queue so the RT thread only ever touches its own queues.
        let (mut atx, arx) = channel::<Action, 16>();
        let fstop = stop.clone();
        let forwarder =
            std::thread::Builder::new()
                .name("dgui-cmd".into())
                .spawn(move || loop {
                    match commands.recv_timeout(std::time::Duration::from_millis(50)) {
                        Ok(a) => {
                            if !atx.push(a) {
                                tracing::error!(
                                    "operator command {a:?} dropped: RT action queue full"
                                );
                            }
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) => {
                            if fstop.load(Ordering::Acquire) {
                                break;
                            }
                        }
                        Err(mpsc::RecvTimeoutError::Disconnected) => break,
                    }
                })?;

        let (record, log) = match &self.record {
            Some(p) => {
                let (rtx, rrx) = channel::<[u8; RECORD_SIZE], RECORD_QUEUE>();
                let h = super::log::spawn_writer(p.clone(), &exec_cfg, rrx, log_stop.clone())?;
                tracing::info!("recording the session to {}", p.display());
                (Some(rtx), Some(h))
            }
            None => (None, None),
        };

        let settings = RtSettings {
            priority: cfg.rt.priority as i32,
            cpu: cfg.rt.cpu,
            mlock: cfg.rt.mlock,
            ..RtSettings::default()
        };
        let (grant_tx, grant_rx) = mpsc::channel();
        let cfg2 = cfg.clone();
        let h2 = health.clone();
        let s2 = stop.clone();
        // Created last: every other thread of the engine already exists, so none inherits FIFO.
        let rt = std::thread::Builder::new()
            .name("dgui-rt".into())
            .stack_size(1 << 20)
            .spawn(move || -> anyhow::Result<()> {
                // Whatever ends this thread — a return, an error, or a panic unwinding out
                // of the loop — the supervisor must see "RT loop stopped", not a stall.
                let _stopped = StoppedOnExit(h2.clone());
                let grant = runner::setup_current_thread(&settings);
                h2.fifo.store(grant.fifo, Ordering::Release);
                h2.mlocked.store(grant.mlocked, Ordering::Release);
                let _ = grant_tx.send(grant);
                let mut io = RtIo {
                    intents: irx,
                    actions: arx,
                    settings: srx,
                    gripper: gtx,
                    telemetry: ttx,
                    record,
                    health: h2.clone(),
                };
                let mut exec = Executive::new(exec_cfg);
                h2.set_mode(Mode::Disarmed);
                let result = (|| -> anyhow::Result<()> {
                    let mut link = factory.connect(&cfg2, &h2, &s2)?;
                    runner::run(link.as_mut(), &mut exec, &mut io, &s2);
                    Ok(())
                })();
                result
            })?;
        let grant = grant_rx
            .recv_timeout(std::time::Duration::from_secs(5))
            .context("RT thread did not start")?;
        report_grant(&grant, &settings);
        Ok(Box::new(Handle {
            stop,
            rt: Some(rt),
            forwarder: Some(forwarder),
            log,
            log_stop,
        }))
    }
}

/// The self-clocked loopback robot: the whole controller runs, nothing physical moves.
pub struct LoopbackFactory {
    pub start: dgui_rt::kinematics::Joints,
}

impl LinkFactory for LoopbackFactory {
    fn name(&self) -> &'static str {
        "loopback (dry run, no robot)"
    }
    fn connect(
        &mut self,
        _cfg: &Config,
        _h: &Health,
        _s: &AtomicBool,
    ) -> anyhow::Result<Box<dyn RobotLink>> {
        Ok(Box::new(runner::LoopbackLink::new(self.start)))
    }
}

/// How a caller builds the production controller (engine and hooks) around a robot link;
/// `cli::wiring::production` is the one real one. Layers above `exec` that run a
/// controller (the simulated session, the benches) are handed it rather than import it.
pub type Wiring = fn(
    Box<dyn LinkFactory>,
    Option<std::path::PathBuf>,
) -> (
    Box<dyn crate::contract::engine::RtEngine>,
    crate::contract::service_hook::Hooks,
);
