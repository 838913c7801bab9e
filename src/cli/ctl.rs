//! `dgui ctl [--socket PATH] status|arm|disarm|pause|resume|reset-estop`: one request to the
//! running service's control socket, its JSON reply on stdout.
//! Exit: 0 ok, 1 the service refused, 3 no service answering.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use dgui_wire::control::{parse_request, HELP};

#[derive(clap::Args, Debug)]
#[command(about = "Talk to the running dgui service over its control socket")]
pub struct Args {
    /// Control socket (default: the one in --config, else /run/dgui/control).
    #[arg(long)]
    socket: Option<PathBuf>,
    /// Read the socket path from this configuration file.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print `key: value` lines instead of the JSON reply.
    #[arg(short = 'H', long)]
    human: bool,
    /// status | arm | disarm | pause | resume | reset-estop
    #[arg(required = true, num_args = 1..)]
    command: Vec<String>,
}

pub fn main(a: Args) -> anyhow::Result<ExitCode> {
    let line = a.command.join(" ");
    if let Err(e) = parse_request(&line) {
        eprintln!("dgui ctl: {e}");
        return Ok(ExitCode::from(2));
    }
    let socket = match (&a.socket, &a.config) {
        (Some(s), _) => s.clone(),
        (None, Some(c)) => {
            // Only the socket path matters here: a config with other errors still names it.
            let text = std::fs::read_to_string(c)?;
            let v: toml::Table = toml::from_str(&text)?;
            v.get("control")
                .and_then(|c| c.get("socket"))
                .and_then(|s| s.as_str())
                .map_or_else(|| PathBuf::from("/run/dgui/control"), PathBuf::from)
        }
        (None, None) => PathBuf::from("/run/dgui/control"),
    };
    let reply = match request(&socket, &line) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("dgui ctl: {}", explain(&socket, &e));
            return Ok(ExitCode::from(3));
        }
    };
    let v: serde_json::Value = serde_json::from_str(&reply)
        .map_err(|e| anyhow::anyhow!("malformed reply from the service ({e}): {reply}"))?;
    if a.human {
        if let Some(obj) = v.as_object() {
            for (k, val) in obj {
                println!(
                    "{k}: {}",
                    val.as_str().map_or_else(|| val.to_string(), str::to_string)
                );
            }
        }
    } else {
        println!("{reply}");
    }
    let ok = v.get("ok").and_then(|o| o.as_bool()) == Some(true);
    if ok && v.get("changed").and_then(|c| c.as_bool()) == Some(false) {
        eprintln!(
            "dgui ctl: delivered, but the mode stayed '{}'",
            v.get("mode").and_then(|m| m.as_str()).unwrap_or("?")
        );
    }
    if !ok {
        eprintln!(
            "dgui ctl: {} ({HELP})",
            v.get("error").and_then(|e| e.as_str()).unwrap_or("refused")
        );
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Where a request to the service failed: the caregiver needs to know which.
#[derive(Debug)]
pub enum RequestError {
    Connect(std::io::Error),
    Send(std::io::Error),
    Reply(std::io::Error),
    /// The service closed the connection without answering.
    NoReply,
}

/// One request line, one reply line.
pub fn request(socket: &std::path::Path, line: &str) -> Result<String, RequestError> {
    let mut s = UnixStream::connect(socket).map_err(RequestError::Connect)?;
    // A calibration takes as long as the user needs to find the target (bounded by the
    // service at 30 s); everything else answers at once.
    let wait = if line.trim() == "calibrate" { 45 } else { 5 };
    let timeouts = s
        .set_read_timeout(Some(Duration::from_secs(wait)))
        .and_then(|_| s.set_write_timeout(Some(Duration::from_secs(5))));
    timeouts.map_err(RequestError::Connect)?;
    s.write_all(format!("{line}\n").as_bytes())
        .map_err(RequestError::Send)?;
    let mut reply = String::new();
    BufReader::new(&s)
        .read_line(&mut reply)
        .map_err(RequestError::Reply)?;
    if reply.is_empty() {
        return Err(RequestError::NoReply);
    }
    Ok(reply.trim_end().to_string())
}

/// What actually happened, in words a caregiver can act on.
pub fn explain(socket: &std::path::Path, e: &RequestError) -> String {
    use std::io::ErrorKind as K;
    let p = socket.display();
    match e {
        RequestError::Connect(e) => match e.kind() {
            K::NotFound => format!("no control socket at {p}: the service is not running (or its [control] socket is elsewhere: --config)"),
            K::ConnectionRefused => format!("{p} exists but no service listens on it: the service is not running (a socket left by a crash)"),
            K::PermissionDenied => format!("permission denied on {p}: you are not in the service's group ([control] group)"),
            K::WouldBlock => format!("the service is not accepting connections on {p} (its queue of new connections is full: it is overloaded or hung)"),
            _ => format!("cannot connect to {p}: {e}"),
        },
        RequestError::Send(e) => format!("connected to {p}, but the request could not be sent: {e}"),
        RequestError::Reply(e) if matches!(e.kind(), K::WouldBlock | K::TimedOut) => {
            format!("connected to {p}, but the service did not answer in time (5 s; 45 s for calibrate): is it hung?")
        }
        RequestError::Reply(e) => format!("connected to {p}, but the reply was lost: {e}"),
        RequestError::NoReply => format!("the service on {p} closed the connection without answering"),
    }
}
