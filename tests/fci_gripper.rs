//! The gripper client against the simulated Franka Hand: homing, move, grasp of a block,
//! the block following the TCP, release onto the table, a grasp on nothing; and the
//! gripper task's rules: requests only run in the mode (and the connection) they were
//! made in, and an e-stop or a pause stops the fingers.

mod common;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use common::*;
use dgui::exec::gripper_hook::serve;
use dgui::robot::config::GripperConfig;
use dgui::robot::gripper::{GripperClient, GripperOptions};
use dgui::sim::panda::SimHandle;
use dgui_rt::executive::{GripperOrder, GripperRequest};
use dgui_rt::fci::MoveStatus;
use dgui_rt::health::Health;
use dgui_rt::kinematics::{forward, franka_hand_tcp, READY};
use dgui_rt::mode::{EStopReason, Mode};
use dgui_rt::time::monotonic_now;

#[test]
fn gripper_homing_move_grasp_carry_and_release() {
    let tcp = forward(&READY, &franka_hand_tcp()).translation.vector;
    // A block centred between the fingers at the start pose, resting on a table.
    let table_z = tcp.z - 0.01;
    let sim = sim(26, |c| {
        c.table_z = table_z;
        c.blocks = vec![[tcp.x, tcp.y, tcp.z]];
    });
    let mut g =
        GripperClient::connect(ip(26), &GripperOptions::default()).expect("gripper connects");
    let s = g.read_state().unwrap();
    assert!((s.width - 0.08).abs() < 1e-9);

    g.homing().expect("homing");
    assert_eq!(g.read_state().unwrap().max_width, 0.08);

    g.move_to(0.05, 0.1).expect("move");
    let s = g.read_state().unwrap();
    assert!((s.width - 0.05).abs() < 1e-6, "width {}", s.width);
    assert!(!s.is_grasped);

    assert_eq!(
        g.grasp(0.02, 0.05, 20.0, 0.01, 0.01),
        Ok(true),
        "the block is between the fingers"
    );
    let s = g.read_state().unwrap();
    assert!(s.is_grasped);
    assert!(
        s.width >= 0.0195 && s.width <= 0.03,
        "fingers stop on the block: {}",
        s.width
    );
    let w = sim.world();
    assert!(w.gripper_grasped && w.blocks[0].grasped);

    // Carry: turn joint 1 by ~0.1 rad; the block follows the TCP.
    let mut arm = connect(26);
    start_velocity_motion(&mut arm);
    drive(&mut arm, 1001, |k, _| {
        let mut dq = [0.0; 7];
        dq[0] = 0.2 * profile(k, 1000, 300);
        dq
    })
    .unwrap();
    assert_eq!(arm.finish_motion(), Ok(MoveStatus::Success));
    let w = sim.world();
    let carried = w.blocks[0].pose.translation.vector;
    assert!(
        (carried - w.hand_tcp.translation.vector).norm() < 1e-6,
        "block rides with the TCP"
    );
    assert!(
        (carried - tcp).norm() > 0.02,
        "the block moved: {carried:?} from {tcp:?}"
    );

    // Release: the block drops onto the table where it is.
    g.move_to(0.08, 0.1).expect("open");
    let w = sim.world();
    assert!(!w.gripper_grasped && !w.blocks[0].grasped);
    let dropped = w.blocks[0].pose.translation.vector;
    assert!(
        (dropped.z - (table_z + 0.01)).abs() < 1e-9,
        "on the table: {dropped:?}"
    );
    assert!((dropped.xy() - carried.xy()).norm() < 1e-6);

    // Lift away from it (sweeping sideways would run a fingertip through the block);
    // now nothing is between the fingers: the grasp closes fully and fails.
    start_velocity_motion(&mut arm);
    drive(&mut arm, 1501, |k, s| {
        joint_velocity_for(&s.q, [0.0, 0.0, 0.03 * profile(k, 1500, 300)])
    })
    .unwrap();
    assert_eq!(arm.finish_motion(), Ok(MoveStatus::Success));
    assert!(
        (sim.world().blocks[0].pose.translation.vector - dropped).norm() < 1e-9,
        "the block stays put"
    );
    assert_eq!(g.grasp(0.02, 0.1, 20.0, 0.005, 0.005), Ok(false));
    assert!(!g.read_state().unwrap().is_grasped);
}

#[test]
fn gripper_stop_aborts_a_slow_move() {
    let _sim = sim(37, |_| {});
    let mut g = GripperClient::connect(ip(37), &GripperOptions::default()).unwrap();
    let id = g
        .start::<dgui_rt::fci::gripper::Move>(&dgui_rt::fci::gripper::GripperMoveRequest {
            width: 0.0,
            speed: 0.01,
        })
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    g.stop().expect("stop succeeds");
    assert_eq!(
        g.wait(id, std::time::Duration::from_secs(5)),
        Ok(dgui_rt::fci::gripper::GripperStatus::Aborted)
    );
    let w = g.read_state().unwrap().width;
    assert!(w > 0.0 && w < 0.08, "stopped part-way: {w}");
}

/// The gripper task (`exec::gripper_hook::serve`) on its own thread, as `dgui run` runs it,
/// fed through the RT loop's queue type; the test plays the executive's side in `Health`.
struct Task {
    tx: dgui_rt::queue::Tx<GripperOrder>,
    health: Arc<Health>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Task {
    fn start(n: u8, speed_mps: f64) -> Task {
        let (tx, rx) = dgui_rt::queue::channel::<GripperOrder, 16>();
        let health = Arc::new(Health::new());
        let stop = Arc::new(AtomicBool::new(false));
        let cfg = GripperConfig {
            speed_mps,
            ..GripperConfig::default()
        };
        let (h, s) = (health.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            serve(ip(n), &cfg, &h, rx, &|| s.load(Ordering::Acquire)).unwrap();
        });
        let t = Task {
            tx,
            health,
            stop,
            thread: Some(thread),
        };
        t.set_mode(Mode::Armed, 1);
        t
    }

    /// What the RT loop publishes every tick.
    fn set_mode(&self, m: Mode, epoch: u32) {
        self.health.mode_epoch.store(epoch, Ordering::Release);
        self.health.set_mode(m);
    }

    /// A request as the RT loop stamps it: now, in `epoch`.
    fn request(&mut self, r: GripperRequest, epoch: u32) {
        assert!(self.tx.push(GripperOrder {
            request: r,
            made_at: monotonic_now(),
            mode_epoch: epoch,
        }));
    }

    fn count(&self, c: &AtomicU64) -> u64 {
        c.load(Ordering::Relaxed)
    }
}

impl Drop for Task {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn wait_until(what: &str, secs: u64, mut f: impl FnMut() -> bool) {
    let t0 = std::time::Instant::now();
    while !f() {
        assert!(
            t0.elapsed().as_secs() < secs,
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The fingers have stopped: the width does not change over 300 ms.
fn settled_width(sim: &SimHandle) -> f64 {
    loop {
        let a = sim.world().gripper_width;
        std::thread::sleep(Duration::from_millis(300));
        let b = sim.world().gripper_width;
        if a == b {
            return b;
        }
    }
}

#[test]
fn a_gripper_request_made_while_the_gripper_is_offline_is_not_executed_when_it_comes_back() {
    let mut task = Task::start(201, 0.05);
    task.request(GripperRequest::Close, 1);
    // The task finds no gripper and retries; then the gripper comes back (within the
    // request's age bound, so only "made while unreachable" can keep it from running).
    std::thread::sleep(Duration::from_millis(700));
    let sim = sim(201, |_| {});
    wait_until("the task to reconnect", 10, || {
        sim.world().gripper_client.is_some()
    });
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(sim.world().gripper_width, 0.08, "the fingers never moved");
    assert_eq!(
        task.count(&task.health.gripper_stale),
        1,
        "dropped and counted"
    );
    // A request made now, with the gripper there, runs.
    task.request(GripperRequest::Close, 1);
    wait_until("the fingers to close", 10, || {
        sim.world().gripper_width < 0.07
    });
}

#[test]
fn a_gripper_request_made_before_an_estop_is_not_executed_after_it() {
    let sim = sim(202, |_| {});
    let mut task = Task::start(202, 0.01);
    wait_until("the task to connect", 10, || {
        sim.world().gripper_client.is_some()
    });
    // A slow close runs; an open is queued behind it; then the e-stop.
    task.request(GripperRequest::Close, 1);
    wait_until("the fingers to move", 10, || {
        sim.world().gripper_width < 0.078
    });
    task.request(GripperRequest::Open, 1);
    task.set_mode(Mode::EStop(EStopReason::Operator), 2);
    let stopped = settled_width(&sim);
    // Reset and re-arm: the queued open is from before all that and never runs.
    task.set_mode(Mode::Disarmed, 3);
    task.set_mode(Mode::Armed, 4);
    std::thread::sleep(Duration::from_millis(800));
    assert_eq!(
        sim.world().gripper_width,
        stopped,
        "nothing ran after the e-stop"
    );
    assert!(
        stopped > 0.0 && stopped < 0.078,
        "stopped part-way: {stopped}"
    );
    assert_eq!(task.count(&task.health.gripper_mode_dropped), 1);
    assert_eq!(task.count(&task.health.gripper_stops), 1);
}

#[test]
fn an_estop_or_a_pause_while_the_gripper_closes_stops_it() {
    let sim = sim(203, |_| {});
    let mut task = Task::start(203, 0.01);
    wait_until("the task to connect", 10, || {
        sim.world().gripper_client.is_some()
    });
    task.request(GripperRequest::Close, 1);
    wait_until("the fingers to close", 10, || {
        sim.world().gripper_width < 0.078
    });
    task.set_mode(Mode::EStop(EStopReason::Force), 2);
    let w = settled_width(&sim);
    assert!(
        w > 0.05 && w < 0.078,
        "the simulated hand stopped moving at {w}"
    );
    assert_eq!(task.count(&task.health.gripper_stops), 1);

    task.set_mode(Mode::Armed, 3);
    task.request(GripperRequest::Close, 3);
    wait_until("the fingers to close again", 10, || {
        sim.world().gripper_width < w - 0.002
    });
    task.set_mode(Mode::Paused, 4);
    let p = settled_width(&sim);
    assert!(p > 0.04 && p < w - 0.002, "a pause stops it too: {p}");
    assert_eq!(task.count(&task.health.gripper_stops), 2);
    assert_eq!(task.count(&task.health.gripper_stale), 0);
}
