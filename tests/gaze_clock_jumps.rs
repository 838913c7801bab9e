//! The device→local clock map against clock jumps (restarts, wraps, steps) and forged
//! timestamps (issue 18): honest samples resume within `CONFIRM` samples of a jump and
//! then map within the network delay of the truth; a lone forged sample changes nothing.

use dgui::gaze::clock::{ClockMap, Verdict, CONFIRM};

const _: () = assert!(CONFIRM as usize <= RESUME_WITHIN);
use dgui_rt::time::Instant;
use proptest::prelude::*;

const PERIOD_US: i64 = 20_000; // 50 Hz
const BASE_DELAY_US: i64 = 1_000;
/// The longest outage a jump may cause, in samples (200 ms at 50 Hz).
const RESUME_WITHIN: usize = 10;

/// One datagram: device timestamp, arrival, and (for honest ones) the true local time.
#[derive(Clone, Copy, Debug)]
struct Obs {
    device: i64,
    rx: i64,
    truth: Option<i64>,
}

fn feed(c: &mut ClockMap, o: &Obs) -> (Verdict, Option<i64>) {
    let v = c.observe(o.device as u64, Instant::from_micros(o.rx as u64));
    (v, c.map(o.device as u64).map(|t| t.as_micros() as i64))
}

/// A big step of the device clock: a restart near zero, or a jump either way.
fn jump() -> impl Strategy<Value = Option<i64>> {
    prop_oneof![
        Just(None),
        (200_000i64..100_000_000).prop_map(Some),
        (200_000i64..100_000_000).prop_map(|j| Some(-j)),
    ]
}

fn forged_offset() -> impl Strategy<Value = i64> {
    prop_oneof![200_000i64..10_000_000, -10_000_000i64..-200_000]
}

proptest! {
    #[test]
    fn honest_samples_resume_within_confirm_samples_of_any_jump_or_forged_burst(
        jitter in 0i64..15_000,
        delays in proptest::collection::vec(0.0f64..1.0, 64),
        segments in proptest::collection::vec((jump(), 0usize..12, forged_offset()), 1..5),
    ) {
        let mut c = ClockMap::new();
        let mut local = 1_000_000_000i64;
        let mut device = 500_000_000i64;
        let mut k = 0usize;
        let mut delay = || { k += 1; BASE_DELAY_US + (delays[k % delays.len()] * jitter as f64) as i64 };
        for (si, (j, burst, forged)) in segments.iter().enumerate() {
            if si > 0 {
                // A restart: the device clock starts again (from after its boot time).
                device = match j { None => 20_000_000, Some(j) => device + j };
                // The forger follows the honest clock at a fixed offset; the honest one
                // runs on meanwhile.
                for _ in 0..*burst {
                    let o = Obs { device: device + forged, rx: local + delay(), truth: None };
                    feed(&mut c, &o);
                    device += PERIOD_US;
                    local += PERIOD_US;
                }
            }
            for i in 0..30usize {
                let o = Obs { device, rx: local + delay(), truth: Some(local) };
                let (v, t) = feed(&mut c, &o);
                if i + 1 >= RESUME_WITHIN || si == 0 {
                    prop_assert_ne!(v, Verdict::Outlier, "segment {} sample {}", si, i);
                    let err = t.unwrap() - o.truth.unwrap();
                    prop_assert!((0..=BASE_DELAY_US + jitter).contains(&err),
                        "segment {} sample {}: mapped {} µs off", si, i, err);
                }
                device += PERIOD_US;
                local += PERIOD_US;
            }
        }
    }

    #[test]
    fn a_lone_forged_sample_never_moves_the_map(
        jitter in 0i64..15_000,
        delays in proptest::collection::vec(0.0f64..1.0, 200),
        forged in proptest::collection::vec((3usize..20, forged_offset()), 1..10),
    ) {
        let honest: Vec<Obs> = (0..200i64).map(|i| Obs {
            device: 3_000_000 + i * PERIOD_US,
            rx: 900_000_000 + i * PERIOD_US + BASE_DELAY_US + (delays[i as usize] * jitter as f64) as i64,
            truth: Some(900_000_000 + i * PERIOD_US),
        }).collect();
        let mut clean = ClockMap::new();
        let reference: Vec<_> = honest.iter().map(|o| feed(&mut clean, o)).collect();

        let mut c = ClockMap::new();
        let mut next_forged = forged.iter().cycle();
        let (mut gap, mut off) = *next_forged.next().unwrap();
        for (i, o) in honest.iter().enumerate() {
            gap -= 1;
            if gap == 0 {
                let f = Obs { device: o.device + off, rx: o.rx - 1, truth: None };
                prop_assert_eq!(feed(&mut c, &f).0, Verdict::Outlier);
                (gap, off) = *next_forged.next().unwrap();
            }
            prop_assert_eq!(feed(&mut c, o), reference[i], "honest sample {}", i);
        }
    }
}
