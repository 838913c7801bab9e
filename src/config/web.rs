//! `[web]`: the caregiver web console (issue 15). Off unless enabled; loopback by default.
//! Any other bind address needs a token file only the service user can read: the console
//! can arm the robot, so on a network it must not answer whoever reaches the port.

use std::net::SocketAddr;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use super::diagnostic::Problem;
use super::validate::Checker;
use crate::interface::tomlwalk::Table;

#[derive(Clone, Debug, PartialEq)]
pub struct WebConfig {
    pub enabled: bool,
    /// `IP:PORT`; kept as written so a mistake is reported against the text.
    pub bind: String,
    /// One line: the token a browser must send (`Authorization: Bearer …`) for controls.
    pub token_file: Option<PathBuf>,
    /// Demand the token even on loopback (a shared bench PC, or the console's own tests).
    pub require_token: bool,
    /// With a token in force, let anyone who reaches the port watch (never control).
    pub public_view: bool,
    /// Scene frames per second sent to a browser (the issue: at most about 10).
    pub max_fps: u32,
    /// Control requests accepted per minute, all clients together.
    pub controls_per_minute: u32,
}

impl Default for WebConfig {
    fn default() -> Self {
        WebConfig {
            enabled: false,
            bind: "127.0.0.1:8090".into(),
            token_file: None,
            require_token: false,
            public_view: false,
            max_fps: 10,
            controls_per_minute: 60,
        }
    }
}

impl WebConfig {
    /// A loopback console with no token: `dgui sim --web ADDR`.
    pub fn open_on(addr: SocketAddr) -> Self {
        WebConfig {
            enabled: true,
            bind: addr.to_string(),
            ..WebConfig::default()
        }
    }

    pub fn addr(&self) -> Option<SocketAddr> {
        self.bind.parse().ok()
    }

    /// Whether controls (and, unless `public_view`, the view) need the token.
    pub fn token_required(&self) -> bool {
        self.require_token || self.addr().is_some_and(|a| !a.ip().is_loopback())
    }
}

pub fn read(root: &Table<'_, '_>, w: &mut WebConfig) {
    let s = root.section("web");
    s.field("enabled", &mut w.enabled);
    s.field("bind", &mut w.bind);
    s.opt_field("token_file", &mut w.token_file);
    s.field("require_token", &mut w.require_token);
    s.field("public_view", &mut w.public_view);
    s.field("max_fps", &mut w.max_fps);
    s.field("controls_per_minute", &mut w.controls_per_minute);
    s.finish();
}

pub fn resolve_paths(w: &mut WebConfig, base: &Path) {
    if let Some(p) = &w.token_file {
        w.token_file = Some(super::referenced_files::resolve(base, p));
    }
}

pub fn check(w: &WebConfig, k: &mut Checker<'_, '_>) {
    if !(1..=25).contains(&w.max_fps) {
        k.error(
            Problem::OutOfRange,
            "web.max_fps",
            format!(
                "{} is outside 1..=25 (a browser needs no more; 10 is plenty)",
                w.max_fps
            ),
        );
    }
    if !(1..=6000).contains(&w.controls_per_minute) {
        k.error(
            Problem::OutOfRange,
            "web.controls_per_minute",
            format!("{} is outside 1..=6000", w.controls_per_minute),
        );
    }
    let Some(addr) = w.addr() else {
        k.error(
            Problem::OutOfRange,
            "web.bind",
            format!(
                "\"{}\" is not IP:PORT (e.g. \"127.0.0.1:8090\", \"[::1]:8090\")",
                w.bind
            ),
        );
        return;
    };
    if !w.enabled {
        return;
    }
    if !w.token_required() {
        return;
    }
    let why = if addr.ip().is_loopback() {
        "web.require_token is true".to_string()
    } else {
        format!("{} is not a loopback address", addr.ip())
    };
    match &w.token_file {
        None => k.error(
            Problem::MissingKey,
            "web.token_file",
            format!("needed because {why}: a file holding the console's token, mode 0600"),
        ),
        Some(p) => {
            if let Err(e) = token_file_problem(p) {
                k.error(Problem::BadFile, "web.token_file", e);
            }
        }
    }
}

/// The token file must exist, be a regular file owned by this user, readable by nobody
/// else, and hold a token long enough not to be guessed.
pub fn token_file_problem(p: &Path) -> Result<(), String> {
    let meta = std::fs::metadata(p).map_err(|e| format!("{}: {e}", p.display()))?;
    if !meta.is_file() {
        return Err(format!("{} is not a regular file", p.display()));
    }
    // SAFETY: geteuid cannot fail.
    let me = unsafe { libc::geteuid() };
    if meta.uid() != me {
        return Err(format!(
            "{} is owned by uid {}, not the service user (uid {me})",
            p.display(),
            meta.uid()
        ));
    }
    if meta.mode() & 0o077 != 0 {
        return Err(format!(
            "{} is readable by group or others (mode {:04o}); chmod 600 it",
            p.display(),
            meta.mode() & 0o7777
        ));
    }
    let token = read_token(p)?;
    if token.len() < 16 {
        return Err(format!(
            "{}: the token is {} characters; use at least 16 (e.g. `openssl rand -hex 16`)",
            p.display(),
            token.len()
        ));
    }
    Ok(())
}

/// The token: the file's first line, surrounding whitespace removed.
pub fn read_token(p: &Path) -> Result<String, String> {
    let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
    let t = text.lines().next().unwrap_or("").trim();
    if !t.chars().all(|c| c.is_ascii_graphic()) {
        return Err(format!(
            "{}: the token must be printable ASCII without spaces",
            p.display()
        ));
    }
    Ok(t.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<crate::config::Loaded, crate::config::ConfigErrors> {
        let site = "[robot]\naddress = \"127.0.0.1\"\n[cage]\nmin = [0.3, -0.15, 0.03]\nmax = [0.7, 0.15, 0.23]\n";
        let src = format!("{site}{text}");
        let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        crate::config::parse_str(
            &src,
            &base.join("dgui.toml"),
            &base,
            &crate::config::FileChecks::default(),
            crate::config::Site::Required,
        )
    }

    #[test]
    fn web_section_errors_name_file_line_and_field() {
        let e = parse("[web]\nenabled = true\nbind = \"0.0.0.0:8090\"\nmax_fps = 99\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("dgui.toml:9"), "{e}");
        assert!(e.contains("web.max_fps"), "{e}");
        assert!(e.contains("web.token_file"), "{e}");
        let e = parse("[web]\nbind = \"localhost\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("web.bind") && e.contains("dgui.toml:7"), "{e}");
        let ok = parse("[web]\nenabled = true\n").unwrap();
        assert!(ok.config.web.enabled && !ok.config.web.token_required());
    }

    #[test]
    fn a_token_file_readable_by_others_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("dgui-web-token-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("token");
        std::fs::write(&f, "0123456789abcdef0123\n").unwrap();
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = token_file_problem(&f).unwrap_err();
        assert!(e.contains("readable by group or others"), "{e}");
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(token_file_problem(&f), Ok(()));
        std::fs::write(&f, "short\n").unwrap();
        assert!(token_file_problem(&f).unwrap_err().contains("at least 16"));
        assert!(token_file_problem(&dir.join("missing")).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
