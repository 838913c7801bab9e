//! Tone patterns for each cue, rendered as S16_LE mono PCM. Pure: the same cue, rate and
//! volume always give the same samples.
//!
//! The patterns are told apart by pitch and rhythm, not loudness: a short high beep for a
//! button, a low three-pulse alarm for the e-stop, rising two tones for "armed" (the arm
//! may move), falling ones for "paused"/"disarmed" (it may not).

use std::f64::consts::PI;

use dgui_rt::mode::Mode;

use super::cues::{ActivationKind, Cue};

/// Every tone starts and ends with a raised-cosine ramp this long: a step onset is heard
/// as a click.
pub const FADE_MS: u32 = 5;
pub const DEFAULT_RATE_HZ: u32 = 16_000;

/// One piece of a pattern: a sine at `hz` (0 ⇒ silence) for `ms`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Segment {
    pub hz: f64,
    pub ms: u32,
}

const fn tone(hz: f64, ms: u32) -> Segment {
    Segment { hz, ms }
}
const fn gap(ms: u32) -> Segment {
    Segment { hz: 0.0, ms }
}

pub const ACTIVATION: &[Segment] = &[tone(880.0, 60)];
/// Motion start: shorter and higher than a discrete press, so "it moves" and "it fired"
/// differ.
pub const MOTION_START: &[Segment] = &[tone(1320.0, 35)];
pub const ESTOP: &[Segment] = &[
    tone(330.0, 160),
    gap(90),
    tone(330.0, 160),
    gap(90),
    tone(330.0, 160),
];
pub const ARMED: &[Segment] = &[tone(660.0, 100), gap(20), tone(990.0, 100)];
pub const PAUSED: &[Segment] = &[tone(990.0, 100), gap(20), tone(660.0, 100)];
/// Lower and longer at the end than "paused": disarmed needs a deliberate act to undo.
pub const DISARMED: &[Segment] = &[tone(990.0, 100), gap(20), tone(495.0, 160)];
pub const REFUSED: &[Segment] = &[tone(440.0, 45), gap(45), tone(440.0, 45)];
pub const CONFIRM_PENDING: &[Segment] = &[tone(1175.0, 40), gap(80), tone(1175.0, 40)];
pub const CONFIRMED: &[Segment] = &[tone(880.0, 50), tone(1760.0, 80)];

/// The pattern that signals `cue`.
pub fn pattern(cue: &Cue) -> &'static [Segment] {
    match cue {
        Cue::Activation {
            kind: ActivationKind::Discrete,
            ..
        } => ACTIVATION,
        Cue::Activation {
            kind: ActivationKind::ContinuousStart,
            ..
        } => MOTION_START,
        Cue::EStop(_) => ESTOP,
        Cue::ModeChanged { to, .. } => match to {
            Mode::Armed => ARMED,
            Mode::Paused => PAUSED,
            Mode::Disarmed => DISARMED,
            // The watcher reports entering the e-stop as `Cue::EStop`; same sound anyway.
            Mode::EStop(_) => ESTOP,
            // Guarded motion only: it must not sound like being armed.
            Mode::Retreat(_) => PAUSED,
        },
        Cue::Refused => REFUSED,
        Cue::ConfirmPending => CONFIRM_PENDING,
        Cue::Confirmed => CONFIRMED,
    }
}

/// Number of samples `ms` takes at `rate` (rounded to the nearest sample).
pub fn samples_for(ms: u32, rate: u32) -> usize {
    ((u64::from(ms) * u64::from(rate) + 500) / 1000) as usize
}

pub fn pattern_len(p: &[Segment], rate: u32) -> usize {
    p.iter().map(|s| samples_for(s.ms, rate)).sum()
}

/// Renders `p` at `rate` Hz with peak amplitude `volume` (0..=1 of full scale; clamped).
pub fn render(p: &[Segment], rate: u32, volume: f64) -> Vec<i16> {
    let mut out = Vec::with_capacity(pattern_len(p, rate));
    for s in p {
        render_segment(*s, rate, volume, &mut out);
    }
    out
}

fn render_segment(s: Segment, rate: u32, volume: f64, out: &mut Vec<i16>) {
    let n = samples_for(s.ms, rate);
    if s.hz <= 0.0 || rate == 0 {
        out.resize(out.len() + n, 0);
        return;
    }
    let amp = volume.clamp(0.0, 1.0) * f64::from(i16::MAX);
    // Short tones get a fade of at most half their length each side.
    let fade = samples_for(FADE_MS, rate).min(n / 2).max(1);
    let w = 2.0 * PI * s.hz / f64::from(rate);
    for i in 0..n {
        let env = envelope(i, n, fade);
        let x = amp * env * (w * i as f64).sin();
        out.push(x.round().clamp(-f64::from(i16::MAX), f64::from(i16::MAX)) as i16);
    }
}

/// Raised cosine 0 → 1 over the first `fade` samples, 1 → 0 over the last `fade`: the
/// first and the last sample are exactly 0.
fn envelope(i: usize, n: usize, fade: usize) -> f64 {
    let ramp = |k: usize| 0.5 - 0.5 * (PI * k as f64 / fade as f64).cos();
    let from_end = n - 1 - i;
    if i < fade {
        ramp(i)
    } else if from_end < fade {
        ramp(from_end)
    } else {
        1.0
    }
}

/// Samples as little-endian bytes (what `aplay -f S16_LE` and a WAV body hold).
pub fn to_le_bytes(samples: &[i16]) -> Vec<u8> {
    samples.iter().flat_map(|s| s.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dgui_rt::mode::EStopReason;

    fn crossings(x: &[i16]) -> usize {
        // Sign changes between non-zero samples, so the exact zeros of the fades and the
        // sine's own zeros are not counted twice.
        let nz: Vec<i16> = x.iter().copied().filter(|v| *v != 0).collect();
        nz.windows(2).filter(|w| (w[0] > 0) != (w[1] > 0)).count()
    }

    #[test]
    fn activation_is_one_880_hz_beep_of_60_ms() {
        let rate = 16_000;
        let x = render(ACTIVATION, rate, 0.5);
        assert_eq!(x.len(), 960);
        // 880 Hz for 60 ms = 52.8 periods ⇒ about 105 sign changes.
        let c = crossings(&x);
        assert!((103..=107).contains(&c), "{c} crossings");
    }

    #[test]
    fn frequency_holds_at_other_rates() {
        for rate in [8_000, 22_050, 44_100, 48_000] {
            let x = render(&[tone(1000.0, 100)], rate, 1.0);
            assert_eq!(x.len(), samples_for(100, rate));
            let c = crossings(&x);
            assert!((198..=201).contains(&c), "{rate} Hz: {c}");
        }
    }

    #[test]
    fn peak_never_exceeds_the_volume() {
        for vol in [0.0, 0.1, 0.5, 1.0, 1.7] {
            for p in [ACTIVATION, ESTOP, ARMED, DISARMED, CONFIRMED] {
                let x = render(p, 16_000, vol);
                let peak = x.iter().map(|v| v.unsigned_abs()).max().unwrap();
                let cap = (vol.min(1.0) * 32767.0).round() as u16;
                assert!(peak <= cap, "vol {vol}: peak {peak} > {cap}");
                if vol >= 0.1 {
                    assert!(f64::from(peak) > 0.95 * f64::from(cap), "too quiet");
                }
            }
        }
    }

    #[test]
    fn every_tone_fades_in_and_out_from_zero() {
        let rate = 16_000;
        let fade = samples_for(FADE_MS, rate);
        for s in ESTOP.iter().chain(CONFIRMED).filter(|s| s.hz > 0.0) {
            let x = render(&[*s], rate, 1.0);
            assert_eq!((x[0], x[x.len() - 1]), (0, 0));
            // Within the first 1 ms the ramp is still below 10 % of full scale.
            let early = x[..rate as usize / 1000].iter().map(|v| v.unsigned_abs());
            assert!(early.max().unwrap() < 3277);
            // And past the fade it reaches full amplitude.
            let mid = x[fade..x.len() - fade].iter().map(|v| v.unsigned_abs());
            assert!(mid.max().unwrap() > 32000);
        }
    }

    #[test]
    fn patterns_are_distinct_and_have_the_advertised_shape() {
        let all = [
            pattern(&Cue::Activation {
                button: 1,
                kind: ActivationKind::Discrete,
            }),
            pattern(&Cue::Activation {
                button: 1,
                kind: ActivationKind::ContinuousStart,
            }),
            pattern(&Cue::EStop(EStopReason::Force)),
            pattern(&Cue::ModeChanged {
                from: Mode::Disarmed,
                to: Mode::Armed,
            }),
            pattern(&Cue::ModeChanged {
                from: Mode::Armed,
                to: Mode::Paused,
            }),
            pattern(&Cue::ModeChanged {
                from: Mode::Paused,
                to: Mode::Disarmed,
            }),
            pattern(&Cue::Refused),
            pattern(&Cue::ConfirmPending),
            pattern(&Cue::Confirmed),
        ];
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert_ne!(a, b);
            }
        }
        let tones = |p: &[Segment]| {
            p.iter()
                .filter(|s| s.hz > 0.0)
                .map(|s| s.hz)
                .collect::<Vec<_>>()
        };
        assert_eq!(tones(ESTOP), vec![330.0; 3], "three low pulses");
        let up = tones(ARMED);
        assert!(up[1] > up[0], "armed rises");
        let down = tones(PAUSED);
        assert!(down[1] < down[0], "paused falls");
        // Each pattern is short enough not to mask the next one: under a second.
        for p in all {
            assert!(p.iter().map(|s| s.ms).sum::<u32>() < 1000);
        }
    }

    #[test]
    fn silence_and_lengths_add_up() {
        let x = render(ESTOP, 16_000, 1.0);
        assert_eq!(x.len(), pattern_len(ESTOP, 16_000));
        assert_eq!(x.len(), 16 * (160 * 3 + 90 * 2));
        let gap = &x[16 * 160..16 * 250];
        assert!(gap.iter().all(|v| *v == 0));
        assert_eq!(to_le_bytes(&[1, -2]), vec![1, 0, 0xfe, 0xff]);
    }
}
