//! The events' session record: one JSON line per delivery (an activation, or its
//! confirmed copy) with the mode it met and every output's decision. Beside the RT
//! session log rather than in it: events never reach the executive, so its replay stays
//! bit for bit what it was; this record replays through the same pure gates instead.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::Path;

use anyhow::Context;
use dgui_rt::mode::Mode;
use serde::{Deserialize, Serialize};

use super::config::EventsConfig;
use super::gate::{Decision, Gate};
use super::EventActivation;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Line {
    pub at_ns: u64,
    pub event: String,
    pub button: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    pub confirmed: bool,
    /// `Mode::code()`: replay needs the exact mode, the name would lose the reason.
    pub mode: u8,
    /// Output name ⇒ decision name; a queue-full drop after `send` says `send-dropped`.
    pub outputs: BTreeMap<String, String>,
}

impl Line {
    pub fn activation(&self) -> EventActivation {
        EventActivation {
            event: self.event.clone(),
            button_id: self.button.clone(),
            label: self.label.clone(),
            at_ns: self.at_ns,
        }
    }
}

pub struct Recorder {
    w: std::io::BufWriter<std::fs::File>,
    path: std::path::PathBuf,
    failed: bool,
}

impl Recorder {
    pub fn create(path: &Path) -> anyhow::Result<Recorder> {
        let f = std::fs::File::create(path)
            .with_context(|| format!("creating the events record {}", path.display()))?;
        Ok(Recorder {
            w: std::io::BufWriter::new(f),
            path: path.to_path_buf(),
            failed: false,
        })
    }

    pub fn write(&mut self, line: &Line) {
        let r = serde_json::to_writer(&mut self.w, line)
            .map_err(std::io::Error::other)
            .and_then(|_| self.w.write_all(b"\n"))
            .and_then(|_| self.w.flush());
        if let Err(e) = r {
            if !self.failed {
                tracing::warn!("events record {}: {e}; not recording", self.path.display());
            }
            self.failed = true;
        }
    }
}

pub fn read(path: &Path) -> anyhow::Result<Vec<Line>> {
    let f = std::fs::File::open(path)
        .with_context(|| format!("opening the events record {}", path.display()))?;
    let mut out = Vec::new();
    for (i, l) in std::io::BufReader::new(f).lines().enumerate() {
        let l = l?;
        if l.trim().is_empty() {
            continue;
        }
        out.push(
            serde_json::from_str(&l).with_context(|| {
                format!("{}:{}: not an events record line", path.display(), i + 1)
            })?,
        );
    }
    Ok(out)
}

/// Feeds the recorded deliveries through fresh gates built from `cfg` and returns the
/// lines (1-based) whose decisions differ from the recorded ones.
pub fn replay(cfg: &EventsConfig, lines: &[Line]) -> Vec<usize> {
    let mut gates: Vec<(String, Gate)> = cfg
        .outputs
        .iter()
        .map(|o| (o.name.clone(), Gate::new(o)))
        .collect();
    let mut bad = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let mode = Mode::from_code(l.mode).unwrap_or(Mode::Disarmed);
        let ev = l.activation();
        let ok = gates.iter_mut().all(|(name, g)| {
            let d = g.decide(&ev, mode, l.confirmed);
            let rec = l.outputs.get(name).map(String::as_str).unwrap_or("");
            let rec = rec.strip_suffix("-dropped").unwrap_or(rec);
            Decision::from_name(rec) == Some(d)
        });
        if !ok {
            bad.push(i + 1);
        }
    }
    bad
}
