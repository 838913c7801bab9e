//! MPEG-TS demultiplexer for the glasses' scene video (ISO/IEC 13818-1), sans-IO.
//!
//! Finds the H.264 stream through PAT → PMT, reassembles its PES packets into access
//! units and hands each out with its 33-bit 90 kHz PTS — the number the glasses' `pts`
//! sync packets refer to. We demux ourselves (rather than let a decoder do it) because
//! that PTS is what aligns gaze with video, and OpenCV 4.6 does not expose it.
//!
//! A PES of unbounded length (the usual case for video) ends when the next one starts;
//! to avoid holding every frame back one frame period, a PES also ends at a TS packet
//! padded with adaptation-field stuffing, which muxers put only at a PES's end. If a
//! muxer ever filled the last packet exactly, the next start still ends it.
//!
//! Depends on std only, so `fuzz/` can include it.

pub const TS_PACKET: usize = 188;
const SYNC: u8 = 0x47;
const STREAM_TYPE_H264: u8 = 0x1B;
/// A coded 1080p frame is well under this; bigger means a lost start or garbage.
const MAX_AU: usize = 4 << 20;

/// One coded picture (H.264 Annex B bytes) and its presentation time.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AccessUnit {
    /// 33-bit PTS, 90 kHz.
    pub pts: u64,
    pub data: Vec<u8>,
    /// Contains an IDR slice: decoding can start here.
    pub keyframe: bool,
    /// No TS packet of it was lost or damaged (continuity counter, PES header).
    pub intact: bool,
}

#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct TsCounters {
    pub packets: u64,
    /// Datagrams not a whole number of 188-byte packets, or packets without 0x47.
    pub bad_packets: u64,
    pub continuity_errors: u64,
    /// PES with a broken header or no PTS: dropped.
    pub bad_pes: u64,
    pub access_units: u64,
}

#[derive(Default)]
pub struct TsDemuxer {
    pmt_pid: Option<u16>,
    video_pid: Option<u16>,
    last_cc: Option<u8>,
    pes: Vec<u8>,
    pes_pts: Option<u64>,
    pes_len: Option<usize>,
    pes_intact: bool,
    /// Inside a PES that we are collecting.
    in_pes: bool,
    /// Video was lost between PES packets (a whole unit may be gone): the next unit is
    /// not intact either, so decoding resynchronises.
    gap: bool,
    pub counters: TsCounters,
}

impl TsDemuxer {
    pub fn new() -> Self {
        TsDemuxer {
            pes: Vec::with_capacity(256 << 10),
            ..Default::default()
        }
    }

    /// Feed bytes of whole TS packets (a UDP datagram carries 1–7 of them); finished
    /// access units are appended to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<AccessUnit>) {
        if !bytes.len().is_multiple_of(TS_PACKET) {
            self.counters.bad_packets += 1;
        }
        for pkt in bytes.chunks_exact(TS_PACKET) {
            self.packet(pkt, out);
        }
    }

    /// Flush a pending access unit (end of a file).
    pub fn finish(&mut self, out: &mut Vec<AccessUnit>) {
        self.end_pes(out);
    }

    fn packet(&mut self, p: &[u8], out: &mut Vec<AccessUnit>) {
        self.counters.packets += 1;
        if p[0] != SYNC || p[1] & 0x80 != 0 {
            // transport_error_indicator set, or not a packet at all.
            self.counters.bad_packets += 1;
            if p[0] == SYNC && self.pid(p) == self.video_pid {
                self.damage();
            }
            return;
        }
        let pusi = p[1] & 0x40 != 0;
        let pid = self.pid(p).unwrap_or(0x1FFF);
        let afc = (p[3] >> 4) & 0x3;
        let cc = p[3] & 0x0F;
        let mut pos = 4;
        let mut stuffed = false;
        if afc & 0x2 != 0 {
            let af_len = p[4] as usize;
            if 5 + af_len > TS_PACKET {
                self.counters.bad_packets += 1;
                return;
            }
            stuffed = af_len > 0 && has_stuffing(&p[5..5 + af_len]);
            pos = 5 + af_len;
        }
        let payload = if afc & 0x1 != 0 { &p[pos..] } else { &[][..] };

        if pid == 0 {
            if pusi {
                self.pat(payload);
            }
        } else if Some(pid) == self.pmt_pid {
            if pusi {
                self.pmt(payload);
            }
        } else if Some(pid) == self.video_pid {
            if afc & 0x1 != 0 {
                // Continuity counts only packets with payload; a repeat is allowed once.
                if let Some(last) = self.last_cc {
                    if cc != (last + 1) & 0x0F && cc != last {
                        self.counters.continuity_errors += 1;
                        self.damage();
                    }
                }
                self.last_cc = Some(cc);
            }
            self.video(pusi, payload, stuffed, out);
        }
    }

    fn damage(&mut self) {
        if self.in_pes {
            self.pes_intact = false;
        } else {
            self.gap = true;
        }
    }

    fn pid(&self, p: &[u8]) -> Option<u16> {
        Some(u16::from(p[1] & 0x1F) << 8 | u16::from(p[2]))
    }

    fn video(&mut self, pusi: bool, payload: &[u8], stuffed: bool, out: &mut Vec<AccessUnit>) {
        if pusi {
            self.end_pes(out);
            self.start_pes(payload);
        } else if self.in_pes {
            self.append(payload);
        }
        let complete = self.pes_len.is_some_and(|n| self.pes.len() >= n);
        if self.in_pes && (stuffed || complete) {
            self.end_pes(out);
        }
    }

    fn start_pes(&mut self, p: &[u8]) {
        self.pes.clear();
        self.pes_pts = None;
        self.pes_len = None;
        self.pes_intact = !self.gap;
        self.gap = false;
        self.in_pes = false;
        // 00 00 01 stream_id len(2) flags(2) header_len
        if p.len() < 9 || p[0..3] != [0, 0, 1] {
            self.counters.bad_pes += 1;
            self.gap = true;
            return;
        }
        let len = usize::from(u16::from_be_bytes([p[4], p[5]]));
        let hlen = usize::from(p[8]);
        if p.len() < 9 + hlen || (len != 0 && len < 3 + hlen) {
            self.counters.bad_pes += 1;
            self.gap = true;
            return;
        }
        if p[7] & 0x80 != 0 && hlen >= 5 {
            self.pes_pts = Some(read_pts(&p[9..14]));
        }
        if self.pes_pts.is_none() {
            self.counters.bad_pes += 1;
            self.gap = true;
            return;
        }
        self.pes_len = (len != 0).then(|| len - 3 - hlen);
        self.in_pes = true;
        self.append(&p[9 + hlen..]);
    }

    fn append(&mut self, payload: &[u8]) {
        if self.pes.len() + payload.len() > MAX_AU {
            self.counters.bad_pes += 1;
            self.in_pes = false;
            self.gap = true;
            return;
        }
        self.pes.extend_from_slice(payload);
    }

    fn end_pes(&mut self, out: &mut Vec<AccessUnit>) {
        if !self.in_pes {
            return;
        }
        self.in_pes = false;
        let Some(pts) = self.pes_pts else { return };
        if let Some(n) = self.pes_len {
            if self.pes.len() < n {
                self.pes_intact = false;
            }
            self.pes.truncate(n);
        }
        self.counters.access_units += 1;
        out.push(AccessUnit {
            pts,
            keyframe: has_idr(&self.pes),
            data: core::mem::take(&mut self.pes),
            intact: self.pes_intact,
        });
        self.pes = Vec::with_capacity(out.last().map_or(0, |a| a.data.len() * 2));
    }

    fn pat(&mut self, payload: &[u8]) {
        let Some(sec) = section(payload, 0x00) else {
            return;
        };
        // program loop: program_number(2) pid(2), skip program 0 (NIT)
        for e in sec.chunks_exact(4) {
            let program = u16::from_be_bytes([e[0], e[1]]);
            if program != 0 {
                self.pmt_pid = Some(u16::from(e[2] & 0x1F) << 8 | u16::from(e[3]));
                return;
            }
        }
    }

    fn pmt(&mut self, payload: &[u8]) {
        let Some(sec) = section(payload, 0x02) else {
            return;
        };
        if sec.len() < 4 {
            return;
        }
        let info_len = usize::from(u16::from_be_bytes([sec[2] & 0x0F, sec[3]]));
        let mut es = sec.get(4 + info_len..).unwrap_or(&[]);
        while es.len() >= 5 {
            let stype = es[0];
            let pid = u16::from(es[1] & 0x1F) << 8 | u16::from(es[2]);
            let n = usize::from(u16::from_be_bytes([es[3] & 0x0F, es[4]]));
            if stype == STREAM_TYPE_H264 {
                if self.video_pid != Some(pid) {
                    self.video_pid = Some(pid);
                    self.last_cc = None;
                }
                return;
            }
            es = es.get(5 + n..).unwrap_or(&[]);
        }
    }
}

/// The body of a PSI section (after the 8-byte long header, before the CRC), if it is
/// one with the expected table id. The CRC is not checked: a bad PAT/PMT only costs us
/// the stream until the next one (sent several times a second).
fn section(payload: &[u8], table_id: u8) -> Option<&[u8]> {
    let ptr = usize::from(*payload.first()?);
    let s = payload.get(1 + ptr..)?;
    if s.len() < 3 || s[0] != table_id {
        return None;
    }
    let len = usize::from(u16::from_be_bytes([s[1] & 0x0F, s[2]]));
    let s = s.get(3..3 + len)?;
    // 5 bytes of table header remain before the loop, 4 bytes CRC after it.
    let body = s.get(5..len.checked_sub(4)?)?;
    Some(body)
}

fn has_stuffing(af: &[u8]) -> bool {
    let flags = af[0];
    let mut used = 1;
    if flags & 0x10 != 0 {
        used += 6; // PCR
    }
    if flags & 0x08 != 0 {
        used += 6; // OPCR
    }
    if flags & 0x04 != 0 {
        used += 1; // splice countdown
    }
    // Private data and extensions are rare in video; if present we do not guess.
    if flags & 0x03 != 0 {
        return false;
    }
    af.len() > used && af[used..].iter().all(|&b| b == 0xFF)
}

fn read_pts(b: &[u8]) -> u64 {
    (u64::from(b[0] >> 1) & 0x07) << 30
        | u64::from(b[1]) << 22
        | (u64::from(b[2]) >> 1) << 15
        | u64::from(b[3]) << 7
        | u64::from(b[4]) >> 1
}

/// Encode a PTS in the 5-byte PES form (prefix `0010`).
pub fn write_pts(pts: u64) -> [u8; 5] {
    let p = pts & PTS_MASK;
    [
        0x21 | ((p >> 29) & 0x0E) as u8,
        (p >> 22) as u8,
        0x01 | ((p >> 14) & 0xFE) as u8,
        (p >> 7) as u8,
        0x01 | ((p << 1) & 0xFE) as u8,
    ]
}

pub const PTS_MASK: u64 = (1 << 33) - 1;

/// Iterate the NAL units of an Annex B byte stream as (type, bytes including header).
pub fn nal_units(data: &[u8]) -> impl Iterator<Item = (u8, &[u8])> {
    let mut rest = data;
    core::iter::from_fn(move || loop {
        let start = find_start_code(rest)?;
        let body = &rest[start..];
        let end = find_start_code_pos(body).unwrap_or(body.len());
        rest = &body[end..];
        let nal = trim_trailing_zeros(&body[..end]);
        if let Some(&h) = nal.first() {
            return Some((h & 0x1F, nal));
        }
    })
}

fn trim_trailing_zeros(mut b: &[u8]) -> &[u8] {
    while let [head @ .., 0] = b {
        b = head;
    }
    b
}

/// Offset just past the first `00 00 01`.
fn find_start_code(b: &[u8]) -> Option<usize> {
    b.windows(3).position(|w| w == [0, 0, 1]).map(|i| i + 3)
}

/// Offset of the first `00 00 01` (where the current NAL ends).
fn find_start_code_pos(b: &[u8]) -> Option<usize> {
    b.windows(3).position(|w| w == [0, 0, 1])
}

pub fn has_idr(data: &[u8]) -> bool {
    nal_units(data).any(|(t, _)| t == 5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pts_roundtrip() {
        for pts in [0, 1, 90_000, PTS_MASK, 0x1_2345_6789 & PTS_MASK] {
            assert_eq!(read_pts(&write_pts(pts)), pts);
        }
    }

    #[test]
    fn nal_iteration_finds_types() {
        let data = [
            0, 0, 0, 1, 0x09, 0xF0, 0, 0, 1, 0x67, 1, 2, 0, 0, 0, 1, 0x65, 9, 9,
        ];
        let types: Vec<u8> = nal_units(&data).map(|(t, _)| t).collect();
        assert_eq!(types, [9, 7, 5]);
        assert!(has_idr(&data));
    }

    #[test]
    fn garbage_is_counted_not_fatal() {
        let mut d = TsDemuxer::new();
        let mut out = Vec::new();
        d.push(&[0xAB; 188 * 3 + 5], &mut out);
        assert!(out.is_empty());
        assert_eq!(d.counters.bad_packets, 4);
    }
}
