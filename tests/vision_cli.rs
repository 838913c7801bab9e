//! `dgui render-test-frame` then `dgui inspect` on the frame: the setup tool sees every
//! plate marker and zone, and the gaze point of a button hits that button.

use std::path::Path;
use std::process::Command;

fn dgui(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args(args)
        .output()
        .expect("run dgui");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// A scratch directory `tag` holding `frame.png` rendered from `config`; returns
/// (directory, frame, render-test-frame's JSON report).
fn rendered_frame(tag: &str, config: &Path) -> (std::path::PathBuf, std::path::PathBuf, String) {
    let dir = std::env::temp_dir().join(format!("dgui-vision-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let frame = dir.join("frame.png");
    let (ok, out, err) = dgui(&[
        "render-test-frame",
        "--config",
        config.to_str().unwrap(),
        "--out",
        frame.to_str().unwrap(),
    ]);
    assert!(ok, "render-test-frame refused {}: {err}", config.display());
    assert!(!err.contains("unknown key"), "{err}");
    (dir, frame, out)
}

#[test]
fn inspect_finds_the_rendered_plate_and_the_button_under_the_gaze() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = root.join("config/layouts/default.toml");
    let dir = std::env::temp_dir().join(format!("dgui-vision-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let frame = dir.join("frame.png");
    let overlay = dir.join("overlay.png");
    let (ok, out, err) = dgui(&[
        "render-test-frame",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        frame.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let left = r["buttons_in_view"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| b["id"] == "left")
        .expect("left in view");
    let gaze = format!("{},{}", left["gaze"][0], left["gaze"][1]);

    for config in [cfg.clone(), root.join("config/layouts/ojoy.csv")] {
        let (ok, out, err) = dgui(&[
            "inspect",
            "--config",
            config.to_str().unwrap(),
            "--image",
            frame.to_str().unwrap(),
            "--gaze",
            &gaze,
            "--json",
            "--overlay",
            overlay.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
        let j: serde_json::Value = serde_json::from_str(&out).unwrap();
        let ids: Vec<u64> = j["markers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["id"].as_u64().unwrap())
            .collect();
        assert_eq!(ids, vec![0, 1, 2, 3], "{}", config.display());
        let visible = j["buttons"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|b| b["visible"] == true)
            .count();
        assert_eq!(visible, 6, "the six plate buttons");
        let want = if config.extension().unwrap() == "csv" {
            "S1X_+1"
        } else {
            "left"
        };
        assert_eq!(j["gaze"]["hit"], want);
        assert!(
            std::fs::metadata(&overlay).unwrap().len() > 10_000,
            "overlay written"
        );
    }

    let (ok, _, err) = dgui(&[
        "inspect",
        "--config",
        cfg.to_str().unwrap(),
        "--image",
        "/nonexistent.png",
    ]);
    assert!(!ok && err.contains("/nonexistent.png"), "{err}");
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "Button ID,x0\n").unwrap();
    let (ok, _, err) = dgui(&[
        "inspect",
        "--config",
        bad.to_str().unwrap(),
        "--image",
        frame.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("bad.csv:1:11: header:"), "{err}");
}

/// The file a caregiver knows is `dgui.toml`: every layout tool takes it and uses the
/// service's layout, calibration and profile, exactly as the running service would.
#[test]
fn layout_tools_accept_the_service_config() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let service = root.join("config/dgui.toml");
    let (dir, frame, out) = rendered_frame("svc", &service);
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(!r["buttons_in_view"].as_array().unwrap().is_empty());
    let (ok, out, err) = dgui(&[
        "inspect",
        "--config",
        service.to_str().unwrap(),
        "--image",
        frame.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "inspect refused dgui.toml: {err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(!j["markers"].as_array().unwrap().is_empty(), "{out}");
    let sheet = dir.join("sheet.svg");
    let (ok, _, err) = dgui(&[
        "print-layout",
        "--config",
        service.to_str().unwrap(),
        "--out",
        sheet.to_str().unwrap(),
    ]);
    assert!(ok, "print-layout refused dgui.toml: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `dgui inspect --json | head` closes stdout early: the program ends as a Unix filter
/// does (SIGPIPE), not with a panic about a broken pipe.
#[test]
fn a_closed_stdout_ends_the_program_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = root.join("config/layouts/default.toml");
    let (dir, frame, _) = rendered_frame("pipe", &cfg);
    let mut child = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args(["inspect", "--config", cfg.to_str().unwrap()])
        .args(["--image", frame.to_str().unwrap(), "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The reader goes away before the first byte is written.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!stderr.contains("Broken pipe"), "{stderr}");
    assert!(
        out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
        "{:?}: {stderr}",
        out.status
    );
    let _ = std::fs::remove_dir_all(&dir);
}
