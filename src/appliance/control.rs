//! The local control interface (design §4.8): a Unix stream socket, mode 0660 and owned by
//! the service's group, answering `status`, `arm`, `disarm`, `pause`, `resume` and
//! `reset-estop` with one JSON line each. Commands go to the executive through a
//! `CommandSink`; nothing here changes a mode by itself.

use std::ffi::CString;
use std::io;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use dgui_rt::health::Health;
use dgui_rt::time::SharedClock;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::watch;

use super::snapshot::{Snapshot, StatusReply};
use crate::config::ControlConfig;
use crate::contract::engine::{CommandSink, DebugControl};
use crate::contract::vision_health::VisionHealth;
use dgui_wire::control::{self as proto, Request};

/// How long a command reply waits for the executive's mode to change.
const MODE_WAIT: Duration = Duration::from_millis(300);
/// Connections kept open at once. A new one is never refused or kept waiting for a slot:
/// past the cap the longest-idle client is closed instead, so idle or hostile local
/// processes cannot lock the caregiver out (`dgui ctl disarm` must always get through).
pub const MAX_CLIENTS: usize = 32;
/// A client that sends nothing between requests for this long is closed.
const IDLE: Duration = Duration::from_secs(30);
/// A started but unfinished request line must be completed within this long: a real client
/// writes its whole line at once.
const INCOMPLETE: Duration = Duration::from_secs(2);

/// One connection as the accept loop sees it: closed by aborting its task.
struct ClientSlot {
    task: tokio::task::JoinHandle<()>,
    /// True while a request is being answered; such a client is closed last.
    busy: Arc<std::sync::atomic::AtomicBool>,
}

/// The open connections, oldest first. Only the accept loop touches it.
#[derive(Default)]
struct Clients(std::collections::VecDeque<ClientSlot>);

impl Clients {
    /// Makes room for one more: forgets finished tasks, then closes the oldest idle client
    /// (or, if every one is mid-request, the oldest) while at the cap. Returns how many it
    /// closed.
    fn make_room(&mut self) -> usize {
        use std::sync::atomic::Ordering;
        self.0.retain(|c| !c.task.is_finished());
        let mut closed = 0;
        while self.0.len() >= MAX_CLIENTS {
            let i = self
                .0
                .iter()
                .position(|c| !c.busy.load(Ordering::Acquire))
                .unwrap_or(0);
            if let Some(c) = self.0.remove(i) {
                c.task.abort();
                closed += 1;
            }
        }
        closed
    }
}

#[derive(Clone)]
pub struct ControlState {
    pub health: Arc<Health>,
    pub vision: Arc<VisionHealth>,
    pub commands: Arc<dyn CommandSink>,
    pub host: Arc<crate::contract::host_requests::HostRequests>,
    pub debug: Option<Arc<dyn DebugControl>>,
    /// The idle timeout, the accept back-off and the wait for a mode change run on it.
    pub clock: SharedClock,
    /// The glasses' REST side (status, calibration); None when there is none.
    pub glasses: Option<Arc<crate::gaze::tobii_rest::monitor::RestMonitor>>,
}

/// The bound socket, before any runtime exists: `dgui run` binds it before starting the RT
/// engine, so a second instance stops here — before it connects to anything.
pub struct ControlServer {
    listener: std::os::unix::net::UnixListener,
    file: SocketFile,
}

/// Removes the socket file when the server goes away, served or not.
struct SocketFile(PathBuf);

impl Drop for SocketFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

impl ControlServer {
    /// Binds the socket. A stale socket file left by a crash is replaced; a live one
    /// (another instance answering) is an error.
    pub fn bind(cfg: &ControlConfig) -> io::Result<Self> {
        let path = cfg.socket.clone();
        if let Some(dir) = path.parent() {
            if !dir.exists() {
                std::fs::create_dir_all(dir)?;
                std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o750))?;
            }
        }
        if let Ok(meta) = std::fs::symlink_metadata(&path) {
            if !meta.file_type().is_socket() {
                return Err(io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    format!(
                        "{} exists and is not a socket; not removing it",
                        path.display()
                    ),
                ));
            }
            if std::os::unix::net::UnixStream::connect(&path).is_ok() {
                return Err(io::Error::new(
                    io::ErrorKind::AddrInUse,
                    format!("{} is answered by another running instance", path.display()),
                ));
            }
            std::fs::remove_file(&path)?;
        }
        let listener = std::os::unix::net::UnixListener::bind(&path)?;
        listener.set_nonblocking(true)?;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o660))?;
        if let Some(group) = &cfg.group {
            let gid = crate::config::unix_group::gid_of(group).ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::NotFound,
                    format!("group '{group}' does not exist"),
                )
            })?;
            chown_group(&path, gid)?;
        }
        Ok(ControlServer {
            listener,
            file: SocketFile(path),
        })
    }

    pub fn path(&self) -> &Path {
        &self.file.0
    }

    /// Serves (on a tokio runtime) until `shutdown` turns true, then removes the socket file.
    pub async fn serve(self, state: ControlState, mut shutdown: watch::Receiver<bool>) {
        let ControlServer {
            listener,
            file: _file,
        } = self;
        let listener = match UnixListener::from_std(listener) {
            Ok(l) => l,
            Err(e) => {
                tracing::error!("control socket: {e}");
                return;
            }
        };
        let mut clients = Clients::default();
        let mut evicted = 0u64;
        loop {
            tokio::select! {
                r = shutdown.changed() => {
                    if r.is_err() || *shutdown.borrow() {
                        break;
                    }
                }
                acc = listener.accept() => match acc {
                    Ok((stream, _)) => {
                        let n = clients.make_room();
                        if n > 0 {
                            evicted += n as u64;
                            // Power-of-two reporting: a flood logs a handful of lines.
                            if evicted.is_power_of_two() {
                                tracing::warn!(
                                    "control socket: {evicted} idle connection(s) closed so far to let new clients in ({MAX_CLIENTS} open at most)"
                                );
                            }
                        }
                        let busy = Arc::new(std::sync::atomic::AtomicBool::new(false));
                        let task = tokio::spawn(client(stream, state.clone(), shutdown.clone(), busy.clone()));
                        clients.0.push_back(ClientSlot { task, busy });
                    }
                    Err(e) => {
                        tracing::warn!("control socket accept: {e}");
                        let back_off = Duration::from_millis(100).into();
                        super::clock_wait::sleep(&*state.clock, back_off).await;
                    }
                },
            }
        }
    }
}

fn chown_group(path: &Path, gid: libc::gid_t) -> io::Result<()> {
    let c = CString::new(path.as_os_str().as_bytes())?;
    // SAFETY: valid NUL-terminated path; uid -1 keeps the owner.
    let rc = unsafe { libc::chown(c.as_ptr(), libc::uid_t::MAX, gid) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

async fn client(
    stream: UnixStream,
    state: ControlState,
    mut shutdown: watch::Receiver<bool>,
    busy: Arc<std::sync::atomic::AtomicBool>,
) {
    use std::sync::atomic::Ordering;
    let who = match stream.peer_cred() {
        Ok(c) => format!("uid {} pid {}", c.uid(), c.pid().unwrap_or(0)),
        Err(_) => "unknown peer".to_string(),
    };
    let (rd, mut wr) = stream.into_split();
    let mut rd = BufReader::new(rd);
    let mut line = String::new();
    loop {
        line.clear();
        // Wait for the first byte of a request (idle between requests is fine), then give
        // the rest of the line only a short time.
        let first = tokio::select! {
            _ = shutdown.changed() => return,
            b = super::clock_wait::timeout_at(&*state.clock, state.clock.deadline(IDLE.into()), rd.fill_buf()) => b,
        };
        match first {
            None | Some(Err(_)) => return,
            Some(Ok([])) => return,
            Some(Ok(_)) => {}
        }
        let mut limited = (&mut rd).take(proto::MAX_LINE as u64 + 1);
        let complete_by = state.clock.deadline(INCOMPLETE.into());
        let read = limited.read_line(&mut line);
        let next = tokio::select! {
            _ = shutdown.changed() => return,
            n = super::clock_wait::timeout_at(&*state.clock, complete_by, read) => n,
        };
        // A garbled or oversized request closes the connection after its error reply.
        let (reply, close) = match next {
            None | Some(Ok(0)) => return,
            Some(Err(_)) => (proto::error_reply("request is not UTF-8 text"), true),
            Some(Ok(_)) if !line.ends_with('\n') && line.len() > proto::MAX_LINE => (
                proto::error_reply(&format!("request longer than {} bytes", proto::MAX_LINE)),
                true,
            ),
            Some(Ok(_)) => {
                busy.store(true, Ordering::Release);
                let r = answer(&line, &state, &who).await;
                (r, false)
            }
        };
        let sent = wr.write_all(format!("{reply}\n").as_bytes()).await;
        busy.store(false, Ordering::Release);
        if sent.is_err() || close {
            return;
        }
    }
}

/// One request → one JSON reply line.
pub async fn answer(line: &str, state: &ControlState, who: &str) -> String {
    match proto::parse_request(line) {
        Err(e) => proto::error_reply(&e),
        Ok(Request::Status) => {
            let s = Snapshot::read(&state.health, &state.vision);
            let mut reply = StatusReply::new(&s);
            reply.glasses_rest = state.glasses.as_ref().map(|g| g.report());
            serde_json::to_string(&reply).unwrap_or_default()
        }
        Ok(Request::Calibrate) => match &state.glasses {
            None => proto::error_reply("this service has no glasses REST client"),
            Some(g) => {
                tracing::info!("control: calibrate from {who}");
                let g = g.clone();
                match tokio::task::spawn_blocking(move || g.calibrate()).await {
                    Ok(o) => super::glasses_rest::calibrate_reply(&o),
                    Err(e) => proto::error_reply(&format!("internal: {e}")),
                }
            }
        },
        Ok(Request::Command { name, action }) => {
            let before = state.health.mode();
            if let Err(e) = state.commands.send(action) {
                tracing::warn!("control: {name} from {who} not delivered: {}", e.message());
                return proto::error_reply(e.message());
            }
            tracing::info!("control: {name} from {who} (mode {})", before.name());
            let clock = &*state.clock;
            let deadline = clock.deadline(MODE_WAIT.into());
            let mut now_mode = state.health.mode();
            while now_mode == before && clock.now() < deadline {
                super::clock_wait::sleep(clock, Duration::from_millis(5).into()).await;
                now_mode = state.health.mode();
            }
            serde_json::to_string(&proto::CommandReply {
                ok: true,
                command: name,
                mode_before: before.name(),
                mode: now_mode.name(),
                changed: now_mode != before,
            })
            .unwrap_or_default()
        }
        Ok(Request::Host(r)) => {
            tracing::info!("control: {r:?} from {who}");
            let host = state.host.clone();
            let answer = tokio::task::spawn_blocking(move || host.ask(r))
                .await
                .unwrap_or_else(|e| Err(format!("internal: {e}")));
            match answer {
                Ok(msg) => serde_json::to_string(&proto::HostReply {
                    ok: true,
                    reply: &msg,
                })
                .unwrap_or_default(),
                Err(e) => proto::error_reply(&e),
            }
        }
        Ok(Request::Debug(what)) => match &state.debug {
            None => proto::error_reply("debug commands need the test-hook engine"),
            Some(d) => match d.debug(&what) {
                Ok(msg) => {
                    tracing::warn!("control: debug {what} from {who}: {msg}");
                    serde_json::to_string(&proto::DebugReply {
                        ok: true,
                        debug: &msg,
                    })
                    .unwrap_or_default()
                }
                Err(e) => proto::error_reply(&e),
            },
        },
    }
}
