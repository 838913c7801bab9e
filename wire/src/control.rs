//! The control socket's line protocol: one request per line, one JSON object per reply line.
//! Pure parsing and reply building, shared by the server and `dgui ctl`.

use dgui_rt::intent::Action;
use serde::Serialize;

/// Longest request line accepted; anything longer is refused and the connection closed.
pub const MAX_LINE: usize = 256;

pub const COMMANDS: [(&str, Action); 12] = [
    ("arm", Action::Arm),
    ("disarm", Action::Disarm),
    ("pause", Action::Pause),
    ("resume", Action::Resume),
    ("estop", Action::EStop),
    // The caregiver's reset: it may also clear the latches only a caregiver may clear.
    ("reset-estop", Action::CaregiverReset),
    ("home", Action::Home),
    ("stop", Action::Stop),
    ("speed-slow", Action::SpeedSlow),
    ("speed-normal", Action::SpeedNormal),
    ("speed-fast", Action::SpeedFast),
    ("speed-toggle", Action::SpeedToggle),
];

pub const HELP: &str =
    "status | arm | disarm | pause | resume | estop | reset-estop | home | stop | \
speed-slow | speed-normal | speed-fast | speed-toggle | user [NAME] | macro NAME | \
macro-record NAME | macro-point | macro-save | macro-cancel | calibrate | recalibrate";

/// Requests the vision side answers (it owns the pipeline, the profile and the macros).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HostRequest {
    /// Switch to this user's profile, or (None) list the users and the active one.
    User(Option<String>),
    RunMacro(String),
    RecordMacro(String),
    MacroPoint,
    SaveMacro,
    CancelMacro,
    /// Re-estimate the gaze tracker's offset from the next looks at a few buttons.
    Recalibrate,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Request {
    Status,
    Command {
        name: &'static str,
        action: Action,
    },
    Host(HostRequest),
    Debug(String),
    /// Run the glasses' own calibration (the user looks at the calibration target).
    Calibrate,
}

/// A user or macro name: what a file stem may safely be.
fn name_arg(word: &str, rest: &str) -> Result<String, String> {
    if rest.is_empty() {
        return Err(format!("'{word}' needs a name"));
    }
    if rest.len() > 64
        || !rest
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(format!(
            "'{word}': a name is up to 64 letters, digits, '_' or '-'"
        ));
    }
    Ok(rest.to_string())
}

/// Shown form of untrusted text: at most 32 characters, escaped.
fn shown(word: &str) -> String {
    word.chars()
        .take(32)
        .flat_map(char::escape_default)
        .collect()
}

pub fn parse_request(line: &str) -> Result<Request, String> {
    // ASCII only, so no Unicode space or look-alike letter (`arm\u{2028}`, a Cyrillic `а`)
    // can smuggle a command past a reader of the log; only a trailing CR/LF is forgiven.
    let line = line.trim_end_matches(['\n', '\r']);
    if let Some(c) = line
        .chars()
        .find(|c| !(c.is_ascii_graphic() || *c == ' ' || *c == '\t'))
    {
        return Err(format!(
            "requests are printable ASCII; found {}",
            c.escape_unicode()
        ));
    }
    let line = line.trim_matches([' ', '\t']);
    let (word, rest) = match line.split_once([' ', '\t']) {
        Some((w, r)) => (w, r.trim_matches([' ', '\t'])),
        None => (line, ""),
    };
    if word == "debug" {
        if rest.is_empty() {
            return Err("debug needs an argument".into());
        }
        return Ok(Request::Debug(rest.to_string()));
    }
    let host = match word {
        "user" if rest.is_empty() => Some(HostRequest::User(None)),
        "user" => Some(HostRequest::User(Some(name_arg(word, rest)?))),
        "macro" => Some(HostRequest::RunMacro(name_arg(word, rest)?)),
        "macro-record" => Some(HostRequest::RecordMacro(name_arg(word, rest)?)),
        _ => None,
    };
    if let Some(h) = host {
        return Ok(Request::Host(h));
    }
    let known = COMMANDS.iter().any(|(n, _)| *n == word)
        || matches!(
            word,
            "status" | "macro-point" | "macro-save" | "macro-cancel" | "calibrate" | "recalibrate"
        );
    if !known {
        return Err(format!("unknown command '{}' ({HELP})", shown(word)));
    }
    if !rest.is_empty() {
        return Err(format!("'{word}' takes no arguments"));
    }
    match word {
        "status" => return Ok(Request::Status),
        "calibrate" => return Ok(Request::Calibrate),
        "macro-point" => return Ok(Request::Host(HostRequest::MacroPoint)),
        "macro-save" => return Ok(Request::Host(HostRequest::SaveMacro)),
        "macro-cancel" => return Ok(Request::Host(HostRequest::CancelMacro)),
        "recalibrate" => return Ok(Request::Host(HostRequest::Recalibrate)),
        _ => {}
    }
    COMMANDS
        .iter()
        .find(|(n, _)| *n == word)
        .map(|(name, action)| Request::Command {
            name,
            action: *action,
        })
        .ok_or_else(|| format!("unknown command '{}' ({HELP})", shown(word)))
}

#[derive(Serialize)]
pub struct ErrorReply<'a> {
    pub ok: bool,
    pub error: &'a str,
}

pub fn error_reply(msg: &str) -> String {
    serde_json::to_string(&ErrorReply {
        ok: false,
        error: msg,
    })
    .unwrap_or_default()
}

#[derive(Serialize)]
pub struct CommandReply<'a> {
    pub ok: bool,
    pub command: &'a str,
    pub mode_before: &'a str,
    pub mode: &'a str,
    /// The executive changed mode within the reply's wait; false means it kept its mode
    /// (already there, or it refused: an e-stop whose cause is still present).
    pub changed: bool,
}

#[derive(Serialize)]
pub struct HostReply<'a> {
    pub ok: bool,
    pub reply: &'a str,
}

#[derive(Serialize)]
pub struct DebugReply<'a> {
    pub ok: bool,
    pub debug: &'a str,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_command_and_refuses_the_rest() {
        assert_eq!(parse_request("status\n"), Ok(Request::Status));
        assert_eq!(parse_request("calibrate"), Ok(Request::Calibrate));
        assert!(parse_request("calibrate now").is_err());
        assert_eq!(
            parse_request("  arm "),
            Ok(Request::Command {
                name: "arm",
                action: Action::Arm
            })
        );
        assert_eq!(
            parse_request("reset-estop"),
            Ok(Request::Command {
                name: "reset-estop",
                action: Action::CaregiverReset
            })
        );
        assert_eq!(
            parse_request("debug stall-rt"),
            Ok(Request::Debug("stall-rt".into()))
        );
        assert_eq!(
            parse_request("user alice"),
            Ok(Request::Host(HostRequest::User(Some("alice".into()))))
        );
        assert_eq!(
            parse_request("user"),
            Ok(Request::Host(HostRequest::User(None)))
        );
        assert_eq!(
            parse_request("macro drink"),
            Ok(Request::Host(HostRequest::RunMacro("drink".into())))
        );
        assert_eq!(
            parse_request("macro-point"),
            Ok(Request::Host(HostRequest::MacroPoint))
        );
        assert!(parse_request("user ../../etc/passwd").is_err());
        assert!(parse_request("macro").is_err());
        assert!(parse_request("macro-point now").is_err());
        assert!(parse_request("arm now").is_err());
        assert!(parse_request("debug").is_err());
        let e = parse_request("fire\x1b[2J").unwrap_err();
        assert!(e.contains("printable ASCII") && !e.contains('\x1b'), "{e}");
        let e = parse_request("fire[2J").unwrap_err();
        assert!(e.contains("unknown command 'fire[2J'"), "{e}");
        assert!(parse_request("").is_err());
    }

    #[test]
    fn only_ascii_requests_are_read() {
        for bad in [
            "arm\u{2028}",
            "\u{2003}arm",
            "\u{430}rm",
            "arm\u{a0}",
            "ar\0m",
        ] {
            let e = parse_request(bad).unwrap_err();
            assert!(e.contains("printable ASCII"), "{bad:?}: {e}");
        }
        assert!(parse_request("arm\r\n").is_ok());
        assert!(parse_request("\tdisarm\t").is_ok());
    }

    #[test]
    fn an_unknown_command_is_named_as_unknown_whatever_follows_it() {
        let e = parse_request("rm -rf /").unwrap_err();
        assert!(e.starts_with("unknown command 'rm'"), "{e}");
        let e = parse_request("status please").unwrap_err();
        assert_eq!(e, "'status' takes no arguments");
    }
}
