//! Blocking FCI client for the RT thread: std sockets, no async runtime, no allocation
//! per cycle once connected (the state, the datagram buffers and the TCP buffer are
//! allocated in `connect`).
//!
//! Cycle: `recv_state()` → compute → `send_command()` echoing `state.message_id`.
//! Motion: `start_motion()` … `finish_motion()`, or `stop_move()`. After a reflex:
//! `automatic_error_recovery()`. After link loss: `reconnect()`.

use std::io::ErrorKind;
use std::net::{IpAddr, SocketAddr, TcpStream, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Duration;

use dgui_rt::time::{self as rtime, Clock, Instant, MonotonicClock};

use dgui_rt::fci::{
    self, AutomaticErrorRecoveryStatus, CommandHeader, Connect, ConnectRequest, ConnectStatus,
    Empty, MoveControllerMode, MoveMotionGeneratorMode, MoveRequest, MoveStatus, ProtocolVersion,
    RobotCommand, RobotMode, RobotState, Service, SetCollisionBehaviorRequest,
    SetJointImpedanceRequest, SetterStatus, StopMoveStatus,
};

use super::error::LinkError;
use super::framed::Framed;
use super::poll;

/// How to reach the robot and how long to wait for it.
#[derive(Copy, Clone, Debug)]
pub struct ConnectOptions {
    /// TCP command port (1337 on a real robot).
    pub port: u16,
    pub connect_timeout: Duration,
    /// How long `recv_state` waits before reporting `Timeout { what: "robot state" }`.
    pub state_timeout: Duration,
    /// How long a TCP request waits for its response.
    pub response_timeout: Duration,
    pub version: ProtocolVersion,
}

impl Default for ConnectOptions {
    fn default() -> Self {
        ConnectOptions {
            port: fci::COMMAND_PORT,
            connect_timeout: Duration::from_secs(3),
            state_timeout: Duration::from_millis(100),
            response_timeout: Duration::from_secs(5),
            version: ProtocolVersion::CURRENT,
        }
    }
}

/// Link health counters, monotonic over the client's life (kept across `reconnect`).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// States accepted (newer than the previous one).
    pub states: u64,
    /// Datagrams from the robot's address that did not decode as a RobotState.
    pub malformed: u64,
    /// Datagrams from any other address.
    pub foreign: u64,
    /// Valid states older than (or equal to) one already seen.
    pub stale: u64,
    /// Robot cycles between two returned states that the caller never saw (network
    /// loss or the caller being late and the newer state superseding them).
    pub lost_cycles: u64,
    pub commands_sent: u64,
    /// Commands the kernel would not take (socket buffer full).
    pub commands_dropped: u64,
    /// `recv_state` calls that timed out.
    pub timeouts: u64,
    /// TCP responses nobody was waiting for.
    pub unexpected_responses: u64,
    pub reconnects: u64,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Motion {
    Idle,
    Running { command_id: u32 },
    Ended { status: MoveStatus },
}

const RX_LEN: usize = 4096;

/// Generic over its [`Clock`] because it runs on the RT thread (no dynamic dispatch in the
/// cycle); `FciClient` on its own is the production client on CLOCK_MONOTONIC. Deadlines
/// and timeouts are read on the clock; the OS `poll` only waits for IO, and each wait is
/// the time the clock says is left.
pub struct FciClient<C: Clock = MonotonicClock> {
    clock: C,
    robot_ip: IpAddr,
    opts: ConnectOptions,
    tcp: Framed,
    udp: UdpSocket,
    server_version: u16,
    next_command_id: u32,
    state: RobotState,
    have_state: bool,
    last_returned_id: Option<u64>,
    robot_udp: Option<SocketAddr>,
    rx: Box<[u8; RX_LEN]>,
    cmd_buf: [u8; fci::MAX_COMMAND_LEN],
    /// A v10 response transcoded to its v5 form (see [`inbound`]).
    scratch: [u8; SCRATCH_LEN],
    last_command: RobotCommand,
    motion: Motion,
    broken: Option<LinkError>,
    counters: LinkCounters,
    /// The request sent by [`FciClient::send_request`] whose response is still owed
    /// (command, command id), and the response once it came: whoever reads the TCP
    /// stream first (`recv_state` on the RT cycle, or `take_response`) files it here.
    outstanding: Option<(u32, u32)>,
    answer: Option<Answer>,
}

/// One filed response, kept as bytes (responses to the requests sent without waiting
/// are a header and a status byte or two).
#[derive(Copy, Clone)]
struct Answer {
    command: u32,
    id: u32,
    len: usize,
    bytes: [u8; ANSWER_LEN],
}

const ANSWER_LEN: usize = 64;

/// Larger than any fixed-size v5 response (GetCartesianLimit's 166 bytes).
const SCRATCH_LEN: usize = 256;

/// The v5 form of one framed response: the bytes themselves at v5, at v10 their
/// transcoding into `scratch` (renumbered command, remapped status, padding dropped).
fn inbound<'a>(
    version: ProtocolVersion,
    msg: &'a [u8],
    scratch: &'a mut [u8; SCRATCH_LEN],
) -> Result<&'a [u8], fci::CodecError> {
    match version {
        ProtocolVersion::V5 => Ok(msg),
        ProtocolVersion::V10 => {
            let n = fci::v10::response_from_v10(msg, scratch)?;
            Ok(&scratch[..n])
        }
    }
}

impl FciClient {
    /// Connects to the robot at `ip`: TCP to the command port, a UDP socket on the same
    /// local address, the Connect handshake (version check), then waits for the first
    /// state so the robot's UDP address is known.
    pub fn connect(ip: IpAddr, opts: &ConnectOptions) -> Result<FciClient, LinkError> {
        FciClient::connect_with_clock(ip, opts, MonotonicClock)
    }
}

impl<C: Clock + Clone> FciClient<C> {
    /// [`FciClient::connect`] with the request, state and motion timeouts kept on `clock`
    /// (a simulation's or a test's). The TCP connect itself is an OS timeout.
    pub fn connect_with_clock(
        ip: IpAddr,
        opts: &ConnectOptions,
        clock: C,
    ) -> Result<FciClient<C>, LinkError> {
        let tcp = TcpStream::connect_timeout(&SocketAddr::new(ip, opts.port), opts.connect_timeout)
            .map_err(LinkError::io("TCP connect to robot"))?;
        let local = tcp
            .local_addr()
            .map_err(LinkError::io("TCP local address"))?;
        let udp =
            UdpSocket::bind(SocketAddr::new(local.ip(), 0)).map_err(LinkError::io("UDP bind"))?;
        udp.set_nonblocking(true)
            .map_err(LinkError::io("set UDP non-blocking"))?;
        let udp_port = udp
            .local_addr()
            .map_err(LinkError::io("UDP local address"))?
            .port();
        let mut client = FciClient {
            clock,
            robot_ip: ip,
            opts: *opts,
            tcp: Framed::new(tcp, 64 * 1024, CommandHeader::frame_len)?,
            udp,
            server_version: 0,
            next_command_id: 1,
            state: RobotState::default(),
            have_state: false,
            last_returned_id: None,
            robot_udp: None,
            rx: Box::new([0u8; RX_LEN]),
            cmd_buf: [0u8; fci::MAX_COMMAND_LEN],
            scratch: [0u8; SCRATCH_LEN],
            last_command: RobotCommand::default(),
            motion: Motion::Idle,
            broken: None,
            counters: LinkCounters::default(),
            outstanding: None,
            answer: None,
        };
        let client_version = opts.version.server_version();
        let resp = client.request::<Connect>(&ConnectRequest {
            version: client_version,
            udp_port,
        })?;
        client.server_version = resp.version;
        if resp.status != ConnectStatus::Success || resp.version != client_version {
            return Err(LinkError::IncompatibleVersion {
                server: resp.version,
                client: client_version,
            });
        }
        let saved = client.opts.state_timeout;
        client.opts.state_timeout = opts.response_timeout;
        let first = client.recv_state().map(|_| ());
        client.opts.state_timeout = saved;
        first?;
        Ok(client)
    }

    /// [`FciClient::connect_with_clock`] with each blocking step bounded by `step` as well
    /// (see [`FciClient::reconnect_within`]); the client keeps `opts` for later.
    pub fn connect_within(
        ip: IpAddr,
        opts: &ConnectOptions,
        clock: C,
        step: Duration,
    ) -> Result<FciClient<C>, LinkError> {
        let mut short = *opts;
        short.connect_timeout = short.connect_timeout.min(step);
        short.response_timeout = short.response_timeout.min(step);
        let mut c = FciClient::connect_with_clock(ip, &short, clock)?;
        c.opts = *opts;
        Ok(c)
    }

    /// Drops the old sockets and connects again with the same address and options. A
    /// motion that was running is gone; the robot stopped it.
    pub fn reconnect(&mut self) -> Result<(), LinkError> {
        self.reconnect_within(Duration::MAX)
    }

    /// [`FciClient::reconnect`] with each blocking step (TCP connect, Connect response,
    /// first state) bounded by `step` as well as by the options: the RT thread reconnects
    /// between heartbeats, so a robot that is slow to answer costs a retry, not the
    /// watchdog. The options themselves are kept for the new connection.
    pub fn reconnect_within(&mut self, step: Duration) -> Result<(), LinkError> {
        let mut fresh =
            FciClient::connect_within(self.robot_ip, &self.opts, self.clock.clone(), step)?;
        fresh.counters = self.counters;
        fresh.counters.reconnects += 1;
        *self = fresh;
        Ok(())
    }

    /// The link is closed after a fatal error (the TCP connection is gone or unusable):
    /// only a reconnect helps.
    pub fn is_broken(&self) -> bool {
        self.broken.is_some()
    }

    /// Waits up to `state_timeout` for the next state, drains the socket so the newest
    /// one wins, and returns it. Malformed, foreign and stale datagrams are counted and
    /// dropped. TCP responses (a motion ending) are processed on the way.
    pub fn recv_state(&mut self) -> Result<&RobotState, LinkError> {
        if let Some(e) = self.broken {
            return Err(e);
        }
        let timeout = self.opts.state_timeout;
        let deadline = self.clock.deadline(timeout.into());
        loop {
            let wait = self.left(deadline);
            let ready = poll::wait(&[self.udp.as_raw_fd(), self.tcp.fd()], wait)
                .map_err(LinkError::io("poll robot sockets"))?;
            if ready.readable(1) || ready.hangup(1) {
                self.service_tcp()?;
            }
            if ready.readable(0) && self.drain_udp()? {
                return Ok(&self.state);
            }
            if self.clock.now() >= deadline {
                self.counters.timeouts += 1;
                return Err(LinkError::Timeout {
                    what: "robot state",
                    ms: timeout.as_millis() as u64,
                });
            }
        }
    }

    /// Sends one command to the address the newest state came from. Fails with
    /// `MotionAborted` once the robot has ended the motion (e.g. a reflex), so the caller
    /// learns why; the state's `errors` / `reflex_reason` hold the details.
    pub fn send_command(&mut self, cmd: &RobotCommand) -> Result<(), LinkError> {
        if let Some(e) = self.broken {
            return Err(e);
        }
        match self.motion {
            Motion::Running { .. } => {}
            Motion::Ended { status } => {
                return Err(LinkError::MotionAborted {
                    status,
                    reflex: self.state.reflex_mask(),
                })
            }
            Motion::Idle => return Err(LinkError::NotMoving),
        }
        self.send_raw(cmd)
    }

    fn send_raw(&mut self, cmd: &RobotCommand) -> Result<(), LinkError> {
        let addr = self.robot_udp.ok_or(LinkError::NotMoving)?;
        let n = self
            .opts
            .version
            .encode_command(cmd, &mut self.cmd_buf)
            .map_err(|err| LinkError::Protocol {
                what: "command",
                err,
            })?;
        match self.udp.send_to(&self.cmd_buf[..n], addr) {
            Ok(_) => self.counters.commands_sent += 1,
            Err(e) if e.kind() == ErrorKind::WouldBlock => self.counters.commands_dropped += 1,
            Err(e) => {
                return Err(LinkError::Io {
                    op: "UDP send command",
                    kind: e.kind(),
                })
            }
        }
        self.last_command = *cmd;
        Ok(())
    }

    /// Starts a motion (for dgui: `JointImpedance` + `JointVelocity`). Returns once the
    /// robot answered `MotionStarted`; then send one command per state.
    pub fn start_motion(
        &mut self,
        controller: MoveControllerMode,
        generator: MoveMotionGeneratorMode,
    ) -> Result<(), LinkError> {
        if let Motion::Running { .. } = self.motion {
            return Err(LinkError::AlreadyMoving);
        }
        let id = self.next_command_id;
        let status = self.request::<fci::Move>(&MoveRequest::new(controller, generator))?;
        if status != MoveStatus::MotionStarted {
            return Err(LinkError::Rejected {
                command: fci::Command::Move,
                status: status.name(),
            });
        }
        self.motion = Motion::Running { command_id: id };
        self.last_command = RobotCommand::default();
        Ok(())
    }

    /// Ends the motion the libfranka way: repeat the last command with
    /// `motion_generation_finished` until the state reports the generator idle, then
    /// read the final Move response. The last command should already be at zero
    /// velocity, or the robot reflexes on the velocity step.
    pub fn finish_motion(&mut self) -> Result<MoveStatus, LinkError> {
        let deadline = self.clock.deadline(self.opts.response_timeout.into());
        if let Motion::Running { .. } = self.motion {
            let mut cmd = self.last_command;
            cmd.motion.motion_generation_finished = true;
            loop {
                cmd.message_id = self.state.message_id;
                self.send_raw(&cmd)?;
                let s = self.recv_state()?;
                let idle = s.motion_generator_mode == fci::MotionGeneratorMode::Idle as u8
                    || s.robot_mode != RobotMode::Move as u8;
                if idle || !matches!(self.motion, Motion::Running { .. }) {
                    break;
                }
                if self.clock.now() >= deadline {
                    return Err(LinkError::Timeout {
                        what: "motion to finish",
                        ms: self.ms(self.opts.response_timeout),
                    });
                }
            }
        }
        let status = self.wait_motion_end(deadline)?;
        self.motion = Motion::Idle;
        if status == MoveStatus::Success {
            Ok(status)
        } else {
            Err(LinkError::MotionAborted {
                status,
                reflex: self.state.reflex_mask(),
            })
        }
    }

    /// Asks the robot to stop the running motion (it decelerates itself) and waits for
    /// the motion's final response.
    pub fn stop_move(&mut self) -> Result<(), LinkError> {
        let status = self.request::<fci::StopMove>(&Empty)?;
        if status != StopMoveStatus::Success {
            return Err(LinkError::Rejected {
                command: fci::Command::StopMove,
                status: status.name(),
            });
        }
        if let Motion::Running { .. } = self.motion {
            let deadline = self.clock.deadline(self.opts.response_timeout.into());
            self.wait_motion_end(deadline)?;
        }
        self.motion = Motion::Idle;
        Ok(())
    }

    /// Clears a reflex (robot_mode Reflex → Idle). A new motion can then be started.
    pub fn automatic_error_recovery(&mut self) -> Result<(), LinkError> {
        let status = self.request::<fci::AutomaticErrorRecovery>(&Empty)?;
        if status != AutomaticErrorRecoveryStatus::Success {
            return Err(LinkError::Rejected {
                command: fci::Command::AutomaticErrorRecovery,
                status: status.name(),
            });
        }
        if !matches!(self.motion, Motion::Running { .. }) {
            self.motion = Motion::Idle;
        }
        Ok(())
    }

    /// Sets the robot's collision reflex thresholds; see
    /// [`super::collision::collision_behavior_near`] for the dgui values.
    pub fn set_collision_behavior(
        &mut self,
        req: &SetCollisionBehaviorRequest,
    ) -> Result<(), LinkError> {
        self.setter::<fci::SetCollisionBehavior>(req)
    }

    pub fn set_joint_impedance(&mut self, k_theta: [f64; 7]) -> Result<(), LinkError> {
        self.setter::<fci::SetJointImpedance>(&SetJointImpedanceRequest { k_theta })
    }

    /// Any setter command (SetEEToK, SetLoad, …): success or `Rejected` with the status.
    pub fn setter<S: Service<Response = SetterStatus>>(
        &mut self,
        req: &S::Request,
    ) -> Result<(), LinkError> {
        let status = self.request::<S>(req)?;
        if status != SetterStatus::Success {
            return Err(LinkError::Rejected {
                command: S::COMMAND,
                status: status.name(),
            });
        }
        Ok(())
    }

    /// Encodes `req` under the next command id (never 0: the robot reads 0 as "none").
    fn encode_next<S: Service>(
        &mut self,
        req: &S::Request,
        buf: &mut [u8; 512],
    ) -> Result<(u32, usize), LinkError> {
        let id = self.next_command_id;
        self.next_command_id = self.next_command_id.wrapping_add(1).max(1);
        let protocol = |err| LinkError::Protocol {
            what: "request",
            err,
        };
        let n = match self.opts.version {
            ProtocolVersion::V5 => fci::encode_request::<S>(id, req, buf).map_err(protocol)?,
            ProtocolVersion::V10 => {
                let mut v5 = [0u8; 512];
                let n = fci::encode_request::<S>(id, req, &mut v5).map_err(protocol)?;
                fci::v10::request_to_v10(&v5[..n], buf).map_err(protocol)?
            }
        };
        Ok((id, n))
    }

    /// Sends one request and blocks (up to `response_timeout`) for the response with the
    /// same command id. Other responses arriving meanwhile are routed (a motion ending).
    pub fn request<S: Service>(&mut self, req: &S::Request) -> Result<S::Response, LinkError> {
        if let Some(e) = self.broken {
            return Err(e);
        }
        let mut buf = [0u8; 512];
        let (id, n) = self.encode_next::<S>(req, &mut buf)?;
        let timeout = self.opts.response_timeout;
        self.tcp
            .send(&buf[..n], timeout, &self.clock)
            .map_err(|e| self.fail(e))?;
        let deadline = self.clock.deadline(timeout.into());
        loop {
            while let Some(len) = self.tcp.peek().map_err(|e| self.fail(e))? {
                let version = self.opts.version;
                let header = inbound(version, self.tcp.message(len), &mut self.scratch)
                    .and_then(CommandHeader::decode)
                    .map_err(|err| {
                        self.fail(LinkError::Protocol {
                            what: "response header",
                            err,
                        })
                    })?;
                if header.command == S::COMMAND as u32 && header.command_id == id {
                    let decoded = inbound(version, self.tcp.message(len), &mut self.scratch)
                        .and_then(fci::decode_response::<S>);
                    self.tcp.consume(len);
                    return decoded.map(|(_, r)| r).map_err(|err| {
                        self.fail(LinkError::Protocol {
                            what: "response",
                            err,
                        })
                    });
                }
                self.route(len)?;
            }
            let now = self.clock.now();
            if now >= deadline {
                return Err(LinkError::Timeout {
                    what: S::COMMAND.name(),
                    ms: self.ms(timeout),
                });
            }
            poll::wait(&[self.tcp.fd()], (deadline - now).as_std())
                .map_err(LinkError::io("poll TCP"))?;
            self.tcp.fill().map_err(|e| self.fail(e))?;
        }
    }

    /// Sends one request without waiting for its response, which [`recv_state`] files as
    /// it services the TCP stream and [`take_response`] hands out. One at a time: a second
    /// one replaces the first, whose response is then counted as unexpected. A `Move`
    /// answered `MotionStarted` starts the motion here, so its final response is routed
    /// like one from [`start_motion`].
    ///
    /// [`recv_state`]: FciClient::recv_state
    /// [`take_response`]: FciClient::take_response
    /// [`start_motion`]: FciClient::start_motion
    pub fn send_request<S: Service>(&mut self, req: &S::Request) -> Result<u32, LinkError> {
        if let Some(e) = self.broken {
            return Err(e);
        }
        if S::COMMAND == fci::Command::Move && self.is_moving() {
            return Err(LinkError::AlreadyMoving);
        }
        let mut buf = [0u8; 512];
        let (id, n) = self.encode_next::<S>(req, &mut buf)?;
        self.outstanding = Some((S::COMMAND as u32, id));
        self.answer = None;
        // A request is a few dozen bytes into an idle socket: the kernel takes it at once,
        // so this bound is only hit when the connection is already dead.
        let timeout = self.opts.response_timeout.min(Duration::from_millis(5));
        self.tcp
            .send(&buf[..n], timeout, &self.clock)
            .map_err(|e| self.fail(e))?;
        Ok(id)
    }

    /// The response to the request `id` sent by [`FciClient::send_request`], if it has
    /// come. Never blocks: reads what the kernel already has.
    pub fn take_response<S: Service>(&mut self, id: u32) -> Result<Option<S::Response>, LinkError> {
        if let Some(e) = self.broken {
            return Err(e);
        }
        self.service_tcp()?;
        match self.answer {
            Some(a) if a.command == S::COMMAND as u32 && a.id == id => {
                self.answer = None;
                fci::decode_response::<S>(&a.bytes[..a.len])
                    .map(|(_, r)| Some(r))
                    .map_err(|err| {
                        self.fail(LinkError::Protocol {
                            what: "response",
                            err,
                        })
                    })
            }
            _ => Ok(None),
        }
    }

    pub fn options(&self) -> &ConnectOptions {
        &self.opts
    }

    /// After a reflex was recovered the motion it ended is over: the next one may start.
    pub fn clear_ended_motion(&mut self) {
        if !self.is_moving() {
            self.motion = Motion::Idle;
        }
    }

    /// Newest state (valid after `connect`).
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// The robot's FCI server version from the Connect response.
    pub fn server_version(&self) -> u16 {
        self.server_version
    }

    pub fn robot_ip(&self) -> IpAddr {
        self.robot_ip
    }

    /// A motion is running (started and not yet ended by the robot).
    pub fn is_moving(&self) -> bool {
        matches!(self.motion, Motion::Running { .. })
    }

    /// Final status of a motion the robot ended on its own, until recovery or the next start.
    pub fn aborted_motion(&self) -> Option<MoveStatus> {
        match self.motion {
            Motion::Ended { status } => Some(status),
            _ => None,
        }
    }

    fn ms(&self, d: Duration) -> u64 {
        d.as_millis() as u64
    }

    /// What is left until `deadline` on the client's clock, as an OS wait.
    fn left(&self, deadline: Instant) -> Duration {
        rtime::Duration::as_std(deadline - self.clock.now())
    }

    /// The clock the client keeps its timeouts on.
    pub fn clock(&self) -> &C {
        &self.clock
    }

    fn fail(&mut self, e: LinkError) -> LinkError {
        if e.is_link_loss() {
            self.broken = Some(e);
        }
        e
    }

    fn service_tcp(&mut self) -> Result<(), LinkError> {
        self.tcp.fill().map_err(|e| self.fail(e))?;
        while let Some(len) = self.tcp.peek().map_err(|e| self.fail(e))? {
            self.route(len)?;
        }
        Ok(())
    }

    /// Handles a response nobody is blocked on: the final answer to the running Move.
    fn route(&mut self, len: usize) -> Result<(), LinkError> {
        let decoded = inbound(self.opts.version, self.tcp.message(len), &mut self.scratch);
        let (msg, header) = match decoded {
            Ok(m) => (
                m,
                CommandHeader::decode(m).map_err(|err| LinkError::Protocol {
                    what: "response header",
                    err,
                }),
            ),
            Err(err) => (
                &[][..],
                Err(LinkError::Protocol {
                    what: "response header",
                    err,
                }),
            ),
        };
        let move_status = match header {
            Ok(h) if h.command == fci::Command::Move as u32 => {
                fci::decode_response::<fci::Move>(msg)
                    .ok()
                    .map(|(h, s)| (h.command_id, s))
            }
            _ => None,
        };
        let filed = match (header, self.outstanding) {
            (Ok(h), Some((command, id)))
                if h.command == command && h.command_id == id && msg.len() <= ANSWER_LEN =>
            {
                let mut a = Answer {
                    command,
                    id,
                    len: msg.len(),
                    bytes: [0u8; ANSWER_LEN],
                };
                a.bytes[..msg.len()].copy_from_slice(msg);
                Some(a)
            }
            _ => None,
        };
        self.tcp.consume(len);
        let header = header.map_err(|e| self.fail(e))?;
        if let Some(a) = filed {
            self.outstanding = None;
            self.answer = Some(a);
            if let Some((id, MoveStatus::MotionStarted)) = move_status {
                self.motion = Motion::Running { command_id: id };
                self.last_command = RobotCommand::default();
            }
            return Ok(());
        }
        match (self.motion, move_status) {
            (Motion::Running { command_id }, Some((id, status)))
                if id == command_id && status.is_final() =>
            {
                self.motion = Motion::Ended { status };
            }
            _ => {
                let _ = header;
                self.counters.unexpected_responses += 1;
            }
        }
        Ok(())
    }

    fn wait_motion_end(&mut self, deadline: Instant) -> Result<MoveStatus, LinkError> {
        loop {
            if let Motion::Ended { status } = self.motion {
                return Ok(status);
            }
            if !matches!(self.motion, Motion::Running { .. }) {
                return Err(LinkError::NotMoving);
            }
            let now = self.clock.now();
            if now >= deadline {
                return Err(LinkError::Timeout {
                    what: "final Move response",
                    ms: self.ms(self.opts.response_timeout),
                });
            }
            // Keep the state fresh while waiting; the response comes over TCP.
            let ready = poll::wait(
                &[self.udp.as_raw_fd(), self.tcp.fd()],
                (deadline - now).as_std(),
            )
            .map_err(LinkError::io("poll robot sockets"))?;
            if ready.readable(1) || ready.hangup(1) {
                self.service_tcp()?;
            }
            if ready.readable(0) {
                self.drain_udp()?;
            }
        }
    }

    /// Reads every queued datagram; keeps the newest valid state. True if one was accepted.
    fn drain_udp(&mut self) -> Result<bool, LinkError> {
        let state_len = self.opts.version.state_len();
        let mut accepted = false;
        loop {
            let (n, from) = match self.udp.recv_from(&mut self.rx[..]) {
                Ok(r) => r,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                // An ICMP error for an earlier send; not this socket's problem.
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => {
                    return Err(LinkError::Io {
                        op: "UDP receive",
                        kind: e.kind(),
                    })
                }
            };
            if from.ip() != self.robot_ip {
                self.counters.foreign += 1;
                continue;
            }
            if n != state_len {
                self.counters.malformed += 1;
                continue;
            }
            let mut id_bytes = [0u8; 8];
            id_bytes.copy_from_slice(&self.rx[..8]);
            let id = u64::from_le_bytes(id_bytes);
            if self.have_state && id <= self.state.message_id {
                self.counters.stale += 1;
                continue;
            }
            match self
                .opts
                .version
                .decode_state_into(&mut self.state, &self.rx[..n])
            {
                Ok(()) => {
                    self.have_state = true;
                    self.robot_udp = Some(from);
                    accepted = true;
                }
                Err(_) => self.counters.malformed += 1,
            }
        }
        if accepted {
            self.counters.states += 1;
            let id = self.state.message_id;
            if let Some(prev) = self.last_returned_id {
                self.counters.lost_cycles += id.saturating_sub(prev).saturating_sub(1);
            }
            self.last_returned_id = Some(id);
        }
        Ok(accepted)
    }
}
