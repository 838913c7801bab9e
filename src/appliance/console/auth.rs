//! Who may watch and who may act. A control needs, in this order: a POST (the router has
//! no other method for it), the `X-Dgui-Control` header (a cross-site form cannot set it
//! without a CORS preflight, which is never granted), an `Origin` that names the `Host`
//! it was sent to, on a loopback bind a `Host` that is loopback (no DNS rebinding), the
//! token when one is in force, and a free slot in the rate limit.

use axum::http::HeaderMap;
use dgui_rt::time::{Duration, Instant};

use crate::config::web::WebConfig;

pub const CONTROL_HEADER: &str = "x-dgui-control";
pub const VIEW_COOKIE: &str = "dgui_view";

pub struct Gate {
    token: Option<String>,
    public_view: bool,
    loopback: bool,
    limit: std::sync::Mutex<Bucket>,
}

/// A token bucket over all clients: `per_minute` controls, refilled evenly.
pub struct Bucket {
    capacity: f64,
    level: f64,
    per_us: f64,
    at: Option<Instant>,
}

impl Bucket {
    pub fn new(per_minute: u32) -> Self {
        let capacity = f64::from(per_minute.clamp(1, 20));
        Bucket {
            capacity,
            level: capacity,
            per_us: f64::from(per_minute) / 60e6,
            at: None,
        }
    }

    pub fn take(&mut self, now: Instant) -> bool {
        if let Some(at) = self.at {
            let dt = now.saturating_since(at).as_micros() as f64;
            self.level = (self.level + dt * self.per_us).min(self.capacity);
        }
        self.at = Some(now);
        if self.level >= 1.0 {
            self.level -= 1.0;
            true
        } else {
            false
        }
    }
}

/// Why a request was refused: the HTTP status and the reason the page shows.
#[derive(Debug, PartialEq, Eq)]
pub struct Refusal {
    pub status: u16,
    pub reason: String,
}

fn refuse(status: u16, reason: &str) -> Refusal {
    Refusal {
        status,
        reason: reason.into(),
    }
}

/// Equal in time whatever the first differing byte: the token is compared byte by byte
/// without an early return.
fn same(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

fn header<'h>(h: &'h HeaderMap, name: &str) -> Option<&'h str> {
    h.get(name).and_then(|v| v.to_str().ok())
}

impl Gate {
    pub fn new(cfg: &WebConfig, token: Option<String>) -> Self {
        Gate {
            token,
            public_view: cfg.public_view,
            loopback: cfg.addr().is_some_and(|a| a.ip().is_loopback()),
            limit: std::sync::Mutex::new(Bucket::new(cfg.controls_per_minute)),
        }
    }

    pub fn token_required(&self) -> bool {
        self.token.is_some()
    }

    fn bearer_ok(&self, h: &HeaderMap) -> bool {
        let Some(t) = &self.token else { return true };
        header(h, "authorization")
            .and_then(|v| v.strip_prefix("Bearer "))
            .is_some_and(|v| same(v.trim().as_bytes(), t.as_bytes()))
    }

    fn cookie_ok(&self, h: &HeaderMap) -> bool {
        let Some(t) = &self.token else { return true };
        h.get_all("cookie")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(';'))
            .filter_map(|kv| kv.trim().split_once('='))
            .any(|(k, v)| k == VIEW_COOKIE && same(v.as_bytes(), t.as_bytes()))
    }

    /// Whether the request carries the token (or none is in force).
    pub fn has_token(&self, h: &HeaderMap) -> bool {
        self.bearer_ok(h) || self.cookie_ok(h)
    }

    pub fn may_view(&self, h: &HeaderMap) -> Result<(), Refusal> {
        if self.host_ok(h) && (self.public_view || self.has_token(h)) {
            Ok(())
        } else if !self.host_ok(h) {
            Err(refuse(
                403,
                "the Host header is not this console's loopback address",
            ))
        } else {
            Err(refuse(401, "this console needs the token to watch"))
        }
    }

    /// Hosts a loopback console answers to: a page served under any other name came by
    /// DNS rebinding.
    fn host_ok(&self, h: &HeaderMap) -> bool {
        if !self.loopback {
            return true;
        }
        let Some(host) = header(h, "host") else {
            return false;
        };
        let name = match host.rsplit_once(':') {
            Some((n, p)) if p.chars().all(|c| c.is_ascii_digit()) => n,
            _ => host,
        };
        let name = name.trim_start_matches('[').trim_end_matches(']');
        name == "localhost"
            || name
                .parse::<std::net::IpAddr>()
                .is_ok_and(|ip| ip.is_loopback())
    }

    pub fn may_control(&self, h: &HeaderMap, now: Instant) -> Result<(), Refusal> {
        if header(h, CONTROL_HEADER) != Some("1") {
            return Err(refuse(
                403,
                "controls are sent by the console page (X-Dgui-Control header missing)",
            ));
        }
        let host = header(h, "host").unwrap_or("");
        match header(h, "origin") {
            Some(o) if o == format!("http://{host}") => {}
            Some(o) => {
                return Err(Refusal {
                    status: 403,
                    reason: format!("request from another site ({o}) refused"),
                })
            }
            None => return Err(refuse(403, "controls need an Origin header")),
        }
        if !self.host_ok(h) {
            return Err(refuse(
                403,
                "the Host header is not this console's loopback address",
            ));
        }
        // Counted before the token check: guessing tokens is rate-limited too.
        let free = self.limit.lock().map(|mut b| b.take(now)).unwrap_or(false);
        if !free {
            return Err(refuse(
                429,
                "too many controls: wait a moment and try again",
            ));
        }
        if !self.bearer_ok(h) {
            return Err(refuse(
                401,
                "refused: this console needs the token for controls (enter it above)",
            ));
        }
        Ok(())
    }

    /// For `/api/login`: the header token checked once, then remembered in a cookie for
    /// the stream (an `<img>` cannot send headers).
    pub fn login(&self, h: &HeaderMap, now: Instant) -> Result<Option<String>, Refusal> {
        let free = self.limit.lock().map(|mut b| b.take(now)).unwrap_or(false);
        if !free {
            return Err(refuse(429, "too many attempts: wait a moment"));
        }
        if !self.bearer_ok(h) {
            return Err(refuse(401, "wrong token"));
        }
        Ok(self.token.clone())
    }
}

/// Idle time after which the bucket is certainly full again (for the tests' reasoning).
pub const REFILL: Duration = Duration::from_secs(60);

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn cfg(bind: &str) -> WebConfig {
        WebConfig {
            enabled: true,
            bind: bind.into(),
            controls_per_minute: 6,
            ..WebConfig::default()
        }
    }

    fn headers(pairs: &[(&'static str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, HeaderValue::from_str(v).unwrap());
        }
        h
    }

    #[test]
    fn controls_need_the_header_a_matching_origin_and_the_token() {
        let g = Gate::new(&cfg("0.0.0.0:8090"), Some("secret-token-123456".into()));
        let t = Instant::from_millis(0);
        let base = [
            ("host", "10.0.0.5:8090"),
            ("origin", "http://10.0.0.5:8090"),
            (CONTROL_HEADER, "1"),
        ];
        let e = g.may_control(&headers(&base), t).unwrap_err();
        assert_eq!(e.status, 401);
        let mut ok = base.to_vec();
        ok.push(("authorization", "Bearer secret-token-123456"));
        assert_eq!(g.may_control(&headers(&ok), t), Ok(()));
        let mut cross = ok.clone();
        cross[1] = ("origin", "http://evil.example");
        assert_eq!(g.may_control(&headers(&cross), t).unwrap_err().status, 403);
        assert_eq!(
            g.may_control(&headers(&ok[..2]), t).unwrap_err().status,
            403
        );
        // The view needs the token too unless public_view.
        assert_eq!(g.may_view(&headers(&base)).unwrap_err().status, 401);
        let cookie = format!("{VIEW_COOKIE}=secret-token-123456");
        assert!(g
            .may_view(&headers(&[("host", "x"), ("cookie", &cookie)]))
            .is_ok());
    }

    #[test]
    fn a_loopback_console_refuses_a_rebound_host_name() {
        let g = Gate::new(&cfg("127.0.0.1:8090"), None);
        let t = Instant::from_millis(0);
        let evil = [
            ("host", "evil.example:8090"),
            ("origin", "http://evil.example:8090"),
            (CONTROL_HEADER, "1"),
        ];
        assert_eq!(g.may_control(&headers(&evil), t).unwrap_err().status, 403);
        let local = [
            ("host", "127.0.0.1:8090"),
            ("origin", "http://127.0.0.1:8090"),
            (CONTROL_HEADER, "1"),
        ];
        assert_eq!(g.may_control(&headers(&local), t), Ok(()));
    }

    #[test]
    fn controls_are_rate_limited_and_the_limit_refills() {
        let g = Gate::new(&cfg("127.0.0.1:8090"), None);
        let h = headers(&[
            ("host", "localhost:8090"),
            ("origin", "http://localhost:8090"),
            (CONTROL_HEADER, "1"),
        ]);
        let t0 = Instant::from_millis(1000);
        let passed = (0..20).filter(|_| g.may_control(&h, t0).is_ok()).count();
        assert_eq!(passed, 6);
        assert_eq!(g.may_control(&h, t0).unwrap_err().status, 429);
        assert!(g.may_control(&h, t0 + Duration::from_secs(11)).is_ok());
        assert!(g.may_control(&h, t0 + REFILL + REFILL).is_ok());
    }
}
