//! A stand-in RT engine for tests and bench checks of the service shell: a plain thread
//! (SCHED_OTHER, reported as such) that beats `Health.heartbeat` every millisecond and
//! applies the control socket's mode commands with the §4.7 transitions. It drives no
//! robot. `debug …` requests on the control socket make it misbehave on purpose so the
//! watchdog and status paths can be tested: `stall-rt`, `resume-rt`, `stall-vision`,
//! `resume-vision`, `estop`, `exit-rt`, `ignore-stop`. `DGUI_TEST_HOOK_START_STALLED=1` starts it stalled,
//! to show that READY=1 waits for a running loop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use dgui_rt::health::Health;
use dgui_rt::intent::Action;
use dgui_rt::mode::{EStopReason, Mode};
use tokio::task;

use crate::config::Config;
use crate::contract::engine::{CommandRx, DebugControl, RtEngine, RtHandle};
use crate::contract::service_hook::{HookContext, ServiceHook};

#[derive(Debug, Default)]
pub struct TestFlags {
    pub stall_rt: AtomicBool,
    pub stall_vision: AtomicBool,
    pub estop: AtomicBool,
    pub exit_rt: AtomicBool,
    /// Ignore stop requests: shows that shutdown is bounded even when the RT side hangs.
    pub ignore_stop: AtomicBool,
    stop: AtomicBool,
}

impl DebugControl for TestFlags {
    fn debug(&self, what: &str) -> Result<String, String> {
        let (flag, value) = match what {
            "stall-rt" => (&self.stall_rt, true),
            "resume-rt" => (&self.stall_rt, false),
            "stall-vision" => (&self.stall_vision, true),
            "resume-vision" => (&self.stall_vision, false),
            "estop" => (&self.estop, true),
            "exit-rt" => (&self.exit_rt, true),
            "ignore-stop" => (&self.ignore_stop, true),
            other => {
                return Err(format!(
                    "unknown debug '{other}' (stall-rt|resume-rt|stall-vision|resume-vision|estop|exit-rt|ignore-stop)"
                ))
            }
        };
        flag.store(value, Ordering::Release);
        Ok(what.to_string())
    }
}

#[derive(Default)]
pub struct TestHookEngine {
    pub flags: Arc<TestFlags>,
}

/// The mode rules of design §4.7, as far as the control socket can exercise them.
pub fn next_mode(m: Mode, a: Action) -> Mode {
    match (m, a) {
        (_, Action::EStop) => Mode::EStop(dgui_rt::mode::EStopReason::Operator),
        (Mode::EStop(_), Action::ResetEStop | Action::CaregiverReset) => Mode::Disarmed,
        (Mode::EStop(r), _) => Mode::EStop(r),
        (Mode::Disarmed, Action::Arm) => Mode::Armed,
        (_, Action::Disarm) => Mode::Disarmed,
        (Mode::Armed, Action::Pause | Action::TogglePause) => Mode::Paused,
        (Mode::Paused, Action::Resume | Action::TogglePause) => Mode::Armed,
        (m, _) => m,
    }
}

impl RtEngine for TestHookEngine {
    fn name(&self) -> &'static str {
        "test-hook"
    }

    fn start(
        &mut self,
        _cfg: &Config,
        health: Arc<Health>,
        commands: CommandRx,
    ) -> anyhow::Result<Box<dyn RtHandle>> {
        if std::env::var_os("DGUI_TEST_HOOK_START_STALLED").is_some_and(|v| v == "1") {
            self.flags.stall_rt.store(true, Ordering::Release);
        }
        let flags = self.flags.clone();
        let thread = std::thread::Builder::new()
            .name("dgui-test-rt".into())
            .spawn(move || {
                health.fifo.store(false, Ordering::Release);
                health.mlocked.store(false, Ordering::Release);
                health.robot_link.store(false, Ordering::Release);
                health.set_mode(Mode::Disarmed);
                let mut mode = Mode::Disarmed;
                let stopping = || {
                    flags.stop.load(Ordering::Acquire) && !flags.ignore_stop.load(Ordering::Acquire)
                };
                while !stopping() && !flags.exit_rt.load(Ordering::Acquire) {
                    if flags.stall_rt.load(Ordering::Acquire) {
                        // Stuck: no beat, no commands, only the stop request is honoured.
                        std::thread::sleep(Duration::from_millis(1));
                        continue;
                    }
                    if flags.estop.swap(false, Ordering::AcqRel) {
                        mode = Mode::EStop(EStopReason::Operator);
                    }
                    while let Ok(a) = commands.try_recv() {
                        mode = next_mode(mode, a);
                    }
                    health.set_mode(mode);
                    health.beat();
                    std::thread::sleep(Duration::from_millis(1));
                }
                health.stopped.store(true, Ordering::Release);
            })?;
        Ok(Box::new(TestHookHandle {
            flags: self.flags.clone(),
            thread,
        }))
    }

    fn debug(&self) -> Option<Arc<dyn DebugControl>> {
        Some(self.flags.clone())
    }
}

struct TestHookHandle {
    flags: Arc<TestFlags>,
    thread: JoinHandle<()>,
}

impl RtHandle for TestHookHandle {
    fn request_stop(&self) {
        self.flags.stop.store(true, Ordering::Release);
    }
    fn join(self: Box<Self>) -> anyhow::Result<()> {
        self.thread
            .join()
            .map_err(|_| anyhow::anyhow!("test-hook RT thread panicked"))
    }
}

/// Stand-in vision pipeline: beats at the scene camera's 25 fps unless told to stall.
pub struct TestVisionHook {
    pub flags: Arc<TestFlags>,
}

impl ServiceHook for TestVisionHook {
    fn name(&self) -> &'static str {
        "test-vision"
    }
    fn spawn(self: Box<Self>, mut ctx: HookContext) -> task::JoinHandle<anyhow::Result<()>> {
        tokio::spawn(async move {
            ctx.vision.set_idle(false);
            let mut every = tokio::time::interval(Duration::from_millis(40));
            loop {
                tokio::select! {
                    _ = every.tick() => {
                        if !self.flags.stall_vision.load(Ordering::Acquire) {
                            ctx.vision.beat();
                        }
                    }
                    r = ctx.shutdown.changed() => if r.is_err() || *ctx.shutdown.borrow() { return Ok(()) },
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_rules_need_deliberate_acts() {
        use Action::*;
        assert_eq!(
            next_mode(Mode::Disarmed, Resume),
            Mode::Disarmed,
            "resume does not arm"
        );
        assert_eq!(next_mode(Mode::Disarmed, Arm), Mode::Armed);
        assert_eq!(next_mode(Mode::Armed, Pause), Mode::Paused);
        assert_eq!(next_mode(Mode::Paused, Resume), Mode::Armed);
        let e = Mode::EStop(EStopReason::Force);
        assert_eq!(next_mode(e, Arm), e, "an e-stop is not armed away");
        assert_eq!(next_mode(e, Resume), e);
        assert_eq!(
            next_mode(e, ResetEStop),
            Mode::Disarmed,
            "reset leaves it disarmed, never moving"
        );
    }
}
