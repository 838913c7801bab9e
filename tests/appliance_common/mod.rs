//! Shared by the appliance integration tests: a scratch directory with a valid config, the
//! `dgui run` binary under the test-hook engine, a fake systemd notify socket that records
//! kernel receive timestamps, and a raw control-socket client.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixDatagram, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

mod site;
pub use site::*;

pub const DGUI: &str = env!("CARGO_BIN_EXE_dgui");
pub const REPO: &str = env!("CARGO_MANIFEST_DIR");

static SEQ: AtomicUsize = AtomicUsize::new(0);

/// A fresh directory under /tmp (short: Unix socket paths are limited to 107 bytes).
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Self {
        let n = SEQ.fetch_add(1, Ordering::Relaxed);
        let p = PathBuf::from(format!("/tmp/dgui-t-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Scratch(p)
    }
    pub fn path(&self, rel: &str) -> PathBuf {
        self.0.join(rel)
    }
    pub fn write(&self, rel: &str, text: &str) -> PathBuf {
        let p = self.path(rel);
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d).unwrap();
        }
        std::fs::write(&p, text).unwrap();
        p
    }
    /// The shipped config plus the files it references, with the site's values (the
    /// paper's robot address and cage) written in, control socket inside here.
    pub fn valid_config(&self) -> PathBuf {
        let fixture =
            |rel: &str| std::fs::read_to_string(Path::new(REPO).join("config").join(rel)).unwrap();
        self.write(
            "camera/tobii-g2-1080p.toml",
            &fixture("camera/tobii-g2-1080p.toml"),
        );
        self.write("layouts/default.toml", &fixture("layouts/default.toml"));
        self.write("profiles/default.toml", &fixture("profiles/default.toml"));
        let shipped = std::fs::read_to_string(Path::new(REPO).join("config/dgui.toml")).unwrap();
        let shipped = with_site_values(&shipped, PAPER_ROBOT);
        let sock = self.path("run/control");
        let text = shipped.replace(
            "socket = \"/run/dgui/control\"",
            &format!("socket = \"{}\"", sock.display()),
        );
        assert_ne!(text, shipped, "shipped config must name its control socket");
        self.write("dgui.toml", &text)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A bound datagram socket standing in for systemd's NOTIFY_SOCKET.
pub struct FakeSystemd {
    pub sock: UnixDatagram,
    pub path: PathBuf,
}

/// One notification and when the kernel queued it (immune to this thread's scheduling).
#[derive(Clone, Debug)]
pub struct Note {
    pub text: String,
    pub kernel_time: Duration,
}

impl FakeSystemd {
    pub fn bind(dir: &Scratch) -> Self {
        let path = dir.path("notify.sock");
        let sock = UnixDatagram::bind(&path).unwrap();
        let on: libc::c_int = 1;
        // SAFETY: valid fd and option buffer.
        let rc = unsafe {
            libc::setsockopt(
                sock.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_TIMESTAMPNS,
                &on as *const _ as *const libc::c_void,
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        assert_eq!(rc, 0);
        FakeSystemd { sock, path }
    }

    /// Next notification, or None after `timeout`.
    pub fn recv(&self, timeout: Duration) -> Option<Note> {
        self.sock
            .set_read_timeout(Some(timeout.max(Duration::from_millis(1))))
            .unwrap();
        let mut buf = [0u8; 4096];
        let mut cbuf = [0u64; 16];
        let mut iov = libc::iovec {
            iov_base: buf.as_mut_ptr() as *mut _,
            iov_len: buf.len(),
        };
        // SAFETY: msghdr points at live buffers for the duration of recvmsg.
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = cbuf.as_mut_ptr() as *mut _;
        msg.msg_controllen = std::mem::size_of_val(&cbuf) as _;
        let n = unsafe { libc::recvmsg(self.sock.as_raw_fd(), &mut msg, 0) };
        if n < 0 {
            return None;
        }
        let mut kernel_time = Duration::ZERO;
        // SAFETY: walking the control messages the kernel filled in.
        unsafe {
            let mut c = libc::CMSG_FIRSTHDR(&msg);
            while !c.is_null() {
                if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == libc::SCM_TIMESTAMPNS {
                    let ts = std::ptr::read_unaligned(libc::CMSG_DATA(c) as *const libc::timespec);
                    kernel_time = Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32);
                }
                c = libc::CMSG_NXTHDR(&msg, c);
            }
        }
        Some(Note {
            text: String::from_utf8_lossy(&buf[..n as usize]).into_owned(),
            kernel_time,
        })
    }

    /// Collects notifications until one satisfies `pred` (returned last) or `timeout` passes.
    pub fn until(
        &self,
        timeout: Duration,
        mut pred: impl FnMut(&str) -> bool,
    ) -> (Vec<Note>, bool) {
        let end = Instant::now() + timeout;
        let mut seen = Vec::new();
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.recv(left) {
                Some(n) => {
                    let hit = pred(&n.text);
                    seen.push(n);
                    if hit {
                        return (seen, true);
                    }
                }
                None => break,
            }
        }
        (seen, false)
    }
}

pub fn has(note: &str, assignment: &str) -> bool {
    note.lines().any(|l| l == assignment)
}

/// `dgui run --engine test-hook` under a fake systemd.
pub struct Service {
    pub child: Child,
    pub config: PathBuf,
    pub control: PathBuf,
    pub log: PathBuf,
}

impl Service {
    pub fn spawn(
        dir: &Scratch,
        sd: &FakeSystemd,
        watchdog_usec: u64,
        env: &[(&str, &str)],
    ) -> Self {
        let config = dir.valid_config();
        let mut cmd = Command::new(DGUI);
        cmd.args(["run", "--engine", "test-hook", "--config"])
            .arg(&config)
            .env("NOTIFY_SOCKET", &sd.path)
            .env("WATCHDOG_USEC", watchdog_usec.to_string())
            .env_remove("WATCHDOG_PID")
            .env_remove("JOURNAL_STREAM")
            .env_remove("DGUI_TEST_HOOK_START_STALLED")
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(dir.path("stderr.log"))
                    .unwrap(),
            );
        for (k, v) in env {
            cmd.env(k, v);
        }
        let child = cmd.spawn().unwrap();
        Service {
            child,
            config,
            control: dir.path("run/control"),
            log: dir.path("stderr.log"),
        }
    }

    pub fn ctl(&self, line: &str) -> String {
        control_request(&self.control, line)
    }

    pub fn signal(&self, sig: libc::c_int) {
        // SAFETY: plain kill(2) on our own child.
        assert_eq!(
            unsafe { libc::kill(self.child.id() as libc::pid_t, sig) },
            0
        );
    }

    /// Waits (bounded) for the process to exit.
    pub fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Some(s) = self.child.try_wait().unwrap() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// One raw request line → one reply line.
pub fn control_request(sock: &Path, line: &str) -> String {
    let mut s =
        UnixStream::connect(sock).unwrap_or_else(|e| panic!("connect {}: {e}", sock.display()));
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(format!("{line}\n").as_bytes()).unwrap();
    let mut r = String::new();
    BufReader::new(&s).read_line(&mut r).unwrap();
    r.trim_end().to_string()
}

pub fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("not JSON ({e}): {s}"))
}

/// Polls `cond` every 20 ms, at most `timeout`.
pub fn eventually(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    cond()
}
