//! The low-success-rate stop (`rt/src/estop_policy.rs`, `LowSuccessRate`) as properties
//! over random success-rate histories and random user acts.

mod common;

use common::Plant;
use dgui_rt::estop_policy::RATE_RECOVERY_STATES;
use dgui_rt::executive::{ExecConfig, DEFAULT_MIN_SUCCESS_RATE};
use dgui_rt::intent::Action;
use dgui_rt::mode::{EStopReason, Mode};
use proptest::prelude::*;

const THRESHOLD: f64 = DEFAULT_MIN_SUCCESS_RATE;

/// A stretch of robot states with one success rate, and the act the user tries at its end.
#[derive(Copy, Clone, Debug)]
struct Stretch {
    rate: f64,
    states: u32,
    act: Action,
}

fn stretch() -> impl Strategy<Value = Stretch> {
    let rate = prop_oneof![
        Just(1.0),
        Just(THRESHOLD),
        0.0..1.0f64,
        (THRESHOLD - 0.05)..(THRESHOLD + 0.05),
    ];
    let act = prop_oneof![
        Just(Action::None),
        Just(Action::Arm),
        Just(Action::ResetEStop),
        Just(Action::CaregiverReset),
        Just(Action::Disarm),
    ];
    (rate, 1u32..250, act).prop_map(|(rate, states, act)| Stretch { rate, states, act })
}

/// An armed plant past the robot's 100-state window, the user looking along +y.
fn armed() -> Plant {
    let mut p = Plant::new(ExecConfig::paper(), common::start_in_cage());
    for _ in 0..RATE_RECOVERY_STATES + 10 {
        p.tick();
    }
    p.arm();
    p.drive([0.0, 0.02, 0.0], 100);
    assert_eq!(p.exec.mode(), Mode::Armed);
    p
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Requirement (policy row `low-success-rate`): a state whose success rate is under
    /// `[robot] min_success_rate` stops motion at once with its own reason, and motion
    /// cannot resume — by Arm, reset or caregiver — until the rate has been at or above
    /// the threshold for the robot's whole window (100 states) in a row.
    #[test]
    fn motion_stops_below_the_success_rate_and_resumes_only_after_a_window_above(
        history in prop::collection::vec(stretch(), 1..12),
    ) {
        let mut p = armed();
        let mut ok_run = u32::MAX; // states in a row at or above the threshold
        for (k, s) in history.iter().enumerate() {
            p.success_rate = s.rate;
            for i in 0..s.states {
                let before = p.exec.mode();
                if i % 20 == 0 {
                    p.intent([0.0, 0.02, 0.0], Action::None);
                }
                p.tick();
                let low = s.rate < THRESHOLD;
                ok_run = if low { 0 } else { ok_run.saturating_add(1) };
                let mode = p.exec.mode();
                if low && before == Mode::Armed {
                    prop_assert_eq!(mode, Mode::EStop(EStopReason::LowSuccessRate),
                        "stretch {} state {}: rate {}", k, i, s.rate);
                }
                if mode == Mode::Armed {
                    prop_assert!(ok_run >= RATE_RECOVERY_STATES,
                        "armed after only {} good states (stretch {} state {})", ok_run, k, i);
                }
            }
            p.exec.on_action(s.act);
            if p.exec.mode() == Mode::Armed {
                prop_assert!(ok_run >= RATE_RECOVERY_STATES,
                    "{:?} armed after only {} good states", s.act, ok_run);
            }
        }
        // And the way out exists: a full window of good states, then the user's Arm.
        p.success_rate = 1.0;
        for _ in 0..RATE_RECOVERY_STATES {
            p.tick();
        }
        if p.exec.mode() == Mode::EStop(EStopReason::LowSuccessRate) {
            p.exec.on_action(Action::Arm);
            prop_assert_eq!(p.exec.mode(), Mode::Armed);
        }
    }
}

/// Requirement: the robot's rate over a window that has not filled yet (a motion just
/// started: a handful of commands, or none) is not judged.
#[test]
fn a_motion_just_started_is_not_judged_on_its_first_commands() {
    let mut p = Plant::new(ExecConfig::paper(), common::start_in_cage());
    p.success_rate = 0.0;
    p.arm();
    // `arm` itself ticks a few states.
    for _ in 0..RATE_RECOVERY_STATES - 10 {
        p.tick();
    }
    assert_eq!(p.exec.mode(), Mode::Armed);
    for _ in 0..10 {
        p.tick();
    }
    assert_eq!(p.exec.mode(), Mode::EStop(EStopReason::LowSuccessRate));
}

/// Requirement (`[robot] min_success_rate = 0`): a threshold of 0 never stops.
#[test]
fn a_zero_threshold_never_stops() {
    let mut cfg = ExecConfig::paper();
    cfg.min_success_rate = 0.0;
    let mut p = Plant::new(cfg, common::start_in_cage());
    p.success_rate = 0.0;
    p.arm();
    for _ in 0..500 {
        p.tick();
    }
    assert_eq!(p.exec.mode(), Mode::Armed);
}
