//! Tasks the service runs on the tokio runtime next to the supervisor and the control socket:
//! the vision pipeline (gaze + scene video → intents), the gripper client, anything else the
//! lead wires in. They get the shared health structs and a shutdown signal.

use std::sync::Arc;

use dgui_rt::health::Health;
use tokio::sync::watch;
use tokio::task::JoinHandle;

use super::engine::CommandSink;
use super::vision_health::VisionHealth;
use crate::config::Config;

#[derive(Clone)]
pub struct HookContext {
    pub config: Arc<Config>,
    pub health: Arc<Health>,
    /// The vision hook must beat it (see `VisionHealth`) or the watchdog stops.
    pub vision: Arc<VisionHealth>,
    /// The same path the control socket uses to reach the executive.
    pub commands: Arc<dyn CommandSink>,
    /// Control-socket requests for the vision side (user switch, macros).
    pub host: Arc<super::host_requests::HostRequests>,
    /// Scene frames and events for the web console (idle unless a browser watches).
    pub console: Arc<super::console_feed::ConsoleFeed>,
    /// Turns true when the service is stopping; finish within the shutdown budget.
    pub shutdown: watch::Receiver<bool>,
}

pub trait ServiceHook: Send {
    fn name(&self) -> &'static str;
    /// Called on the runtime after the RT engine started. Blocking work (OpenCV, socket
    /// reads) belongs on `spawn_blocking` or its own thread, not on the runtime's workers.
    fn spawn(self: Box<Self>, ctx: HookContext) -> JoinHandle<anyhow::Result<()>>;
}

/// What `dgui run` starts besides the RT engine.
#[derive(Default)]
pub struct Hooks {
    /// `None` ⇒ vision is marked deliberately idle and the watchdog does not watch it.
    pub vision: Option<Box<dyn ServiceHook>>,
    pub gripper: Option<Box<dyn ServiceHook>>,
    pub extra: Vec<Box<dyn ServiceHook>>,
}
