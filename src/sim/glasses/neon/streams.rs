//! The simulated Neon's producers: gaze on a 200 Hz grid of the device clock, and the
//! camera → encoder → access units, each published to the RTSP sessions watching it.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use dgui_rt::time::{monotonic_now, Duration as RtDuration, Instant};
use dgui_wire::mpegts::{nal_units, AccessUnit, TsDemuxer};
use opencv::core::{Mat, Scalar, CV_8UC3};

use super::{Item, Shared, RTP_CLOCK_HZ, TRUTH_KEEP};
use crate::sim::glasses::encoder::Encoder;
use crate::sim::glasses::{FrameProducer, FrameTruth, GazeProducer, SimTime};

/// Subscribers to one stream. A slow one loses units (as over a real network).
#[derive(Default)]
pub(crate) struct Fanout {
    subs: Mutex<Vec<SyncSender<Arc<Item>>>>,
}

impl Fanout {
    pub fn publish(&self, item: Item) {
        let mut subs = self.subs.lock().unwrap_or_else(|e| e.into_inner());
        if subs.is_empty() {
            return;
        }
        let item = Arc::new(item);
        subs.retain(|s| !matches!(s.try_send(item.clone()), Err(TrySendError::Disconnected(_))));
    }

    pub fn len(&self) -> usize {
        self.subs.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    pub fn subscribe(&self, depth: usize) -> Receiver<Arc<Item>> {
        let (tx, rx) = mpsc::sync_channel(depth);
        self.subs.lock().unwrap_or_else(|e| e.into_inner()).push(tx);
        rx
    }
}

/// RTP timestamp (90 kHz) of a device-clock instant.
pub(crate) fn rtp_ts(device_us: u64) -> u32 {
    (u128::from(device_us) * u128::from(RTP_CLOCK_HZ) / 1_000_000) as u32
}

fn wait_until(s: &Shared, due: Instant) -> bool {
    loop {
        if s.stop.load(Ordering::Relaxed) {
            return false;
        }
        let now = monotonic_now();
        if now >= due {
            return true;
        }
        std::thread::sleep((due - now).as_std().min(Duration::from_millis(50)));
    }
}

/// The next grid index not more than 1 s behind (a device that fell behind skips).
fn catch_up(next: u64, period_us: u64, elapsed_us: u64) -> u64 {
    next.max(elapsed_us.saturating_sub(1_000_000) / period_us)
}

pub(crate) fn gaze_loop(s: &Shared, mut producer: Box<dyn GazeProducer>) {
    let period_us = 1_000_000 / u64::from(s.cfg.gaze_hz);
    let (w, h) = (s.cfg.width as f64, s.cfg.height as f64);
    let mut i = 0u64;
    loop {
        i = catch_up(i, period_us, (monotonic_now() - s.t0).as_micros());
        let elapsed_us = i * period_us;
        if !wait_until(s, s.t0 + RtDuration::from_micros(elapsed_us)) {
            return;
        }
        let device_us = s.cfg.device_clock_start_us + elapsed_us;
        let gp = producer.gaze(SimTime {
            elapsed_us,
            device_us,
        });
        let worn = s.worn.load(Ordering::Relaxed) && gp.is_some();
        let [x, y] = gp.unwrap_or([0.0, 0.0]);
        s.gaze_subs.publish(Item::Gaze {
            device_us,
            rtp_ts: rtp_ts(device_us),
            payload: dgui_wire::rtp::encode_neon_gaze((x * w) as f32, (y * h) as f32, worn),
        });
        let mut st = s.stats();
        st.gaze_samples += 1;
        st.gaze_not_worn += u64::from(!worn);
        drop(st);
        i += 1;
    }
}

pub(crate) type CaptureQueue = Arc<Mutex<VecDeque<(u64, u64)>>>;

/// The encoder's MPEG-TS goes through a demuxer to get each picture back as an access
/// unit; its capture time comes from the queue the camera loop fills in order.
pub(crate) fn start_encoder(s: Arc<Shared>) -> anyhow::Result<(Encoder, CaptureQueue)> {
    let queue: CaptureQueue = Arc::default();
    let q = queue.clone();
    let mut demux = TsDemuxer::new();
    let mut aus: Vec<AccessUnit> = Vec::new();
    let enc = Encoder::spawn(s.cfg.width, s.cfg.height, s.cfg.fps, move |ts| {
        demux.push(ts, &mut aus);
        for au in aus.drain(..) {
            let Some((index, device_us)) = q.lock().unwrap_or_else(|e| e.into_inner()).pop_front()
            else {
                continue;
            };
            if au.keyframe {
                learn_params(&s, &au.data);
            }
            let mut st = s.stats();
            if st.truth.len() == TRUTH_KEEP {
                st.truth.pop_front();
            }
            st.truth.push_back(FrameTruth {
                index,
                device_us,
                pts: u64::from(rtp_ts(device_us)),
            });
            st.frames_encoded += 1;
            drop(st);
            s.video_subs.publish(Item::Video {
                device_us,
                rtp_ts: rtp_ts(device_us),
                keyframe: au.keyframe,
                data: au.data,
            });
        }
    })?;
    Ok((enc, queue))
}

fn learn_params(s: &Shared, au: &[u8]) {
    let (mut sps, mut pps) = (None, None);
    for (t, nal) in nal_units(au) {
        match t {
            7 => sps = Some(nal.to_vec()),
            8 => pps = Some(nal.to_vec()),
            _ => {}
        }
    }
    if let (Some(a), Some(b)) = (sps, pps) {
        *s.params.lock().unwrap_or_else(|e| e.into_inner()) = Some((a, b));
    }
}

pub(crate) fn camera_loop(
    s: &Shared,
    mut producer: Box<dyn FrameProducer>,
    mut enc: Encoder,
    queue: CaptureQueue,
) {
    let period_us = 1_000_000 / u64::from(s.cfg.fps);
    let Ok(mut image) =
        Mat::new_rows_cols_with_default(s.cfg.height, s.cfg.width, CV_8UC3, Scalar::all(0.0))
    else {
        return;
    };
    let mut n = 0u64;
    loop {
        n = catch_up(n, period_us, (monotonic_now() - s.t0).as_micros());
        let elapsed_us = n * period_us;
        if !wait_until(s, s.t0 + RtDuration::from_micros(elapsed_us)) {
            break;
        }
        let device_us = s.cfg.device_clock_start_us + elapsed_us;
        let t = SimTime {
            elapsed_us,
            device_us,
        };
        if let Err(e) = producer.render(n, t, &mut image) {
            tracing::error!("simulated Neon camera: frame producer failed: {e:#}");
            break;
        }
        queue
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push_back((n, device_us));
        if let Err(e) = enc.write(&image) {
            tracing::error!("simulated Neon camera: {e:#}");
            break;
        }
        n += 1;
    }
    drop(enc);
}
