//! OS set-up for the RT thread: SCHED_FIFO, mlockall, stack prefault, CPU affinity.
//! What was granted is reported, never assumed, so the caller can say so loudly.

/// What the OS granted the RT thread. Never pretend: callers log and report this.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct RtGrant {
    pub fifo: bool,
    pub fifo_errno: i32,
    pub mlocked: bool,
    pub mlock_errno: i32,
    pub pinned: bool,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct RtSettings {
    pub priority: i32,
    pub cpu: Option<usize>,
    pub mlock: bool,
    /// Bytes of stack to touch up front so the loop never page-faults on it.
    pub prefault_stack: usize,
}

impl Default for RtSettings {
    fn default() -> Self {
        RtSettings {
            priority: 80,
            cpu: None,
            mlock: true,
            prefault_stack: 256 * 1024,
        }
    }
}

#[inline(never)]
fn prefault(bytes: usize) {
    // Touch the stack in one go; black_box keeps the writes.
    let mut buf = [0u8; 64 * 1024];
    let mut left = bytes;
    while left > 0 {
        for b in buf.iter_mut().step_by(4096) {
            *b = 1;
        }
        core::hint::black_box(&mut buf);
        left = left.saturating_sub(buf.len());
    }
}

/// Apply the settings to the calling thread. Call it on the RT thread itself, after all
/// other threads are created (threads inherit the scheduling policy).
pub fn setup_current_thread(s: &RtSettings) -> RtGrant {
    let mut g = RtGrant::default();
    if s.mlock {
        // SAFETY: mlockall takes only flags and touches no memory of ours.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        g.mlocked = r == 0;
        if r != 0 {
            g.mlock_errno = std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
        }
    }
    prefault(s.prefault_stack);
    if let Some(cpu) = s.cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET bounds-checks against its size.
        unsafe {
            let mut set: libc::cpu_set_t = core::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            g.pinned =
                libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) == 0;
        }
    }
    let param = libc::sched_param {
        sched_priority: s.priority,
    };
    // SAFETY: pthread_self is always valid for the calling thread, and `param` outlives
    // the call that reads it.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    g.fifo = r == 0;
    g.fifo_errno = r;
    g
}
