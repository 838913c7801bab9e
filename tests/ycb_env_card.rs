//! `dgui sim --env-card`: the synthetic user presses the card's LAMP once, the controller's
//! vision fires the event once, and the summary carries it; without the card the summary
//! has no environment entry (the default session is unchanged).

use dgui::sim::ycb::params::UserParams;
use dgui::sim::ycb::session::SessionOptions;
use dgui::sim::ycb::virtual_session::run_virtual;

#[test]
fn the_user_presses_the_lamp_once_and_the_controller_fires_it_once() {
    let o = SessionOptions {
        seed: 3,
        blocks: 1,
        timeout_s: 40.0,
        user: UserParams::default(),
        progress: false,
        env_card: true,
        ..SessionOptions::default()
    };
    let r = run_virtual(&o, None).expect("session runs").result;
    assert_eq!(r.environment.len(), 1, "{:?}", r.environment);
    let p = &r.environment[0];
    assert_eq!(p.event, "lamp");
    assert_eq!(p.fired_by_controller, Some(1));
    assert!(
        p.user_pressed_at_s > 0.5 && p.user_pressed_at_s < 10.0,
        "{p:?}"
    );
    let json = serde_json::to_string(&r).unwrap();
    assert!(
        json.contains("\"environment\":[{\"event\":\"lamp\""),
        "{json}"
    );
    let plain = SessionOptions {
        env_card: false,
        timeout_s: 1.0,
        ..o
    };
    let r = run_virtual(&plain, None).expect("session runs").result;
    assert!(r.environment.is_empty());
    assert!(!serde_json::to_string(&r).unwrap().contains("environment"));
}
