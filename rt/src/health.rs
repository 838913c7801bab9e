//! What the RT thread shares with the supervisor: atomics only, written by the RT thread,
//! read by anyone. The systemd watchdog is fed only while `heartbeat` advances.

use core::sync::atomic::{AtomicBool, AtomicI32, AtomicU32, AtomicU64, AtomicU8, Ordering};

use crate::mode::Mode;

/// A tick slower than this (state in → command out) counts as an overrun.
pub const OVERRUN_US: u64 = 500;
/// An answer this long after its state's arrival missed the robot's 1 ms window: the
/// robot will have counted it lost (a late command).
pub const LATE_US: u64 = 1000;

#[derive(Debug, Default)]
pub struct Health {
    /// Bumped once per RT tick (1 kHz with a robot, self-clocked otherwise).
    pub heartbeat: AtomicU64,
    /// `Mode::code()` of the executive's current mode.
    pub mode: AtomicU8,
    /// A fresh robot state arrived within the link timeout.
    pub robot_link: AtomicBool,
    /// The RT thread got SCHED_FIFO (false ⇒ running on SCHED_OTHER: say so in status).
    pub fifo: AtomicBool,
    /// mlockall succeeded.
    pub mlocked: AtomicBool,
    /// Ticks whose answer took longer than [`OVERRUN_US`] from the state's arrival: the
    /// command may miss the robot's 1 ms window.
    pub overruns: AtomicU64,
    /// Intents the producer dropped because the queue was full.
    pub intents_dropped: AtomicU64,
    /// Last observed robot message_id.
    pub robot_message_id: AtomicU64,
    /// Worst state-to-command time seen, µs.
    pub max_late_us: AtomicU32,
    /// Set by the RT thread when it has left its loop.
    pub stopped: AtomicBool,
    /// `SpeedMode::code()`.
    pub speed: AtomicU8,
    /// `AutoStatus::code()` of the autonomous move, and a count of its changes.
    pub auto: AtomicU8,
    pub auto_seq: AtomicU32,
    /// TCP position (base frame, µm): where macro recording takes its waypoints.
    pub tcp_um: [AtomicI32; 3],
    /// Settings the executive refused (the host checks first; this should stay 0).
    pub settings_refused: AtomicU64,
    /// Actions the executive refused for the mode (arm while the force is high, a gripper
    /// action while paused, …): the feedback hook sounds each new one.
    pub actions_refused: AtomicU64,
    /// The executive's mode epoch (it counts mode changes), published every tick: a
    /// gripper request stamped with another epoch is from before a mode change.
    pub mode_epoch: AtomicU32,
    /// Written by the gripper task: requests it dropped as too old (or made while the
    /// gripper was unreachable), requests it dropped because the mode changed since they
    /// were made, and Stop commands it sent because an e-stop or pause came in while the
    /// fingers moved.
    pub gripper_stale: AtomicU64,
    pub gripper_mode_dropped: AtomicU64,
    pub gripper_stops: AtomicU64,
    /// Robot cycles the controller never saw a state for (message_id gaps).
    pub lost_cycles: AtomicU64,
    /// Commands sent [`LATE_US`] or more after their state arrived.
    pub late_commands: AtomicU64,
    /// The robot's `control_command_success_rate` in the last state (f64 bits; see
    /// [`Health::success_rate`]).
    pub success_rate_bits: AtomicU64,
}

impl Health {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn beat(&self) {
        self.heartbeat.fetch_add(1, Ordering::Release);
    }
    pub fn heartbeat(&self) -> u64 {
        self.heartbeat.load(Ordering::Acquire)
    }
    pub fn set_mode(&self, m: Mode) {
        self.mode.store(m.code(), Ordering::Release);
    }
    pub fn set_tcp(&self, p: &[f64; 3]) {
        for (a, v) in self.tcp_um.iter().zip(crate::intent::um_from_m(*p)) {
            a.store(v, Ordering::Relaxed);
        }
    }
    pub fn tcp(&self) -> [f64; 3] {
        crate::intent::m_from_um(core::array::from_fn(|i| {
            self.tcp_um[i].load(Ordering::Relaxed)
        }))
    }
    pub fn auto(&self) -> (crate::goto::AutoStatus, u32) {
        let seq = self.auto_seq.load(Ordering::Acquire);
        let s = crate::goto::AutoStatus::from_code(self.auto.load(Ordering::Relaxed));
        (s.unwrap_or_default(), seq)
    }
    pub fn speed(&self) -> crate::settings::SpeedMode {
        crate::settings::SpeedMode::from_code(self.speed.load(Ordering::Relaxed))
            .unwrap_or_default()
    }
    pub fn set_success_rate(&self, r: f64) {
        self.success_rate_bits.store(r.to_bits(), Ordering::Relaxed);
    }
    /// The robot's success rate as last reported; 0 before the first state.
    pub fn success_rate(&self) -> f64 {
        f64::from_bits(self.success_rate_bits.load(Ordering::Relaxed))
    }
    pub fn mode(&self) -> Mode {
        Mode::from_code(self.mode.load(Ordering::Acquire)).unwrap_or(Mode::Disarmed)
    }
}
