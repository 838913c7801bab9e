//! `[events]`: the environment buttons' outputs (`events::config`). Each
//! `[[events.output]]` names its `kind` first; only that kind's keys are read, so a key
//! of the other kind is reported as unknown at its line.

use super::diagnostic::Problem;
use super::validate::Checker;
use crate::events::config::{CommandConfig, EventsConfig, MqttConfig, OutputConfig, OutputKind};
use crate::interface::tomlwalk::Table;

pub fn read(root: &Table<'_, '_>, c: &mut EventsConfig) {
    let s = root.section("events");
    s.field("queue", &mut c.queue);
    s.opt_field("record", &mut c.record);
    for (i, t) in s.tables("output").into_iter().enumerate() {
        if let Some(o) = read_output(&t, i) {
            c.outputs.push(o);
        }
        t.finish();
    }
    s.finish();
}

fn read_output(t: &Table<'_, '_>, i: usize) -> Option<OutputConfig> {
    let kind = match t.require("kind").and_then(|v| v.str().map(|s| (s, v))) {
        Some(("mqtt", _)) => OutputKind::Mqtt(read_mqtt(t)),
        Some(("command", _)) => OutputKind::Command(CommandConfig {
            program: {
                let mut p = std::path::PathBuf::new();
                t.required_field("program", &mut p, "the program to run (no shell)");
                p
            },
            timeout_ms: {
                let mut ms = 1000;
                t.field("timeout_ms", &mut ms);
                ms
            },
        }),
        Some((other, v)) => {
            v.err(format!(
                "unknown output kind \"{other}\" (known: \"mqtt\", \"command\")"
            ));
            return None;
        }
        None => return None,
    };
    let mut o = OutputConfig::new(&format!("{}{i}", kind.name()), kind);
    o.index = i;
    t.field("name", &mut o.name);
    t.field("events", &mut o.events);
    t.field("min_interval_ms", &mut o.min_interval_ms);
    t.field("when_disarmed", &mut o.when_disarmed);
    t.field("when_estop", &mut o.when_estop);
    t.field("confirm", &mut o.confirm);
    Some(o)
}

fn read_mqtt(t: &Table<'_, '_>) -> MqttConfig {
    let mut m = MqttConfig::default();
    let mut broker = String::new();
    t.required_field(
        "broker",
        &mut broker,
        "the broker as \"host\" or \"host:port\" (e.g. \"127.0.0.1:1883\")",
    );
    if !broker.is_empty() {
        match split_broker(&broker) {
            Ok((h, p)) => {
                m.host = h;
                m.port = p;
            }
            Err(why) => t.err("broker", format!("\"{broker}\": {why}")),
        }
    }
    t.field("client_id", &mut m.client_id);
    t.field("topic_prefix", &mut m.topic_prefix);
    t.field("discovery", &mut m.discovery);
    t.field("discovery_prefix", &mut m.discovery_prefix);
    t.field("device_name", &mut m.device_name);
    t.field("keep_alive_s", &mut m.keep_alive_s);
    t.field("backoff_min_ms", &mut m.backoff_min_ms);
    t.field("backoff_max_ms", &mut m.backoff_max_ms);
    m
}

/// `host`, `host:port` or `[v6]:port`.
pub fn split_broker(s: &str) -> Result<(String, u16), String> {
    let (host, port) = if let Some(rest) = s.strip_prefix('[') {
        let (h, tail) = rest.split_once(']').ok_or("unclosed '['")?;
        match tail.strip_prefix(':') {
            Some(p) => (h, Some(p)),
            None if tail.is_empty() => (h, None),
            None => return Err("expected ':PORT' after ']'".into()),
        }
    } else {
        match s.rsplit_once(':') {
            Some((h, p)) if !h.contains(':') => (h, Some(p)),
            Some(_) => (s, None),
            None => (s, None),
        }
    };
    let port = match port {
        None => 1883,
        Some(p) => match p.parse::<u16>() {
            Ok(n) if n > 0 => n,
            _ => return Err(format!("port \"{p}\" is not 1..=65535")),
        },
    };
    super::validate::check_host(host).map_err(|w| format!("host: {w}"))?;
    Ok((host.to_string(), port))
}

/// A topic prefix / client id as MQTT allows it in a topic we publish to.
fn topic_ok(s: &str) -> Result<(), &'static str> {
    if s.is_empty() {
        Err("empty")
    } else if s.contains(['+', '#', '\0']) {
        Err("'+', '#' and NUL are wildcards or forbidden in a topic name")
    } else if s.starts_with('/') || s.ends_with('/') {
        Err("leading or trailing '/' makes an empty topic level")
    } else {
        Ok(())
    }
}

pub fn check(c: &super::Config, k: &mut Checker<'_, '_>) {
    let e = &c.events;
    if !(1..=4096).contains(&e.queue) {
        k.error(
            Problem::OutOfRange,
            "events.queue",
            format!("{} is outside 1..=4096 activations", e.queue),
        );
    }
    let mut names: Vec<&str> = Vec::new();
    let mut ids: Vec<(&str, u16, &str, &str)> = Vec::new();
    for o in &e.outputs {
        let i = o.index;
        let f = |key: &str| format!("events.output[{i}].{key}");
        if names.contains(&o.name.as_str()) {
            k.error(
                Problem::OutOfRange,
                &f("name"),
                format!("\"{}\" names two outputs; give each its own name", o.name),
            );
        }
        names.push(&o.name);
        if o.min_interval_ms > 3_600_000 {
            k.error(
                Problem::OutOfRange,
                &f("min_interval_ms"),
                format!("{} is above one hour", o.min_interval_ms),
            );
        }
        for (j, ev) in o.events.iter().enumerate() {
            if ev.is_empty() {
                k.error(
                    Problem::OutOfRange,
                    &format!("events.output[{i}].events[{j}]"),
                    "an empty event name".into(),
                );
            }
        }
        if o.confirm && !c.confirm.enabled {
            k.error(
                Problem::OutOfRange,
                &f("confirm"),
                "this output waits for the confirm switch, but [confirm] enabled = false: \
                 nothing could ever release it"
                    .into(),
            );
        }
        match &o.kind {
            OutputKind::Mqtt(m) => {
                for (key, v) in [
                    ("client_id", &m.client_id),
                    ("topic_prefix", &m.topic_prefix),
                    ("discovery_prefix", &m.discovery_prefix),
                ] {
                    if let Err(why) = topic_ok(v) {
                        k.error(Problem::OutOfRange, &f(key), format!("\"{v}\": {why}"));
                    }
                }
                if m.client_id.len() > 23 {
                    k.warn(
                        Problem::OutOfRange,
                        &f("client_id"),
                        "longer than the 23 bytes every MQTT 3.1.1 broker must accept".into(),
                    );
                }
                if !(1..=600).contains(&m.keep_alive_s) {
                    k.error(
                        Problem::OutOfRange,
                        &f("keep_alive_s"),
                        format!("{} is outside 1..=600 s", m.keep_alive_s),
                    );
                }
                if m.backoff_min_ms == 0 || m.backoff_min_ms > m.backoff_max_ms {
                    k.error(
                        Problem::OutOfRange,
                        &f("backoff_min_ms"),
                        format!(
                            "{} ms must be positive and at most backoff_max_ms ({} ms)",
                            m.backoff_min_ms, m.backoff_max_ms
                        ),
                    );
                }
                if m.backoff_max_ms > 300_000 {
                    k.error(
                        Problem::OutOfRange,
                        &f("backoff_max_ms"),
                        format!("{} ms is above 5 minutes", m.backoff_max_ms),
                    );
                }
                // Two outputs with one client id on one broker throw each other off.
                if let Some((_, _, _, n)) = ids
                    .iter()
                    .find(|(id, p, h, _)| *id == m.client_id && *p == m.port && *h == m.host)
                {
                    k.error(
                        Problem::OutOfRange,
                        &f("client_id"),
                        format!(
                            "\"{}\" is also output \"{n}\"'s client id on the same broker: the \
                             broker would disconnect one whenever the other connects",
                            m.client_id
                        ),
                    );
                }
                ids.push((&m.client_id, m.port, &m.host, &o.name));
            }
            OutputKind::Command(cmd) => {
                if !(10..=60_000).contains(&cmd.timeout_ms) {
                    k.error(
                        Problem::OutOfRange,
                        &f("timeout_ms"),
                        format!("{} is outside 10..=60000 ms", cmd.timeout_ms),
                    );
                }
            }
        }
    }
}

/// Relative program and record paths are the config file's neighbours.
pub fn resolve_paths(e: &mut EventsConfig, base: &std::path::Path) {
    use super::referenced_files::resolve;
    if let Some(r) = &e.record {
        e.record = Some(resolve(base, r));
    }
    for o in &mut e.outputs {
        if let OutputKind::Command(c) = &mut o.kind {
            c.program = resolve(base, &c.program);
        }
    }
}
