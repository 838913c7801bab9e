//! A short seeded YCB session, closed loop in real time: simulated Panda over FCI and
//! simulated glasses on loopback, the controller as `dgui run` starts it, the synthetic
//! user with the paper-like gaze model. Two blocks must both be attempted and score > 0.

use std::net::IpAddr;

use dgui::sim::ycb::params::UserParams;
use dgui::sim::ycb::session::{run_session, SessionOptions};

#[test]
fn a_seeded_two_block_session_completes_with_a_positive_score() {
    let o = SessionOptions {
        seed: 7,
        blocks: 2,
        timeout_s: 150.0,
        user: UserParams::default(),
        robot: IpAddr::from([127, 0, 0, 150]),
        glasses: IpAddr::from([127, 0, 0, 151]),
        progress: true,
        ..SessionOptions::default()
    };
    let r = run_session(&o, dgui::cli::wiring::production).expect("session runs");
    println!("{}", serde_json::to_string(&r).unwrap());
    assert!(r.completed, "every block attempted: {r:?}");
    assert!(!r.timed_out);
    assert!(r.score > 0, "score {} of {}", r.score, r.max_score);
    assert_eq!(r.blocks.len(), 2);
    // Every block that scored was picked before it was placed.
    for b in &r.blocks {
        if b.points > 0 {
            let (p, q) = (b.picked_at_s.unwrap(), b.placed_at_s.unwrap());
            assert!(p < q, "{b:?}");
        }
    }
}
