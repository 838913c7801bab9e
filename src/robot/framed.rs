//! A non-blocking TCP stream cut into protocol messages by their header's `size` field.
//! The buffer is allocated once at connect; only a message larger than it (a model
//! library download) grows it, never the per-cycle path.

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::os::fd::{AsRawFd, RawFd};
use std::time::Duration;

use dgui_rt::fci::CodecError;
use dgui_rt::time::Clock;

use super::error::LinkError;
use super::poll;

/// Largest message we accept; anything bigger is a corrupt header.
const MAX_MESSAGE: usize = 64 << 20;

pub type FrameLen = fn(&[u8]) -> Result<Option<usize>, CodecError>;

pub struct Framed {
    stream: TcpStream,
    buf: Vec<u8>,
    len: usize,
    frame_len: FrameLen,
    eof: bool,
}

impl Framed {
    pub fn new(stream: TcpStream, capacity: usize, frame_len: FrameLen) -> Result<Self, LinkError> {
        stream
            .set_nonblocking(true)
            .map_err(LinkError::io("set TCP non-blocking"))?;
        stream
            .set_nodelay(true)
            .map_err(LinkError::io("set TCP_NODELAY"))?;
        Ok(Framed {
            stream,
            buf: vec![0; capacity],
            len: 0,
            frame_len,
            eof: false,
        })
    }

    pub fn fd(&self) -> RawFd {
        self.stream.as_raw_fd()
    }

    /// Reads what the kernel has, without blocking. EOF is reported once the buffered
    /// messages are consumed, so a final response before a close is not lost.
    pub fn fill(&mut self) -> Result<(), LinkError> {
        loop {
            if self.len == self.buf.len() {
                // Only when a single message is larger than the buffer.
                let want = match (self.frame_len)(&self.buf[..self.len]) {
                    Ok(Some(n)) if n <= MAX_MESSAGE => n.max(self.buf.len() * 2),
                    Ok(_) => self.buf.len() * 2,
                    Err(err) => {
                        return Err(LinkError::Protocol {
                            what: "TCP message header",
                            err,
                        })
                    }
                };
                if want > MAX_MESSAGE {
                    return Err(LinkError::Protocol {
                        what: "TCP message size",
                        err: CodecError::WrongLength {
                            expected: MAX_MESSAGE,
                            got: want,
                        },
                    });
                }
                self.buf.resize(want, 0);
            }
            match self.stream.read(&mut self.buf[self.len..]) {
                Ok(0) => {
                    self.eof = true;
                    return Ok(());
                }
                Ok(n) => self.len += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(()),
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => {
                    return Err(LinkError::Io {
                        op: "TCP read",
                        kind: e.kind(),
                    })
                }
            }
        }
    }

    /// Length of the complete message at the front of the buffer, if one is there.
    pub fn peek(&self) -> Result<Option<usize>, LinkError> {
        match (self.frame_len)(&self.buf[..self.len]) {
            Ok(Some(n)) if n > MAX_MESSAGE => Err(LinkError::Protocol {
                what: "TCP message size",
                err: CodecError::WrongLength {
                    expected: MAX_MESSAGE,
                    got: n,
                },
            }),
            Ok(Some(n)) if n <= self.len => Ok(Some(n)),
            Ok(_) if self.eof => Err(LinkError::Disconnected),
            Ok(_) => Ok(None),
            Err(err) => Err(LinkError::Protocol {
                what: "TCP message header",
                err,
            }),
        }
    }

    /// The first `n` buffered bytes (a message `peek` reported).
    pub fn message(&self, n: usize) -> &[u8] {
        &self.buf[..n.min(self.len)]
    }

    pub fn consume(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    /// Writes all of `bytes`, waiting for socket space up to `timeout` on `clock` (the
    /// caller's: the client that owns this stream keeps all its deadlines on one clock).
    pub fn send<C: Clock + ?Sized>(
        &mut self,
        bytes: &[u8],
        timeout: Duration,
        clock: &C,
    ) -> Result<(), LinkError> {
        let deadline = clock.deadline(timeout.into());
        let mut off = 0;
        while off < bytes.len() {
            match self.stream.write(&bytes[off..]) {
                Ok(0) => return Err(LinkError::Disconnected),
                Ok(n) => off += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    let now = clock.now();
                    if now >= deadline {
                        return Err(LinkError::Timeout {
                            what: "TCP send",
                            ms: timeout.as_millis() as u64,
                        });
                    }
                    poll::wait_writable(self.fd(), (deadline - now).as_std())
                        .map_err(LinkError::io("poll TCP"))?;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e)
                    if e.kind() == ErrorKind::BrokenPipe
                        || e.kind() == ErrorKind::ConnectionReset =>
                {
                    return Err(LinkError::Disconnected)
                }
                Err(e) => {
                    return Err(LinkError::Io {
                        op: "TCP write",
                        kind: e.kind(),
                    })
                }
            }
        }
        Ok(())
    }
}
