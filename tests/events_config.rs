//! `[events]` in dgui.toml: every mistake named with file, line and field, the whole
//! file refused (nothing half-applied), relative paths resolved.

#[path = "appliance_common/mod.rs"]
mod common;

use common::*;
use dgui::config::{self, Diagnostic, FileChecks, OutputKind, Problem};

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

fn find<'a>(ds: &'a [Diagnostic], field: &str) -> &'a Diagnostic {
    ds.iter()
        .find(|d| d.field == field)
        .unwrap_or_else(|| panic!("no diagnostic for {field}: {ds:#?}"))
}

fn line_of(src: &str, needle: &str) -> usize {
    src.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

const GOOD: &str = r#"[events]
queue = 16
record = "events.jsonl"

[[events.output]]
kind = "mqtt"
name = "home"
broker = "127.0.2.9:1884"
events = ["lamp", "door"]
min_interval_ms = 500
when_estop = true

[[events.output]]
kind = "command"
program = "bin/lamp"
timeout_ms = 250
confirm = false
"#;

#[test]
fn events_outputs_read_with_their_defaults_and_resolved_paths() {
    let dir = Scratch::new("evcfg-ok");
    let (r, _) = load(&dir, GOOD);
    let e = r.unwrap_or_else(|e| panic!("{e}")).config.events;
    assert_eq!(e.queue, 16);
    assert_eq!(e.record, Some(dir.path("events.jsonl")));
    assert_eq!(e.outputs.len(), 2);
    let m = &e.outputs[0];
    assert_eq!(m.name, "home");
    assert_eq!(m.events, ["lamp", "door"]);
    assert_eq!(m.min_interval_ms, 500);
    assert!(m.when_disarmed && m.when_estop && !m.confirm);
    let OutputKind::Mqtt(mq) = &m.kind else {
        panic!("{m:?}")
    };
    assert_eq!((mq.host.as_str(), mq.port), ("127.0.2.9", 1884));
    assert!(mq.discovery);
    assert_eq!(mq.discovery_prefix, "homeassistant");
    let c = &e.outputs[1];
    assert_eq!(c.name, "command1");
    // E-stop is off by default; Disarmed on.
    assert!(c.when_disarmed && !c.when_estop);
    let OutputKind::Command(cmd) = &c.kind else {
        panic!("{c:?}")
    };
    assert_eq!(cmd.program, dir.path("bin/lamp"));
    assert_eq!(cmd.timeout_ms, 250);
    // No [events] at all: no outputs.
    let (r, _) = load(&dir, "");
    assert!(r.unwrap().config.events.outputs.is_empty());
}

#[test]
fn events_mistakes_are_named_with_file_line_and_field_and_refuse_the_file() {
    let dir = Scratch::new("evcfg-bad");
    let bad = r#"[events]
queue = 0

[[events.output]]
kind = "mqtt"
broker = "127.0.2.9:99999"
topic_prefix = "dgui/#"
keep_alive_s = 0
program = "x"

[[events.output]]
kind = "lamp"

[[events.output]]
kind = "command"
timeout_ms = 5
confirm = true
"#;
    let (r, src) = load(&dir, bad);
    let errs = r.expect_err("a bad [events] must refuse the file").errors;
    for (field, needle, problem) in [
        ("events.queue", "queue", Problem::OutOfRange),
        ("events.output[0].broker", "broker", Problem::OutOfRange),
        (
            "events.output[0].topic_prefix",
            "topic_prefix",
            Problem::OutOfRange,
        ),
        (
            "events.output[0].keep_alive_s",
            "keep_alive_s",
            Problem::OutOfRange,
        ),
        // A command's key in an MQTT output.
        ("events.output[0].program", "program", Problem::UnknownKey),
        ("events.output[1].kind", "\"lamp\"", Problem::OutOfRange),
        (
            "events.output[2].timeout_ms",
            "timeout_ms = 5",
            Problem::OutOfRange,
        ),
        ("events.output[2].confirm", "confirm", Problem::OutOfRange),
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
    assert!(find(&errs, "events.output[0].broker")
        .message
        .contains("99999"));
    // The command output without its program names the missing key.
    let d = find(&errs, "events.output[2].program");
    assert_eq!(d.problem, Problem::MissingKey, "{d}");
    // Two outputs with one client id on one broker.
    let (r, _) = load(
        &dir,
        "[[events.output]]\nkind = \"mqtt\"\nbroker = \"h\"\n[[events.output]]\nkind = \"mqtt\"\nbroker = \"h:1883\"\nname = \"b\"\n",
    );
    let errs = r.unwrap_err().errors;
    assert!(
        find(&errs, "events.output[1].client_id")
            .message
            .contains("same broker"),
        "{errs:#?}"
    );
}

/// `dgui replay --events dgui.toml RECORD`: a record the service's gates wrote replays
/// clean through the configured outputs; a tampered decision is found and fails the run.
#[test]
fn events_record_replays_clean_through_dgui_replay_and_a_tampered_line_fails() {
    use dgui::events::counters::EventCounters;
    use dgui::events::dispatch::{Delivery, Dispatcher};
    use dgui::events::EventActivation;
    use dgui_rt::mode::Mode;
    use dgui_rt::time::Instant;

    let dir = Scratch::new("evcfg-replay");
    let config = dir.valid_config();
    let record = dir.path("events.jsonl");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        format!(
            "{text}\n[events]\nrecord = \"{}\"\n[[events.output]]\nkind = \"command\"\nname = \"cmd\"\nprogram = \"/bin/true\"\nmin_interval_ms = 300\nwhen_disarmed = false\n",
            record.display()
        ),
    )
    .unwrap();
    let loaded = config::load(&config).unwrap_or_else(|e| panic!("{e}"));
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (_tx, shut) = tokio::sync::watch::channel(false);
    let (mut d, _) = Dispatcher::start(
        &loaded.config.events,
        &[],
        std::sync::Arc::new(EventCounters::default()),
        shut,
        rt.handle(),
    )
    .unwrap();
    for (i, (ms, mode)) in [
        (0, Mode::Armed),
        (100, Mode::Armed),
        (500, Mode::Disarmed),
        (900, Mode::Paused),
    ]
    .into_iter()
    .enumerate()
    {
        let ev = EventActivation {
            event: "lamp".into(),
            button_id: "L".into(),
            label: None,
            at_ns: ms * 1_000_000,
        };
        d.handle(
            &Delivery {
                ev,
                confirmed: false,
            },
            mode,
            Instant::from_millis(i as u64),
        );
    }
    drop(d);
    let replay = || {
        std::process::Command::new(DGUI)
            .args(["replay", "--events"])
            .arg(&config)
            .arg(&record)
            .output()
            .unwrap()
    };
    let out = replay();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("4 deliveries replayed, 0 mismatches"),
        "{stdout}"
    );
    let rec = std::fs::read_to_string(&record).unwrap();
    assert_eq!(
        rec.lines()
            .map(|l| serde_json::from_str::<dgui::events::record::Line>(l)
                .unwrap()
                .outputs["cmd"]
                .clone())
            .collect::<Vec<_>>(),
        ["send", "rate-limited", "disarmed", "send"]
    );
    // The rate-limited line claims it went out.
    std::fs::write(&record, rec.replacen("\"rate-limited\"", "\"send\"", 1)).unwrap();
    let out = replay();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("first mismatch at line 2"), "{stdout}");
}
