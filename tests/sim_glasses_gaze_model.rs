//! `dgui sim-glasses --gaze PRESET`: the simulated glasses send the scripted tour through
//! the measured error model (issue 13), so a client meets an offset, lost samples and
//! blinks, the same for the same seed.

use std::path::Path;
use std::process::Command;

/// (valid, gp) of every gaze datagram of a recording made by `dgui sim-glasses`.
fn record(dir: &Path, extra: &[&str]) -> Vec<(bool, [f64; 2])> {
    let _ = std::fs::remove_dir_all(dir);
    let out = Command::new(env!("CARGO_BIN_EXE_dgui"))
        .args([
            "sim-glasses",
            "--duration",
            "10",
            "--width",
            "320",
            "--height",
            "240",
        ])
        .arg("--record-to")
        .arg(dir)
        .args(extra)
        .output()
        .expect("dgui sim-glasses");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join("livedata.jsonl")).unwrap();
    text.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v.get("gp").is_some())
        .map(|v| {
            let gp = &v["gp"];
            (
                v["s"] == 0,
                [gp[0].as_f64().unwrap_or(0.0), gp[1].as_f64().unwrap_or(0.0)],
            )
        })
        .collect()
}

#[test]
fn sim_glasses_gaze_presets_add_the_models_offset_and_loss_reproducibly() {
    let base = std::env::temp_dir().join(format!("dgui-sg-model-{}", std::process::id()));
    let plain = record(&base.join("plain"), &[]);
    let poor = record(&base.join("poor"), &["--gaze", "poor", "--gaze-seed", "3"]);
    let again = record(&base.join("again"), &["--gaze", "poor", "--gaze-seed", "3"]);
    let other = record(&base.join("other"), &["--gaze", "poor", "--gaze-seed", "4"]);
    assert_eq!(plain.len(), 500, "10 s at 50 Hz");
    assert_eq!(
        poor.len(),
        plain.len(),
        "the model drops no datagram, it marks samples"
    );
    let valid = |v: &[(bool, [f64; 2])]| v.iter().filter(|s| s.0).count();
    assert!(
        valid(&poor) < valid(&plain),
        "blinks and lost samples: {} valid with the model, {} without",
        valid(&poor),
        valid(&plain)
    );
    // Where both are valid, the poor preset's ≥ 2° offset moves the point (1° is about
    // 0.012 of the 1080p scene camera's width).
    let moved: Vec<f64> = plain
        .iter()
        .zip(&poor)
        .filter(|(a, b)| a.0 && b.0)
        .map(|(a, b)| ((a.1[0] - b.1[0]).powi(2) + (a.1[1] - b.1[1]).powi(2)).sqrt())
        .collect();
    let mean = moved.iter().sum::<f64>() / moved.len() as f64;
    assert!(mean > 0.012, "mean displacement {mean:.4}");
    assert_eq!(poor, again, "the same seed gives the same gaze");
    assert_ne!(poor, other, "another seed, another eye");
    let _ = std::fs::remove_dir_all(&base);
}
