//! The caregiver web console (issue 15) in a real browser: Debian's headless Chromium,
//! driven over chromedriver's W3C WebDriver HTTP API, against `dgui run --engine loopback`
//! with the simulated glasses.
//!
//! The console here is bound to 127.0.4.1 (loopback) with `require_token = true` and
//! `public_view = true`: the same gate a non-loopback bind puts in force (token needed for
//! controls, view open), without this test listening on a non-loopback address. A
//! separate check shows a non-loopback bind with a group-readable token file refused at
//! start-up.

#[path = "appliance_common/site.rs"]
#[allow(dead_code)]
mod site;

use std::io::{Read, Write};
use std::net::{IpAddr, Ipv4Addr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use dgui::sim::glasses::producers::{ArucoFrames, ScriptedGaze};
use dgui::sim::glasses::{SimGlasses, SimGlassesConfig, SimVideo};
use serde_json::{json, Value};

const WEB: &str = "127.0.4.1:8090";
const GLASSES: Ipv4Addr = Ipv4Addr::new(127, 0, 4, 2);
const TOKEN: &str = "console-test-token-5f1d2c3b";

// ---------------------------------------------------------------- tiny HTTP/1.1 client

struct HttpReply {
    status: u16,
    body: Vec<u8>,
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(i) = b.windows(2).position(|w| w == b"\r\n") {
        let n = usize::from_str_radix(std::str::from_utf8(&b[..i]).unwrap_or("0").trim(), 16)
            .unwrap_or(0);
        if n == 0 || b.len() < i + 2 + n {
            break;
        }
        out.extend_from_slice(&b[i + 2..i + 2 + n]);
        b = &b[(i + 4 + n).min(b.len())..];
    }
    out
}

fn http(addr: &str, method: &str, path: &str, headers: &[(&str, &str)], body: &str) -> HttpReply {
    let mut s = TcpStream::connect(addr).unwrap_or_else(|e| panic!("connect {addr}: {e}"));
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    req.push_str(body);
    s.write_all(req.as_bytes()).unwrap();
    // Read the head, then exactly the body: a server may keep the connection open.
    let mut raw = Vec::new();
    let mut chunk = [0u8; 65536];
    let split = loop {
        if let Some(i) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            break i;
        }
        match s.read(&mut chunk) {
            Ok(0) | Err(_) => break raw.len(),
            Ok(n) => raw.extend_from_slice(&chunk[..n]),
        }
    };
    let head = String::from_utf8_lossy(&raw[..split]).to_ascii_lowercase();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let length: Option<usize> = head
        .lines()
        .find_map(|l| l.strip_prefix("content-length:"))
        .and_then(|v| v.trim().parse().ok());
    let chunked = head.contains("transfer-encoding: chunked");
    let mut rest = raw.get(split + 4..).unwrap_or_default().to_vec();
    loop {
        let done = match length {
            Some(n) => rest.len() >= n,
            None if chunked => rest.ends_with(b"0\r\n\r\n"),
            None => false,
        };
        if done {
            break;
        }
        match s.read(&mut chunk) {
            Ok(0) | Err(_) => break,
            Ok(n) => rest.extend_from_slice(&chunk[..n]),
        }
    }
    let body = if chunked { dechunk(&rest) } else { rest };
    HttpReply { status, body }
}

fn json_of(r: &HttpReply) -> Value {
    serde_json::from_slice(&r.body).unwrap_or(Value::Null)
}

fn b64decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let mut out = Vec::new();
    let (mut acc, mut bits) = (0u32, 0);
    for v in s.bytes().filter_map(val) {
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    out
}

// ---------------------------------------------------------------- WebDriver

const ELEMENT: &str = "element-6066-11e4-a6c6-a4e32db00b3f";

struct Browser {
    driver: Child,
    addr: String,
    session: String,
    profile: PathBuf,
}

impl Browser {
    fn start(scratch: &Path) -> Browser {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let driver = Command::new("/usr/bin/chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(scratch.join("chromedriver.log")).unwrap())
            .spawn()
            .expect("chromedriver (Debian's chromium-driver, setup/apt-packages.txt)");
        let addr = format!("127.0.0.1:{port}");
        let t = Instant::now();
        while TcpStream::connect(&addr).is_err() {
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "chromedriver did not listen"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = scratch.join("chromium-profile");
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--window-size=1280,900",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([format!("--user-data-dir={}", profile.display())])
        .collect::<Vec<_>>();
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": "/usr/bin/chromium", "args": args}
        }}});
        let r = http(
            &addr,
            "POST",
            "/session",
            &[("Content-Type", "application/json")],
            &caps.to_string(),
        );
        let v = json_of(&r);
        let session = v["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no WebDriver session: {v}"))
            .to_string();
        Browser {
            driver,
            addr,
            session,
            profile,
        }
    }

    fn cmd(&self, method: &str, path: &str, body: Value) -> Value {
        let p = format!("/session/{}{path}", self.session);
        let b = if method == "GET" {
            String::new()
        } else {
            body.to_string()
        };
        let r = http(
            &self.addr,
            method,
            &p,
            &[("Content-Type", "application/json")],
            &b,
        );
        let v = json_of(&r);
        assert!(
            r.status == 200,
            "WebDriver {method} {path}: {} {v}",
            r.status
        );
        v["value"].clone()
    }

    fn goto(&self, url: &str) {
        self.cmd("POST", "/url", json!({ "url": url }));
    }

    fn find(&self, css: &str) -> String {
        let v = self.cmd(
            "POST",
            "/element",
            json!({"using": "css selector", "value": css}),
        );
        // The W3C key; some chromedriver builds answer under another `element-…` key.
        v[ELEMENT]
            .as_str()
            .or_else(|| {
                v.as_object()?
                    .iter()
                    .find(|(k, _)| k.starts_with("element-"))?
                    .1
                    .as_str()
            })
            .unwrap_or_else(|| panic!("no element {css}: {v}"))
            .to_string()
    }

    fn text(&self, css: &str) -> String {
        let e = self.find(css);
        self.cmd("GET", &format!("/element/{e}/text"), Value::Null)
            .as_str()
            .unwrap_or_default()
            .to_string()
    }

    fn click(&self, css: &str) {
        let e = self.find(css);
        self.cmd("POST", &format!("/element/{e}/click"), json!({}));
    }

    fn type_into(&self, css: &str, text: &str) {
        let e = self.find(css);
        self.cmd(
            "POST",
            &format!("/element/{e}/value"),
            json!({ "text": text }),
        );
    }

    fn script(&self, js: &str) -> Value {
        self.cmd("POST", "/execute/sync", json!({"script": js, "args": []}))
    }

    fn element_png(&self, css: &str) -> Vec<u8> {
        let e = self.find(css);
        b64decode(
            self.cmd("GET", &format!("/element/{e}/screenshot"), Value::Null)
                .as_str()
                .unwrap_or(""),
        )
    }

    fn page_png(&self) -> Vec<u8> {
        b64decode(
            self.cmd("GET", "/screenshot", Value::Null)
                .as_str()
                .unwrap_or(""),
        )
    }

    /// Waits until `css`'s text satisfies `f`; fails with what it showed last.
    fn text_until(&self, css: &str, what: &str, f: impl Fn(&str) -> bool) -> String {
        let t = Instant::now();
        loop {
            let s = self.text(css);
            if f(&s) {
                return s;
            }
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "{what}: {css} shows {s:?}"
            );
            std::thread::sleep(Duration::from_millis(150));
        }
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let p = format!("/session/{}", self.session);
        let _ = std::panic::catch_unwind(|| http(&self.addr, "DELETE", &p, &[], ""));
        let _ = self.driver.kill();
        let _ = self.driver.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

// ---------------------------------------------------------------- the service

struct Service {
    child: Child,
    dir: PathBuf,
}

impl Service {
    fn ctl(&self, cmd: &str) -> Value {
        let out = Command::new(env!("CARGO_BIN_EXE_dgui"))
            .args(["ctl", "--socket"])
            .arg(self.dir.join("control"))
            .args(cmd.split_whitespace())
            .output()
            .unwrap();
        serde_json::from_slice(&out.stdout).unwrap_or(Value::Null)
    }

    fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("stderr.log")).unwrap_or_default()
    }

    fn status_until(&self, what: &str, f: impl Fn(&Value) -> bool) -> Value {
        let t = Instant::now();
        loop {
            let s = self.ctl("status");
            if f(&s) {
                return s;
            }
            assert!(
                t.elapsed() < Duration::from_secs(60),
                "timed out waiting for {what}; last {s}\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dgui-console-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    for rel in [
        "camera/tobii-g2-1080p.toml",
        "layouts/default.toml",
        "profiles/default.toml",
    ] {
        let to = dir.join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(repo.join("config").join(rel), to).unwrap();
    }
    dir
}

fn write_config(dir: &Path, web: &str) -> PathBuf {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shipped = std::fs::read_to_string(repo.join("config/dgui.toml")).unwrap();
    // The shipped [web] section is last: the test's own replaces it.
    let shipped = match shipped.find("\n[web]\n") {
        Some(i) => shipped[..i].to_string(),
        None => shipped,
    };
    let cfg = site::with_site_values(&shipped, "127.0.4.3")
        .replace(
            "address = \"192.168.71.50\"",
            &format!("address = \"{GLASSES}\""),
        )
        .replace("video = \"rtsp\"", "video = \"mpegts\"")
        .replace(
            "socket = \"/run/dgui/control\"",
            &format!("socket = \"{}\"", dir.join("control").display()),
        );
    let path = dir.join("dgui.toml");
    std::fs::write(&path, format!("{cfg}\n{web}")).unwrap();
    path
}

fn write_token(dir: &Path, mode: u32) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("web-token");
    std::fs::write(&p, format!("{TOKEN}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
    p
}

/// Takes element screenshots of the scene until one differs from `before` (a loaded VM may
/// take a while between frames; what is asserted is that a new one comes at all).
fn scene_changes(b: &Browser, before: &[u8], what: &str) -> Vec<u8> {
    let t = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(300));
        let now = b.element_png("#scene");
        if now.as_slice() != before {
            return now;
        }
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "{what}: the scene image did not change in 30 s"
        );
    }
}

/// Reads the scene stream until `n` frames have arrived (the first may be the one already
/// encoded); fails if they do not come within a minute. Returns how many arrived.
fn frames_to_a_reader(addr: &str, n: usize) -> usize {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    s.write_all(format!("GET /stream.mjpg HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
        .unwrap();
    let t = Instant::now();
    let (mut seen, mut tail) = (0, Vec::new());
    let mut buf = vec![0u8; 1 << 20];
    while seen < n {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "a reading client got {seen} of {n} frames in 60 s"
        );
        if let Ok(k) = s.read(&mut buf) {
            tail.extend_from_slice(&buf[..k]);
            seen += tail.windows(7).filter(|w| w == b"--frame").count();
            // Keep only what could hold the start of a boundary split across reads.
            let keep = tail.len().saturating_sub(6);
            tail.drain(..keep);
        }
    }
    seen
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// `ctl status` a few times: (vision latencies in ms, the last frame counter).
fn sample_vision(svc: &Service, n: usize) -> (Vec<f64>, u64) {
    let mut lat = Vec::new();
    let mut frames = 0;
    for _ in 0..n {
        let s = svc.ctl("status");
        lat.push(s["vision_latency_ms"].as_f64().unwrap_or(f64::NAN));
        frames = s["frames"].as_u64().unwrap_or(0);
        std::thread::sleep(Duration::from_millis(400));
    }
    (lat, frames)
}

#[test]
fn console_refuses_to_start_off_loopback_with_a_group_readable_token_file() {
    let dir = scratch("perm");
    let token = write_token(&dir, 0o640);
    let web = format!(
        "[web]\nenabled = true\nbind = \"0.0.0.0:18090\"\ntoken_file = \"{}\"\n",
        token.display()
    );
    let cfg = write_config(&dir, &web);
    let out = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args(["run", "--engine", "loopback", "--config"])
        .arg(&cfg)
        .env_remove("NOTIFY_SOCKET")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(78), "{err}");
    assert!(
        err.contains("dgui.toml:")
            && err.contains("web.token_file")
            && err.contains("readable by group"),
        "{err}"
    );
    // No token file at all: refused too, naming the field.
    let cfg = write_config(&dir, "[web]\nenabled = true\nbind = \"0.0.0.0:18090\"\n");
    let out = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args(["check-config"])
        .arg(&cfg)
        .output()
        .unwrap();
    let err =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(
        !out.status.success() && err.contains("web.token_file"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn console_shows_the_live_scene_and_mode_and_controls_need_the_token() {
    if !Path::new("/usr/bin/chromedriver").exists() {
        println!("SKIP: /usr/bin/chromedriver missing (apt-get install chromium-driver)");
        return;
    }
    let dir = scratch("browser");
    let token = write_token(&dir, 0o600);
    let web = format!(
        "[web]\nenabled = true\nbind = \"{WEB}\"\nrequire_token = true\npublic_view = true\ntoken_file = \"{}\"\n",
        token.display()
    );
    let cfg = write_config(&dir, &web);
    // The plate's markers in view, the gaze on a corner no button covers: tracked, still.
    let glasses = SimGlasses::spawn(
        SimGlassesConfig {
            listen: IpAddr::V4(GLASSES),
            video: SimVideo::Mpegts,
            ..SimGlassesConfig::default()
        },
        Box::new(ArucoFrames::default_layout(1920, 1080).unwrap()),
        Box::new(ScriptedGaze::fixed(0.98, 0.03)),
    )
    .expect("sim glasses");
    let svc = Service {
        child: Command::new(env!("CARGO_BIN_EXE_dgui"))
            .args(["run", "--engine", "loopback", "--config"])
            .arg(&cfg)
            .env_remove("NOTIFY_SOCKET")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join("stderr.log")).unwrap())
            .spawn()
            .unwrap(),
        dir: dir.clone(),
    };
    let t0 = Instant::now();
    let phase = |what: &str| println!("[{:5.1} s] {what}", t0.elapsed().as_secs_f64());
    svc.status_until("glasses and markers", |s| {
        s["glasses_link"] == true && s["markers_in_view"].as_u64() > Some(0)
    });

    phase("service tracking the markers");
    let b = Browser::start(&dir);
    phase("browser session");
    b.goto(&format!("http://{WEB}/"));
    b.text_until("#mode", "the page shows the mode", |t| t == "Disarmed");
    let t = Instant::now();
    while b
        .script("return document.getElementById('scene').naturalWidth")
        .as_u64()
        < Some(1)
    {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "no scene frame reached the page"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let shot1 = b.element_png("#scene");
    let shot2 = scene_changes(&b, &shot1, "live view");
    assert!(shot1.starts_with(b"\x89PNG") && shot2.starts_with(b"\x89PNG"));

    // Controls without the token: refused, the reason on the page, the mode unchanged.
    b.click("#btn-arm");
    let r = b.text_until("#reply", "a refusal", |t| t.contains("refused"));
    assert!(r.contains("token"), "{r}");
    assert_eq!(svc.ctl("status")["mode"], "disarmed");
    // A cross-site POST, even with the token, and a control by GET: refused.
    let bearer = format!("Bearer {TOKEN}");
    let cross = http(
        WEB,
        "POST",
        "/api/ctl",
        &[
            ("Origin", "http://evil.example"),
            ("X-Dgui-Control", "1"),
            ("Authorization", &bearer),
        ],
        "arm",
    );
    assert_eq!(
        cross.status,
        403,
        "{}",
        String::from_utf8_lossy(&cross.body)
    );
    assert_eq!(http(WEB, "GET", "/api/ctl?cmd=arm", &[], "").status, 405);
    assert_eq!(svc.ctl("status")["mode"], "disarmed");

    // With the token: Arm, then Pause changes the displayed mode.
    b.type_into("#token", TOKEN);
    b.click("#btn-token");
    b.text_until("#reply", "token accepted", |t| t.contains("token accepted"));
    b.click("#btn-arm");
    b.text_until("#mode", "armed", |t| t == "Armed");
    b.click("#btn-pause");
    b.text_until("#mode", "paused", |t| t == "Paused");
    assert_eq!(svc.ctl("status")["mode"], "paused");

    // A stalled client: opens the stream and never reads. The vision pipeline goes on.
    let (before, frames_before) = sample_vision(&svc, 6);
    let stalled = {
        let s = socket2_small_rcvbuf(WEB);
        let mut s = s;
        s.write_all(format!("GET /stream.mjpg HTTP/1.1\r\nHost: {WEB}\r\n\r\n").as_bytes())
            .unwrap();
        s
    };
    std::thread::sleep(Duration::from_secs(2));
    let (during, frames_during) = sample_vision(&svc, 6);
    let viewers = json_of(&http(WEB, "GET", "/api/status", &[], ""))["viewers"]
        .as_u64()
        .unwrap_or(0);
    // Another client that reads keeps getting new frames meanwhile.
    let parts = frames_to_a_reader(WEB, 3);
    println!(
        "vision latency (ctl status, median of 6): {:.1} ms without, {:.1} ms with a stalled \
         stream client; frames {frames_before} -> {frames_during}; viewers {viewers}; a \
         reading client got {parts} frames meanwhile",
        median(before),
        median(during)
    );
    assert!(
        viewers >= 2,
        "the stalled client is not counted as a viewer"
    );
    assert!(
        frames_during > frames_before + 10,
        "frames stopped being processed while a client stalled: {frames_before} -> {frames_during}"
    );
    drop(stalled);
    phase("stalled client checked");

    // E-stop: the mode, its reason and what clears it on the page; Arm is refused with why.
    b.click("#btn-estop");
    b.text_until("#mode", "e-stop", |t| t == "E-stop");
    assert_eq!(b.text("#estop-reason"), "operator");
    let clears = b.text("#estop-clears");
    assert!(clears.starts_with("Cleared by"), "{clears}");
    b.click("#btn-arm");
    let r = b.text_until("#reply", "arm refused in e-stop", |t| {
        t.starts_with("arm: refused")
    });
    assert!(r.contains("stays latched"), "{r}");
    let events = b.text("#events");
    assert!(events.contains("E-stop: operator"), "{events}");

    phase("e-stop shown");
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/console-browser");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("console-estop.png"), b.page_png()).unwrap();
    drop(b);
    drop(svc);
    glasses.shutdown();
    let _ = std::fs::remove_dir_all(&dir);
}

/// A TCP connection whose receive buffer is as small as the kernel allows, so the server's
/// writes back up at once.
fn socket2_small_rcvbuf(addr: &str) -> TcpStream {
    use std::os::fd::FromRawFd;
    let sa: std::net::SocketAddrV4 = addr.parse().unwrap();
    // SAFETY: plain socket calls on a descriptor this function owns until it is wrapped.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM, 0);
        assert!(fd >= 0);
        let small: libc::c_int = 1024;
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            &small as *const _ as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as u32,
        );
        let sin = libc::sockaddr_in {
            sin_family: libc::AF_INET as u16,
            sin_port: sa.port().to_be(),
            sin_addr: libc::in_addr {
                s_addr: u32::from(*sa.ip()).to_be(),
            },
            sin_zero: [0; 8],
        };
        let rc = libc::connect(
            fd,
            &sin as *const _ as *const libc::sockaddr,
            std::mem::size_of::<libc::sockaddr_in>() as u32,
        );
        assert_eq!(rc, 0, "connect {addr}");
        TcpStream::from_raw_fd(fd)
    }
}
