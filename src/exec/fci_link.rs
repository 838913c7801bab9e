//! The executive's robot link over FCI: `FciClient` adapted to `runner::RobotLink`, with
//! a non-blocking recovery (see [`FciLink`]), and the factory that connects at start-up
//! (retrying with bounded back-off while keeping the heartbeat alive, so the service
//! reports "robot unreachable" instead of hanging). The connect starts no motion and
//! recovers no reflex: the RT loop does both, as the e-stop policy allows.

use std::net::{IpAddr, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use dgui_rt::estop_policy::Recovery;
use dgui_rt::executive::RobotInput;
use dgui_rt::fci::errors::ReflexClass;
use dgui_rt::fci::{
    AutomaticErrorRecovery, AutomaticErrorRecoveryStatus, Empty, Move, MoveControllerMode,
    MoveMotionGeneratorMode, MoveRequest, MoveStatus, RobotCommand, RobotMode,
    SetCollisionBehavior, SetterStatus,
};
use dgui_rt::health::Health;
use dgui_rt::kinematics::Joints;
use dgui_rt::runner::{LinkError as RtLinkError, RobotLink};
use dgui_rt::time::{Clock, Instant, MonotonicClock, SharedClock};

use super::engine::LinkFactory;
use crate::config::Config;
use dgui_rt::fci::SetCollisionBehaviorRequest;

use crate::config::CollisionConfig;
use crate::robot::error::LinkError;
use crate::robot::fci_client::{ConnectOptions, FciClient};

/// Generic over the client's clock like [`FciClient`] (it is the RT thread's link); plain
/// `FciLink` is on CLOCK_MONOTONIC.
///
/// Getting a motion back is a small state machine stepped by [`RobotLink::restore`], one
/// short call per RT pass: the requests (AutomaticErrorRecovery, SetCollisionBehavior,
/// Move) are sent without waiting, their responses are picked up while `recv` keeps
/// reading the robot's states, and only a reconnect blocks, each of its steps for at most
/// [`RECONNECT_STEP`].
pub struct FciLink<C: Clock = MonotonicClock> {
    client: FciClient<C>,
    collision: SetCollisionBehaviorRequest,
    /// SetCollisionBehavior was accepted on this connection (the robot keeps it).
    collision_set: bool,
    step: Step,
    /// Doubles per failed reconnect, from 50 ms up to 500 ms; the loop is not slept for
    /// it (there is no robot to answer), `recv` only waits out the link timeout.
    backoff: Duration,
    last_state: Instant,
    counters: RecoveryCounters,
}

/// Where the recovery stands.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Step {
    /// Nothing under way: the next `restore` looks at the newest state and decides.
    Decide,
    /// Nothing is sent before `at` (after a refusal, so a robot that keeps refusing is
    /// not asked at 1 kHz).
    Wait { at: Instant },
    /// The link is dead: reconnect at `at`.
    Reconnect { at: Instant },
    /// A request is outstanding since `since`.
    Awaiting { req: Req, id: u32, since: Instant },
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Req {
    Recovery,
    Collision,
    Move,
}

/// How the link's recoveries went, monotonic over its life.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct RecoveryCounters {
    /// AutomaticErrorRecovery requests sent.
    pub recoveries: u64,
    /// Motions started (the first one included).
    pub motions_started: u64,
    pub reconnect_attempts: u64,
    /// Requests given up on for want of a response (the link is then reconnected).
    pub unanswered: u64,
    /// Requests the robot refused (tried again after [`RETRY_AFTER`]).
    pub refused: u64,
}

/// Longest a single blocking step of a reconnect (TCP connect, Connect response, first
/// state) may take: three of them stay under the 100 ms the heartbeat is held to.
pub const RECONNECT_STEP: std::time::Duration = std::time::Duration::from_millis(30);
/// A link silent this long (and at least the link timeout) is reconnected: by then the
/// robot has given the motion up itself (it allows 20 lost commands), so the reconnect cuts
/// nothing short. A shorter silence latches link-loss but keeps the connection, so a motion
/// that outlived it is brought to rest by the executive's own stop.
pub const RECONNECT_SILENCE: dgui_rt::time::Duration = dgui_rt::time::Duration::from_millis(100);
/// A refused request is asked again after this long.
pub const RETRY_AFTER: dgui_rt::time::Duration = dgui_rt::time::Duration::from_millis(100);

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
    /// Connect and set up the link; the motion itself is started by the RT loop's first
    /// `restore` (after the executive has seen the robot's first state, so a reflex found
    /// at boot is recovered only as the e-stop policy allows).
    pub fn open(
        ip: IpAddr,
        opts: &ConnectOptions,
        collision: SetCollisionBehaviorRequest,
    ) -> Result<FciLink, LinkError> {
        FciLink::open_with_clock(ip, opts, collision, MonotonicClock)
    }
}

impl<C: Clock + Clone> FciLink<C> {
    /// [`FciLink::open`] with the client's timeouts and the recovery's deadlines on `clock`.
    pub fn open_with_clock(
        ip: IpAddr,
        opts: &ConnectOptions,
        collision: SetCollisionBehaviorRequest,
        clock: C,
    ) -> Result<FciLink<C>, LinkError> {
        FciLink::open_within(ip, opts, collision, clock, opts.response_timeout)
    }

    /// [`FciLink::open_with_clock`] with each blocking step of the connect bounded by
    /// `step`: the boot connect on the RT thread, which beats its heartbeat between tries.
    pub fn open_within(
        ip: IpAddr,
        opts: &ConnectOptions,
        collision: SetCollisionBehaviorRequest,
        clock: C,
        step: std::time::Duration,
    ) -> Result<FciLink<C>, LinkError> {
        let client = FciClient::connect_within(ip, opts, clock, step)?;
        let last_state = client.clock().now();
        Ok(FciLink {
            client,
            collision,
            collision_set: false,
            step: Step::Decide,
            backoff: Duration::from_millis(50),
            last_state,
            counters: RecoveryCounters::default(),
        })
    }

    pub fn client(&self) -> &FciClient<C> {
        &self.client
    }

    pub fn recovery_counters(&self) -> RecoveryCounters {
        self.counters
    }

    fn send<S: dgui_rt::fci::Service>(
        &mut self,
        req: Req,
        body: &S::Request,
        now: Instant,
    ) -> Result<Joints, RtLinkError> {
        match self.client.send_request::<S>(body) {
            Ok(id) => {
                self.step = Step::Awaiting {
                    req,
                    id,
                    since: now,
                };
                Err(RtLinkError::Pending)
            }
            Err(e) => self.dead(now, e),
        }
    }

    /// The connection is gone or unanswered: reconnect, now.
    fn dead(&mut self, now: Instant, e: LinkError) -> Result<Joints, RtLinkError> {
        self.step = Step::Reconnect { at: now };
        Err(map(e))
    }

    fn refused(&mut self, now: Instant) -> Result<Joints, RtLinkError> {
        self.counters.refused += 1;
        self.step = Step::Wait {
            at: now + RETRY_AFTER,
        };
        Err(RtLinkError::Pending)
    }

    /// The next request, from the newest state.
    fn decide(&mut self, recovery: Recovery, now: Instant) -> Result<Joints, RtLinkError> {
        let timeout: dgui_rt::time::Duration = self.client.options().state_timeout.into();
        let silent = now.saturating_since(self.last_state);
        if self.client.is_broken() || silent >= timeout.max(RECONNECT_SILENCE) {
            return self.dead(now, LinkError::Closed);
        }
        if silent >= timeout {
            // Quiet, but not long enough to be sure the robot has given the motion up: a
            // reconnect now could cut short a motion the executive can still bring to rest.
            return Err(RtLinkError::Pending);
        }
        let s = *self.client.state();
        if self.client.is_moving() {
            if s.robot_mode == RobotMode::Move as u8 {
                // Still streaming and the motion still runs: the error was transient.
                return Ok(s.dq);
            }
            // The robot has ended the motion; its final response is on the way.
            return Err(RtLinkError::Pending);
        }
        match s.robot_mode {
            m if m == RobotMode::Reflex as u8 => {
                // A collision waits for the person's reset (e-stop policy); until then the
                // motion stays stopped and the loop keeps reading states for that reset.
                if !recovery.allows(ReflexClass::classify(s.error_mask() | s.reflex_mask())) {
                    return Err(RtLinkError::Pending);
                }
                self.counters.recoveries += 1;
                self.send::<AutomaticErrorRecovery>(Req::Recovery, &Empty, now)
            }
            m if m == RobotMode::Idle as u8 => {
                if !self.collision_set {
                    let c = self.collision;
                    return self.send::<SetCollisionBehavior>(Req::Collision, &c, now);
                }
                self.send::<Move>(
                    Req::Move,
                    &MoveRequest::new(
                        MoveControllerMode::JointImpedance,
                        MoveMotionGeneratorMode::JointVelocity,
                    ),
                    now,
                )
            }
            // Recovering, user-stopped, guiding…: nothing to ask until the robot is idle.
            _ => Err(RtLinkError::Pending),
        }
    }

    fn reconnect(&mut self, now: Instant) -> Result<Joints, RtLinkError> {
        self.counters.reconnect_attempts += 1;
        match self.client.reconnect_within(RECONNECT_STEP) {
            Ok(()) => {
                self.collision_set = false;
                self.backoff = Duration::from_millis(50);
                self.last_state = self.client.clock().now();
                self.step = Step::Decide;
                Err(RtLinkError::Pending)
            }
            Err(e) => {
                self.step = Step::Reconnect {
                    at: now + self.backoff.into(),
                };
                self.backoff = (self.backoff * 2).min(Duration::from_millis(500));
                Err(map(e))
            }
        }
    }

    fn awaiting(
        &mut self,
        req: Req,
        id: u32,
        since: Instant,
        now: Instant,
    ) -> Result<Joints, RtLinkError> {
        let answered = match req {
            Req::Recovery => self
                .client
                .take_response::<AutomaticErrorRecovery>(id)
                .map(|r| r.map(|s| s == AutomaticErrorRecoveryStatus::Success)),
            Req::Collision => self
                .client
                .take_response::<SetCollisionBehavior>(id)
                .map(|r| r.map(|s| s == SetterStatus::Success)),
            Req::Move => self
                .client
                .take_response::<Move>(id)
                .map(|r| r.map(|s| s == MoveStatus::MotionStarted)),
        };
        match answered {
            Ok(Some(true)) => {
                self.step = Step::Decide;
                match req {
                    Req::Recovery => {
                        self.client.clear_ended_motion();
                        // Let the robot's next states show it idle before the next ask.
                        self.step = Step::Wait {
                            at: now + dgui_rt::time::Duration::from_millis(2),
                        };
                    }
                    Req::Collision => self.collision_set = true,
                    Req::Move => {
                        self.counters.motions_started += 1;
                        return Ok(self.client.state().dq);
                    }
                }
                Err(RtLinkError::Pending)
            }
            Ok(Some(false)) => self.refused(now),
            Ok(None)
                if now.saturating_since(since) > self.client.options().response_timeout.into() =>
            {
                self.counters.unanswered += 1;
                self.dead(now, LinkError::Closed)
            }
            Ok(None) => Err(RtLinkError::Pending),
            Err(e) => self.dead(now, e),
        }
    }
}

impl<C: Clock + Clone> RobotLink for FciLink<C> {
    fn recv(&mut self) -> Result<RobotInput, RtLinkError> {
        if let Step::Reconnect { at } = self.step {
            // Dead link: nothing to answer, so waiting here costs no command; bounded by
            // the link timeout so the loop beats and sees a stop request.
            let clock = self.client.clock();
            let until = at.min(clock.now() + self.client.options().state_timeout.into());
            clock.sleep_until(until);
            return Err(RtLinkError::Disconnected);
        }
        match self.client.recv_state() {
            Ok(s) => {
                let input = to_input(s);
                self.last_state = self.client.clock().now();
                Ok(input)
            }
            Err(e) => Err(map(e)),
        }
    }

    fn send(&mut self, message_id: u64, dq_c: &Joints) -> Result<(), RtLinkError> {
        self.client
            .send_command(&RobotCommand::joint_velocity(message_id, *dq_c))
            .map_err(map)?;
        // The motion runs (the Move answer was filed on the way in): nothing to recover.
        self.step = Step::Decide;
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RtLinkError> {
        self.client.finish_motion().map(|_| ()).map_err(map)
    }

    fn restore(&mut self, recovery: Recovery) -> Result<Joints, RtLinkError> {
        let now = self.client.clock().now();
        match self.step {
            Step::Decide => self.decide(recovery, now),
            Step::Wait { at } if now >= at => self.decide(recovery, now),
            Step::Wait { .. } => Err(RtLinkError::Pending),
            Step::Reconnect { at } if now >= at => self.reconnect(now),
            Step::Reconnect { .. } => Err(RtLinkError::Disconnected),
            Step::Awaiting { req, id, since } => self.awaiting(req, id, since, now),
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
        state_timeout: Duration::from_millis(cfg.robot.link_timeout_ms.max(2)),
        // Validated: only implemented versions reach here.
        version: dgui_rt::fci::ProtocolVersion::from_server_version(cfg.robot.fci_version)
            .unwrap_or(dgui_rt::fci::ProtocolVersion::CURRENT),
        ..ConnectOptions::default()
    };
    let mut backoff = Duration::from_millis(100);
    let mut last_log: Option<dgui_rt::time::Instant> = None;
    loop {
        if stop.load(Ordering::Acquire) {
            anyhow::bail!("stopped before the robot was reached");
        }
        let collision = collision_from_config(&cfg.robot.collision);
        health.beat();
        let opened = FciLink::open_within(ip, &opts, collision, clock.clone(), RECONNECT_STEP);
        health.beat();
        match opened {
            Ok(l) => {
                tracing::info!(
                    "robot {ip}: connected (FCI server version {}); the RT loop starts the motion",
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
