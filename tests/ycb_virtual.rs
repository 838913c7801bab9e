//! YCB sessions on the virtual clock: the whole closed loop (simulated Panda through the
//! FCI codecs, simulated glasses through the datagram parser and the live client, the
//! scene camera through ArUco detection, the executive through `runner::loop_once`) in
//! lockstep simulated time. Real time over sockets is tests/ycb_session.rs.

use dgui::sim::ycb::params::UserParams;
use dgui::sim::ycb::session::SessionOptions;
use dgui::sim::ycb::virtual_session::run_virtual;

fn one_block(seed: u64, user: UserParams) -> SessionOptions {
    SessionOptions {
        seed,
        blocks: 1,
        timeout_s: 120.0,
        user,
        progress: true,
        ..SessionOptions::default()
    }
}

#[test]
fn one_seed_gives_the_same_report_and_session_log_bit_for_bit() {
    let o = one_block(5, UserParams::default());
    let a = run_virtual(&o, None).expect("first session runs");
    let b = run_virtual(&o, None).expect("second session runs");
    let (ja, jb) = (
        serde_json::to_string(&a.result).unwrap(),
        serde_json::to_string(&b.result).unwrap(),
    );
    println!("{ja}");
    assert_eq!(ja, jb, "reports differ");
    assert!(
        a.records > 1000,
        "a session log with records: {}",
        a.records
    );
    assert_eq!(a.log.len(), b.log.len(), "session log lengths differ");
    assert!(a.log == b.log, "session logs differ");
    assert!(a.result.completed && a.result.score >= 1, "{ja}");
}

#[test]
fn a_zero_noise_user_reaches_the_maximum_score_for_one_block() {
    let r = run_virtual(&one_block(3, UserParams::zero_noise()), None)
        .expect("session runs")
        .result;
    println!("{}", serde_json::to_string(&r).unwrap());
    assert!(r.completed && !r.timed_out, "{r:?}");
    assert_eq!(r.score, 2, "{r:?}");
    assert_eq!(r.counts[0], 1, "entirely on its square");
    assert!(r.blocks[0].pick_s.is_some() && r.blocks[0].place_s.is_some());
    assert!(r.robot_reflexes.is_empty(), "{:?}", r.robot_reflexes);
}
