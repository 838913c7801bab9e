//! The RT thread: OS set-up (SCHED_FIFO, mlockall, stack prefault, CPU affinity), a
//! drift-free absolute-deadline ticker, lateness accounting without allocation, and the
//! loop that moves data between the robot link, the executive and the queues.
//!
//! The robot clocks the loop when connected (each state is answered within its
//! millisecond); with no robot the [`LoopbackLink`] clocks itself with the ticker.

use core::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::executive::{Executive, GripperRequest, RobotInput, TickOutput};
use crate::health::Health;
use crate::intent::{Action, Intent};
use crate::kinematics::Joints;
use crate::mode::Mode;
use crate::queue::{RingTx, Rx, Tx};
use crate::record::{gripper_code, Record};
use crate::settings::Settings;
use crate::time::{Duration, Instant};

/// Kept at its old path; the one implementation lives in [`crate::time`].
pub use crate::time::monotonic_now;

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
        // SAFETY: plain syscall.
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
    // SAFETY: pthread_self is always valid for the calling thread.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    g.fifo = r == 0;
    g.fifo_errno = r;
    g
}

/// Drift-free periodic wake-ups: `deadline += period`, sleeping to an absolute time.
pub struct Ticker {
    period_ns: u64,
    next: libc::timespec,
}

impl Ticker {
    pub fn new(period: Duration) -> Self {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: valid pointer.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        Ticker {
            period_ns: period.as_micros() * 1000,
            next: ts,
        }
    }

    /// Sleep until the next deadline; returns how late we woke (µs). If a whole period
    /// was missed, the schedule skips ahead instead of bursting to catch up.
    pub fn wait(&mut self) -> u64 {
        let add = |ts: &mut libc::timespec, ns: u64| {
            let total = ts.tv_nsec as u64 + ns;
            ts.tv_sec += (total / 1_000_000_000) as libc::time_t;
            ts.tv_nsec = (total % 1_000_000_000) as libc::c_long;
        };
        add(&mut self.next, self.period_ns);
        // SAFETY: absolute sleep on a valid timespec; EINTR just wakes us early, which the
        // loop below handles.
        loop {
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &self.next,
                    core::ptr::null_mut(),
                )
            };
            if r != libc::EINTR {
                break;
            }
        }
        let mut now = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: valid pointer.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) };
        let ns = |t: &libc::timespec| t.tv_sec as i128 * 1_000_000_000 + t.tv_nsec as i128;
        let late_ns = (ns(&now) - ns(&self.next)).max(0) as u64;
        if late_ns > self.period_ns {
            let skip = late_ns / self.period_ns;
            add(&mut self.next, skip * self.period_ns);
        }
        late_ns / 1000
    }
}

/// Lateness histogram in µs with log-spaced buckets; fixed storage.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Histogram {
    /// Bucket k counts values in [edge(k-1), edge(k)); edges 1, 2, 5, 10, 20, 50 … µs.
    pub counts: [u64; 24],
    pub n: u64,
    pub max: u64,
}

impl Histogram {
    pub fn edge(k: usize) -> u64 {
        let base = [1u64, 2, 5];
        base[k % 3] * 10u64.pow((k / 3) as u32)
    }
    pub fn add(&mut self, us: u64) {
        let mut k = 0;
        while k < 23 && us >= Self::edge(k) {
            k += 1;
        }
        self.counts[k] += 1;
        self.n += 1;
        self.max = self.max.max(us);
    }
    /// Upper bucket edge containing quantile `q` (a conservative estimate).
    pub fn quantile(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let want = (q * self.n as f64).ceil() as u64;
        let mut acc = 0;
        for k in 0..24 {
            acc += self.counts[k];
            if acc >= want {
                return Self::edge(k).min(self.max.max(1));
            }
        }
        self.max
    }
}

/// A link failure, small and `Copy` so the RT loop can match on it without allocating.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LinkError {
    /// No state within the link timeout.
    Timeout,
    /// The robot aborted the motion (reflex); a new motion must be started after recovery.
    MotionAborted,
    /// Socket closed or unusable.
    Disconnected,
}

/// The robot side of the loop. Implemented over FCI sockets by the appliance, and by
/// [`LoopbackLink`] for dry runs and tests.
pub trait RobotLink {
    /// Block until the next robot state.
    fn recv(&mut self) -> Result<RobotInput, LinkError>;
    /// Answer the state `message_id` with a joint-velocity command.
    fn send(&mut self, message_id: u64, dq_c: &Joints) -> Result<(), LinkError>;
    /// Finish the motion cleanly (the arm is at rest). Called once on shutdown.
    fn finish(&mut self) -> Result<(), LinkError>;
    /// Try to get back to a running motion after a failure: reconnect and/or recover,
    /// then start a new motion. Returns the joint velocity the robot has now.
    fn restore(&mut self) -> Result<Joints, LinkError>;
}

/// A self-clocked ideal robot: [`IdealRobot`] paced at 1 kHz by an absolute-deadline
/// ticker. For dry runs (no robot) and loop-timing benchmarks.
pub struct LoopbackLink {
    ticker: Ticker,
    pub robot: IdealRobot,
    pub lateness: Histogram,
}

impl LoopbackLink {
    pub fn new(q: Joints) -> Self {
        LoopbackLink {
            ticker: Ticker::new(Duration::from_millis(1)),
            robot: IdealRobot::new(q),
            lateness: Histogram::default(),
        }
    }
}

impl RobotLink for LoopbackLink {
    fn recv(&mut self) -> Result<RobotInput, LinkError> {
        let late = self.ticker.wait();
        self.lateness.add(late);
        self.robot.recv()
    }
    fn send(&mut self, id: u64, dq_c: &Joints) -> Result<(), LinkError> {
        self.robot.send(id, dq_c)
    }
    fn finish(&mut self) -> Result<(), LinkError> {
        Ok(())
    }
    fn restore(&mut self) -> Result<Joints, LinkError> {
        self.robot.restore()
    }
}

/// A compact per-tick summary for status and telemetry consumers.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Telemetry {
    pub now: Instant,
    pub message_id: u64,
    pub mode: u8,
    pub q: Joints,
    pub dq_c: Joints,
    pub tcp: [f64; 3],
    pub v_target: [f64; 3],
    pub force_n: f64,
    pub gripper: u8,
    /// Mode before this tick, when it changed on this tick.
    pub mode_changed_from: Option<u8>,
    pub compute_us: u32,
}

/// Everything the RT loop talks to besides the robot: preallocated, owned by the loop.
pub struct RtIo {
    pub intents: Rx<Intent>,
    pub actions: Rx<Action>,
    /// Profile switches: the new user's speeds, boost and home.
    pub settings: Rx<Settings>,
    pub gripper: Tx<GripperRequest>,
    pub telemetry: RingTx<Telemetry, 1024>,
    pub record: Option<Tx<[u8; crate::record::RECORD_SIZE]>>,
    pub health: Arc<Health>,
}

/// Per-loop statistics kept on the RT thread.
#[derive(Copy, Clone, Debug, Default)]
pub struct LoopStats {
    pub ticks: u64,
    pub compute: Histogram,
    pub link_errors: u64,
    pub records_dropped: u64,
}

/// Most intents drained per tick: bounded work, newest wins for motion, every action seen.
pub const MAX_INTENTS_PER_TICK: usize = 8;

fn record(io: &mut RtIo, stats: &mut LoopStats, r: Record) {
    if let Some(tx) = io.record.as_mut() {
        let mut buf = [0u8; crate::record::RECORD_SIZE];
        r.encode(&mut buf);
        if !tx.push(buf) {
            stats.records_dropped += 1;
        }
    }
}

/// One pass: drain queues, run the executive on `state`, answer the robot, publish.
/// Split out of [`run`] so tests can drive the exact loop body with a scripted clock.
pub fn loop_once(
    link: &mut dyn RobotLink,
    exec: &mut Executive,
    io: &mut RtIo,
    stats: &mut LoopStats,
    state: &RobotInput,
    now: Instant,
    t_compute: &dyn Fn() -> Instant,
) -> Result<TickOutput, LinkError> {
    let t0 = t_compute();
    for _ in 0..MAX_INTENTS_PER_TICK {
        let Some(i) = io.intents.pop() else { break };
        record(io, stats, Record::Intent { intent: i });
        exec.on_intent(&i);
    }
    while let Some(a) = io.actions.pop() {
        record(io, stats, Record::Action { action: a });
        exec.on_action(a);
    }
    while let Some(s) = io.settings.pop() {
        record(io, stats, Record::Settings { settings: s });
        if exec.apply_settings(&s).is_err() {
            io.health.settings_refused.fetch_add(1, Ordering::Relaxed);
        }
    }
    let before = exec.mode();
    let out = exec.tick(state, now);
    let sent = link.send(state.message_id, &out.dq_c);
    let mode = out.mode.unwrap_or(Mode::Disarmed);
    record(
        io,
        stats,
        Record::Tick {
            now,
            robot: *state,
            dq_c: out.dq_c,
            mode: mode.code(),
            gripper: gripper_code(out.gripper),
        },
    );
    if out.gripper != GripperRequest::None {
        io.gripper.push(out.gripper);
    }
    let h = &io.health;
    h.set_mode(mode);
    let refused = out
        .events
        .iter()
        .filter(|e| matches!(e, crate::executive::Event::Refused(_)))
        .count();
    if refused > 0 {
        h.actions_refused
            .fetch_add(refused as u64, Ordering::Relaxed);
    }
    h.speed.store(out.speed.code(), Ordering::Relaxed);
    h.set_tcp(&out.tcp);
    // Status before its sequence number: a reader that sees the new number sees it.
    h.auto.store(out.auto.code(), Ordering::Relaxed);
    h.auto_seq.store(out.auto_seq, Ordering::Release);
    h.robot_link.store(true, Ordering::Relaxed);
    h.robot_message_id
        .store(state.message_id, Ordering::Relaxed);
    h.intents_dropped
        .store(io.intents.dropped(), Ordering::Relaxed);
    let compute = t_compute().saturating_since(t0).as_micros();
    stats.compute.add(compute);
    if compute > crate::health::OVERRUN_US {
        h.overruns.fetch_add(1, Ordering::Relaxed);
    }
    h.max_late_us
        .fetch_max(compute.min(u32::MAX as u64) as u32, Ordering::Relaxed);
    stats.ticks += 1;
    io.telemetry.push(Telemetry {
        now,
        message_id: state.message_id,
        mode: mode.code(),
        q: state.q,
        dq_c: out.dq_c,
        tcp: out.tcp,
        v_target: out.v_target,
        force_n: out.force_n,
        gripper: gripper_code(out.gripper),
        mode_changed_from: (before != mode).then(|| before.code()),
        compute_us: compute.min(u32::MAX as u64) as u32,
    });
    h.beat();
    sent.map(|_| out)
}

/// The RT loop. Runs until `stop` is set, then decelerates to rest and finishes the motion.
pub fn run(
    link: &mut dyn RobotLink,
    exec: &mut Executive,
    io: &mut RtIo,
    stop: &AtomicBool,
) -> LoopStats {
    let mut stats = LoopStats::default();
    let mut stopping = false;
    loop {
        if stop.load(Ordering::Relaxed) && !stopping {
            stopping = true;
            // A stop is an input like any other: recorded, so a replay ends the same way.
            record(
                io,
                &mut stats,
                Record::Action {
                    action: Action::Disarm,
                },
            );
            exec.request_stop();
        }
        let failed = match link.recv() {
            Ok(state) => {
                let now = monotonic_now();
                match loop_once(link, exec, io, &mut stats, &state, now, &monotonic_now) {
                    Ok(out) => {
                        if stopping && out.at_rest {
                            let _ = link.finish();
                            break;
                        }
                        None
                    }
                    Err(e) => Some(e),
                }
            }
            Err(e) => Some(e),
        };
        if let Some(e) = failed {
            stats.link_errors += 1;
            io.health.robot_link.store(false, Ordering::Relaxed);
            if !matches!(exec.mode(), Mode::EStop(_)) {
                record(io, &mut stats, Record::LinkLost);
                exec.on_link_lost();
            }
            io.health.set_mode(exec.mode());
            io.health.beat();
            // Stopping with a broken link: nothing left to bring to rest.
            if stopping {
                break;
            }
            let _ = e;
            if let Ok(dq) = link.restore() {
                record(io, &mut stats, Record::MotionStart { dq });
                exec.on_motion_start(&dq);
            }
        }
    }
    io.health.stopped.store(true, Ordering::Release);
    stats
}

/// A robot that never sleeps and tracks its commands perfectly: for tests, replays and
/// compute benchmarks. `f_ext` is whatever the caller sets before the next `recv`.
#[derive(Clone, Debug)]
pub struct IdealRobot {
    pub q: Joints,
    pub dq: Joints,
    pub ddq: Joints,
    pub message_id: u64,
    pub f_ext: [f64; 6],
}

impl IdealRobot {
    pub fn new(q: Joints) -> Self {
        IdealRobot {
            q,
            dq: [0.0; 7],
            ddq: [0.0; 7],
            message_id: 0,
            f_ext: [0.0; 6],
        }
    }
}

impl RobotLink for IdealRobot {
    fn recv(&mut self) -> Result<RobotInput, LinkError> {
        self.message_id += 1;
        Ok(RobotInput {
            message_id: self.message_id,
            q: self.q,
            dq_d: self.dq,
            ddq_d: self.ddq,
            f_ext: self.f_ext,
            robot_mode: 2,
            robot_error: false,
        })
    }
    fn send(&mut self, _id: u64, dq_c: &Joints) -> Result<(), LinkError> {
        for i in 0..7 {
            self.q[i] += dq_c[i] * 0.001;
            self.ddq[i] = (dq_c[i] - self.dq[i]) / 0.001;
        }
        self.dq = *dq_c;
        Ok(())
    }
    fn finish(&mut self) -> Result<(), LinkError> {
        Ok(())
    }
    fn restore(&mut self) -> Result<Joints, LinkError> {
        Ok(self.dq)
    }
}

/// The non-RT ends of the queues [`queues`] creates.
pub struct HostQueues {
    pub intents: Tx<Intent>,
    pub actions: Tx<Action>,
    pub settings: Tx<Settings>,
    pub gripper: Rx<GripperRequest>,
    pub telemetry: crate::queue::RingRx<Telemetry, 1024>,
    pub record: Option<Rx<[u8; crate::record::RECORD_SIZE]>>,
}

/// Records a recording loop may hold before the logger drains it (≈2 s at 1 kHz).
pub const RECORD_QUEUE: usize = 2048;

/// All the loop's queues, preallocated: the RT side as [`RtIo`], the other ends for the host.
pub fn queues(health: Arc<Health>, record: bool) -> (RtIo, HostQueues) {
    let (itx, irx) = crate::queue::channel::<Intent, 64>();
    let (atx, arx) = crate::queue::channel::<Action, 16>();
    let (stx, srx) = crate::queue::channel::<Settings, 4>();
    let (gtx, grx) = crate::queue::channel::<GripperRequest, 16>();
    let (ttx, trx) = crate::queue::ring::<Telemetry, 1024>();
    let (rtx, rrx) = if record {
        let (t, r) = crate::queue::channel::<[u8; crate::record::RECORD_SIZE], RECORD_QUEUE>();
        (Some(t), Some(r))
    } else {
        (None, None)
    };
    (
        RtIo {
            intents: irx,
            actions: arx,
            settings: srx,
            gripper: gtx,
            telemetry: ttx,
            record: rtx,
            health,
        },
        HostQueues {
            intents: itx,
            actions: atx,
            settings: stx,
            gripper: grx,
            telemetry: trx,
            record: rrx,
        },
    )
}
