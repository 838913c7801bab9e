//! `[glasses] kind`: "tobii" (the default) or "neon"; anything else, or a Neon REST port of
//! 0, is named by file, line and field before anything starts.

use dgui::config::{self, FileChecks};
use dgui::gaze::kind::GlassesKind;

fn load(name: &str, glasses: &str) -> Result<config::Loaded, config::ConfigErrors> {
    let dir = std::env::temp_dir().join(format!("dgui-neon-cfg-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = format!(
        "[robot]\naddress = \"127.0.6.9\"\n[cage]\nmin = [0.3, -0.15, 0.03]\nmax = [0.7, 0.15, 0.23]\n\
         [camera]\ncalibration = \"cal.toml\"\n[interface]\nlayout = \"layout.csv\"\n[glasses]\n{glasses}"
    );
    // The checks below accept any content; the files must only exist.
    std::fs::write(dir.join("cal.toml"), "fx = 1\n").unwrap();
    std::fs::write(dir.join("layout.csv"), "x\n").unwrap();
    let file = dir.join("dgui.toml");
    std::fs::write(&file, src).unwrap();
    let checks = FileChecks {
        layout: |_| Ok(()),
        calibration: |_| Ok(()),
    };
    let r = config::load_with(&file, &checks);
    let _ = std::fs::remove_dir_all(&dir);
    r
}

#[test]
fn glasses_kind_is_tobii_by_default_neon_when_asked_and_anything_else_is_named_with_its_line() {
    let c = load("default", "address = \"127.0.6.9\"\n").unwrap().config;
    assert_eq!(c.glasses.kind, GlassesKind::Tobii);
    let c = load(
        "neon",
        "kind = \"neon\"\naddress = \"127.0.6.9\"\nneon_port = 8081\n",
    )
    .unwrap()
    .config;
    assert_eq!(
        (c.glasses.kind, c.glasses.neon_port),
        (GlassesKind::Neon, 8081)
    );

    let e = load("typo", "address = \"127.0.6.9\"\nkind = \"pupil\"\n").unwrap_err();
    let d = e
        .errors
        .iter()
        .find(|d| d.field == "glasses.kind")
        .expect("kind is named");
    // [robot] 2 lines, [cage] 3, [camera] 2, [interface] 2, [glasses], address: kind is 12.
    assert_eq!(d.line, Some(12), "{d}");
    assert!(d.to_string().contains("dgui.toml:12:"), "{d}");
    assert!(
        d.message.contains("tobii") && d.message.contains("neon"),
        "{}",
        d.message
    );

    let e = load(
        "port",
        "kind = \"neon\"\naddress = \"127.0.6.9\"\nneon_port = 0\n",
    )
    .unwrap_err();
    let d = e
        .errors
        .iter()
        .find(|d| d.field == "glasses.neon_port")
        .expect("port is named");
    assert_eq!(d.line, Some(13), "{d}");
}
