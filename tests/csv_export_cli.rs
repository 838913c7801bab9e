//! `dgui export-csv` writes a layout as the authors' CSV plus a TOML naming it, and the pair
//! loads as the original model; a CSV given directly takes its markers from `--dictionary`
//! / `--marker-mm` in render-test-frame and inspect.

use std::path::Path;
use std::process::Command;

use dgui::interface::{ArucoDict, VisionConfig};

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

#[test]
fn exported_csv_and_its_layout_load_as_the_original_and_csv_flags_pick_the_markers() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("dgui-csv-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The default layout with the pause button turned into a lamp, in AprilTag markers.
    let src = std::fs::read_to_string(root.join("config/layouts/default.toml"))
        .unwrap()
        .replace("../camera/", &format!("{}/config/camera/", root.display()))
        .replace(
            "../profiles/",
            &format!("{}/config/profiles/", root.display()),
        )
        .replace("DICT_4X4_50", "DICT_APRILTAG_36h11")
        .replace(
            "joy = \"Y\"\naction = \"toggle_pause\"",
            "action = \"event:lamp\"",
        );
    let toml = dir.join("lamp.toml");
    std::fs::write(&toml, &src).unwrap();
    let a = VisionConfig::load(&toml).unwrap().interface;
    assert_eq!(a.button("pause").unwrap().event.as_deref(), Some("lamp"));
    let (csv, back) = (dir.join("lamp.csv"), dir.join("lamp-csv.toml"));
    let (ok, out, err) = dgui(&[
        "export-csv",
        "--config",
        toml.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--layout-out",
        back.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("\"events\":1"), "{out}");
    let b = VisionConfig::load(&back).unwrap().interface;
    assert_eq!(a, b);

    // The CSV alone: markers from the flags, else refused naming the row.
    let frame = dir.join("frame.png");
    let (ok, _, err) = dgui(&[
        "render-test-frame",
        "--config",
        csv.to_str().unwrap(),
        "--dictionary",
        ArucoDict::April36h11.name(),
        "--out",
        frame.to_str().unwrap(),
        "--view",
        "table",
    ]);
    assert!(ok, "{err}");
    let (ok, out, err) = dgui(&[
        "inspect",
        "--config",
        csv.to_str().unwrap(),
        "--dictionary",
        "DICT_APRILTAG_36h11",
        "--marker-mm",
        "40",
        "--image",
        frame.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let seen: Vec<u64> = (v["markers"].as_array().unwrap().iter())
        .map(|m| m["id"].as_u64().unwrap())
        .collect();
    assert!(seen.contains(&10) && seen.contains(&11), "{out}");
    let lamp = (v["buttons"].as_array().unwrap().iter())
        .find(|b| b["id"] == "pause")
        .unwrap();
    assert_eq!(lamp["action"], "event:lamp");
    assert_eq!(lamp["visible"], true);
    let _ = std::fs::remove_dir_all(&dir);
}
