//! Every child process dgui starts (ffmpeg decoders and encoders, the light program) is
//! registered here, so that no child outlives the service: a normal stop kills and reaps
//! each one where its owner is dropped, and a forced exit (a third SIGTERM) kills whatever
//! is still registered before the process goes.
//!
//! Children are registered with their owner. `dgui sim` and `bench ycb` run the simulated
//! glasses (an ffmpeg encoder) in the service's own process; the service's end-of-run
//! sweep must not kill those, or the simulator's later drop would kill and wait for a pid
//! already reaped — a number the kernel may have handed to another process or to one of
//! our own threads (seen: a bench under load vanished after its session, report unprinted).

use std::io;
use std::process::{Child, Command};
use std::sync::Mutex;

/// Who started a child: the service (decoders, lights) or a simulator beside it.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Owner {
    Service,
    Sim,
}

static LIVE: Mutex<Vec<(u32, Owner)>> = Mutex::new(Vec::new());

fn live() -> std::sync::MutexGuard<'static, Vec<(u32, Owner)>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// `cmd.spawn()` for the service, with the child's pid registered until [`reaped`].
pub fn spawn(cmd: &mut Command) -> io::Result<Child> {
    spawn_for(Owner::Service, cmd)
}

/// `cmd.spawn()`, registered under `owner`.
pub fn spawn_for(owner: Owner, cmd: &mut Command) -> io::Result<Child> {
    let child = cmd.spawn()?;
    live().push((child.id(), owner));
    Ok(child)
}

/// The child has been waited for: its pid may be reused, so forget it.
pub fn reaped(pid: u32) {
    live().retain(|(p, _)| *p != pid);
}

/// The child is still ours to kill and wait for: false once a sweep here has killed and
/// reaped it, when its pid may already name someone else.
pub fn owned(pid: u32) -> bool {
    live().iter().any(|(p, _)| *p == pid)
}

/// Pids of the children not reaped yet.
pub fn running() -> Vec<u32> {
    live().iter().map(|(p, _)| *p).collect()
}

/// [`kill_all`] for the service's own children only (the end of a run).
pub fn kill_service_children() -> usize {
    let pids: Vec<u32> = {
        let mut l = live();
        let (service, rest): (Vec<_>, Vec<_>) = l.iter().partition(|(_, o)| *o == Owner::Service);
        *l = rest;
        service.into_iter().map(|(p, _)| p).collect()
    };
    kill_and_reap(&pids)
}

/// SIGKILL to every registered child, then reap it (their owners are not going to run
/// their drops, and an unreaped child would linger as a zombie of whoever inherits it).
pub fn kill_all() -> usize {
    let pids: Vec<u32> = std::mem::take(&mut *live())
        .into_iter()
        .map(|(p, _)| p)
        .collect();
    kill_and_reap(&pids)
}

fn kill_and_reap(pids: &[u32]) -> usize {
    for p in pids {
        // SAFETY: kill(2) and waitpid(2) on a pid we started and have not reaped (so not
        // reused); SIGKILL cannot be caught, so the wait returns promptly.
        unsafe {
            libc::kill(*p as libc::pid_t, libc::SIGKILL);
            libc::waitpid(*p as libc::pid_t, std::ptr::null_mut(), 0);
        }
    }
    pids.len()
}
