//! The simulated Panda keeps time like a real one: `message_id` is its 1 kHz clock, in
//! step with CLOCK_MONOTONIC, so a client can measure its own lateness against it.

mod common;

use std::time::{Duration, Instant};

use common::*;

/// Over 10 s, message_id advances by the milliseconds CLOCK_MONOTONIC advanced, within
/// 0.1 %. Measured from the client as the offset (receive time − message_id · 1 ms),
/// taking the smallest offset in the first and in the last second: the smallest is the
/// state that arrived promptly, so neither side being descheduled now and then (a loaded
/// VM) moves it — only a clock that runs slow or fast does.
#[test]
fn message_id_keeps_step_with_the_monotonic_clock_within_0_1_percent_over_10_s() {
    let _sim = sim(40, |_| {});
    let mut c = connect(40);
    let start = Instant::now();
    let window = Duration::from_secs(1);
    let span = Duration::from_secs(10);
    let (mut first_min, mut last_min) = (i64::MAX, i64::MAX);
    let (mut first_id, mut last_id) = (None, 0u64);
    let mut states = 0u64;
    loop {
        let id = c.recv_state().expect("states keep coming").message_id;
        let t = start.elapsed();
        let offset_us = t.as_micros() as i64 - id as i64 * 1000;
        first_id.get_or_insert(id);
        assert!(id >= last_id, "message_id went back: {last_id} → {id}");
        last_id = id;
        states += 1;
        if t < window {
            first_min = first_min.min(offset_us);
        } else if t >= span - window {
            last_min = last_min.min(offset_us);
        }
        if t >= span {
            break;
        }
    }
    let ids = last_id - first_id.unwrap_or(0);
    let drift = (last_min - first_min) as f64 / (span - window).as_micros() as f64;
    println!(
        "{states} states, message_id advanced {ids} in {:.3} s; clock drift {:+.4} %",
        start.elapsed().as_secs_f64(),
        drift * 100.0
    );
    assert!(
        drift.abs() < 0.001,
        "message_id drifts {:+.3} % from CLOCK_MONOTONIC (smallest receive offset {first_min} µs in \
         the first second, {last_min} µs in the last)",
        drift * 100.0
    );
}
