//! Session recording: what the glasses sent, as they sent it.
//!
//! `livedata.jsonl` holds the live-data datagrams one per line — the same JSON-lines form
//! the glasses write to their SD card (`livedata.json`) — and `scene.ts` the MPEG-TS bytes
//! of the scene video. A replay reads both back through the same parser and demuxer.
//! `frame_times.txt` holds, per delivered frame, its PTS and the device time the live
//! client gave it: live, a frame is timed by the sync pairs that had arrived when it was
//! decoded, which depends on how the two sockets interleaved; a replay that re-derived it
//! from all pairs could differ by tens of microseconds (seen under load), and the frame
//! time decides which gaze samples merge with which frame.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;

pub const LIVEDATA: &str = "livedata.jsonl";
pub const SCENE: &str = "scene.ts";
pub const FRAME_TIMES: &str = "frame_times.txt";

pub struct Recorder {
    dir: PathBuf,
}

impl Recorder {
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating recording folder {}", dir.display()))?;
        Ok(Recorder {
            dir: dir.to_path_buf(),
        })
    }

    pub fn livedata(&self) -> LineSink {
        LineSink::create(&self.dir.join(LIVEDATA))
    }

    pub fn scene(&self) -> ByteSink {
        ByteSink::create(&self.dir.join(SCENE))
    }

    pub fn frame_times(&self) -> LineSink {
        LineSink::create(&self.dir.join(FRAME_TIMES))
    }
}

/// `pts device_ts` per line, both decimal.
pub fn frame_time_line(pts: u64, device_ts: u64) -> String {
    format!("{pts} {device_ts}")
}

/// The frame times of a recording; lines that do not parse are skipped (a recording cut
/// short ends mid-line), and such frames fall back to the sync pairs.
pub fn read_frame_times(path: &Path) -> std::collections::HashMap<u64, u64> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let (a, b) = l.split_once(' ')?;
            Some((a.parse().ok()?, b.parse().ok()?))
        })
        .collect()
}

/// Datagrams as lines. One with a newline or invalid UTF-8 cannot be a line and is
/// skipped (the parser would reject it anyway). Write errors stop the recording, not
/// the source.
pub struct LineSink {
    w: Option<BufWriter<File>>,
    pub skipped: u64,
}

impl LineSink {
    pub fn create(path: &Path) -> Self {
        let w = File::create(path)
            .map_err(|e| tracing::error!("recording disabled: {}: {e}", path.display()))
            .ok()
            .map(BufWriter::new);
        LineSink { w, skipped: 0 }
    }

    pub fn write_line(&mut self, bytes: &[u8]) {
        if bytes.contains(&b'\n') || std::str::from_utf8(bytes).is_err() {
            self.skipped += 1;
            return;
        }
        if let Some(w) = &mut self.w {
            if w.write_all(bytes).and_then(|_| w.write_all(b"\n")).is_err() {
                self.w = None;
            }
        }
    }
}

pub struct ByteSink {
    w: Option<BufWriter<File>>,
}

impl ByteSink {
    pub fn create(path: &Path) -> Self {
        let w = File::create(path)
            .map_err(|e| tracing::error!("recording disabled: {}: {e}", path.display()))
            .ok()
            .map(BufWriter::new);
        ByteSink { w }
    }

    pub fn write(&mut self, bytes: &[u8]) {
        if let Some(w) = &mut self.w {
            if w.write_all(bytes).is_err() {
                self.w = None;
            }
        }
    }
}
