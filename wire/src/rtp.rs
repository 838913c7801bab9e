//! RTP (RFC 3550) and RTCP sender reports, the Pupil Labs Neon gaze payload
//! (`com.pupillabs.gaze1`), and H.264 over RTP (RFC 6184) back to access units. Sans-IO:
//! every function takes bytes from the network and returns a value or a reason it was
//! dropped, never a panic; the counters say how much was dropped and why.
//!
//! Facts (the vendor client `pupil-labs-realtime-api` 1.9, read for them, and RFC 3550):
//! - A gaze datum is one RTP payload, big-endian: `f32 x, f32 y` in scene-camera pixels,
//!   `u8 worn` (255 worn, 0 not), then optional `f32` fields (eye state, eyelids, dual
//!   monocular points). The length names the variant: 9, 17, 25, 65, 89 or 105 bytes.
//! - Time is the RTP timestamp over the SDP clock rate, anchored on wall-clock (NTP) time by
//!   the stream's RTCP sender reports; gaze and scene video share that NTP clock, which is
//!   how their samples are matched.

use crate::mpegts::{AccessUnit, PTS_MASK};

/// Why an RTP or RTCP packet was dropped.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum RtpReject {
    /// Shorter than its own header says.
    Short,
    /// Not RTP version 2.
    Version,
    /// Padding longer than the packet.
    Padding,
    /// An RTCP compound packet whose lengths do not add up, or a sender report cut short.
    Rtcp,
}

impl RtpReject {
    pub fn as_str(self) -> &'static str {
        match self {
            RtpReject::Short => "short",
            RtpReject::Version => "version",
            RtpReject::Padding => "padding",
            RtpReject::Rtcp => "rtcp",
        }
    }
}

/// An RTP packet's header fields and its payload (padding and extension removed).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct RtpPacket<'a> {
    pub pt: u8,
    pub marker: bool,
    pub seq: u16,
    pub ts: u32,
    pub ssrc: u32,
    pub payload: &'a [u8],
}

pub fn parse_rtp(b: &[u8]) -> Result<RtpPacket<'_>, RtpReject> {
    if b.len() < 12 {
        return Err(RtpReject::Short);
    }
    if b[0] >> 6 != 2 {
        return Err(RtpReject::Version);
    }
    let csrc = usize::from(b[0] & 0x0F);
    let mut start = 12 + 4 * csrc;
    if b.len() < start {
        return Err(RtpReject::Short);
    }
    if b[0] & 0x10 != 0 {
        // Header extension: 16-bit profile, 16-bit length in words.
        let Some(h) = b.get(start..start + 4) else {
            return Err(RtpReject::Short);
        };
        start += 4 + 4 * usize::from(u16::from_be_bytes([h[2], h[3]]));
        if b.len() < start {
            return Err(RtpReject::Short);
        }
    }
    let mut end = b.len();
    if b[0] & 0x20 != 0 {
        let pad = usize::from(b[end - 1]);
        if pad == 0 || end - start < pad {
            return Err(RtpReject::Padding);
        }
        end -= pad;
    }
    Ok(RtpPacket {
        pt: b[1] & 0x7F,
        marker: b[1] & 0x80 != 0,
        seq: u16::from_be_bytes([b[2], b[3]]),
        ts: u32::from_be_bytes([b[4], b[5], b[6], b[7]]),
        ssrc: u32::from_be_bytes([b[8], b[9], b[10], b[11]]),
        payload: &b[start..end],
    })
}

/// Write an RTP header (version 2, no CSRC, no extension) followed by `payload`.
pub fn encode_rtp(
    out: &mut Vec<u8>,
    pt: u8,
    marker: bool,
    seq: u16,
    ts: u32,
    ssrc: u32,
    payload: &[u8],
) {
    out.extend_from_slice(&[0x80, (pt & 0x7F) | if marker { 0x80 } else { 0 }]);
    out.extend_from_slice(&seq.to_be_bytes());
    out.extend_from_slice(&ts.to_be_bytes());
    out.extend_from_slice(&ssrc.to_be_bytes());
    out.extend_from_slice(payload);
}

/// An RTCP sender report: this NTP instant is this RTP timestamp on the sender's clock.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct SenderReport {
    pub ssrc: u32,
    /// 64-bit NTP timestamp (seconds since 1900 in the high 32 bits, fraction below).
    pub ntp: u64,
    pub rtp_ts: u32,
    pub packets: u32,
    pub octets: u32,
}

const RTCP_SR: u8 = 200;
/// Seconds from 1900 (NTP) to 1970 (Unix).
const NTP_UNIX_OFFSET_S: u64 = 2_208_988_800;

/// Walk a compound RTCP packet; the first sender report in it, if any.
pub fn parse_rtcp(b: &[u8]) -> Result<Option<SenderReport>, RtpReject> {
    let mut rest = b;
    if rest.is_empty() {
        return Err(RtpReject::Short);
    }
    let mut found = None;
    while !rest.is_empty() {
        if rest.len() < 4 {
            return Err(RtpReject::Rtcp);
        }
        if rest[0] >> 6 != 2 {
            return Err(RtpReject::Version);
        }
        let len = 4 * (usize::from(u16::from_be_bytes([rest[2], rest[3]])) + 1);
        let Some(pkt) = rest.get(..len) else {
            return Err(RtpReject::Rtcp);
        };
        if pkt[1] == RTCP_SR && found.is_none() {
            if pkt.len() < 28 {
                return Err(RtpReject::Rtcp);
            }
            let w = |i: usize| u32::from_be_bytes([pkt[i], pkt[i + 1], pkt[i + 2], pkt[i + 3]]);
            found = Some(SenderReport {
                ssrc: w(4),
                ntp: (u64::from(w(8)) << 32) | u64::from(w(12)),
                rtp_ts: w(16),
                packets: w(20),
                octets: w(24),
            });
        }
        rest = &rest[len..];
    }
    Ok(found)
}

/// A sender report with no reception blocks (28 bytes).
pub fn encode_sender_report(sr: &SenderReport) -> [u8; 28] {
    let mut b = [0u8; 28];
    b[0] = 0x80;
    b[1] = RTCP_SR;
    b[2..4].copy_from_slice(&6u16.to_be_bytes());
    b[4..8].copy_from_slice(&sr.ssrc.to_be_bytes());
    b[8..16].copy_from_slice(&sr.ntp.to_be_bytes());
    b[16..20].copy_from_slice(&sr.rtp_ts.to_be_bytes());
    b[20..24].copy_from_slice(&sr.packets.to_be_bytes());
    b[24..28].copy_from_slice(&sr.octets.to_be_bytes());
    b
}

/// NTP timestamp → µs since the Unix epoch; `None` before 1970.
pub fn ntp_to_unix_us(ntp: u64) -> Option<u64> {
    let secs = (ntp >> 32).checked_sub(NTP_UNIX_OFFSET_S)?;
    let frac_us = ((ntp & 0xFFFF_FFFF) * 1_000_000) >> 32;
    Some(secs * 1_000_000 + frac_us)
}

/// µs since the Unix epoch → NTP timestamp (the inverse of [`ntp_to_unix_us`] to the µs).
pub fn unix_us_to_ntp(us: u64) -> u64 {
    let secs = us / 1_000_000 + NTP_UNIX_OFFSET_S;
    // Round up so that converting back gives the same µs.
    let frac = ((us % 1_000_000) << 32).div_ceil(1_000_000);
    (secs << 32) | frac
}

/// Extends 32-bit RTP timestamps to 64 bits around the last one seen (RTP wraps every
/// 13.3 h at 90 kHz).
#[derive(Copy, Clone, Debug, Default)]
pub struct TsUnwrap {
    last: Option<u64>,
}

impl TsUnwrap {
    pub fn unwrap(&mut self, ts: u32) -> u64 {
        let v = self.peek(ts);
        self.last = Some(v);
        v
    }

    /// As [`Self::unwrap`], without moving the reference.
    pub fn peek(&self, ts: u32) -> u64 {
        const WRAP: u64 = 1 << 32;
        match self.last {
            None => u64::from(ts) + WRAP,
            Some(near) => {
                let c = (near & !(WRAP - 1)) | u64::from(ts);
                [c.saturating_sub(WRAP), c, c + WRAP]
                    .into_iter()
                    .min_by_key(|v| v.abs_diff(near))
                    .unwrap_or(c)
            }
        }
    }
}

/// RTP time → NTP time for one stream, from its sender reports.
#[derive(Copy, Clone, Debug)]
pub struct RtpClock {
    rate: u32,
    unwrap: TsUnwrap,
    /// (unix µs, unwrapped RTP ts) of the newest sender report.
    anchor: Option<(u64, u64)>,
}

impl RtpClock {
    /// `rate`: the SDP clock rate (Hz), > 0.
    pub fn new(rate: u32) -> Self {
        RtpClock {
            rate: rate.max(1),
            unwrap: TsUnwrap::default(),
            anchor: None,
        }
    }

    pub fn rate(&self) -> u32 {
        self.rate
    }

    /// A sender report for this stream. Reports before 1970 are ignored.
    pub fn on_sender_report(&mut self, sr: &SenderReport) -> bool {
        let Some(us) = ntp_to_unix_us(sr.ntp) else {
            return false;
        };
        let ts = self.unwrap.unwrap(sr.rtp_ts);
        self.anchor = Some((us, ts));
        true
    }

    pub fn is_anchored(&self) -> bool {
        self.anchor.is_some()
    }

    /// The unwrapped timestamp of a packet (moves the unwrap reference).
    pub fn extend(&mut self, ts: u32) -> u64 {
        self.unwrap.unwrap(ts)
    }

    /// Wall-clock µs of an unwrapped RTP timestamp; `None` before the first report.
    pub fn unix_us(&self, ext_ts: u64) -> Option<u64> {
        let (us, at) = self.anchor?;
        let dt = (i128::from(ext_ts) - i128::from(at)) * 1_000_000 / i128::from(self.rate);
        u64::try_from(i128::from(us) + dt).ok()
    }
}

/// Gaze payload lengths the vendor client knows, shortest first.
pub const NEON_GAZE_LENGTHS: [usize; 6] = [9, 17, 25, 65, 89, 105];

/// One Neon gaze datum (the fields dgui uses).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct NeonGaze {
    /// Scene-camera pixels.
    pub x: f32,
    pub y: f32,
    /// The worn byte is 255. Anything else is "not worn": safer to stop than to guess.
    pub worn: bool,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum GazeReject {
    /// Not one of [`NEON_GAZE_LENGTHS`].
    Length,
    /// x or y is NaN or infinite.
    NonFinite,
}

impl GazeReject {
    pub fn as_str(self) -> &'static str {
        match self {
            GazeReject::Length => "length",
            GazeReject::NonFinite => "non_finite",
        }
    }
}

pub fn parse_neon_gaze(p: &[u8]) -> Result<NeonGaze, GazeReject> {
    if !NEON_GAZE_LENGTHS.contains(&p.len()) {
        return Err(GazeReject::Length);
    }
    let x = f32::from_be_bytes([p[0], p[1], p[2], p[3]]);
    let y = f32::from_be_bytes([p[4], p[5], p[6], p[7]]);
    if !x.is_finite() || !y.is_finite() {
        return Err(GazeReject::NonFinite);
    }
    Ok(NeonGaze {
        x,
        y,
        worn: p[8] == 255,
    })
}

/// The 9-byte payload (`!ffB`).
pub fn encode_neon_gaze(x: f32, y: f32, worn: bool) -> [u8; 9] {
    let mut b = [0u8; 9];
    b[0..4].copy_from_slice(&x.to_be_bytes());
    b[4..8].copy_from_slice(&y.to_be_bytes());
    b[8] = if worn { 255 } else { 0 };
    b
}

/// What the Neon streams dropped or counted, for `ctl status` and benches.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct RtpCounters {
    pub rtp_packets: u64,
    pub rtp_bad: u64,
    pub rtcp_sender_reports: u64,
    pub rtcp_bad: u64,
    /// Sequence numbers skipped (packets lost on the way).
    pub seq_gaps: u64,
    pub gaze: u64,
    pub gaze_not_worn: u64,
    pub gaze_bad: u64,
    /// Gaze or video before the stream's first sender report (no time yet): dropped.
    pub unanchored: u64,
    /// NAL packet types RFC 6184 allows but the Neon does not send (STAP-B, MTAP, FU-B).
    pub nal_unsupported: u64,
    pub access_units: u64,
    /// Interleaved frames or RTSP responses that did not parse: the connection is dropped.
    pub rtsp_bad: u64,
}

impl RtpCounters {
    /// Everything dropped as malformed.
    pub fn malformed(&self) -> u64 {
        self.rtp_bad + self.rtcp_bad + self.gaze_bad + self.nal_unsupported + self.rtsp_bad
    }
}

/// Largest access unit kept; a bigger one is a broken stream.
const MAX_AU: usize = 4 << 20;
const START: [u8; 4] = [0, 0, 0, 1];

/// H.264 RTP payloads (single NAL, STAP-A, FU-A) → Annex B access units, one per RTP
/// timestamp. A unit with a lost packet (sequence gap, FU-A without its start) is handed on
/// with `intact = false`, so the decode gate waits for the next IDR.
#[derive(Debug, Default)]
pub struct H264Depacketizer {
    cur: Vec<u8>,
    cur_ts: Option<u32>,
    intact: bool,
    keyframe: bool,
    fu_open: bool,
    last_seq: Option<u16>,
    unwrap: TsUnwrap,
    /// A packet was lost since the last unit ended: the next one is damaged.
    lost_before: bool,
    pub counters: RtpCounters,
}

impl H264Depacketizer {
    pub fn new() -> Self {
        Self::default()
    }

    /// `out` gets each unit as it completes (marker bit, or a new timestamp). Its `pts` is
    /// the unwrapped RTP timestamp in 33 bits (90 kHz, as an MPEG-TS PTS).
    pub fn push(&mut self, p: &RtpPacket<'_>, out: &mut Vec<AccessUnit>) {
        self.counters.rtp_packets += 1;
        if let Some(last) = self.last_seq {
            let gap = p.seq.wrapping_sub(last);
            if gap == 0 || gap > 0x8000 {
                return; // duplicate or reordered late: already past it
            }
            if gap > 1 {
                self.counters.seq_gaps += u64::from(gap - 1);
                self.intact = false;
                self.lost_before = true;
                self.fu_open = false;
            }
        }
        self.last_seq = Some(p.seq);
        if self.cur_ts.is_some_and(|t| t != p.ts) {
            self.finish(out);
        }
        if self.cur_ts.is_none() {
            self.cur_ts = Some(p.ts);
            self.intact = !self.lost_before;
            self.lost_before = false;
            self.keyframe = false;
            self.cur.clear();
        }
        self.payload(p.payload);
        if self.cur.len() > MAX_AU {
            self.intact = false;
            self.cur.clear();
        }
        if p.marker {
            self.finish(out);
        }
    }

    fn nal(&mut self, nal: &[u8]) {
        if nal.is_empty() {
            return;
        }
        if nal[0] & 0x1F == 5 {
            self.keyframe = true;
        }
        self.cur.extend_from_slice(&START);
        self.cur.extend_from_slice(nal);
    }

    fn payload(&mut self, pl: &[u8]) {
        let Some(&h) = pl.first() else {
            self.counters.rtp_bad += 1;
            self.intact = false;
            return;
        };
        if h & 0x80 != 0 {
            self.counters.rtp_bad += 1; // forbidden_zero_bit
            self.intact = false;
            return;
        }
        match h & 0x1F {
            1..=23 => {
                self.fu_open = false;
                self.nal(pl);
            }
            24 => {
                self.fu_open = false;
                let mut rest = &pl[1..];
                while rest.len() >= 2 {
                    let n = usize::from(u16::from_be_bytes([rest[0], rest[1]]));
                    let Some(nal) = rest.get(2..2 + n) else {
                        self.counters.rtp_bad += 1;
                        self.intact = false;
                        return;
                    };
                    self.nal(nal);
                    rest = &rest[2 + n..];
                }
                if !rest.is_empty() {
                    self.counters.rtp_bad += 1;
                    self.intact = false;
                }
            }
            28 => {
                let Some(&fu) = pl.get(1) else {
                    self.counters.rtp_bad += 1;
                    self.intact = false;
                    return;
                };
                let (start, end) = (fu & 0x80 != 0, fu & 0x40 != 0);
                if start {
                    let hdr = (h & 0xE0) | (fu & 0x1F);
                    self.nal(&[hdr]);
                    self.fu_open = true;
                } else if !self.fu_open {
                    self.intact = false; // its start was lost
                    return;
                }
                self.cur.extend_from_slice(&pl[2..]);
                if end {
                    self.fu_open = false;
                }
            }
            _ => {
                self.counters.nal_unsupported += 1;
                self.intact = false;
            }
        }
    }

    fn finish(&mut self, out: &mut Vec<AccessUnit>) {
        let Some(ts) = self.cur_ts.take() else {
            return;
        };
        let intact = self.intact && !self.fu_open;
        self.fu_open = false;
        if self.cur.is_empty() {
            return;
        }
        self.counters.access_units += 1;
        out.push(AccessUnit {
            pts: self.unwrap.unwrap(ts) & PTS_MASK,
            data: std::mem::take(&mut self.cur),
            keyframe: self.keyframe,
            intact,
        });
    }
}

/// Split one access unit (Annex B) into RTP payloads of at most `mtu` bytes: single NAL
/// packets, FU-A above it; access-unit delimiters left out. The last payload carries the
/// marker bit (`true`).
pub fn packetize_h264(au: &[u8], mtu: usize) -> Vec<(Vec<u8>, bool)> {
    let mtu = mtu.max(16);
    let nals: Vec<&[u8]> = crate::mpegts::nal_units(au)
        .filter(|(t, _)| *t != 9)
        .map(|(_, n)| n)
        .collect();
    let mut out = Vec::new();
    for (k, nal) in nals.iter().enumerate() {
        let last_nal = k + 1 == nals.len();
        if nal.len() <= mtu {
            out.push((nal.to_vec(), last_nal));
            continue;
        }
        let (hdr, body) = (nal[0], &nal[1..]);
        let chunks: Vec<&[u8]> = body.chunks(mtu - 2).collect();
        let n = chunks.len();
        for (i, c) in chunks.into_iter().enumerate() {
            let s = if i == 0 { 0x80 } else { 0 };
            let e = if i + 1 == n { 0x40 } else { 0 };
            let mut p = vec![(hdr & 0xE0) | 28, s | e | (hdr & 0x1F)];
            p.extend_from_slice(c);
            out.push((p, last_nal && i + 1 == n));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rtp_round_trip_and_rejects() {
        let mut b = Vec::new();
        encode_rtp(&mut b, 96, true, 7, 90_000, 42, b"abc");
        let p = parse_rtp(&b).unwrap();
        assert_eq!(
            (p.pt, p.marker, p.seq, p.ts, p.ssrc),
            (96, true, 7, 90_000, 42)
        );
        assert_eq!(p.payload, b"abc");
        assert_eq!(parse_rtp(&b[..11]), Err(RtpReject::Short));
        let mut v1 = b.clone();
        v1[0] = 0x40;
        assert_eq!(parse_rtp(&v1), Err(RtpReject::Version));
        let mut pad = b.clone();
        pad[0] |= 0x20;
        *pad.last_mut().unwrap() = 200;
        assert_eq!(parse_rtp(&pad), Err(RtpReject::Padding));
    }

    #[test]
    fn sender_report_round_trip_and_ntp() {
        let us = 1_767_225_600_123_456u64; // 2026-01-01 + a bit
        let sr = SenderReport {
            ssrc: 9,
            ntp: unix_us_to_ntp(us),
            rtp_ts: 12345,
            packets: 3,
            octets: 4,
        };
        let b = encode_sender_report(&sr);
        assert_eq!(parse_rtcp(&b), Ok(Some(sr)));
        assert_eq!(ntp_to_unix_us(sr.ntp), Some(us));
        assert_eq!(parse_rtcp(&b[..27]), Err(RtpReject::Rtcp));
        // An RR (no SR) is fine and says nothing.
        let rr = [0x80, 201, 0, 1, 0, 0, 0, 9];
        assert_eq!(parse_rtcp(&rr), Ok(None));
    }

    #[test]
    fn rtp_clock_maps_through_the_wrap() {
        let mut c = RtpClock::new(90_000);
        let t0 = 1_000_000_000u64;
        c.on_sender_report(&SenderReport {
            ssrc: 1,
            ntp: unix_us_to_ntp(t0),
            rtp_ts: u32::MAX - 8999,
            packets: 0,
            octets: 0,
        });
        let later = c.extend(9000); // 18000 ticks = 200 ms later, past the wrap
        assert_eq!(c.unix_us(later), Some(t0 + 200_000));
    }

    #[test]
    fn gaze_variants_and_rejects() {
        let g = parse_neon_gaze(&encode_neon_gaze(800.5, 600.25, true)).unwrap();
        assert_eq!((g.x, g.y, g.worn), (800.5, 600.25, true));
        assert!(
            !parse_neon_gaze(&encode_neon_gaze(1.0, 2.0, false))
                .unwrap()
                .worn
        );
        let mut long = encode_neon_gaze(1.0, 2.0, true).to_vec();
        long.resize(65, 0);
        assert!(parse_neon_gaze(&long).is_ok());
        assert_eq!(parse_neon_gaze(&long[..10]), Err(GazeReject::Length));
        let nan = encode_neon_gaze(f32::NAN, 0.0, true);
        assert_eq!(parse_neon_gaze(&nan), Err(GazeReject::NonFinite));
    }

    fn au(nals: &[&[u8]]) -> Vec<u8> {
        let mut v = Vec::new();
        for n in nals {
            v.extend_from_slice(&START);
            v.extend_from_slice(n);
        }
        v
    }

    #[test]
    fn depacketizer_reassembles_and_marks_losses() {
        let idr: Vec<u8> = std::iter::once(0x65)
            .chain((0..5000).map(|i| i as u8))
            .collect();
        let sps = [0x67, 1, 2, 3];
        let unit = au(&[&sps, &idr]);
        let pk = packetize_h264(&unit, 1400);
        assert!(pk.len() > 3);
        let mut d = H264Depacketizer::new();
        let mut out = Vec::new();
        let mut buf = Vec::new();
        let mut seq = 100u16;
        for (ts, drop) in [(3000u32, None), (6000, Some(2usize))] {
            for (i, (p, m)) in pk.iter().enumerate() {
                seq = seq.wrapping_add(1);
                if Some(i) == drop {
                    continue;
                }
                buf.clear();
                encode_rtp(&mut buf, 96, *m, seq, ts, 1, p);
                d.push(&parse_rtp(&buf).unwrap(), &mut out);
            }
        }
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].data, unit);
        assert!(out[0].keyframe && out[0].intact);
        assert_eq!(out[0].pts, (3000 + (1u64 << 32)) & PTS_MASK);
        assert!(!out[1].intact);
        assert_eq!(d.counters.seq_gaps, 1);
    }
}
