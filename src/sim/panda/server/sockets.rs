//! The server's sockets and its TCP sessions: non-blocking, buffered both ways, so one
//! slow client never stalls the 1 kHz loop.

use super::*;

pub(in crate::sim::panda) struct Sockets {
    pub(super) robot_listener: TcpListener,
    pub(super) robot_udp: UdpSocket,
    pub(super) gripper_listener: TcpListener,
    pub(super) gripper_udp: UdpSocket,
}

fn bind_err(what: &str, addr: SocketAddr) -> impl FnOnce(io::Error) -> io::Error + '_ {
    move |e| {
        io::Error::new(
            e.kind(),
            format!("sim-robot: cannot bind {what} {addr}: {e}"),
        )
    }
}

impl Sockets {
    pub(in crate::sim::panda) fn bind(ip: IpAddr) -> io::Result<Sockets> {
        let robot = SocketAddr::new(ip, COMMAND_PORT);
        let gripper = SocketAddr::new(ip, GRIPPER_PORT);
        let s = Sockets {
            robot_listener: TcpListener::bind(robot).map_err(bind_err("robot TCP", robot))?,
            robot_udp: UdpSocket::bind(robot).map_err(bind_err("robot UDP", robot))?,
            gripper_listener: TcpListener::bind(gripper)
                .map_err(bind_err("gripper TCP", gripper))?,
            gripper_udp: UdpSocket::bind(gripper).map_err(bind_err("gripper UDP", gripper))?,
        };
        s.robot_listener.set_nonblocking(true)?;
        s.robot_udp.set_nonblocking(true)?;
        s.gripper_listener.set_nonblocking(true)?;
        s.gripper_udp.set_nonblocking(true)?;
        Ok(s)
    }
}

/// One TCP client (robot or gripper side).
pub(super) struct Session {
    pub(super) stream: TcpStream,
    pub(super) peer: SocketAddr,
    pub(super) rx: Vec<u8>,
    pub(super) tx: Vec<u8>,
    /// Where states go, once Connect succeeded.
    pub(super) udp_to: Option<SocketAddr>,
    pub(super) close_after_flush: bool,
    /// Gripper requests not answered yet.
    pub(super) pending: Vec<(u32, GripperCommand)>,
}

pub(super) enum ReadOutcome {
    Open,
    Closed,
}

impl Session {
    pub(super) fn new(stream: TcpStream, peer: SocketAddr) -> io::Result<Session> {
        stream.set_nonblocking(true)?;
        stream.set_nodelay(true)?;
        Ok(Session {
            stream,
            peer,
            rx: Vec::with_capacity(4096),
            tx: Vec::with_capacity(4096),
            udp_to: None,
            close_after_flush: false,
            pending: Vec::new(),
        })
    }

    pub(super) fn read(&mut self) -> ReadOutcome {
        let mut buf = [0u8; 4096];
        loop {
            match self.stream.read(&mut buf) {
                Ok(0) => return ReadOutcome::Closed,
                Ok(n) => self.rx.extend_from_slice(&buf[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => return ReadOutcome::Open,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => return ReadOutcome::Closed,
            }
        }
    }

    /// Writes what the socket takes; false if the peer is gone.
    pub(super) fn flush(&mut self) -> bool {
        while !self.tx.is_empty() {
            match self.stream.write(&self.tx) {
                Ok(0) => return false,
                Ok(n) => {
                    self.tx.drain(..n);
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return true,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => return false,
            }
        }
        true
    }

    pub(super) fn fd(&self) -> RawFd {
        self.stream.as_raw_fd()
    }
}
