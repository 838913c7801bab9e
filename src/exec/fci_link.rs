//! The executive's robot link over FCI: `FciClient` adapted to `runner::RobotLink`, and
//! the factory that connects at start-up (retrying with bounded back-off while keeping the
//! heartbeat alive, so the service reports "robot unreachable" instead of hanging).

use std::net::{IpAddr, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use dgui_rt::estop_policy::Recovery;
use dgui_rt::executive::RobotInput;
use dgui_rt::fci::errors::ReflexClass;
use dgui_rt::fci::{MoveControllerMode, MoveMotionGeneratorMode, RobotCommand, RobotMode};
use dgui_rt::health::Health;
use dgui_rt::kinematics::Joints;
use dgui_rt::runner::{LinkError as RtLinkError, RobotLink};
use dgui_rt::time::{Clock, MonotonicClock, SharedClock};

use super::engine::LinkFactory;
use crate::config::Config;
use dgui_rt::fci::SetCollisionBehaviorRequest;

use crate::config::CollisionConfig;
use crate::robot::error::LinkError;
use crate::robot::fci_client::{ConnectOptions, FciClient};

/// Generic over the client's clock like [`FciClient`] (it is the RT thread's link); plain
/// `FciLink` is on CLOCK_MONOTONIC.
pub struct FciLink<C: Clock = MonotonicClock> {
    client: FciClient<C>,
    /// Back-off for `restore`, doubled per failure up to 200 ms: the RT loop beats its
    /// heartbeat between attempts, and the watchdog must keep seeing it (the service stays
    /// up and reports the lost robot instead of being restarted by systemd).
    backoff: Duration,
    collision: SetCollisionBehaviorRequest,
}

/// The robot's own collision reflex from `[robot.collision]`; the same thresholds for the
/// acceleration and nominal phases, so the limit does not depend on the motion phase.
pub fn collision_from_config(c: &CollisionConfig) -> SetCollisionBehaviorRequest {
    SetCollisionBehaviorRequest {
        lower_torque_thresholds_acceleration: c.torque_lower,
        upper_torque_thresholds_acceleration: c.torque_upper,
        lower_torque_thresholds_nominal: c.torque_lower,
        upper_torque_thresholds_nominal: c.torque_upper,
        lower_force_thresholds_acceleration: c.force_lower,
        upper_force_thresholds_acceleration: c.force_upper,
        lower_force_thresholds_nominal: c.force_lower,
        upper_force_thresholds_nominal: c.force_upper,
    }
}

fn to_input(s: &dgui_rt::fci::RobotState) -> RobotInput {
    RobotInput {
        message_id: s.message_id,
        q: s.q,
        dq_d: s.dq_d,
        ddq_d: s.ddq_d,
        f_ext: s.o_f_ext_hat_k,
        robot_mode: s.robot_mode,
        robot_error: s.errors.iter().any(|e| *e),
        reflex: ReflexClass::classify(s.error_mask() | s.reflex_mask()),
        success_rate: s.control_command_success_rate,
    }
}

fn map(e: LinkError) -> RtLinkError {
    match e {
        LinkError::MotionAborted { .. } | LinkError::NotMoving => RtLinkError::MotionAborted,
        LinkError::Timeout { .. } => RtLinkError::Timeout,
        _ => RtLinkError::Disconnected,
    }
}

impl FciLink {
    /// Connect, set the robot's own collision thresholds near our e-stop, start a
    /// joint-velocity motion.
    pub fn open(
        ip: IpAddr,
        opts: &ConnectOptions,
        collision: SetCollisionBehaviorRequest,
    ) -> Result<FciLink, LinkError> {
        FciLink::open_with_clock(ip, opts, collision, MonotonicClock)
    }
}

impl<C: Clock + Clone> FciLink<C> {
    /// [`FciLink::open`] with the client's timeouts and the restore back-off on `clock`.
    pub fn open_with_clock(
        ip: IpAddr,
        opts: &ConnectOptions,
        collision: SetCollisionBehaviorRequest,
        clock: C,
    ) -> Result<FciLink<C>, LinkError> {
        let client = FciClient::connect_with_clock(ip, opts, clock)?;
        let mut l = FciLink {
            client,
            backoff: Duration::from_millis(50),
            collision,
        };
        // At boot nothing is latched yet and the arm stays Disarmed until the user arms.
        l.prepare(Recovery::Any)?;
        Ok(l)
    }

    fn prepare(&mut self, recovery: Recovery) -> Result<(), LinkError> {
        let s = self.client.state();
        if s.robot_mode == RobotMode::Reflex as u8 {
            // A collision waits for the person's reset (e-stop policy); until then the
            // motion stays stopped and the loop keeps reading states for that reset.
            if !recovery.allows(ReflexClass::classify(s.error_mask() | s.reflex_mask())) {
                return Err(LinkError::NotMoving);
            }
            self.client.automatic_error_recovery()?;
        }
        self.client.set_collision_behavior(&self.collision)?;
        self.client.start_motion(
            MoveControllerMode::JointImpedance,
            MoveMotionGeneratorMode::JointVelocity,
        )?;
        Ok(())
    }

    pub fn client(&self) -> &FciClient<C> {
        &self.client
    }
}

impl<C: Clock + Clone> RobotLink for FciLink<C> {
    fn recv(&mut self) -> Result<RobotInput, RtLinkError> {
        self.client.recv_state().map(to_input).map_err(map)
    }

    fn send(&mut self, message_id: u64, dq_c: &Joints) -> Result<(), RtLinkError> {
        self.client
            .send_command(&RobotCommand::joint_velocity(message_id, *dq_c))
            .map_err(map)
    }

    fn finish(&mut self) -> Result<(), RtLinkError> {
        self.client.finish_motion().map(|_| ()).map_err(map)
    }

    fn restore(&mut self, recovery: Recovery) -> Result<Joints, RtLinkError> {
        self.client.clock().sleep(self.backoff.into());
        let r = (|| {
            let alive = self.client.recv_state().is_ok();
            if alive && self.client.is_moving() {
                // Still streaming and the motion still runs: the error was transient.
                return Ok(());
            }
            if !alive {
                self.client.reconnect()?;
            }
            self.prepare(recovery)
        })();
        match r {
            Ok(()) => {
                self.backoff = Duration::from_millis(50);
                Ok(self.client.state().dq)
            }
            Err(e) => {
                self.backoff = (self.backoff * 2).min(Duration::from_millis(200));
                Err(map(e))
            }
        }
    }
}

/// Connects the FCI link on CLOCK_MONOTONIC (the production factory);
/// [`FciFactory::with_clock`] makes one whose link and retry loop run on another clock.
pub struct FciFactory;

impl FciFactory {
    pub fn with_clock(clock: SharedClock) -> FciFactoryOn {
        FciFactoryOn { clock }
    }
}

/// [`FciFactory`] on a given clock.
pub struct FciFactoryOn {
    clock: SharedClock,
}

impl LinkFactory for FciFactory {
    fn name(&self) -> &'static str {
        "fci"
    }

    fn connect(
        &mut self,
        cfg: &Config,
        health: &Health,
        stop: &AtomicBool,
    ) -> anyhow::Result<Box<dyn RobotLink>> {
        connect_link(MonotonicClock, cfg, health, stop)
    }
}

impl LinkFactory for FciFactoryOn {
    fn name(&self) -> &'static str {
        "fci"
    }

    fn connect(
        &mut self,
        cfg: &Config,
        health: &Health,
        stop: &AtomicBool,
    ) -> anyhow::Result<Box<dyn RobotLink>> {
        connect_link(self.clock.clone(), cfg, health, stop)
    }
}

fn connect_link<C: Clock + Clone + 'static>(
    clock: C,
    cfg: &Config,
    health: &Health,
    stop: &AtomicBool,
) -> anyhow::Result<Box<dyn RobotLink>> {
    let ip = (cfg.robot.address.as_str(), 0)
        .to_socket_addrs()
        .with_context(|| format!("robot.address {:?}", cfg.robot.address))?
        .next()
        .context("robot.address resolves to nothing")?
        .ip();
    let opts = ConnectOptions {
        connect_timeout: Duration::from_millis(200),
        state_timeout: Duration::from_millis(cfg.robot.link_timeout_ms.max(2)),
        ..ConnectOptions::default()
    };
    let mut backoff = Duration::from_millis(100);
    let mut last_log: Option<dgui_rt::time::Instant> = None;
    loop {
        if stop.load(Ordering::Acquire) {
            anyhow::bail!("stopped before the robot was reached");
        }
        let collision = collision_from_config(&cfg.robot.collision);
        match FciLink::open_with_clock(ip, &opts, collision, clock.clone()) {
            Ok(l) => {
                tracing::info!(
                    "robot {ip}: connected (FCI server version {}), motion started",
                    l.client.server_version()
                );
                health.robot_link.store(true, Ordering::Release);
                return Ok(Box::new(l));
            }
            Err(e @ LinkError::IncompatibleVersion { .. }) => return Err(anyhow::anyhow!("{e}")),
            Err(e) => {
                let quiet = Duration::from_secs(10).into();
                if last_log.is_none_or(|t| clock.since(t) > quiet) {
                    tracing::warn!("robot {ip} unreachable ({e}); retrying");
                    last_log = Some(clock.now());
                }
            }
        }
        // Keep the watchdog fed while we wait: the loop is alive, the robot is not.
        let until = clock.deadline(backoff.into());
        while clock.now() < until {
            health.beat();
            clock.sleep(dgui_rt::time::Duration::from_millis(50));
        }
        backoff = (backoff * 2).min(Duration::from_secs(2));
    }
}
