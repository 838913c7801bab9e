//! Simulated Franka Panda speaking real FCI v5 on loopback: robot on TCP/UDP 1337, Franka
//! Hand on TCP/UDP 1338 of the listen address. Free-running at 1 kHz on an absolute clock
//! ([`SimPanda::spawn`]), or scripted request by request for protocol unit tests
//! ([`scripted::ScriptedRobot`]).
//!
//! What it enforces like the hardware: the Connect version, joint position limits,
//! velocity / acceleration / jerk of the commanded motion (finite differences at 1 kHz,
//! Panda limits), a motion starting from rest, the lost-command budget
//! (communication_constraints_violation), collision thresholds from
//! SetCollisionBehavior against a table/blocks contact model. Reflexes put the robot in
//! Reflex with the error bits and answer the Move `ReflexAborted`;
//! AutomaticErrorRecovery clears them. What it does not model: link dynamics (tracking
//! is ideal), gravity in τ_J, Cartesian motion generators and torque control (rejected
//! with CommandNotPossibleRejected), the model library (LoadModelLibrary answers Error).

pub mod arm;
pub mod core;
mod fci_v10;
pub mod hand;
pub mod lockstep;
pub mod scripted;
mod server;
pub mod service;
pub mod stats;
pub mod urdf;
pub mod view;
pub mod world;

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use nalgebra::Isometry3;

use dgui_rt::fci::RobotMode;
use dgui_rt::kinematics::READY;

pub use stats::{LinkStats, RttHistogram};

/// Above the controller's RT thread (`[rt] priority`, 80 by default): the robot is
/// another machine, and nothing on this one should make it late.
pub const SIM_FIFO_PRIORITY: i32 = 85;

/// Everything the simulated robot can be configured with.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Loopback address to serve on (robot 1337, gripper 1338).
    pub listen: IpAddr,
    /// FCI server version announced at Connect. Only 5 can stream; any other value
    /// makes the simulator refuse every client, as a robot of that version would
    /// refuse a v5 libfranka.
    pub server_version: u16,
    /// Height of the table surface in the base frame (m).
    pub table_z: f64,
    /// Contact stiffness of the table and the blocks (N/m).
    pub stiffness: f64,
    /// Block centres (m); a block resting on the table has z = table_z + 0.01.
    pub blocks: Vec<[f64; 3]>,
    /// Consecutive lost commands before communication_constraints_violation (20 on the
    /// real robot; tests on loaded machines may loosen it).
    pub loss_limit: u32,
    /// Joint configuration at start.
    pub initial_q: [f64; 7],
    /// Gripper state datagram period (ms).
    pub gripper_period_ms: u64,
    /// How long AutomaticErrorRecovery takes (ms).
    pub recovery_ms: u64,
    /// Run the simulator thread SCHED_FIFO at this priority, if permitted; `None` keeps
    /// SCHED_OTHER. On by default: message_id is the robot's clock, so a simulator
    /// starved by other jobs shows the controller gaps in it — a stall of more than 20 ms
    /// while moving latches the controller's watchdog stop — that a real robot, which is
    /// never late, would not. The thread sleeps between deadlines; FIFO costs nothing.
    pub fifo_priority: Option<i32>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            listen: IpAddr::V4(Ipv4Addr::LOCALHOST),
            server_version: 5,
            table_z: 0.0,
            stiffness: 5000.0,
            blocks: Vec::new(),
            loss_limit: 20,
            initial_q: READY,
            gripper_period_ms: 20,
            recovery_ms: 100,
            fifo_priority: Some(SIM_FIFO_PRIORITY),
        }
    }
}

/// A block as the world sees it.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BlockPose {
    pub pose: Isometry3<f64>,
    pub grasped: bool,
}

/// The simulated world, published once per robot cycle.
#[derive(Clone, Debug)]
pub struct WorldSnapshot {
    /// Robot time (ms) of the last cycle.
    pub message_id: u64,
    pub q: [f64; 7],
    pub dq: [f64; 7],
    /// Base → EE as the state reports it.
    pub ee: Isometry3<f64>,
    /// Base → Franka Hand TCP (between the fingertips).
    pub hand_tcp: Isometry3<f64>,
    pub robot_mode: RobotMode,
    /// Active error bits (bit i = `FrankaError` i) and the last motion's reflex reason.
    pub errors: u64,
    pub reflex_reason: u64,
    /// External wrench at the hand TCP, base frame.
    pub external_wrench: [f64; 6],
    pub gripper_width: f64,
    pub gripper_grasped: bool,
    pub blocks: Vec<BlockPose>,
    pub robot_client: Option<SocketAddr>,
    pub gripper_client: Option<SocketAddr>,
    pub success_rate: f64,
    pub link: LinkStats,
}

impl Default for WorldSnapshot {
    fn default() -> Self {
        WorldSnapshot {
            message_id: 0,
            q: [0.0; 7],
            dq: [0.0; 7],
            ee: Isometry3::identity(),
            hand_tcp: Isometry3::identity(),
            robot_mode: RobotMode::Idle,
            errors: 0,
            reflex_reason: 0,
            external_wrench: [0.0; 6],
            gripper_width: 0.0,
            gripper_grasped: false,
            blocks: Vec::new(),
            robot_client: None,
            gripper_client: None,
            success_rate: 0.0,
            link: LinkStats::default(),
        }
    }
}

pub(crate) struct Shared {
    shutdown: AtomicBool,
    world: Mutex<WorldSnapshot>,
    rtt: Mutex<RttHistogram>,
    new_blocks: Mutex<Option<Vec<[f64; 3]>>>,
}

/// Entry point of the free-running simulator.
pub struct SimPanda;

impl SimPanda {
    /// Binds the robot and gripper ports on `cfg.listen` (errors name the address) and
    /// starts the 1 kHz loop in its own thread. Clients may connect once this returns.
    pub fn spawn(cfg: SimConfig) -> std::io::Result<SimHandle> {
        let sockets = server::Sockets::bind(cfg.listen)?;
        let shared = Arc::new(Shared {
            shutdown: AtomicBool::new(false),
            world: Mutex::new(WorldSnapshot::default()),
            rtt: Mutex::new(RttHistogram::default()),
            new_blocks: Mutex::new(None),
        });
        let listen = cfg.listen;
        let thread_shared = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name(format!("sim-panda {listen}"))
            .spawn(move || server::run(cfg, sockets, thread_shared))?;
        Ok(SimHandle {
            shared,
            thread: Some(thread),
            listen,
        })
    }
}

/// Handle on a running simulator; dropping it shuts the simulator down.
pub struct SimHandle {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    listen: IpAddr,
}

impl SimHandle {
    pub fn listen(&self) -> IpAddr {
        self.listen
    }

    /// The world as of the last robot cycle.
    pub fn world(&self) -> WorldSnapshot {
        self.shared
            .world
            .lock()
            .map(|w| w.clone())
            .unwrap_or_default()
    }

    /// Round trips measured so far (state sent → matching command received).
    pub fn rtt(&self) -> RttHistogram {
        self.shared
            .rtt
            .lock()
            .map(|h| h.clone())
            .unwrap_or_default()
    }

    pub fn clear_rtt(&self) {
        if let Ok(mut h) = self.shared.rtt.lock() {
            h.clear();
        }
    }

    /// Replaces the blocks at the next cycle (e.g. a new benchmark trial).
    pub fn set_blocks(&self, blocks: &[[f64; 3]]) {
        if let Ok(mut b) = self.shared.new_blocks.lock() {
            *b = Some(blocks.to_vec());
        }
    }

    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the loop and closes the sockets.
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        self.shared.shutdown.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for SimHandle {
    fn drop(&mut self) {
        self.stop();
    }
}
