//! The `[confirm]` section: defaults off, every mistake named by file:line: field, and the
//! effective setting shown by `dgui check-config`.

#[path = "appliance_common/mod.rs"]
mod common;

use common::*;
use dgui::config::{self, Diagnostic, FileChecks, Problem, Severity, SwitchKind};
use dgui::confirm::gpio::{Bias, Edge};
use dgui_rt::intent::Action;

fn ok_files() -> FileChecks {
    FileChecks {
        layout: |_| Ok(()),
        calibration: |_| Ok(()),
    }
}

/// `src` as `dir/dgui.toml`, with the two files every config references in place and the
/// site's values after it.
fn load(dir: &Scratch, src: &str) -> Result<config::Loaded, Vec<Diagnostic>> {
    dir.write("camera/tobii-g2-1080p.toml", "fx = 1\n");
    dir.write("layouts/default.toml", "x\n");
    let file = dir.write("dgui.toml", &format!("{src}{SITE_TOML}"));
    config::load_with(&file, &ok_files()).map_err(|e| e.errors)
}

fn line_of(src: &str, needle: &str) -> usize {
    src.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

fn find<'a>(errs: &'a [Diagnostic], field: &str) -> &'a Diagnostic {
    errs.iter().find(|d| d.field == field).unwrap_or_else(|| {
        panic!(
            "no error for {field}: {:#?}",
            errs.iter().map(|d| d.to_string()).collect::<Vec<_>>()
        )
    })
}

#[test]
fn confirm_is_off_by_default_and_gates_all_but_stops() {
    let dir = Scratch::new("cfm-default");
    let c = load(&dir, "").unwrap().config.confirm;
    assert!(!c.enabled);
    assert_eq!(c.window_ms, 3000);
    let listed: Vec<Action> = c.actions.0.iter().collect();
    assert_eq!(
        listed,
        [
            Action::GripperOpen,
            Action::GripperClose,
            Action::Arm,
            Action::Resume,
            Action::ResetEStop
        ]
    );
}

#[test]
fn a_full_gpio_section_reads_back() {
    let dir = Scratch::new("cfm-gpio");
    let src = "[confirm]\nenabled = true\nwindow_ms = 1500\nactions = [\"gripper_close\", \"arm\"]\nsource = \"gpio\"\n[confirm.gpio]\nchip = \"/dev/gpiochip1\"\nline = 17\nactive_low = true\nedge = \"falling\"\nbias = \"pull-up\"\ndebounce_ms = 30\n";
    let loaded = load(&dir, src).unwrap_or_else(|e| panic!("{e:#?}"));
    let c = &loaded.config.confirm;
    assert_eq!(c.source, SwitchKind::Gpio);
    assert_eq!(c.gpio.line, Some(17));
    assert_eq!((c.gpio.edge, c.gpio.bias), (Edge::Falling, Bias::PullUp));
    assert!(c.gate().needs(Action::Arm) && !c.gate().needs(Action::GripperOpen));
    assert_eq!(c.gate().window.as_micros(), 1_500_000);
    // The chip is absent on this host: a warning, not an error (it may appear later).
    let w = loaded
        .warnings
        .iter()
        .find(|d| d.field == "confirm.gpio.chip")
        .expect("host warning");
    assert_eq!((w.severity, w.problem), (Severity::Warning, Problem::Host));
    // Every key written was read (the loader is the only schema; nothing else checks it).
    assert!(c.enabled && c.gpio.active_low);
    assert_eq!(c.gpio.chip, std::path::Path::new("/dev/gpiochip1"));
    assert_eq!(c.gpio.debounce_ms, 30);
    assert_eq!(c.evdev, config::Config::default().confirm.evdev);
}

#[test]
fn bad_names_window_and_paths_are_named_with_file_line_and_field() {
    let dir = Scratch::new("cfm-bad");
    let src = "[confirm]\nenabled = true\nwindow_ms = 0\nactions = [\"gripper_close\", \"grab_cup\"]\nsource = \"bluetooth\"\n[confirm.evdev]\ndevice = \"input/event3\"\nkey = \"KEY_ENTR\"\n[confirm.gpio]\ndebounce_ms = 5000\nedge = \"both\"\n";
    let errs = load(&dir, src).unwrap_err();
    let at = |field: &str, needle: &str, problem: Problem| {
        let d = find(&errs, field);
        assert_eq!(d.line, Some(line_of(src, needle)), "{d}");
        assert_eq!(d.problem, problem, "{d}");
        assert!(
            d.to_string()
                .starts_with(&format!("{}:", dir.path("dgui.toml").display())),
            "{d}"
        );
        d.message.clone()
    };
    assert!(at("confirm.window_ms", "window_ms", Problem::OutOfRange).contains("1..=60000"));
    let m = at("confirm.actions", "grab_cup", Problem::OutOfRange);
    assert!(m.contains("element 1") && m.contains("\"grab_cup\""), "{m}");
    at("confirm.source", "bluetooth", Problem::OutOfRange);
    assert!(at("confirm.evdev.device", "input/event3", Problem::OutOfRange).contains("absolute"));
    let m = at("confirm.evdev.key", "KEY_ENTR", Problem::OutOfRange);
    assert!(m.contains("KEY_ENTER"), "lists the known names: {m}");
    at(
        "confirm.gpio.debounce_ms",
        "debounce_ms",
        Problem::OutOfRange,
    );
    at("confirm.gpio.edge", "both", Problem::OutOfRange);
}

#[test]
fn a_stop_can_never_be_made_to_wait_for_the_switch() {
    let dir = Scratch::new("cfm-stop");
    for stop in ["pause", "disarm", "toggle_pause", "none"] {
        let src = format!("[confirm]\nactions = [\"arm\", \"{stop}\"]\n");
        let errs = load(&dir, &src).unwrap_err();
        let d = find(&errs, "confirm.actions");
        assert_eq!(d.line, Some(2));
        assert!(d.message.contains(stop), "{d}");
    }
}

#[test]
fn enabled_without_a_device_or_line_points_at_the_source() {
    let dir = Scratch::new("cfm-missing");
    let src = "[confirm]\nenabled = true\nsource = \"evdev\"\n";
    let d = find(&load(&dir, src).unwrap_err(), "confirm.evdev.device").clone();
    assert_eq!(
        (d.problem, d.line),
        (Problem::Inconsistent, Some(line_of(src, "source")))
    );
    let src = "[confirm]\nenabled = true\nsource = \"gpio\"\n";
    let d = find(&load(&dir, src).unwrap_err(), "confirm.gpio.line").clone();
    assert_eq!(d.line, Some(line_of(src, "source")));
    // Disabled, the same omissions are fine.
    assert!(load(&dir, "[confirm]\nsource = \"gpio\"\n").is_ok());
}

#[test]
fn key_codes_by_number_and_unknown_keys_in_the_section() {
    let dir = Scratch::new("cfm-keys");
    let c = load(&dir, "[confirm.evdev]\nkey = 256\n").unwrap().config;
    assert_eq!(c.confirm.evdev.key.0, 0x100);
    let errs = load(&dir, "[confirm.evdev]\nkey = 70000\ngrap = true\n").unwrap_err();
    assert_eq!(find(&errs, "confirm.evdev.key").line, Some(2));
    let d = find(&errs, "confirm.evdev.grap");
    assert_eq!(d.problem, Problem::UnknownKey);
    assert!(d.message.contains("did you mean 'grab'"), "{d}");
}

#[test]
fn check_config_summarises_an_enabled_switch() {
    let dir = Scratch::new("cfm-cli");
    let file = dir.valid_config();
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("enabled = false\nwindow_ms", "enabled = true\nwindow_ms");
    let text = text.replace(
        "# device = \"/dev/input/by-id/usb-Example_Switch-event-kbd\"",
        "device = \"/dev/null\"",
    );
    std::fs::write(&file, text).unwrap();
    let out = std::process::Command::new(DGUI)
        .args(["check-config", file.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("confirm    gripper_open, gripper_close, arm, resume, reset_estop wait up to 3000 ms for KEY_ENTER on /dev/null, grabbed"),
        "{stdout}"
    );
}
