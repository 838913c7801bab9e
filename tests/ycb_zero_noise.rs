//! With a perfectly steady eye (no noise, drift, glances, blinks or head motion) the
//! synthetic user puts one block entirely on its square: the maximum score, 2 points —
//! through the glasses, the vision pipeline, the dwell logic and the FCI link.

use std::net::IpAddr;

use dgui::sim::ycb::params::UserParams;
use dgui::sim::ycb::session::{run_session, SessionOptions};

#[test]
fn a_zero_noise_user_reaches_the_maximum_score_for_one_block() {
    let o = SessionOptions {
        seed: 3,
        blocks: 1,
        timeout_s: 120.0,
        user: UserParams::zero_noise(),
        robot: IpAddr::from([127, 0, 0, 152]),
        glasses: IpAddr::from([127, 0, 0, 153]),
        progress: true,
        ..SessionOptions::default()
    };
    let r = run_session(&o, dgui::cli::wiring::production).expect("session runs");
    println!("{}", serde_json::to_string(&r).unwrap());
    assert!(r.completed, "{r:?}");
    assert_eq!(r.score, 2, "{r:?}");
    assert_eq!(r.counts[0], 1, "entirely on its square");
    assert!(r.blocks[0].pick_s.is_some() && r.blocks[0].place_s.is_some());
}
