//! The button-light hook: an integrator's program run once per cue with the cue as its
//! arguments (no shell, so nothing in a cue is ever interpreted). The feedback loop only
//! spawns and polls; a run that outlives its timeout is killed, finished ones are reaped.
//!
//! Arguments:
//! `activation BUTTON discrete|continuous`, `mode TO FROM` (`armed`, `paused`, `disarmed`),
//! `estop REASON` (`force`, `link-loss`, …), `refused`, `confirm pending|done`.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use dgui_rt::time::Instant;

use super::cues::Cue;

/// Runs still going beyond this many are not started: a wedged program must not pile up
/// processes.
pub const MAX_RUNNING: usize = 8;

/// The light program's arguments for `cue`.
pub fn args(cue: &Cue) -> Vec<String> {
    let v: Vec<String> = match cue {
        Cue::Activation { button, kind } => {
            vec!["activation".into(), button.to_string(), kind.name().into()]
        }
        Cue::ModeChanged { from, to } => vec!["mode".into(), to.name().into(), from.name().into()],
        Cue::EStop(r) => vec!["estop".into(), r.name().into()],
        Cue::Refused => vec!["refused".into()],
        Cue::ConfirmPending => vec!["confirm".into(), "pending".into()],
        Cue::Confirmed => vec!["confirm".into(), "done".into()],
    };
    v
}

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LightStats {
    pub started: u64,
    pub exited_ok: u64,
    pub exited_failed: u64,
    pub killed: u64,
    /// Not started: too many still running, or the program could not be run.
    pub skipped: u64,
}

pub struct Lights {
    program: PathBuf,
    timeout: Duration,
    running: Vec<(Child, Instant)>,
    /// The last spawn failed: logged once, not again until a spawn succeeds.
    failing: bool,
    pub stats: LightStats,
}

impl Lights {
    pub fn new(program: &Path, timeout: Duration) -> Self {
        Lights {
            program: program.to_path_buf(),
            timeout,
            running: Vec::new(),
            failing: false,
            stats: LightStats::default(),
        }
    }

    /// Starts the program with `args` and returns at once.
    fn spawn(&self, args: &[String]) -> std::io::Result<std::process::Child> {
        crate::sys::children::spawn(
            Command::new(&self.program)
                .args(args)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                // Its complaints belong in the service's journal.
                .stderr(Stdio::inherit()),
        )
    }

    pub fn fire(&mut self, cue: &Cue, now: Instant) {
        self.fire_args(&args(cue), now);
    }

    /// Runs the program with `args` (the environment buttons' command output uses the
    /// same bounded, shell-less runner).
    pub fn fire_args(&mut self, args: &[String], now: Instant) {
        self.reap(now);
        if self.running.len() >= MAX_RUNNING {
            self.stats.skipped += 1;
            tracing::debug!("lights: {MAX_RUNNING} runs still going, {args:?} skipped");
            return;
        }
        let mut spawned = self.spawn(args);
        // ETXTBSY: the program was just written (an update, or another thread of ours was
        // between fork and exec with it open); it clears within microseconds.
        for _ in 0..5 {
            match &spawned {
                Err(e) if e.raw_os_error() == Some(libc::ETXTBSY) => {
                    std::thread::sleep(std::time::Duration::from_millis(2));
                    spawned = self.spawn(args);
                }
                _ => break,
            }
        }
        match spawned {
            Ok(child) => {
                self.failing = false;
                self.stats.started += 1;
                self.running.push((child, now));
            }
            Err(e) => {
                self.stats.skipped += 1;
                if !self.failing {
                    let hint = if e.kind() == ErrorKind::NotFound {
                        " (no such program)"
                    } else {
                        ""
                    };
                    tracing::warn!(
                        "lights: cannot run {}: {e}{hint}; the lights stay dark until it can be run",
                        self.program.display()
                    );
                }
                self.failing = true;
            }
        }
    }

    /// Collects finished runs and kills those past the timeout. Call it often (every loop
    /// turn): it never waits for a running child.
    pub fn reap(&mut self, now: Instant) {
        let timeout = self.timeout;
        let stats = &mut self.stats;
        let program = &self.program;
        self.running.retain_mut(|(child, started)| {
            let keep = reap_one(child, started, now, timeout, stats, program);
            if !keep {
                crate::sys::children::reaped(child.id());
            }
            keep
        });
    }

    pub fn running(&self) -> usize {
        self.running.len()
    }

    /// Kills whatever still runs (service stopping).
    pub fn shutdown(&mut self) {
        for (mut c, _) in self.running.drain(..) {
            // Already killed and reaped by the registry's sweep: the pid is not ours now.
            let done = !crate::sys::children::owned(c.id()) || matches!(c.try_wait(), Ok(Some(_)));
            if !done {
                let _ = c.kill();
                let _ = c.wait();
                self.stats.killed += 1;
            }
            crate::sys::children::reaped(c.id());
        }
    }
}

/// One running light program: false once it has ended (exited, or killed past `timeout`).
fn reap_one(
    child: &mut std::process::Child,
    started: &Instant,
    now: Instant,
    timeout: std::time::Duration,
    stats: &mut LightStats,
    program: &std::path::Path,
) -> bool {
    match child.try_wait() {
        Ok(Some(status)) => {
            if status.success() {
                stats.exited_ok += 1;
            } else {
                stats.exited_failed += 1;
                tracing::debug!("lights: {} exited with {status}", program.display());
            }
            false
        }
        Ok(None) if now.saturating_since(*started).as_std() >= timeout => {
            let _ = child.kill();
            // SIGKILL cannot be ignored: this wait returns promptly.
            let _ = child.wait();
            stats.killed += 1;
            tracing::warn!(
                "lights: {} still running after {} ms: killed",
                program.display(),
                timeout.as_millis()
            );
            false
        }
        Ok(None) => true,
        Err(_) => {
            let _ = child.kill();
            let _ = child.wait();
            false
        }
    }
}

impl Drop for Lights {
    fn drop(&mut self) {
        self.shutdown();
    }
}
