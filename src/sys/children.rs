//! Every child process dgui starts (ffmpeg decoders and encoders, the light program) is
//! registered here, so that no child outlives the service: a normal stop kills and reaps
//! each one where its owner is dropped, and a forced exit (a third SIGTERM) kills whatever
//! is still registered before the process goes.

use std::io;
use std::process::{Child, Command};
use std::sync::Mutex;

static LIVE: Mutex<Vec<u32>> = Mutex::new(Vec::new());

fn live() -> std::sync::MutexGuard<'static, Vec<u32>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// `cmd.spawn()`, with the child's pid registered until [`reaped`] is called for it.
pub fn spawn(cmd: &mut Command) -> io::Result<Child> {
    let child = cmd.spawn()?;
    live().push(child.id());
    Ok(child)
}

/// The child has been waited for: its pid may be reused, so forget it.
pub fn reaped(pid: u32) {
    live().retain(|p| *p != pid);
}

/// Pids of the children not reaped yet.
pub fn running() -> Vec<u32> {
    live().clone()
}

/// SIGKILL to every registered child, then reap it (their owners are not going to run
/// their drops, and an unreaped child would linger as a zombie of whoever inherits it).
pub fn kill_all() -> usize {
    let pids = std::mem::take(&mut *live());
    for p in &pids {
        // SAFETY: kill(2) and waitpid(2) on a pid we started and have not reaped (so not
        // reused); SIGKILL cannot be caught, so the wait returns promptly.
        unsafe {
            libc::kill(*p as libc::pid_t, libc::SIGKILL);
            libc::waitpid(*p as libc::pid_t, std::ptr::null_mut(), 0);
        }
    }
    pids.len()
}
