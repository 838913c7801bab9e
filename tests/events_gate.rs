//! The environment buttons' gates as properties over random activation sequences: the
//! rate limit, the mode settings (E-stop off by default), the confirm pass, and the
//! events record replaying to the same decisions.

use std::collections::HashMap;

use dgui::events::config::{CommandConfig, EventsConfig, OutputConfig, OutputKind};
use dgui::events::counters::EventCounters;
use dgui::events::dispatch::{Delivery, Dispatcher};
use dgui::events::gate::{Decision, Gate};
use dgui::events::EventActivation;
use dgui_rt::mode::{EStopReason, Mode};
use dgui_rt::time::Instant;
use proptest::prelude::*;

const EVENTS: [&str; 3] = ["lamp", "door", "C#3"];

fn mode_of(i: u8) -> Mode {
    match i % 5 {
        0 => Mode::Disarmed,
        1 => Mode::Armed,
        2 => Mode::Paused,
        3 => Mode::EStop(EStopReason::Operator),
        _ => Mode::Retreat(EStopReason::Force),
    }
}

fn output(min_interval_ms: u64, disarmed: bool, estop: bool, confirm: bool) -> OutputConfig {
    let mut o = OutputConfig::new(
        "cmd",
        OutputKind::Command(CommandConfig {
            program: "/bin/true".into(),
            timeout_ms: 1000,
        }),
    );
    o.min_interval_ms = min_interval_ms;
    o.when_disarmed = disarmed;
    o.when_estop = estop;
    o.confirm = confirm;
    o
}

fn ev(i: usize, at_ns: u64) -> EventActivation {
    EventActivation {
        event: EVENTS[i % EVENTS.len()].into(),
        button_id: format!("b{i}"),
        label: None,
        at_ns,
    }
}

/// (event index, gap before it in ms, mode index, confirmed copy?)
fn steps() -> impl Strategy<Value = Vec<(usize, u64, u8, bool)>> {
    prop::collection::vec((0..3usize, 0..1500u64, 0..5u8, any::<bool>()), 1..80)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// No event leaves an output twice within its interval; and once the interval has
    /// passed (in a mode the output works in, on its pass), the next one does leave.
    #[test]
    fn event_rate_limit_holds_per_event(
        s in steps(),
        interval in 0..2000u64,
        disarmed in any::<bool>(),
        estop in any::<bool>(),
        confirm in any::<bool>(),
    ) {
        let mut g = Gate::new(&output(interval, disarmed, estop, confirm));
        let mut last: HashMap<String, u64> = HashMap::new();
        let mut t = 0u64;
        for (e, gap, m, confirmed) in s {
            t += gap * 1_000_000;
            let a = ev(e, t);
            let d = g.decide(&a, mode_of(m), confirmed);
            let prev = last.get(&a.event).copied();
            let due = prev.is_none_or(|p| t >= p + interval * 1_000_000);
            if d == Decision::Send {
                prop_assert!(due, "{} sent again {} ns after the last", a.event, t - prev.unwrap());
                last.insert(a.event.clone(), t);
            }
            if due && confirmed == confirm {
                prop_assert!(d == Decision::Send || d == Decision::Disarmed || d == Decision::EStop, "{d:?}");
            }
            if !due && confirmed == confirm && d != Decision::Disarmed && d != Decision::EStop {
                prop_assert_eq!(d, Decision::RateLimited);
            }
        }
    }

    /// An output acts in E-stop (or its Retreat tail) only when it says `when_estop`, and
    /// while Disarmed only when it says `when_disarmed`; Armed and Paused always pass.
    #[test]
    fn event_outputs_act_in_estop_and_disarmed_only_when_configured(
        s in steps(),
        disarmed in any::<bool>(),
        estop in any::<bool>(),
    ) {
        // No rate limit: only the mode decides.
        let mut g = Gate::new(&output(0, disarmed, estop, false));
        let mut t = 0;
        for (e, gap, m, _) in s {
            t += gap * 1_000_000 + 1;
            let mode = mode_of(m);
            let d = g.decide(&ev(e, t), mode, false);
            match mode {
                Mode::EStop(_) | Mode::Retreat(_) => prop_assert_eq!(d == Decision::Send, estop),
                Mode::Disarmed => prop_assert_eq!(d == Decision::Send, disarmed),
                _ => prop_assert_eq!(d, Decision::Send),
            }
        }
    }

    /// An output that waits for the confirm switch never acts on the unconfirmed copy,
    /// and one that does not never acts twice (on the confirmed copy too).
    #[test]
    fn event_confirm_outputs_act_only_on_the_confirmed_copy(s in steps(), confirm in any::<bool>()) {
        let mut g = Gate::new(&output(0, true, true, confirm));
        let mut t = 0;
        for (e, gap, m, confirmed) in s {
            t += gap * 1_000_000 + 1;
            let d = g.decide(&ev(e, t), mode_of(m), confirmed);
            if confirmed != confirm {
                prop_assert_eq!(d, Decision::NotThisPass);
            }
        }
    }
}

/// The record's decisions replay bit for bit through fresh gates (the service's
/// decisions depend only on what the record holds).
#[test]
fn events_record_replays_to_the_same_decisions() {
    let dir = std::env::temp_dir().join(format!("dgui-evrec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("events.jsonl");
    let mut only_lamp = output(700, false, false, false);
    only_lamp.name = "lamp-only".into();
    only_lamp.events = vec!["lamp".into()];
    let cfg = EventsConfig {
        queue: 8,
        record: Some(path.clone()),
        outputs: vec![output(300, true, false, false), only_lamp],
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (_tx, shut) = tokio::sync::watch::channel(false);
    let counters = std::sync::Arc::new(EventCounters::default());
    let (mut d, _) = Dispatcher::start(&cfg, &[], counters.clone(), shut, rt.handle()).unwrap();
    let mut rng = 0x2545_f491_u64;
    let mut t = 0u64;
    for i in 0..200 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        t += (rng % 400) * 1_000_000;
        let del = Delivery {
            ev: ev((rng >> 20) as usize, t),
            confirmed: rng & 1 << 40 != 0,
        };
        d.handle(&del, mode_of((rng >> 33) as u8), Instant::from_millis(i));
    }
    drop(d);
    let lines = dgui::events::record::read(&path).unwrap();
    assert_eq!(lines.len(), 200);
    assert!(lines.iter().any(|l| l.outputs["cmd"] == "send"));
    assert!(lines.iter().any(|l| l.outputs["cmd"] == "rate-limited"));
    assert!(lines.iter().any(|l| l.outputs["lamp-only"] == "not-listed"));
    assert_eq!(
        dgui::events::record::replay(&cfg, &lines),
        Vec::<usize>::new()
    );
    // A changed setting shows up as mismatching lines.
    let mut other = cfg.clone();
    other.outputs[0].min_interval_ms = 0;
    assert!(!dgui::events::record::replay(&other, &lines).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The command output runs the integrator's program with the event as plain arguments
/// (no shell: nothing in a name or label is interpreted) and kills one that overstays.
#[test]
fn event_command_output_runs_the_program_without_a_shell_and_kills_it_at_its_timeout() {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("dgui-evcmd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("args.txt");
    let prog = dir.join("lamp.sh");
    std::fs::write(
        &prog,
        format!(
            "#!/bin/sh\nfor a in \"$@\"; do printf '%s|' \"$a\" >> {}; done\necho >> {}\n[ \"$2\" = slow ] && sleep 10\nexit 0\n",
            out.display(),
            out.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&prog, std::fs::Permissions::from_mode(0o755)).unwrap();
    let mut o = OutputConfig::new(
        "cmd",
        OutputKind::Command(CommandConfig {
            program: prog.clone(),
            timeout_ms: 200,
        }),
    );
    o.min_interval_ms = 0;
    let cfg = EventsConfig {
        queue: 8,
        record: None,
        outputs: vec![o],
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (_tx, shut) = tokio::sync::watch::channel(false);
    let counters = std::sync::Arc::new(EventCounters::default());
    let (mut d, _) = Dispatcher::start(&cfg, &[], counters.clone(), shut, rt.handle()).unwrap();
    let t0 = dgui_rt::time::monotonic_now();
    let lamp = EventActivation {
        event: "lamp".into(),
        button_id: "L".into(),
        label: Some("Lamp; rm -rf $HOME".into()),
        at_ns: 1,
    };
    d.handle(
        &Delivery {
            ev: lamp,
            confirmed: false,
        },
        Mode::Armed,
        t0,
    );
    let slow = EventActivation {
        event: "slow".into(),
        button_id: "S".into(),
        label: None,
        at_ns: 2,
    };
    d.handle(
        &Delivery {
            ev: slow,
            confirmed: false,
        },
        Mode::Armed,
        t0,
    );
    let start = std::time::Instant::now();
    loop {
        d.poll(dgui_rt::time::monotonic_now());
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        if text.lines().count() >= 2
            && counters
                .command_failed
                .load(std::sync::atomic::Ordering::Relaxed)
                >= 1
        {
            assert!(
                text.lines()
                    .any(|l| l == "event|lamp|L|Lamp; rm -rf $HOME|"),
                "{text}"
            );
            assert!(text.lines().any(|l| l == "event|slow|S|"), "{text}");
            break;
        }
        assert!(start.elapsed().as_secs() < 10, "{text}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(counters.sent.load(std::sync::atomic::Ordering::Relaxed), 2);
    let _ = std::fs::remove_dir_all(&dir);
}
