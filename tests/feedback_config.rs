//! `[feedback]` in dgui.toml: read with positions like every other section, range-checked,
//! and never a reason to refuse the service over its lights.

#[path = "appliance_common/mod.rs"]
mod common;

use std::process::Command;

use common::*;
use dgui::config::{self, Diagnostic, FeedbackCue, FileChecks, Problem, Severity};

fn ok_files() -> FileChecks {
    FileChecks {
        layout: |_| Ok(()),
        calibration: |_| Ok(()),
    }
}

fn load(dir: &Scratch, extra: &str) -> (Result<config::Loaded, config::ConfigErrors>, String) {
    dir.write("cal.toml", "fx = 1\n");
    dir.write("layout.csv", "x\n");
    let src = format!(
        "[camera]\ncalibration = \"cal.toml\"\n[interface]\nlayout = \"layout.csv\"\n{extra}"
    );
    let file = dir.write("dgui.toml", &format!("{src}{SITE_TOML}"));
    (config::load_with(&file, &ok_files()), src)
}

fn errors(dir: &Scratch, extra: &str) -> (Vec<Diagnostic>, String) {
    let (r, src) = load(dir, extra);
    (r.err().map(|e| e.errors).unwrap_or_default(), src)
}

fn find<'a>(ds: &'a [Diagnostic], field: &str) -> &'a Diagnostic {
    ds.iter()
        .find(|d| d.field == field)
        .unwrap_or_else(|| panic!("no diagnostic for {field}: {ds:#?}"))
}

fn line_of(src: &str, needle: &str) -> usize {
    src.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

#[test]
fn defaults_signal_everything_on_the_default_device() {
    let dir = Scratch::new("fbcfg-def");
    let (r, _) = load(&dir, "");
    let f = r.unwrap().config.feedback;
    assert!(f.sound);
    assert_eq!(f.device, "default");
    assert_eq!(f.rate_hz, 16_000);
    assert_eq!(f.cues, FeedbackCue::ALL.to_vec());
    assert_eq!(f.lights.command, None);
}

#[test]
fn feedback_mistakes_are_named_with_file_line_and_field() {
    let dir = Scratch::new("fbcfg-bad");
    let (errs, src) = errors(
        &dir,
        "[feedback]\nvolume = 1.5\nrate_hz = 4000\ncues = [\"activation\", \"beep\"]\ndevice = \"\"\nmax_per_s = 0\nloud = true\n[feedback.lights]\ntimeout_ms = 0\n",
    );
    for (field, needle, problem) in [
        ("feedback.volume", "volume", Problem::OutOfRange),
        ("feedback.rate_hz", "rate_hz", Problem::OutOfRange),
        ("feedback.cues", "cues", Problem::OutOfRange),
        ("feedback.device", "device", Problem::OutOfRange),
        ("feedback.max_per_s", "max_per_s", Problem::OutOfRange),
        ("feedback.loud", "loud", Problem::UnknownKey),
        (
            "feedback.lights.timeout_ms",
            "timeout_ms",
            Problem::OutOfRange,
        ),
    ] {
        let d = find(&errs, field);
        assert_eq!(
            (d.problem, d.line),
            (problem, Some(line_of(&src, needle))),
            "{d}"
        );
        assert!(
            d.to_string()
                .starts_with(&format!("{}:", dir.path("dgui.toml").display())),
            "{d}"
        );
    }
    let d = find(&errs, "feedback.cues");
    assert!(
        d.message.contains("element 1")
            && d.message.contains("\"beep\"")
            && d.message.contains("\"estop\""),
        "{d}"
    );
    let (errs, _) = errors(&dir, "[feedback]\ncues = \"estop\"\nsound = \"yes\"\n");
    assert_eq!(find(&errs, "feedback.cues").problem, Problem::WrongType);
    assert_eq!(find(&errs, "feedback.sound").problem, Problem::WrongType);
}

#[test]
fn a_missing_light_program_is_a_warning_and_relative_paths_resolve() {
    let dir = Scratch::new("fbcfg-lights");
    let (r, src) = load(
        &dir,
        "[feedback.lights]\ncommand = \"bin/dgui-lights\"\ntimeout_ms = 250\n",
    );
    let loaded = r.unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        loaded.config.feedback.lights.command,
        Some(dir.path("bin/dgui-lights"))
    );
    let w = find(&loaded.warnings, "feedback.lights.command");
    assert_eq!(
        (w.severity, w.problem, w.line),
        (
            Severity::Warning,
            Problem::Host,
            Some(line_of(&src, "command"))
        )
    );
    // Present and executable: no warning.
    dir.write("bin/dgui-lights", "#!/bin/sh\n");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(
        dir.path("bin/dgui-lights"),
        std::fs::Permissions::from_mode(0o755),
    )
    .unwrap();
    let (r, _) = load(&dir, "[feedback.lights]\ncommand = \"bin/dgui-lights\"\n");
    assert!(r.unwrap().warnings.is_empty());
}

#[test]
fn leaving_out_the_estop_cue_is_warned_about() {
    let dir = Scratch::new("fbcfg-estop");
    let (r, _) = load(&dir, "[feedback]\ncues = [\"mode\", \"mode\"]\n");
    let loaded = r.unwrap();
    let ws: Vec<_> = loaded
        .warnings
        .iter()
        .filter(|d| d.field == "feedback.cues")
        .map(|d| d.message.clone())
        .collect();
    assert!(ws.iter().any(|m| m.contains("listed twice")), "{ws:?}");
    assert!(
        ws.iter().any(|m| m.contains("\"estop\" is not listed")),
        "{ws:?}"
    );
    // Nothing signalled at all: nothing to warn about.
    let (r, _) = load(&dir, "[feedback]\nsound = false\ncues = []\n");
    assert!(r.unwrap().warnings.is_empty());
}

#[test]
fn check_config_summarises_feedback() {
    let dir = Scratch::new("fbcfg-cli");
    let good = dir.valid_config();
    let out = Command::new(DGUI)
        .args(["check-config"])
        .arg(&good)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("feedback   sound on ALSA \"default\" at 16000 Hz")
            && stdout.contains("cues activation,estop,mode,refused,confirm"),
        "{stdout}"
    );
}
