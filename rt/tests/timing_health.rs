//! Timing health through the exact loop body: message_id gaps, answers that miss the
//! robot's window and the robot's success rate reach Health and telemetry.

mod common;

use std::cell::Cell;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use common::start_in_cage;
use dgui_rt::executive::{ExecConfig, Executive};
use dgui_rt::health::{Health, LATE_US};
use dgui_rt::runner::{loop_once, queues, IdealRobot, LoopStats, RobotLink};
use dgui_rt::time::{Duration, Instant};

#[test]
fn lost_cycles_late_commands_and_the_success_rate_reach_health_and_telemetry() {
    let health = Arc::new(Health::new());
    let (mut io, mut host) = queues(health.clone(), false);
    let mut exec = Executive::new(ExecConfig::paper());
    let mut link = IdealRobot::new(start_in_cage());
    let mut stats = LoopStats::default();
    // The scripted clock: the state "arrives" at `arrival`, the work takes `work` µs.
    let clock = Cell::new(Instant::from_micros(0));
    let mut tick = |link: &mut IdealRobot, skip: u64, work_us: u64, rate: f64| {
        link.message_id += skip;
        let mut s = link.recv().unwrap();
        s.success_rate = rate;
        let arrival = Instant::from_millis(s.message_id);
        clock.set(arrival);
        let t = || {
            let now = clock.get();
            clock.set(now + Duration::from_micros(work_us / 2));
            now
        };
        loop_once(link, &mut exec, &mut io, &mut stats, &s, arrival, &t).unwrap();
    };
    tick(&mut link, 0, 10, 1.0);
    tick(&mut link, 0, 10, 1.0);
    assert_eq!(health.lost_cycles.load(Ordering::Relaxed), 0);
    // Five states never seen, then one answer that leaves after the robot's window.
    tick(&mut link, 5, 10, 0.97);
    tick(&mut link, 0, 3 * LATE_US, 0.96);
    assert_eq!(health.lost_cycles.load(Ordering::Relaxed), 5);
    assert_eq!(health.late_commands.load(Ordering::Relaxed), 1);
    assert_eq!(health.success_rate(), 0.96);
    assert_eq!((stats.lost_cycles, stats.late_commands), (5, 1));
    let mut seen = Vec::new();
    while let Some(t) = host.telemetry.pop() {
        seen.push((t.lost_cycles, t.late, t.success_rate));
    }
    assert_eq!(
        seen,
        [
            (0, false, 1.0),
            (0, false, 1.0),
            (5, false, 0.97),
            (0, true, 0.96)
        ]
    );
}
