//! The simulated Panda without sockets or a clock, for lockstep drivers: the caller hands
//! it the bytes a client would send (framed TCP requests for the robot and the hand, the
//! UDP RobotCommand datagram) and steps it one robot millisecond at a time; it answers
//! with the bytes the robot would send (TCP responses, the encoded RobotState).
//!
//! Same core and request handlers as the free-running [`super::server`]: the checks a
//! command datagram passes (sender, message_id neither ahead of the newest state nor
//! stale) and the reflexes are the same. What it leaves out: the 20 ms gripper state
//! datagrams (the controller's gripper task only uses the TCP responses), round-trip
//! timing, and time dilation (a lockstep robot is never late).

use dgui_rt::fci::gripper::{
    self as gp, GripperCommand, GripperConnectStatus, GripperHeader, GRIPPER_VERSION,
};
use dgui_rt::fci::{
    self, CodecError, CommandHeader, ConnectResponse, ConnectStatus, ProtocolVersion, RobotCommand,
};

use super::arm::{Arm, ArmEvent, ArmMode};
use super::core::PandaCore;
use super::service::{
    encode_arm_events, encode_hand_done, handle_gripper_request, handle_robot_request,
};
use super::world::World;
use super::{LinkStats, SimConfig};

pub struct LockstepPanda {
    pub core: PandaCore,
    pub stats: LinkStats,
    server_version: u16,
    robot_connected: bool,
    gripper_connected: bool,
    robot_tx: Vec<u8>,
    gripper_tx: Vec<u8>,
    gripper_pending: Vec<(u32, GripperCommand)>,
    pending: Option<RobotCommand>,
    newest_command_id: u64,
    last_sent: u64,
    state_buf: [u8; fci::MAX_STATE_LEN],
    /// The wire format of `server_version` (v5 when it names none).
    proto: ProtocolVersion,
    urdf: String,
}

impl LockstepPanda {
    pub fn new(cfg: &SimConfig) -> LockstepPanda {
        let mut arm = Arm::new(cfg.initial_q, cfg.loss_limit);
        arm.recovery_ms = cfg.recovery_ms;
        if cfg.server_version == 10 {
            arm.model = &dgui_rt::arm_model::FR3;
        }
        let world = World::new(cfg.table_z, cfg.stiffness, &cfg.blocks);
        LockstepPanda {
            core: PandaCore::new(arm, world, 0),
            stats: LinkStats::default(),
            server_version: cfg.server_version,
            robot_connected: false,
            gripper_connected: false,
            robot_tx: Vec::new(),
            gripper_tx: Vec::new(),
            gripper_pending: Vec::new(),
            pending: None,
            newest_command_id: 0,
            last_sent: 0,
            state_buf: [0u8; fci::MAX_STATE_LEN],
            proto: ProtocolVersion::from_server_version(cfg.server_version)
                .unwrap_or(ProtocolVersion::V5),
            urdf: if cfg.server_version == 10 {
                super::urdf::urdf(&dgui_rt::arm_model::FR3)
            } else {
                String::new()
            },
        }
    }

    /// One framed request on the robot's TCP connection (Connect first).
    pub fn robot_request(&mut self, msg: &[u8]) -> Result<(), CodecError> {
        if !self.robot_connected {
            let (h, req) = fci::decode_request::<fci::Connect>(msg)?;
            let server = self.server_version;
            let ok =
                req.version == server && ProtocolVersion::from_server_version(server).is_some();
            let status = if ok {
                ConnectStatus::Success
            } else {
                self.stats.rejected_connects += 1;
                ConnectStatus::IncompatibleLibraryVersion
            };
            let mut buf = [0u8; 32];
            let resp = ConnectResponse {
                status,
                version: server,
            };
            let n = fci::encode_response::<fci::Connect>(h.command_id, &resp, &mut buf)?;
            self.robot_tx.extend_from_slice(&buf[..n]);
            self.robot_connected = ok;
            self.stats.robot_connections += 1;
            self.newest_command_id = self.core.now_ms;
            return Ok(());
        }
        CommandHeader::frame_len(msg)?;
        if self.proto == ProtocolVersion::V5 {
            return handle_robot_request(&mut self.core, msg, &mut self.robot_tx).map(|_| ());
        }
        match super::fci_v10::inbound(self.proto, msg.to_vec())? {
            super::fci_v10::Inbound::RobotModel(id) => {
                super::fci_v10::robot_model_answer(id, &self.urdf, &mut self.robot_tx);
                Ok(())
            }
            super::fci_v10::Inbound::V5(m) => {
                let mut v5 = Vec::new();
                let r = handle_robot_request(&mut self.core, &m, &mut v5).map(|_| ());
                super::fci_v10::outbound(self.proto, &v5, &mut self.robot_tx);
                r
            }
        }
    }

    /// The FCI version this robot speaks.
    pub fn protocol(&self) -> ProtocolVersion {
        self.proto
    }

    /// One framed request on the hand's TCP connection (Connect first).
    pub fn gripper_request(&mut self, msg: &[u8]) -> Result<(), CodecError> {
        if !self.gripper_connected {
            let (h, req) = gp::decode_request::<gp::Connect>(msg)?;
            let ok = req.version == GRIPPER_VERSION;
            let resp = gp::GripperConnectResponse {
                status: if ok {
                    GripperConnectStatus::Success
                } else {
                    GripperConnectStatus::IncompatibleLibraryVersion
                },
                version: GRIPPER_VERSION,
            };
            let mut buf = [0u8; 32];
            let n = gp::encode_response::<gp::Connect>(h.command_id, &resp, &mut buf)?;
            self.gripper_tx.extend_from_slice(&buf[..n]);
            self.gripper_connected = ok;
            self.stats.gripper_connections += 1;
            return Ok(());
        }
        GripperHeader::frame_len(msg)?;
        handle_gripper_request(
            &mut self.core.world.hand,
            msg,
            &mut self.gripper_pending,
            &mut self.gripper_tx,
        )
        .map(|_| ())
    }

    /// Bytes the robot has written on its TCP connection since the last call.
    pub fn take_robot_tx(&mut self, out: &mut Vec<u8>) {
        out.append(&mut self.robot_tx);
    }

    pub fn take_gripper_tx(&mut self, out: &mut Vec<u8>) {
        out.append(&mut self.gripper_tx);
    }

    /// One RobotCommand datagram from the client, checked as the server checks it.
    pub fn command(&mut self, bytes: &[u8]) {
        let cmd = match self.proto.decode_command(bytes) {
            Ok(c) => c,
            Err(_) => {
                self.stats.malformed += 1;
                return;
            }
        };
        if cmd.message_id > self.last_sent {
            self.stats.malformed += 1;
        } else if cmd.message_id <= self.newest_command_id {
            self.stats.stale += 1;
        } else if cmd.message_id < self.last_sent {
            self.stats.late += 1;
            self.newest_command_id = cmd.message_id;
        } else {
            self.newest_command_id = cmd.message_id;
            self.pending = Some(cmd);
        }
    }

    /// One robot millisecond with the command received since the last one; returns the
    /// state datagram of the new cycle (when a client is connected).
    pub fn tick(&mut self) -> Option<&[u8]> {
        let cmd = self.pending.take();
        if self.core.arm.mode == ArmMode::Move {
            match cmd {
                Some(_) => self.stats.commands += 1,
                None => self.stats.missed_cycles += 1,
            }
        }
        let (events, hand) = self.core.tick(cmd.as_ref());
        for e in &events {
            if let ArmEvent::Reflex { mask } = *e {
                self.stats.reflexes += 1;
                self.stats.last_reflex = mask;
                tracing::warn!(
                    "sim-robot (lockstep): REFLEX at robot time {} ms: {}",
                    self.core.now_ms,
                    fci::ErrorMask(mask)
                );
            }
        }
        if self.robot_connected {
            if self.proto == ProtocolVersion::V5 {
                encode_arm_events(&events, &mut self.robot_tx);
            } else {
                let mut v5 = Vec::new();
                encode_arm_events(&events, &mut v5);
                super::fci_v10::outbound(self.proto, &v5, &mut self.robot_tx);
            }
        }
        if let Some(d) = hand {
            encode_hand_done(d, &mut self.gripper_pending, &mut self.gripper_tx);
        }
        if !self.robot_connected {
            return None;
        }
        let n = self
            .proto
            .encode_state(self.core.state(), &mut self.state_buf)
            .ok()?;
        self.stats.states_sent += 1;
        self.last_sent = self.core.now_ms;
        Some(&self.state_buf[..n])
    }
}
