//! Franka Hand client (protocol v3, TCP 1338 + UDP state). Blocking calls for a normal
//! thread or a `spawn_blocking` task: each command waits for its response, as libfranka's
//! `franka::Gripper` does; `start` + `wait` split that for callers that poll.

use std::io::ErrorKind;
use std::net::{IpAddr, SocketAddr, TcpStream, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::fci::gripper::{
    self, GraspEpsilon, GraspRequest, GripperCommand, GripperConnectRequest, GripperConnectStatus,
    GripperHeader, GripperMoveRequest, GripperService, GripperState, GripperStatus, GRIPPER_PORT,
    GRIPPER_VERSION,
};
use dgui_rt::fci::Empty;
use dgui_rt::time::{Clock, Instant, MonotonicClock, SharedClock};

use super::error::LinkError;
use super::framed::Framed;
use super::poll;

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum GripperError {
    Link(LinkError),
    /// The gripper refused our protocol version.
    IncompatibleVersion {
        server: u16,
        client: u16,
    },
    /// A command finished with a non-success status.
    Status {
        command: GripperCommand,
        status: GripperStatus,
    },
}

impl From<LinkError> for GripperError {
    fn from(e: LinkError) -> Self {
        GripperError::Link(e)
    }
}

impl core::fmt::Display for GripperError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GripperError::Link(e) => write!(f, "gripper {e}"),
            GripperError::IncompatibleVersion { server, client } => write!(
                f,
                "gripper speaks protocol version {server}, this client implements version {client}"
            ),
            GripperError::Status { command, status } => write!(f, "gripper {command}: {status}"),
        }
    }
}

impl std::error::Error for GripperError {}

#[derive(Copy, Clone, Debug)]
pub struct GripperOptions {
    pub port: u16,
    pub connect_timeout: Duration,
    /// Longest a command may take (homing takes seconds on the real hand).
    pub command_timeout: Duration,
    /// How long `read_state` waits for a datagram.
    pub state_timeout: Duration,
}

impl Default for GripperOptions {
    fn default() -> Self {
        GripperOptions {
            port: GRIPPER_PORT,
            connect_timeout: Duration::from_secs(3),
            command_timeout: Duration::from_secs(15),
            state_timeout: Duration::from_secs(1),
        }
    }
}

pub struct GripperClient {
    /// Command and state timeouts are kept on this clock (CLOCK_MONOTONIC unless built
    /// with [`GripperClient::connect_with_clock`]).
    clock: SharedClock,
    ip: IpAddr,
    opts: GripperOptions,
    tcp: Framed,
    udp: UdpSocket,
    next_id: u32,
    state: GripperState,
    have_state: bool,
    /// Responses that arrived while waiting for another command.
    done: Vec<(u32, GripperStatus)>,
    rx: [u8; 256],
    /// Datagrams that were not a gripper state, or came from elsewhere.
    pub malformed: u64,
}

impl GripperClient {
    pub fn connect(ip: IpAddr, opts: &GripperOptions) -> Result<GripperClient, GripperError> {
        Self::connect_with_clock(ip, opts, Arc::new(MonotonicClock))
    }

    /// [`GripperClient::connect`] with its timeouts on `clock`; the TCP connect itself is
    /// an OS timeout.
    pub fn connect_with_clock(
        ip: IpAddr,
        opts: &GripperOptions,
        clock: SharedClock,
    ) -> Result<GripperClient, GripperError> {
        let tcp = TcpStream::connect_timeout(&SocketAddr::new(ip, opts.port), opts.connect_timeout)
            .map_err(LinkError::io("TCP connect to gripper"))?;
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
        let mut c = GripperClient {
            clock,
            ip,
            opts: *opts,
            tcp: Framed::new(tcp, 4096, GripperHeader::frame_len)?,
            udp,
            next_id: 1,
            state: GripperState::default(),
            have_state: false,
            done: Vec::with_capacity(8),
            rx: [0u8; 256],
            malformed: 0,
        };
        let id = c.send::<gripper::Connect>(&GripperConnectRequest {
            version: GRIPPER_VERSION,
            udp_port,
        })?;
        let resp = c.wait_for::<gripper::Connect>(id, opts.command_timeout)?;
        if resp.status != GripperConnectStatus::Success || resp.version != GRIPPER_VERSION {
            return Err(GripperError::IncompatibleVersion {
                server: resp.version,
                client: GRIPPER_VERSION,
            });
        }
        c.read_state()?;
        Ok(c)
    }

    /// Closes and opens the fingers to calibrate `max_width`.
    pub fn homing(&mut self) -> Result<(), GripperError> {
        let id = self.start::<gripper::Homing>(&Empty)?;
        self.expect_success(GripperCommand::Homing, id)
    }

    /// Moves the fingers to `width` (m) at `speed` (m/s).
    pub fn move_to(&mut self, width: f64, speed: f64) -> Result<(), GripperError> {
        let id = self.start::<gripper::Move>(&GripperMoveRequest { width, speed })?;
        self.expect_success(GripperCommand::Move, id)
    }

    /// Grasps an object of `width` ± tolerance. `Ok(false)` when the fingers did not stop
    /// on an object within the tolerance (libfranka's `grasp` returning false).
    pub fn grasp(
        &mut self,
        width: f64,
        speed: f64,
        force: f64,
        epsilon_inner: f64,
        epsilon_outer: f64,
    ) -> Result<bool, GripperError> {
        let req = GraspRequest {
            width,
            epsilon: GraspEpsilon {
                inner: epsilon_inner,
                outer: epsilon_outer,
            },
            speed,
            force,
        };
        let id = self.start::<gripper::Grasp>(&req)?;
        match self.wait(id, self.opts.command_timeout)? {
            GripperStatus::Success => Ok(true),
            GripperStatus::Unsuccessful => Ok(false),
            status => Err(GripperError::Status {
                command: GripperCommand::Grasp,
                status,
            }),
        }
    }

    /// Stops a running move or grasp (that command then answers `Aborted`).
    pub fn stop(&mut self) -> Result<(), GripperError> {
        let id = self.start::<gripper::Stop>(&Empty)?;
        self.expect_success(GripperCommand::Stop, id)
    }

    /// Sends a command and returns its id without waiting; pair with [`Self::wait`].
    pub fn start<S: GripperService<Response = GripperStatus>>(
        &mut self,
        req: &S::Request,
    ) -> Result<u32, GripperError> {
        self.send::<S>(req)
    }

    /// Waits for the response to command `id`.
    pub fn wait(&mut self, id: u32, timeout: Duration) -> Result<GripperStatus, GripperError> {
        let deadline = self.clock.deadline(timeout.into());
        loop {
            if let Some(i) = self.done.iter().position(|(d, _)| *d == id) {
                return Ok(self.done.swap_remove(i).1);
            }
            self.pump(deadline, "gripper response")?;
        }
    }

    /// Waits at most `timeout` for the response to command `id`: `Ok(None)` if it has not
    /// come yet (the command still runs), so a caller can watch for a reason to stop it.
    pub fn try_wait(
        &mut self,
        id: u32,
        timeout: Duration,
    ) -> Result<Option<GripperStatus>, GripperError> {
        let deadline = self.clock.deadline(timeout.into());
        loop {
            if let Some(i) = self.done.iter().position(|(d, _)| *d == id) {
                return Ok(Some(self.done.swap_remove(i).1));
            }
            if self.clock.now() >= deadline {
                return Ok(None);
            }
            match self.pump(deadline, "gripper response") {
                Err(GripperError::Link(LinkError::Timeout { .. })) => {}
                r => r?,
            }
        }
    }

    /// Waits for the next state datagram and returns the newest one.
    pub fn read_state(&mut self) -> Result<GripperState, GripperError> {
        let deadline = self.clock.deadline(self.opts.state_timeout.into());
        loop {
            let wait = (deadline - self.clock.now()).as_std();
            let ready = poll::wait(&[self.udp.as_raw_fd()], wait)
                .map_err(LinkError::io("poll gripper UDP"))?;
            if ready.readable(0) && self.drain_udp()? {
                return Ok(self.state);
            }
            if self.clock.now() >= deadline {
                return Err(LinkError::Timeout {
                    what: "gripper state",
                    ms: self.opts.state_timeout.as_millis() as u64,
                }
                .into());
            }
        }
    }

    /// Newest state without waiting (drains what is queued).
    pub fn state(&mut self) -> Result<GripperState, GripperError> {
        self.drain_udp()?;
        Ok(self.state)
    }

    pub fn ip(&self) -> IpAddr {
        self.ip
    }

    fn expect_success(&mut self, command: GripperCommand, id: u32) -> Result<(), GripperError> {
        match self.wait(id, self.opts.command_timeout)? {
            GripperStatus::Success => Ok(()),
            status => Err(GripperError::Status { command, status }),
        }
    }

    fn send<S: GripperService>(&mut self, req: &S::Request) -> Result<u32, GripperError> {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        let mut buf = [0u8; 128];
        let n =
            gripper::encode_request::<S>(id, req, &mut buf).map_err(|err| LinkError::Protocol {
                what: "gripper request",
                err,
            })?;
        self.tcp
            .send(&buf[..n], self.opts.command_timeout, &*self.clock)?;
        Ok(id)
    }

    fn wait_for<S: GripperService>(
        &mut self,
        id: u32,
        timeout: Duration,
    ) -> Result<S::Response, GripperError> {
        let deadline = self.clock.deadline(timeout.into());
        loop {
            if let Some(len) = self.tcp.peek()? {
                let msg = self.tcp.message(len);
                let decoded = gripper::decode_response::<S>(msg);
                self.tcp.consume(len);
                match decoded {
                    Ok((h, r)) if h.command_id == id => return Ok(r),
                    Ok(_) => continue,
                    Err(err) => {
                        return Err(LinkError::Protocol {
                            what: "gripper response",
                            err,
                        }
                        .into())
                    }
                }
            }
            let now = self.clock.now();
            if now >= deadline {
                return Err(LinkError::Timeout {
                    what: "gripper response",
                    ms: timeout.as_millis() as u64,
                }
                .into());
            }
            poll::wait(&[self.tcp.fd()], (deadline - now).as_std())
                .map_err(LinkError::io("poll gripper TCP"))?;
            self.tcp.fill()?;
        }
    }

    /// Reads TCP responses (and UDP states) until something arrives or `deadline`.
    fn pump(&mut self, deadline: Instant, what: &'static str) -> Result<(), GripperError> {
        if let Some(len) = self.tcp.peek()? {
            let parsed = gripper::decode_status_response(self.tcp.message(len))
                .map(|(h, status)| (h.command_id, status));
            self.tcp.consume(len);
            match parsed {
                Ok((id, status)) => {
                    if self.done.len() >= 64 {
                        self.done.remove(0);
                    }
                    self.done.push((id, status));
                }
                Err(err) => {
                    return Err(LinkError::Protocol {
                        what: "gripper response",
                        err,
                    }
                    .into())
                }
            }
            return Ok(());
        }
        let now = self.clock.now();
        if now >= deadline {
            return Err(LinkError::Timeout {
                what,
                ms: self.opts.command_timeout.as_millis() as u64,
            }
            .into());
        }
        let ready = poll::wait(
            &[self.tcp.fd(), self.udp.as_raw_fd()],
            (deadline - now).as_std(),
        )
        .map_err(LinkError::io("poll gripper"))?;
        if ready.readable(1) {
            self.drain_udp()?;
        }
        if ready.readable(0) || ready.hangup(0) {
            self.tcp.fill()?;
        }
        Ok(())
    }

    fn drain_udp(&mut self) -> Result<bool, GripperError> {
        let mut got = false;
        loop {
            match self.udp.recv_from(&mut self.rx) {
                Ok((n, from)) => {
                    if from.ip() != self.ip {
                        self.malformed += 1;
                        continue;
                    }
                    match GripperState::decode(&self.rx[..n]) {
                        Ok(s) if !self.have_state || s.message_id > self.state.message_id => {
                            self.state = s;
                            self.have_state = true;
                            got = true;
                        }
                        Ok(_) => {}
                        Err(_) => self.malformed += 1,
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(got),
                Err(e)
                    if e.kind() == ErrorKind::Interrupted
                        || e.kind() == ErrorKind::ConnectionRefused => {}
                Err(e) => {
                    return Err(LinkError::Io {
                        op: "gripper UDP receive",
                        kind: e.kind(),
                    }
                    .into())
                }
            }
        }
    }
}
