//! The loop's preallocated queues: the RT ends ([`RtIo`]), the host ends ([`HostQueues`]),
//! and the telemetry record they carry out.

use std::sync::Arc;

use crate::executive::GripperOrder;
use crate::health::Health;
use crate::intent::{Action, Intent};
use crate::kinematics::Joints;
use crate::queue::{RingTx, Rx, Tx};
use crate::settings::Settings;
use crate::time::Instant;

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
    /// Robot cycles missed just before this state (message_id gap − 1).
    pub lost_cycles: u32,
    /// This tick's command went out too late for the robot's window.
    pub late: bool,
    /// The robot's `control_command_success_rate` in this state.
    pub success_rate: f64,
}

/// Everything the RT loop talks to besides the robot: preallocated, owned by the loop.
pub struct RtIo {
    pub intents: Rx<Intent>,
    pub actions: Rx<Action>,
    /// Profile switches: the new user's speeds, boost and home.
    pub settings: Rx<Settings>,
    pub gripper: Tx<GripperOrder>,
    pub telemetry: RingTx<Telemetry, 1024>,
    pub record: Option<Tx<[u8; crate::record::RECORD_SIZE]>>,
    pub health: Arc<Health>,
}

/// The non-RT ends of the queues [`queues`] creates.
pub struct HostQueues {
    pub intents: Tx<Intent>,
    pub actions: Tx<Action>,
    pub settings: Tx<Settings>,
    pub gripper: Rx<GripperOrder>,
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
    let (gtx, grx) = crate::queue::channel::<GripperOrder, 16>();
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
