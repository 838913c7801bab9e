//! Scripted robot for deterministic protocol tests, in the spirit of libfranka's
//! `MockServer`: the test drives the robot side request by request — expect this
//! request, send that response, send this state datagram — while the client under test
//! runs in another thread. Nothing is clocked; every wait has a timeout.

use std::io::{self, ErrorKind, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::time::Duration;

use dgui_rt::time::monotonic_now;

use dgui_rt::fci::{
    self, CommandHeader, ConnectRequest, ConnectResponse, ConnectStatus, RobotCommand, RobotState,
    Service, COMMAND_PORT,
};

fn proto(e: impl std::fmt::Display) -> io::Error {
    io::Error::new(ErrorKind::InvalidData, e.to_string())
}

pub struct ScriptedRobot {
    listener: TcpListener,
    udp: UdpSocket,
    tcp: Option<TcpStream>,
    client_udp: Option<SocketAddr>,
    rx: Vec<u8>,
}

impl ScriptedRobot {
    /// Listens on TCP and UDP 1337 of `ip`.
    pub fn bind(ip: IpAddr) -> io::Result<ScriptedRobot> {
        let addr = SocketAddr::new(ip, COMMAND_PORT);
        Ok(ScriptedRobot {
            listener: TcpListener::bind(addr)?,
            udp: UdpSocket::bind(addr)?,
            tcp: None,
            client_udp: None,
            rx: Vec::new(),
        })
    }

    /// Waits for the client's TCP connection.
    pub fn accept(&mut self, timeout: Duration) -> io::Result<SocketAddr> {
        self.listener.set_nonblocking(true)?;
        let deadline = monotonic_now() + timeout.into();
        loop {
            match self.listener.accept() {
                Ok((s, peer)) => {
                    s.set_nonblocking(false)?;
                    s.set_nodelay(true)?;
                    self.tcp = Some(s);
                    return Ok(peer);
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    if monotonic_now() >= deadline {
                        return Err(io::Error::new(ErrorKind::TimedOut, "no client connected"));
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Reads the next whole request from the client.
    pub fn next_request(&mut self, timeout: Duration) -> io::Result<Vec<u8>> {
        let tcp = self
            .tcp
            .as_mut()
            .ok_or_else(|| io::Error::new(ErrorKind::NotConnected, "no client"))?;
        tcp.set_read_timeout(Some(timeout))?;
        loop {
            if let Some(n) = CommandHeader::frame_len(&self.rx).map_err(proto)? {
                if n <= self.rx.len() {
                    return Ok(self.rx.drain(..n).collect());
                }
            }
            let mut buf = [0u8; 4096];
            let n = tcp.read(&mut buf)?;
            if n == 0 {
                return Err(io::Error::new(ErrorKind::UnexpectedEof, "client closed"));
            }
            self.rx.extend_from_slice(&buf[..n]);
        }
    }

    /// Expects request `S` next; returns its command id and payload.
    pub fn expect<S: Service>(&mut self, timeout: Duration) -> io::Result<(u32, S::Request)> {
        let msg = self.next_request(timeout)?;
        let (h, req) = fci::decode_request::<S>(&msg).map_err(proto)?;
        Ok((h.command_id, req))
    }

    /// Sends a response to request `command_id`.
    pub fn reply<S: Service>(&mut self, command_id: u32, resp: &S::Response) -> io::Result<()> {
        let mut buf = [0u8; 512];
        let n = fci::encode_response::<S>(command_id, resp, &mut buf).map_err(proto)?;
        self.send_raw_tcp(&buf[..n])
    }

    pub fn send_raw_tcp(&mut self, bytes: &[u8]) -> io::Result<()> {
        let tcp = self
            .tcp
            .as_mut()
            .ok_or_else(|| io::Error::new(ErrorKind::NotConnected, "no client"))?;
        tcp.write_all(bytes)
    }

    /// Handles the Connect handshake: answers `status` with `version`, remembers the
    /// client's UDP port on success. Returns the request.
    pub fn handshake(
        &mut self,
        status: ConnectStatus,
        version: u16,
        timeout: Duration,
    ) -> io::Result<ConnectRequest> {
        let (id, req) = self.expect::<fci::Connect>(timeout)?;
        self.reply::<fci::Connect>(id, &ConnectResponse { status, version })?;
        if status == ConnectStatus::Success {
            let peer = self.tcp.as_ref().map(|t| t.peer_addr()).transpose()?;
            self.client_udp = peer.map(|p| SocketAddr::new(p.ip(), req.udp_port));
        }
        Ok(req)
    }

    pub fn client_udp(&self) -> Option<SocketAddr> {
        self.client_udp
    }

    /// Sends one state datagram to the client.
    pub fn send_state(&mut self, state: &RobotState) -> io::Result<()> {
        let mut buf = [0u8; RobotState::WIRE_LEN];
        state.encode(&mut buf).map_err(proto)?;
        self.send_raw_udp(&buf)
    }

    /// Sends arbitrary bytes to the client's UDP port (malformed-input tests).
    pub fn send_raw_udp(&mut self, bytes: &[u8]) -> io::Result<()> {
        let to = self
            .client_udp
            .ok_or_else(|| io::Error::new(ErrorKind::NotConnected, "no handshake yet"))?;
        self.udp.send_to(bytes, to).map(|_| ())
    }

    /// Waits for one command datagram from the client.
    pub fn recv_command(&mut self, timeout: Duration) -> io::Result<RobotCommand> {
        self.udp.set_read_timeout(Some(timeout))?;
        let mut buf = [0u8; 1024];
        let (n, _) = self.udp.recv_from(&mut buf)?;
        RobotCommand::decode(&buf[..n]).map_err(proto)
    }

    /// Closes the TCP connection (link-loss tests).
    pub fn disconnect(&mut self) {
        self.tcp = None;
        self.rx.clear();
    }
}
