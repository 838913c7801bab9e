//! The `feedback` service hook end to end: a fake executive whose mode the test changes,
//! cues from the channel, sound through a recorder (or ALSA's `null` PCM), the light
//! program writing to a file. Waits are bounded polls that fail only on timeout.

use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dgui::config::{Config, FeedbackCue};
use dgui::contract::service_hook::{HookContext, ServiceHook};
use dgui::contract::vision_health::VisionHealth;
use dgui::exec::feedback_hook::{FeedbackHook, CUE_QUEUE};
use dgui::feedback::player::{Outcome, Sound};
use dgui::feedback::{ActivationKind, Cue};
use dgui_rt::health::Health;
use dgui_rt::intent::Action;
use dgui_rt::mode::{EStopReason, Mode};
use std::sync::atomic::Ordering;
use tokio::sync::watch;

#[derive(Clone, Default)]
struct Recorder(Arc<Mutex<Vec<Cue>>>);

impl Sound for Recorder {
    fn play(&mut self, cue: &Cue, _stop: &dyn Fn() -> bool) -> Outcome {
        self.0.lock().unwrap().push(*cue);
        Outcome::Heard
    }
}

impl Recorder {
    fn heard(&self) -> Vec<Cue> {
        self.0.lock().unwrap().clone()
    }
}

fn wait_for(what: &str, cond: impl Fn() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(t0.elapsed() < Duration::from_secs(10), "timed out: {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

struct Service {
    health: Arc<Health>,
    stop: watch::Sender<bool>,
    task: Option<tokio::task::JoinHandle<anyhow::Result<()>>>,
    rt: Option<tokio::runtime::Runtime>,
}

impl Drop for Service {
    // A failed assertion must not leave the hook's thread running forever.
    fn drop(&mut self) {
        let _ = self.stop.send(true);
        if let Some(rt) = self.rt.take() {
            rt.shutdown_timeout(Duration::from_secs(5));
        }
    }
}

impl Service {
    fn start(cfg: Config, hook: FeedbackHook) -> Service {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .unwrap();
        let health = Arc::new(Health::new());
        let (stop, shutdown) = watch::channel(false);
        let (cmd_tx, _cmd_rx) = std::sync::mpsc::sync_channel::<Action>(4);
        let ctx = HookContext {
            config: Arc::new(cfg),
            health: health.clone(),
            vision: Arc::new(VisionHealth::new()),
            commands: Arc::new(cmd_tx),
            host: Arc::default(),
            console: Arc::default(),
            shutdown,
        };
        let task = {
            let _g = rt.enter();
            assert_eq!(hook.name(), "feedback");
            let stats = hook.stats();
            let task = Box::new(hook).spawn(ctx);
            // The watcher's first poll is its reference: a mode set before it is no change.
            wait_for("first poll", || stats.polls.load(Ordering::Acquire) > 0);
            task
        };
        Service {
            health,
            stop,
            task: Some(task),
            rt: Some(rt),
        }
    }

    fn stop(mut self) {
        self.stop.send(true).unwrap();
        let task = self.task.take().unwrap();
        let r = self
            .rt
            .as_ref()
            .unwrap()
            .block_on(async { tokio::time::timeout(Duration::from_secs(10), task).await })
            .expect("the hook stops within 10 s");
        r.unwrap().unwrap();
    }
}

fn scratch(tag: &str) -> PathBuf {
    let p = PathBuf::from(format!("/tmp/dgui-t-fbhook-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

fn light_script(dir: &std::path::Path) -> (PathBuf, PathBuf) {
    let log = dir.join("lights.log");
    let prog = dir.join("lights.sh");
    std::fs::write(
        &prog,
        format!("#!/bin/sh\necho \"$*\" >> {}\n", log.display()),
    )
    .unwrap();
    std::fs::set_permissions(&prog, std::fs::Permissions::from_mode(0o755)).unwrap();
    (prog, log)
}

fn lines(p: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn mode_changes_estop_and_activations_are_heard_and_lit() {
    let dir = scratch("e2e");
    let (prog, log) = light_script(&dir);
    let mut cfg = Config::default();
    cfg.feedback.lights.command = Some(prog);
    let rec = Recorder::default();
    let (hook, tx) = FeedbackHook::new(CUE_QUEUE);
    let hook = hook.with_sound({
        let rec = rec.clone();
        move |_| Box::new(rec)
    });
    let stats = hook.stats();
    let svc = Service::start(cfg, hook);

    // One step at a time, each waited for: the rate gate is not what this test is about.
    let mut expect = Vec::new();
    let mut step = |what: Cue, act: &dyn Fn()| {
        act();
        expect.push(what);
        let n = expect.len();
        wait_for(&format!("{what:?} heard"), || rec.heard().len() >= n);
        assert_eq!(rec.heard(), expect);
        wait_for(&format!("{what:?} lit"), || lines(&log).len() >= n);
    };
    step(
        Cue::ModeChanged {
            from: Mode::Disarmed,
            to: Mode::Armed,
        },
        &|| svc.health.set_mode(Mode::Armed),
    );
    let press = Cue::Activation {
        button: 5,
        kind: ActivationKind::Discrete,
    };
    step(press, &|| tx.send(press).unwrap());
    step(
        Cue::ModeChanged {
            from: Mode::Armed,
            to: Mode::Paused,
        },
        &|| svc.health.set_mode(Mode::Paused),
    );
    // The executive refused an action (a gripper press while paused): one blip.
    step(Cue::Refused, &|| {
        svc.health.actions_refused.fetch_add(1, Ordering::Relaxed);
    });
    step(Cue::EStop(EStopReason::Force), &|| {
        svc.health.set_mode(Mode::EStop(EStopReason::Force))
    });
    assert_eq!(
        lines(&log),
        vec![
            "mode armed disarmed",
            "activation 5 discrete",
            "mode paused armed",
            "refused",
            "estop force"
        ]
    );
    assert_eq!(stats.cues.load(Ordering::Relaxed), 5);
    svc.stop();
}

#[test]
fn a_burst_is_coalesced_but_the_estop_is_heard_at_once() {
    let mut cfg = Config::default();
    cfg.feedback.max_per_s = 1;
    let rec = Recorder::default();
    let (hook, tx) = FeedbackHook::new(CUE_QUEUE);
    let hook = hook.with_sound({
        let rec = rec.clone();
        move |_| Box::new(rec)
    });
    let stats = hook.stats();
    let svc = Service::start(cfg, hook);
    let a = |b| Cue::Activation {
        button: b,
        kind: ActivationKind::ContinuousStart,
    };
    tx.send(a(1)).unwrap();
    wait_for("first activation heard", || rec.heard().len() == 1);
    // Within the same second: held back and coalesced...
    for b in 2..=6 {
        tx.send(a(b)).unwrap();
    }
    wait_for("burst taken from the channel", || {
        stats.cues.load(Ordering::Relaxed) == 6
    });
    // ...but the e-stop goes through regardless of the limit.
    svc.health.set_mode(Mode::EStop(EStopReason::LinkLoss));
    wait_for("e-stop heard", || {
        rec.heard().contains(&Cue::EStop(EStopReason::LinkLoss))
    });
    // The held activation surfaces afterwards (at most one of the burst, the latest) —
    // unless the e-stop replaced it. Either way, nothing of the burst but the latest.
    let heard = rec.heard();
    assert_eq!(heard[0], a(1));
    assert_eq!(heard[1], Cue::EStop(EStopReason::LinkLoss));
    assert!(heard.len() <= 3, "{heard:?}");
    for c in &heard[2..] {
        assert_eq!(*c, a(6));
    }
    assert!(stats.coalesced.load(Ordering::Relaxed) >= 4);
    svc.stop();
}

#[test]
fn cues_not_listed_in_the_config_are_not_signalled() {
    let mut cfg = Config::default();
    cfg.feedback.cues = vec![FeedbackCue::EStop];
    let rec = Recorder::default();
    let (hook, tx) = FeedbackHook::new(CUE_QUEUE);
    let hook = hook.with_sound({
        let rec = rec.clone();
        move |_| Box::new(rec)
    });
    let stats = hook.stats();
    let svc = Service::start(cfg, hook);
    svc.health.set_mode(Mode::Armed);
    tx.send(Cue::Refused).unwrap();
    wait_for("two cues seen", || {
        stats.filtered.load(Ordering::Relaxed) == 2
    });
    svc.health.set_mode(Mode::EStop(EStopReason::Operator));
    wait_for("e-stop heard", || !rec.heard().is_empty());
    assert_eq!(rec.heard(), vec![Cue::EStop(EStopReason::Operator)]);
    svc.stop();
}

#[test]
fn the_real_alsa_path_plays_to_the_null_pcm() {
    let mut cfg = Config::default();
    cfg.feedback.device = "null".into();
    let (hook, tx) = FeedbackHook::new(CUE_QUEUE);
    let stats = hook.stats();
    let svc = Service::start(cfg, hook);
    let heard = |n: u64| {
        let stats = stats.clone();
        move || {
            stats
                .sound
                .get()
                .is_some_and(|s| s.heard.load(Ordering::Relaxed) >= n)
        }
    };
    svc.health.set_mode(Mode::Armed);
    wait_for("armed tone played", heard(1));
    tx.send(Cue::Confirmed).unwrap();
    wait_for("confirmed tone played", heard(2));
    let s = stats.sound.get().unwrap();
    assert_eq!(s.unavailable.load(Ordering::Relaxed), 0, "no device errors");
    svc.stop();
}

#[test]
fn no_sound_card_is_not_fatal() {
    let mut cfg = Config::default();
    cfg.feedback.device = "dgui-no-such-pcm".into();
    let (hook, _tx) = FeedbackHook::new(CUE_QUEUE);
    let stats = hook.stats();
    let svc = Service::start(cfg, hook);
    svc.health.set_mode(Mode::Armed);
    wait_for("the cue was tried", || {
        stats
            .sound
            .get()
            .is_some_and(|s| s.unavailable.load(Ordering::Relaxed) >= 1)
    });
    svc.health.set_mode(Mode::Paused);
    wait_for("the next cue was seen too", || {
        stats.cues.load(Ordering::Relaxed) >= 2
    });
    svc.stop();
}
