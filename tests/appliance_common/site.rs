//! The shipped dgui.toml leaves out what only a site knows (the robot's address, the cage)
//! so that an installed copy refuses to start until someone writes them; a test site fills
//! them in with the paper's values, as an integrator would.

/// The robot address and cage the paper's setup used (also the defaults in `Config`).
pub const PAPER_ROBOT: &str = "172.16.0.2";
pub const PAPER_CAGE_MIN: &str = "[0.30, -0.15, 0.03]";
pub const PAPER_CAGE_MAX: &str = "[0.70, 0.15, 0.23]";

/// `shipped` with `[robot] address = robot` and the paper's cage written in.
pub fn with_site_values(shipped: &str, robot: &str) -> String {
    // The first commented address is [robot]'s; [gripper] has one too, which stays a comment.
    let fills = [
        (
            "# address = \"172.16.0.2\"".to_string(),
            format!("address = \"{robot}\""),
        ),
        (
            "# min = [x, y, z]".into(),
            format!("min = {PAPER_CAGE_MIN}"),
        ),
        (
            "# max = [x, y, z]".into(),
            format!("max = {PAPER_CAGE_MAX}"),
        ),
    ];
    let mut text = shipped.to_string();
    for (from, to) in fills {
        assert!(
            text.contains(&from),
            "shipped dgui.toml lost its line «{from}»"
        );
        text = text.replacen(&from, &to, 1);
    }
    text
}

/// The same values as tables, for tests that build a dgui.toml from fragments: appended
/// after the fragment, so its line numbers stay where the test counted them.
pub const SITE_TOML: &str = "\n[robot]\naddress = \"172.16.0.2\"\n[cage]\nmin = [0.30, -0.15, 0.03]\nmax = [0.70, 0.15, 0.23]\n";
