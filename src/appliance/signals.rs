//! SIGTERM, SIGINT and SIGHUP without a signal handler: block them in the main thread
//! before any other thread exists (every thread created later inherits the mask, the RT
//! thread included, so no signal ever interrupts it), and take them with sigwait on one
//! dedicated thread. A signal that arrives during start-up stays pending until that thread
//! takes it.
//!
//! The policy (README, "Signals"):
//! - the first of them starts the safe stop: the arm is brought to rest, the motion is
//!   finished on the robot, children are reaped, the socket file is removed, exit 0;
//! - SIGHUP is the same safe stop, not a reload: under systemd nothing sends it (the unit
//!   has no ExecReload), so it means the terminal that ran `dgui run` went away, and an
//!   arm nobody watches must come to rest. A changed config takes a restart;
//! - a second signal is logged and changes nothing: someone pressing Ctrl-C twice must not
//!   skip bringing the arm to rest;
//! - only a third forces the exit: every registered child is killed first, so none
//!   outlives the service, and the exit status is 1.

use std::io;

use tokio::sync::watch;

fn term_set() -> libc::sigset_t {
    // SAFETY: sigemptyset/sigaddset initialise the set in place.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGTERM);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGHUP);
        set
    }
}

/// Call first in `main`, before spawning threads. The receiver holds the first signal taken;
/// a second one is only logged, a third forces the exit (see the module doc).
pub fn install() -> io::Result<watch::Receiver<Option<i32>>> {
    let set = term_set();
    // SAFETY: valid set; only the calling thread's mask changes.
    let rc = unsafe { libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) };
    if rc != 0 {
        return Err(io::Error::from_raw_os_error(rc));
    }
    let (tx, rx) = watch::channel(None);
    std::thread::Builder::new()
        .name("dgui-signals".into())
        .spawn(move || {
            let mut taken = 0;
            loop {
                let mut sig: libc::c_int = 0;
                // SAFETY: valid set and out-pointer.
                if unsafe { libc::sigwait(&set, &mut sig) } != 0 {
                    continue;
                }
                taken += 1;
                match taken {
                    1 => {
                        let _ = tx.send(Some(sig));
                    }
                    2 => tracing::warn!(
                        "{}: already stopping; the arm is being brought to rest first (a third signal forces the exit)",
                        name(sig)
                    ),
                    _ => {
                        let killed = crate::sys::children::kill_all();
                        tracing::error!(
                            "{}: third signal: forced exit without finishing the stop ({killed} child process(es) killed)",
                            name(sig)
                        );
                        std::process::exit(1);
                    }
                }
            }
        })?;
    Ok(rx)
}

pub fn name(sig: i32) -> &'static str {
    match sig {
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGHUP => "SIGHUP",
        _ => "signal",
    }
}
