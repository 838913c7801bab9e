//! Tones through alsa-lib to its `null` PCM (defined in alsa-lib's own configuration, so it
//! exists on any host with libasound2, sound card or not), and what a bad device does.

use std::time::Duration;

use dgui::feedback::alsa::{AlsaPcm, Played, Stage};
use dgui::feedback::player::{AlsaSound, Outcome, Sound};
use dgui::feedback::tone;
use dgui::feedback::{ActivationKind, Cue};
use dgui_rt::mode::{EStopReason, Mode};

fn all_cues() -> Vec<Cue> {
    vec![
        Cue::Activation {
            button: 3,
            kind: ActivationKind::Discrete,
        },
        Cue::Activation {
            button: 4,
            kind: ActivationKind::ContinuousStart,
        },
        Cue::EStop(EStopReason::Force),
        Cue::ModeChanged {
            from: Mode::Disarmed,
            to: Mode::Armed,
        },
        Cue::ModeChanged {
            from: Mode::Armed,
            to: Mode::Paused,
        },
        Cue::ModeChanged {
            from: Mode::Paused,
            to: Mode::Disarmed,
        },
        Cue::Refused,
        Cue::ConfirmPending,
        Cue::Confirmed,
    ]
}

#[test]
fn every_cue_pattern_plays_to_the_null_pcm() {
    let mut pcm = AlsaPcm::open("null", tone::DEFAULT_RATE_HZ).expect("ALSA null PCM");
    assert_eq!(pcm.rate(), 16_000);
    for cue in all_cues() {
        let x = tone::render(tone::pattern(&cue), pcm.rate(), 0.5);
        assert_eq!(pcm.play(&x, &|| false), Ok(Played::Done), "{cue:?}");
    }
    // The same handle keeps working after each drain.
    let x = tone::render(tone::ESTOP, pcm.rate(), 1.0);
    assert_eq!(pcm.play(&x, &|| false), Ok(Played::Done));
}

#[test]
fn other_rates_open_and_play() {
    for rate in [8_000, 44_100, 48_000] {
        let mut pcm = AlsaPcm::open("null", rate).unwrap();
        let x = tone::render(tone::ARMED, pcm.rate(), 0.3);
        assert_eq!(pcm.play(&x, &|| false), Ok(Played::Done));
    }
}

#[test]
fn a_stop_request_cuts_the_tone() {
    let mut pcm = AlsaPcm::open("null", 16_000).unwrap();
    let x = tone::render(tone::ESTOP, 16_000, 0.5);
    assert_eq!(pcm.play(&x, &|| true), Ok(Played::Interrupted));
    // And the next one plays normally.
    assert_eq!(pcm.play(&x, &|| false), Ok(Played::Done));
}

#[test]
fn an_unknown_device_is_a_clear_error_not_a_panic() {
    let e = AlsaPcm::open("dgui-no-such-pcm", 16_000)
        .err()
        .expect("must fail");
    assert_eq!(e.stage, Stage::Open);
    assert!(e.errno > 0);
    let msg = e.to_string();
    assert!(
        msg.contains("\"dgui-no-such-pcm\"") && msg.contains("cannot open"),
        "{msg}"
    );
    let e = AlsaPcm::open("bad\0name", 16_000).err().expect("must fail");
    assert_eq!(e.stage, Stage::Name);
    assert!(e.to_string().contains("not a valid ALSA PCM name"));
    assert_eq!(AlsaPcm::open("", 16_000).err().unwrap().stage, Stage::Name);
}

#[test]
fn a_missing_device_leaves_the_cue_silent_and_is_retried_later() {
    let mut s = AlsaSound::new("dgui-no-such-pcm", 16_000, 0.5);
    let cue = Cue::Refused;
    // Fails, then backs off: neither panics nor blocks.
    let t0 = std::time::Instant::now();
    assert_eq!(s.play(&cue, &|| false), Outcome::Unavailable);
    assert_eq!(s.play(&cue, &|| false), Outcome::Unavailable);
    assert!(t0.elapsed() < Duration::from_secs(5));
    let mut ok = AlsaSound::new("null", 16_000, 0.5);
    assert_eq!(ok.play(&cue, &|| false), Outcome::Heard);
}

/// A box without a sound card must not get raw `ALSA lib …` lines on stderr: alsa-lib's
/// own messages are swallowed (and counted) while the open still fails with a clear error.
/// The child process holds only this open, so its stderr is alsa-lib's alone.
#[test]
fn alsa_lib_messages_are_silenced_in_favour_of_dgui_errors() {
    if std::env::var_os("DGUI_ALSA_CHILD").is_some() {
        let before =
            dgui::feedback::alsa::ALSA_LIB_MESSAGES.load(std::sync::atomic::Ordering::Relaxed);
        let e = AlsaPcm::open("hw:97", 16_000)
            .err()
            .expect("no card 97 here");
        assert_eq!(e.stage, Stage::Open);
        let after =
            dgui::feedback::alsa::ALSA_LIB_MESSAGES.load(std::sync::atomic::Ordering::Relaxed);
        println!("\nswallowed {}", after - before);
        return;
    }
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "alsa_lib_messages_are_silenced_in_favour_of_dgui_errors",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("DGUI_ALSA_CHILD", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed:\n{stdout}\n{stderr}");
    assert!(!stderr.contains("ALSA lib"), "alsa-lib printed:\n{stderr}");
    let n: u64 = stdout
        .lines()
        .find_map(|l| l.split("swallowed ").nth(1))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("child reports its count:\n{stdout}\n{stderr}"));
    assert!(
        n > 0,
        "alsa-lib said nothing to swallow: the handler was not exercised"
    );
}
