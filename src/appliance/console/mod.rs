//! The caregiver web console (issue 15): `[web]` in dgui.toml. A small page served by the
//! service itself (no build step, no CDN), the scene camera as MJPEG with the pipeline's
//! view drawn on it, the status, the event list, and the controls — sent through the same
//! `control::answer` as `dgui ctl`, so the executive's rules and refusals are the same.
//!
//! Runs on the service's tokio runtime; JPEG encoding on a blocking thread of its own.
//! Nothing here touches the RT thread: it reads `Health` atomics and sends commands into
//! the same bounded queue as the control socket.

pub mod auth;
pub mod frames;
pub mod page;
pub mod server;
pub mod status;

use std::net::SocketAddr;
use std::sync::Arc;

use anyhow::Context;

use crate::config::web::{self, WebConfig};

/// The bound listener and the token, before any runtime exists: a busy port or a bad
/// token file stops `dgui run` before it touches the robot.
pub struct ConsoleServer {
    pub listener: std::net::TcpListener,
    pub addr: SocketAddr,
    pub cfg: WebConfig,
    pub token: Option<String>,
}

impl ConsoleServer {
    /// `None` when `[web]` is off.
    pub fn bind(cfg: &WebConfig) -> anyhow::Result<Option<Self>> {
        if !cfg.enabled {
            return Ok(None);
        }
        let addr = cfg
            .addr()
            .with_context(|| format!("web.bind {:?} is not IP:PORT", cfg.bind))?;
        let token = if cfg.token_required() {
            let p = cfg
                .token_file
                .as_ref()
                .context("web.token_file is needed for this bind address")?;
            // Checked again here: the file may have changed since the config was validated.
            web::token_file_problem(p).map_err(|e| anyhow::anyhow!("web.token_file: {e}"))?;
            Some(web::read_token(p).map_err(|e| anyhow::anyhow!("web.token_file: {e}"))?)
        } else {
            None
        };
        let listener = std::net::TcpListener::bind(addr)
            .with_context(|| format!("web console: binding {addr}"))?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        Ok(Some(ConsoleServer {
            listener,
            addr,
            cfg: cfg.clone(),
            token,
        }))
    }
}

pub use server::serve;

/// The shared pieces `serve` needs besides the control state.
pub struct ConsoleParts {
    pub feed: Arc<crate::contract::console_feed::ConsoleFeed>,
    pub gripper_enabled: bool,
}
