//! The robot side of the RT loop: the [`RobotLink`] trait, its small `Copy` error, and
//! the two links that need no robot.

use crate::estop_policy::Recovery;
use crate::executive::RobotInput;
use crate::kinematics::Joints;
use crate::time::Duration;

use super::ticker::{Histogram, Ticker};

/// A link failure, small and `Copy` so the RT loop can match on it without allocating.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LinkError {
    /// No state within the link timeout.
    Timeout,
    /// The robot aborted the motion (reflex); a new motion must be started after recovery.
    MotionAborted,
    /// Socket closed or unusable.
    Disconnected,
    /// `restore` is under way (a request to the robot is outstanding, or the robot holds
    /// a reflex the e-stop policy keeps): call it again after the next state.
    Pending,
}

/// The robot side of the loop. Implemented over FCI sockets by the appliance, and by
/// [`LoopbackLink`] for dry runs and tests.
pub trait RobotLink {
    /// Wait for the next robot state, at most the link timeout. States keep coming while
    /// no motion runs (a robot in a reflex still streams them); `Timeout` means the link
    /// is dead by its own definition (no state within the link timeout).
    fn recv(&mut self) -> Result<RobotInput, LinkError>;
    /// Answer the state `message_id` with a joint-velocity command.
    fn send(&mut self, message_id: u64, dq_c: &Joints) -> Result<(), LinkError>;
    /// Finish the motion cleanly (the arm is at rest). Called once on shutdown.
    fn finish(&mut self) -> Result<(), LinkError>;
    /// One step towards a running motion after a failure: reconnect and/or recover, then
    /// start a new motion. Returns the joint velocity the robot has now once the motion
    /// runs, `Pending` while it is under way. Each call returns within a few
    /// milliseconds, or within a bounded reconnect attempt when the link is dead: the
    /// loop beats its heartbeat between calls and keeps reading states meanwhile. A robot
    /// reflex is cleared by automatic error recovery only if `recovery` allows its class
    /// (the e-stop policy); otherwise this stays `Pending` and the loop keeps ticking the
    /// executive on the robot's states until a reset changes the answer.
    fn restore(&mut self, recovery: Recovery) -> Result<Joints, LinkError>;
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
    fn restore(&mut self, recovery: Recovery) -> Result<Joints, LinkError> {
        self.robot.restore(recovery)
    }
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
            reflex: Default::default(),
            success_rate: 1.0,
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
    fn restore(&mut self, _recovery: Recovery) -> Result<Joints, LinkError> {
        Ok(self.dq)
    }
}
