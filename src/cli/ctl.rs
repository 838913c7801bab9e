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
            eprintln!(
                "dgui ctl: {}: {e} (is the service running? are you in its group?)",
                socket.display()
            );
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

/// One request line, one reply line.
pub fn request(socket: &std::path::Path, line: &str) -> std::io::Result<String> {
    let mut s = UnixStream::connect(socket)?;
    s.set_read_timeout(Some(Duration::from_secs(5)))?;
    s.set_write_timeout(Some(Duration::from_secs(5)))?;
    s.write_all(format!("{line}\n").as_bytes())?;
    let mut reply = String::new();
    BufReader::new(&s).read_line(&mut reply)?;
    if reply.is_empty() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            "no reply",
        ));
    }
    Ok(reply.trim_end().to_string())
}
