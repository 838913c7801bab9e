//! The controller's end of a lockstep FCI link: the executive's `RobotLink` for
//! `runner::loop_once`, with every message as bytes. Requests are encoded with the
//! controller's codec and handed to the simulated robot's request handler; its
//! responses come back as the TCP byte stream and are framed and decoded here; each
//! joint-velocity command is encoded as the RobotCommand datagram the robot decodes.
//!
//! `send` fails with `MotionAborted` once the robot has answered the Move with a final
//! status, as `FciClient::send_command` does, so the loop's failure path runs.

use dgui_rt::executive::RobotInput;
use dgui_rt::fci::{
    self, AutomaticErrorRecoveryStatus, CodecError, Command, CommandHeader, ConnectRequest,
    ConnectStatus, MoveControllerMode, MoveMotionGeneratorMode, MoveRequest, MoveStatus,
    RobotCommand, RobotState, Service, SetCollisionBehaviorRequest, SetterStatus,
};
use dgui_rt::kinematics::Joints;
use dgui_rt::runner::{LinkError, RobotLink};

use crate::sim::panda::lockstep::LockstepPanda;

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Motion {
    Idle,
    Running { id: u32 },
    Ended { status: MoveStatus },
}

pub struct VirtualLink {
    cmd: [u8; fci::MAX_COMMAND_LEN],
    cmd_len: usize,
    /// The wire format spoken (the robot must answer Connect with the same version).
    version: fci::ProtocolVersion,
    cmd_ready: bool,
    pub motion: Motion,
    next_id: u32,
    rx: Vec<u8>,
    /// The last AutomaticErrorRecovery: its id and, once answered, its status.
    pub recovery: Option<(u32, Option<AutomaticErrorRecoveryStatus>)>,
    pub collision: SetCollisionBehaviorRequest,
}

/// What the executive reads from a decoded state (as `fci_link` maps it).
pub fn to_input(s: &RobotState) -> RobotInput {
    RobotInput {
        message_id: s.message_id,
        q: s.q,
        dq_d: s.dq_d,
        ddq_d: s.ddq_d,
        f_ext: s.o_f_ext_hat_k,
        robot_mode: s.robot_mode,
        robot_error: s.errors.iter().any(|e| *e),
        reflex: dgui_rt::fci::errors::ReflexClass::classify(s.error_mask() | s.reflex_mask()),
        success_rate: s.control_command_success_rate,
    }
}

impl VirtualLink {
    pub fn new(collision: SetCollisionBehaviorRequest) -> Self {
        VirtualLink {
            cmd: [0u8; fci::MAX_COMMAND_LEN],
            cmd_len: 0,
            version: fci::ProtocolVersion::V5,
            cmd_ready: false,
            motion: Motion::Idle,
            next_id: 1,
            rx: Vec::new(),
            recovery: None,
            collision,
        }
    }

    fn request<S: Service>(
        &mut self,
        robot: &mut LockstepPanda,
        req: &S::Request,
    ) -> Result<u32, CodecError> {
        let id = self.next_id;
        self.next_id += 1;
        let mut buf = [0u8; 1024];
        let n = fci::encode_request::<S>(id, req, &mut buf)?;
        if self.version == fci::ProtocolVersion::V10 {
            let mut v10 = [0u8; 1024];
            let m = fci::v10::request_to_v10(&buf[..n], &mut v10)?;
            robot.robot_request(&v10[..m])?;
        } else {
            robot.robot_request(&buf[..n])?;
        }
        Ok(id)
    }

    /// Speak `version` instead of v5 (an FR3 at v10).
    pub fn with_version(mut self, version: fci::ProtocolVersion) -> Self {
        self.version = version;
        self
    }

    /// Decodes one state datagram of the link's version.
    pub fn decode_state(&self, bytes: &[u8]) -> Result<RobotState, CodecError> {
        let mut s = RobotState::default();
        self.version.decode_state_into(&mut s, bytes)?;
        Ok(s)
    }

    /// The first whole response in `rx`, in its v5 form, removed from `rx`.
    fn next_response(&mut self) -> Result<Option<Vec<u8>>, CodecError> {
        let Some(n) = CommandHeader::frame_len(&self.rx)? else {
            return Ok(None);
        };
        if n > self.rx.len() {
            return Ok(None);
        }
        let msg: Vec<u8> = self.rx.drain(..n).collect();
        if self.version == fci::ProtocolVersion::V10 {
            let mut v5 = [0u8; 512];
            let m = fci::v10::response_from_v10(&msg, &mut v5)?;
            return Ok(Some(v5[..m].to_vec()));
        }
        Ok(Some(msg))
    }

    /// Connect (the link's version), as `FciClient::connect` opens the session.
    pub fn connect(&mut self, robot: &mut LockstepPanda) -> anyhow::Result<()> {
        let req = ConnectRequest {
            version: self.version.server_version(),
            udp_port: 0,
        };
        self.request::<fci::Connect>(robot, &req)?;
        robot.take_robot_tx(&mut self.rx);
        let msg = self
            .next_response()?
            .ok_or_else(|| anyhow::anyhow!("no Connect response"))?;
        let (_, resp) = fci::decode_response::<fci::Connect>(&msg)?;
        anyhow::ensure!(
            resp.status == ConnectStatus::Success,
            "robot refused Connect: version {}",
            resp.version
        );
        Ok(())
    }

    /// Collision thresholds, then a joint-velocity motion (`FciLink::prepare` after any
    /// recovery). Both answer at once in the simulator.
    pub fn prepare(&mut self, robot: &mut LockstepPanda) -> anyhow::Result<()> {
        let collision = self.collision;
        self.request::<fci::SetCollisionBehavior>(robot, &collision)?;
        let mv = MoveRequest::new(
            MoveControllerMode::JointImpedance,
            MoveMotionGeneratorMode::JointVelocity,
        );
        let id = self.request::<fci::Move>(robot, &mv)?;
        self.motion = Motion::Running { id };
        self.poll(robot)?;
        match self.motion {
            Motion::Running { .. } => Ok(()),
            m => anyhow::bail!("Move refused: {m:?}"),
        }
    }

    pub fn start_recovery(&mut self, robot: &mut LockstepPanda) -> anyhow::Result<()> {
        let id = self.request::<fci::AutomaticErrorRecovery>(robot, &fci::Empty)?;
        self.recovery = Some((id, None));
        self.poll(robot)
    }

    /// Reads the robot's responses: a Move's final status, a recovery's answer.
    pub fn poll(&mut self, robot: &mut LockstepPanda) -> anyhow::Result<()> {
        robot.take_robot_tx(&mut self.rx);
        while let Some(msg) = self.next_response()? {
            let h = CommandHeader::decode(&msg)?;
            match h.command()? {
                Command::Move => {
                    let (_, s) = fci::decode_response::<fci::Move>(&msg)?;
                    if self.motion == (Motion::Running { id: h.command_id })
                        && s != MoveStatus::MotionStarted
                    {
                        self.motion = Motion::Ended { status: s };
                    }
                }
                Command::AutomaticErrorRecovery => {
                    let (_, s) = fci::decode_response::<fci::AutomaticErrorRecovery>(&msg)?;
                    if let Some((id, st)) = self.recovery.as_mut() {
                        if *id == h.command_id {
                            *st = Some(s);
                        }
                    }
                }
                Command::SetCollisionBehavior => {
                    let (_, s) = fci::decode_response::<fci::SetCollisionBehavior>(&msg)?;
                    if s != SetterStatus::Success {
                        tracing::warn!("SetCollisionBehavior answered {}", s.name());
                    }
                }
                c => tracing::warn!("unexpected response to {c:?}"),
            }
        }
        Ok(())
    }

    /// The command datagram the executive sent for the newest state, if any.
    pub fn take_command(&mut self) -> Option<&[u8]> {
        std::mem::take(&mut self.cmd_ready).then_some(&self.cmd[..self.cmd_len])
    }
}

impl RobotLink for VirtualLink {
    /// Never called: the lockstep driver decodes each state and calls `loop_once`.
    fn recv(&mut self) -> Result<RobotInput, LinkError> {
        Err(LinkError::Timeout)
    }

    fn send(&mut self, message_id: u64, dq_c: &Joints) -> Result<(), LinkError> {
        match self.motion {
            Motion::Running { .. } => {}
            Motion::Ended { .. } => return Err(LinkError::MotionAborted),
            Motion::Idle => return Err(LinkError::MotionAborted),
        }
        self.cmd_len = self
            .version
            .encode_command(
                &RobotCommand::joint_velocity(message_id, *dq_c),
                &mut self.cmd,
            )
            .map_err(|_| LinkError::Disconnected)?;
        self.cmd_ready = true;
        Ok(())
    }

    fn finish(&mut self) -> Result<(), LinkError> {
        Ok(())
    }

    /// Restoring takes robot time (recovery); the driver runs it between ticks.
    fn restore(&mut self, _: dgui_rt::estop_policy::Recovery) -> Result<Joints, LinkError> {
        Err(LinkError::Disconnected)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::panda::SimConfig;

    fn step(robot: &mut LockstepPanda, link: &mut VirtualLink, dq: Option<&Joints>) -> bool {
        if let Some(c) = link.take_command() {
            robot.command(c);
        }
        let bytes = robot.tick().expect("connected").to_vec();
        let s = link.decode_state(&bytes).expect("state decodes");
        link.poll(robot).expect("responses decode");
        match dq {
            Some(dq) => link.send(s.message_id, dq).is_ok(),
            None => true,
        }
    }

    #[test]
    fn a_jerk_reflex_aborts_the_motion_and_recovery_restarts_it() {
        let mut robot = LockstepPanda::new(&SimConfig::default());
        let mut link = VirtualLink::new(SetCollisionBehaviorRequest {
            lower_torque_thresholds_acceleration: [20.0; 7],
            upper_torque_thresholds_acceleration: [40.0; 7],
            lower_torque_thresholds_nominal: [20.0; 7],
            upper_torque_thresholds_nominal: [40.0; 7],
            lower_force_thresholds_acceleration: [20.0; 6],
            upper_force_thresholds_acceleration: [40.0; 6],
            lower_force_thresholds_nominal: [20.0; 6],
            upper_force_thresholds_nominal: [40.0; 6],
        });
        link.connect(&mut robot).unwrap();
        link.prepare(&mut robot).unwrap();
        for _ in 0..10 {
            assert!(step(&mut robot, &mut link, Some(&[0.0; 7])));
        }
        assert_eq!(
            robot.stats.missed_cycles, 1,
            "only the cycle before the first state"
        );
        // A 1 rad/s step in one millisecond breaks the acceleration limits.
        let jerk = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut aborted = false;
        for _ in 0..5 {
            if !step(&mut robot, &mut link, Some(&jerk)) {
                aborted = true;
                break;
            }
        }
        assert!(aborted, "{:?}", link.motion);
        assert!(
            matches!(link.motion, Motion::Ended { status } if status == MoveStatus::ReflexAborted)
        );
        assert_eq!(robot.stats.reflexes, 1);
        link.start_recovery(&mut robot).unwrap();
        for _ in 0..200 {
            step(&mut robot, &mut link, None);
        }
        assert_eq!(
            link.recovery.and_then(|r| r.1),
            Some(AutomaticErrorRecoveryStatus::Success)
        );
        link.prepare(&mut robot).unwrap();
        assert!(step(&mut robot, &mut link, Some(&[0.0; 7])));
    }

    /// The FR3 at v10 in lock-step: the robot refuses a v5 link, serves a v10 one, and
    /// reflexes on a jerk the Panda would allow but the FR3's 5000 rad/s³ does not.
    #[test]
    fn fr3_at_v10_refuses_v5_and_enforces_its_own_jerk_limit() {
        let cfg = SimConfig {
            server_version: 10,
            ..SimConfig::default()
        };
        let collision = crate::robot::collision::collision_behavior_near(35.0);
        let mut robot = LockstepPanda::new(&cfg);
        let mut v5 = VirtualLink::new(collision);
        assert!(
            v5.connect(&mut robot).is_err(),
            "a v5 client at a v10 robot"
        );
        let mut robot = LockstepPanda::new(&cfg);
        assert_eq!(robot.protocol(), fci::ProtocolVersion::V10);
        let mut link = VirtualLink::new(collision).with_version(fci::ProtocolVersion::V10);
        link.connect(&mut robot).unwrap();
        link.prepare(&mut robot).unwrap();
        for _ in 0..10 {
            assert!(step(&mut robot, &mut link, Some(&[0.0; 7])));
        }
        // Joint 1 acceleration ramping at 7000 rad/s³: under the Panda's 7500 for J1,
        // over the FR3's 5000.
        let mut aborted = false;
        let mut dq = [0.0; 7];
        for k in 1..=3 {
            dq[0] += 7000.0 * 1e-6 * k as f64;
            if !step(&mut robot, &mut link, Some(&dq)) {
                aborted = true;
                break;
            }
        }
        for _ in 0..3 {
            if aborted {
                break;
            }
            aborted = !step(&mut robot, &mut link, Some(&dq));
        }
        assert!(aborted, "{:?}", link.motion);
        assert!(
            matches!(link.motion, Motion::Ended { status } if status == MoveStatus::ReflexAborted)
        );
        assert_eq!(robot.stats.reflexes, 1);
        assert!(
            crate::sim::panda::arm::check_limits(
                &[0.0; 7],
                &[0.0; 7],
                &[0.007, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ) == 0,
            "the Panda's limits allow the same first step"
        );
    }
}
