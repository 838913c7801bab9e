//! The HTTP side: routes, the MJPEG stream, the control endpoint and the watcher that turns
//! mode changes into events and counters into rates.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use axum::body::Body;
use axum::extract::{ConnectInfo, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::Response;
use axum::routing::{get, post};
use axum::Router;
use bytes::Bytes;
use dgui_rt::mode::Mode;
use dgui_rt::time::Duration;
use serde_json::{json, Value};
use tokio::sync::watch;

use super::auth::{Gate, VIEW_COOKIE};
use super::status::{estop_view, page_status, PageInputs, Rates};
use super::{page, ConsoleParts, ConsoleServer};
use crate::appliance::control::{answer, ControlState};
use crate::appliance::snapshot::Snapshot;
use crate::contract::console_feed::ConsoleFeed;

/// First words of the control lines the console sends; anything else (debug, macro
/// recording) stays with `dgui ctl`. `recalibrate` and `calibrate` are answered once the
/// control protocol knows them; until then they are refused like any unknown command.
pub const CONSOLE_COMMANDS: [&str; 14] = [
    "arm",
    "pause",
    "resume",
    "disarm",
    "stop",
    "estop",
    "reset-estop",
    "user",
    "speed-slow",
    "speed-normal",
    "speed-fast",
    "home",
    "recalibrate",
    "calibrate",
];

/// Scene streams served at once: each holds a connection and a task, so a flood of
/// clients that never read is turned away instead of piling up.
pub const MAX_STREAMS: u32 = 8;

#[derive(Clone)]
struct App {
    ctl: ControlState,
    feed: Arc<ConsoleFeed>,
    gate: Arc<Gate>,
    frames: watch::Receiver<Bytes>,
    rates: Arc<Mutex<(f64, f64)>>,
    gripper_enabled: bool,
    shutdown: watch::Receiver<bool>,
}

fn respond(status: u16, ctype: &str, body: impl Into<Body>) -> Response {
    Response::builder()
        .status(StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR))
        .header(header::CONTENT_TYPE, ctype)
        .header(header::CACHE_CONTROL, "no-store")
        .header("x-content-type-options", "nosniff")
        // No other site may frame the controls (clickjacking) or load anything into it.
        .header("x-frame-options", "DENY")
        .header(
            "content-security-policy",
            "default-src 'self'; img-src 'self'; frame-ancestors 'none'",
        )
        .body(body.into())
        .unwrap_or_default()
}

fn json_reply(status: u16, v: &Value) -> Response {
    respond(status, "application/json", v.to_string())
}

fn refused(status: u16, reason: &str) -> Response {
    json_reply(status, &json!({ "ok": false, "error": reason }))
}

pub async fn serve(
    server: ConsoleServer,
    ctl: ControlState,
    parts: ConsoleParts,
    mut shutdown: watch::Receiver<bool>,
) -> anyhow::Result<()> {
    let ConsoleServer {
        listener,
        addr,
        cfg,
        token,
    } = server;
    let listener = tokio::net::TcpListener::from_std(listener)?;
    let (tx, rx) = watch::channel(Bytes::new());
    let every = std::time::Duration::from_micros(1_000_000 / u64::from(cfg.max_fps.max(1)));
    let encoder = {
        let feed = parts.feed.clone();
        let sd = shutdown.clone();
        tokio::task::spawn_blocking(move || super::frames::encode_loop(feed, tx, every, sd))
    };
    let app = App {
        ctl,
        feed: parts.feed,
        gate: Arc::new(Gate::new(&cfg, token)),
        frames: rx,
        rates: Arc::default(),
        gripper_enabled: parts.gripper_enabled,
        shutdown: shutdown.clone(),
    };
    tracing::info!(
        "web console on http://{addr}/ (token {})",
        if app.gate.token_required() {
            if cfg.public_view {
                "needed for controls; view open"
            } else {
                "needed"
            }
        } else {
            "not needed: loopback"
        }
    );
    let watcher = tokio::spawn(watch_loop(app.clone()));
    let router = Router::new()
        .route("/", get(index))
        .route(
            "/app.js",
            get(|| async { respond(200, "text/javascript", page::APP_JS) }),
        )
        .route(
            "/app.css",
            get(|| async { respond(200, "text/css", page::APP_CSS) }),
        )
        .route("/api/status", get(status))
        .route("/stream.mjpg", get(stream))
        .route("/api/ctl", post(control))
        .route("/api/login", post(login))
        .with_state(app);
    let served = axum::serve(
        listener,
        router.into_make_service_with_connect_info::<SocketAddr>(),
    );
    // Not a graceful shutdown: a stalled stream client would hold it open forever.
    tokio::select! {
        r = served => r?,
        _ = shutdown.wait_for(|s| *s) => {}
    }
    watcher.abort();
    let _ = encoder.await;
    Ok(())
}

async fn index() -> Response {
    respond(200, "text/html; charset=utf-8", page::INDEX_HTML)
}

async fn status(State(app): State<App>, h: HeaderMap) -> Response {
    if let Err(r) = app.gate.may_view(&h) {
        return refused(r.status, &r.reason);
    }
    let snap = Snapshot::read(&app.ctl.health, &app.ctl.vision);
    let (gaze_hz, video_fps) = app.rates.lock().map(|r| *r).unwrap_or_default();
    let events = app.feed.events();
    let body = page_status(PageInputs {
        snap: &snap,
        rates: Rates { gaze_hz, video_fps },
        user: app.feed.user(),
        gripper_enabled: app.gripper_enabled,
        viewers: app.feed.viewers(),
        token_required: app.gate.token_required(),
        has_token: app.gate.has_token(&h),
        now_us: app.ctl.clock.now().as_micros(),
        events: &events,
    });
    respond(200, "application/json", body)
}

/// Counts a stream's viewer for as long as its body lives (the connection).
struct Viewer(Arc<ConsoleFeed>);

impl Drop for Viewer {
    fn drop(&mut self) {
        self.0.viewer_left();
    }
}

async fn stream(State(app): State<App>, h: HeaderMap) -> Response {
    if let Err(r) = app.gate.may_view(&h) {
        return refused(r.status, &r.reason);
    }
    if app.feed.viewers() >= MAX_STREAMS {
        return refused(
            503,
            &format!("{MAX_STREAMS} scene streams are open already; close one"),
        );
    }
    app.feed.viewer_joined();
    let viewer = Viewer(app.feed.clone());
    let mut rx = app.frames.clone();
    // A frame already encoded goes out at once; afterwards only new ones.
    rx.mark_changed();
    let state = (rx, viewer, app.shutdown.clone());
    let parts = futures_util::stream::unfold(state, |(mut rx, v, mut sd)| async move {
        loop {
            tokio::select! {
                r = rx.changed() => r.ok()?,
                _ = sd.wait_for(|s| *s) => return None,
            }
            // The newest frame only: whatever was sent while this client was busy is gone.
            let jpeg = rx.borrow_and_update().clone();
            if jpeg.is_empty() {
                continue;
            }
            let mut part = format!(
                "--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n",
                jpeg.len()
            )
            .into_bytes();
            part.extend_from_slice(&jpeg);
            part.extend_from_slice(b"\r\n");
            return Some((Ok::<_, std::io::Error>(Bytes::from(part)), (rx, v, sd)));
        }
    });
    respond(
        200,
        "multipart/x-mixed-replace; boundary=frame",
        Body::from_stream(parts),
    )
}

async fn control(
    State(app): State<App>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    h: HeaderMap,
    body: String,
) -> Response {
    let now = app.ctl.clock.now();
    if let Err(r) = app.gate.may_control(&h, now) {
        tracing::warn!("web console: control from {peer} refused: {}", r.reason);
        app.feed
            .event(now, "refusal", format!("web control refused: {}", r.reason));
        return refused(r.status, &r.reason);
    }
    let line = body.trim();
    let word = line.split_whitespace().next().unwrap_or("");
    if line.len() > dgui_wire::control::MAX_LINE || !CONSOLE_COMMANDS.contains(&word) {
        let shown: String = word
            .chars()
            .take(32)
            .flat_map(char::escape_default)
            .collect();
        return refused(400, &format!("'{shown}' is not a console control"));
    }
    let who = format!("web {peer}");
    let reply = answer(line, &app.ctl, &who).await;
    let mut v: Value = serde_json::from_str(&reply).unwrap_or(Value::Null);
    if v["ok"] == false {
        let e = v["error"].as_str().unwrap_or("refused").to_string();
        app.feed.event(now, "refusal", format!("{line}: {e}"));
    } else if v["changed"] == false {
        // The executive kept its mode: say why as far as the status tells.
        let mode = app.ctl.health.mode();
        let why = match estop_view(mode) {
            Some(e) => format!("the e-stop ({}) stays latched. {}", e.reason, e.clears),
            None => format!("the mode stayed {}", mode.name()),
        };
        app.feed.event(now, "refusal", format!("{line}: {why}"));
        v["note"] = Value::String(why);
    }
    json_reply(200, &v)
}

async fn login(State(app): State<App>, h: HeaderMap) -> Response {
    match app.gate.login(&h, app.ctl.clock.now()) {
        Err(r) => refused(r.status, &r.reason),
        Ok(token) => {
            let mut r = json_reply(200, &json!({ "ok": true }));
            if let Some(t) = token {
                let c = format!("{VIEW_COOKIE}={t}; HttpOnly; SameSite=Strict; Path=/");
                if let Ok(v) = c.parse() {
                    r.headers_mut().insert(header::SET_COOKIE, v);
                }
            }
            r
        }
    }
}

/// Mode changes become events (10 Hz look); frame and gaze counters become rates (1 Hz).
async fn watch_loop(app: App) {
    let clock = app.ctl.clock.clone();
    let mut last_mode: Option<Mode> = None;
    let v = &app.ctl.vision;
    let count = || {
        use std::sync::atomic::Ordering::Relaxed;
        (v.frames.load(Relaxed), v.gaze_samples.load(Relaxed))
    };
    let mut base = (clock.now(), count());
    loop {
        let now = clock.now();
        let mode = app.ctl.health.mode();
        if last_mode != Some(mode) {
            if last_mode.is_some() {
                let (kind, text) = match estop_view(mode) {
                    Some(e) => ("estop", format!("E-stop: {} ({})", e.reason, e.latched_by)),
                    None => ("mode", format!("mode {}", mode.name())),
                };
                app.feed.event(now, kind, text);
            }
            last_mode = Some(mode);
        }
        let dt = now.saturating_since(base.0);
        if dt >= Duration::from_secs(1) {
            let c = count();
            let s = dt.as_secs_f64();
            let fps = c.0.saturating_sub(base.1 .0) as f64 / s;
            let hz = c.1.saturating_sub(base.1 .1) as f64 / s;
            if let Ok(mut r) = app.rates.lock() {
                *r = (hz, fps);
            }
            base = (now, c);
        }
        crate::appliance::clock_wait::sleep(&*clock, Duration::from_millis(100)).await;
    }
}
