//! H.264 decoding in an `ffmpeg` subprocess, fed access units we demuxed ourselves.
//!
//! Why a subprocess: OpenCV 4.6 cannot decode from memory, and we must keep the PTS of
//! each unit (see `mpegts`). ffmpeg reads Annex B from stdin and writes raw BGR frames of
//! a fixed size to stdout. Every unit fed from an IDR on yields exactly one picture, and
//! pictures come out in presentation order, so the k-th picture out carries the smallest
//! PTS still pending — correct with or without B-frames.
//!
//! That 1:1 count is kept by [`DecodeGate`]: decoding starts at an IDR, and after a
//! damaged or dropped unit nothing is fed until the next IDR (a decoder given a broken
//! reference chain may conceal, merge or drop pictures, and the count would slip).
//!
//! Each unit is written without its leading access-unit delimiter and followed by one, so
//! ffmpeg's parser sees the end of the picture at once instead of one frame later.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use anyhow::Context;
use dgui_rt::time::Instant;
use opencv::core::{Mat, Scalar, CV_8UC3};
use opencv::prelude::*;

use super::clock::monotonic_now;
use super::mpegts::{nal_units, AccessUnit, PTS_MASK};

const AUD: [u8; 6] = [0, 0, 0, 1, 0x09, 0xF0];

/// Whether an access unit may go to the decoder, sans-IO.
#[derive(Clone, Debug, Default)]
pub struct DecodeGate {
    synced: bool,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum GateDecision {
    Feed,
    /// Waiting for an IDR.
    SkipUntilIdr,
    /// Damaged unit: dropped, and decoding resynchronises at the next IDR.
    Damaged,
}

impl DecodeGate {
    pub fn decide(&mut self, au: &AccessUnit) -> GateDecision {
        if !au.intact {
            self.synced = false;
            return GateDecision::Damaged;
        }
        if au.keyframe {
            self.synced = true;
        }
        if self.synced {
            GateDecision::Feed
        } else {
            GateDecision::SkipUntilIdr
        }
    }
    /// A unit that passed the gate could not be fed after all (queue full).
    pub fn lost(&mut self) {
        self.synced = false;
    }
}

/// One decoded picture.
pub struct DecodedFrame {
    /// 33-bit PTS of the unit it came from.
    pub pts: u64,
    pub image: Mat,
    /// When its unit was handed to the decoder, and when the picture was out.
    pub fed_at: Instant,
    pub decoded_at: Instant,
}

pub struct H264Decoder {
    child: Child,
    feed: Option<SyncSender<Vec<u8>>>,
    pending: Arc<Mutex<Pending>>,
    threads: Vec<JoinHandle<()>>,
    width: i32,
    height: i32,
}

#[derive(Default)]
struct Pending {
    heap: BinaryHeap<Reverse<(u64, u64)>>, // (unwrapped pts, fed_at µs)
    last: Option<u64>,
}

impl Pending {
    fn unwrap(&mut self, raw: u64) -> u64 {
        let wrap = PTS_MASK + 1;
        let v = match self.last {
            None => raw + wrap,
            Some(near) => {
                let c = (near & !PTS_MASK) | raw;
                [c.saturating_sub(wrap), c, c + wrap]
                    .into_iter()
                    .min_by_key(|&v| v.abs_diff(near))
                    .unwrap_or(c)
            }
        };
        self.last = Some(v);
        v
    }
}

impl H264Decoder {
    /// Start `ffmpeg`; decoded pictures (scaled to `width`×`height` if the stream differs)
    /// go to `on_frame` on the decoder's reader thread. `queue` units may wait for the
    /// decoder.
    pub fn spawn(
        width: i32,
        height: i32,
        queue: usize,
        mut on_frame: impl FnMut(DecodedFrame) + Send + 'static,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(
            width > 0 && height > 0 && width % 2 == 0 && height % 2 == 0,
            "bad size {width}x{height}"
        );
        let mut child = crate::sys::children::spawn(
            Command::new("ffmpeg")
                .args(["-hide_banner", "-nostdin", "-loglevel", "error"])
                .args(["-probesize", "32", "-analyzeduration", "0"])
                .args(["-threads", "1", "-f", "h264", "-i", "pipe:0"])
                .args([
                    "-vf",
                    &format!("scale={width}:{height}"),
                    "-fps_mode",
                    "passthrough",
                ])
                // Output side single-threaded too: see the module comment.
                .args([
                    "-threads",
                    "1",
                    "-pix_fmt",
                    "bgr24",
                    "-f",
                    "rawvideo",
                    "-flush_packets",
                    "1",
                    "pipe:1",
                ])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped()),
        )
        .context("starting ffmpeg (apt package ffmpeg) for H.264 decoding")?;
        let mut stdin = child.stdin.take().context("ffmpeg stdin")?;
        let mut stdout = child.stdout.take().context("ffmpeg stdout")?;
        let stderr = child.stderr.take().context("ffmpeg stderr")?;
        let (tx, rx) = mpsc::sync_channel::<Vec<u8>>(queue.max(1));
        let pending = Arc::new(Mutex::new(Pending::default()));
        let mut threads = Vec::new();
        threads.push(
            std::thread::Builder::new()
                .name("h264-feed".into())
                .spawn(move || {
                    for bytes in rx {
                        if stdin.write_all(&bytes).and_then(|_| stdin.flush()).is_err() {
                            break;
                        }
                    }
                })?,
        );
        let pend = pending.clone();
        threads.push(
            std::thread::Builder::new()
                .name("h264-out".into())
                .spawn(move || {
                    let n = width as usize * height as usize * 3;
                    loop {
                        let Ok(mut image) = Mat::new_rows_cols_with_default(
                            height,
                            width,
                            CV_8UC3,
                            Scalar::all(0.0),
                        ) else {
                            break;
                        };
                        let Ok(buf) = image.data_bytes_mut() else {
                            break;
                        };
                        debug_assert_eq!(buf.len(), n);
                        if stdout.read_exact(buf).is_err() {
                            break;
                        }
                        let decoded_at = monotonic_now();
                        let Some(Reverse((pts, fed))) =
                            pend.lock().map(|mut p| p.heap.pop()).unwrap_or(None)
                        else {
                            tracing::warn!("decoder produced a picture with no pending unit");
                            continue;
                        };
                        on_frame(DecodedFrame {
                            pts: pts & PTS_MASK,
                            image,
                            fed_at: Instant::from_micros(fed),
                            decoded_at,
                        });
                    }
                })?,
        );
        threads.push(
            std::thread::Builder::new()
                .name("h264-log".into())
                .spawn(move || {
                    for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                        tracing::debug!(target: "dgui::gaze::ffmpeg", "{line}");
                    }
                })?,
        );
        Ok(H264Decoder {
            child,
            feed: Some(tx),
            pending,
            threads,
            width,
            height,
        })
    }

    pub fn size(&self) -> (i32, i32) {
        (self.width, self.height)
    }

    /// Hand a unit to the decoder. `block`: wait for room (replays) or give up at once
    /// (live: returns `false`, the caller must resynchronise at the next IDR).
    pub fn feed(&self, au: &AccessUnit, block: bool) -> bool {
        let Some(tx) = &self.feed else { return false };
        let mut bytes = Vec::with_capacity(au.data.len() + 16);
        for (t, nal) in nal_units(&au.data) {
            if t != 9 {
                bytes.extend_from_slice(&[0, 0, 0, 1]);
                bytes.extend_from_slice(nal);
            }
        }
        bytes.extend_from_slice(&AUD);
        // Register the PTS before the bytes can reach ffmpeg, so the reader finds it.
        let key = {
            let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
            let k = (p.unwrap(au.pts), monotonic_now().as_micros());
            p.heap.push(Reverse(k));
            k
        };
        let sent = if block {
            tx.send(bytes).is_ok()
        } else {
            match tx.try_send(bytes) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => false,
            }
        };
        if !sent {
            let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
            p.heap.retain(|Reverse(k)| *k != key);
        }
        sent
    }

    /// Stop feeding and wait for the pictures still in the decoder (end of a replay).
    pub fn finish(mut self) {
        self.feed = None;
        let _ = self.child.wait();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for H264Decoder {
    fn drop(&mut self) {
        self.feed = None;
        if crate::sys::children::owned(self.child.id()) {
            let _ = self.child.kill();
            let _ = self.child.wait();
            crate::sys::children::reaped(self.child.id());
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn au(keyframe: bool, intact: bool) -> AccessUnit {
        AccessUnit {
            pts: 0,
            data: vec![],
            keyframe,
            intact,
        }
    }

    #[test]
    fn gate_starts_at_idr_and_resyncs_after_damage() {
        let mut g = DecodeGate::default();
        use GateDecision::*;
        let seq = [
            au(false, true),
            au(true, true),
            au(false, true),
            au(false, false),
            au(false, true),
            au(true, true),
        ];
        let got: Vec<_> = seq.iter().map(|a| g.decide(a)).collect();
        assert_eq!(got, [SkipUntilIdr, Feed, Feed, Damaged, SkipUntilIdr, Feed]);
    }
}
