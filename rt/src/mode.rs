//! Operating modes (design §4.7). The arm never moves at boot: the executive starts
//! Disarmed, and only a deliberate act arms it or clears a latched e-stop.

/// Why the e-stop latched. Kept until an explicit reset after the cause is gone.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum EStopReason {
    /// External force above the threshold past the filter delay.
    Force = 1,
    /// No robot state for longer than the link timeout.
    LinkLoss = 2,
    /// The robot itself reported a reflex / error that is neither a collision nor a
    /// communication violation (joint limits, discontinuities, power limit, …).
    RobotReflex = 3,
    /// Operator or caregiver pressed stop (control socket, external switch).
    Operator = 4,
    /// The commanded TCP was found outside the cage by more than the tolerance.
    CageBreach = 5,
    /// The executive found a non-finite value in its own pipeline.
    InternalFault = 6,
    /// The robot's own collision reflex (`cartesian_reflex` / `joint_reflex`).
    CollisionReflex = 7,
    /// The robot's communication reflex (`communication_constraints_violation`): it
    /// missed our commands.
    CommReflex = 8,
    /// The RT loop itself fell behind: a gap of robot states longer than the robot
    /// tolerates while the arm was commanded to move.
    Watchdog = 9,
    /// The robot's `control_command_success_rate` (its share of our last 100 commands
    /// that arrived in time) fell under `[robot] min_success_rate` while moving: the link
    /// still works, but too badly to steer by.
    LowSuccessRate = 10,
}

impl EStopReason {
    pub const ALL: [EStopReason; 10] = [
        EStopReason::Force,
        EStopReason::LinkLoss,
        EStopReason::RobotReflex,
        EStopReason::Operator,
        EStopReason::CageBreach,
        EStopReason::InternalFault,
        EStopReason::CollisionReflex,
        EStopReason::CommReflex,
        EStopReason::Watchdog,
        EStopReason::LowSuccessRate,
    ];
    pub fn name(self) -> &'static str {
        match self {
            EStopReason::Force => "force",
            EStopReason::LinkLoss => "link-loss",
            EStopReason::RobotReflex => "robot-reflex",
            EStopReason::Operator => "operator",
            EStopReason::CageBreach => "cage-breach",
            EStopReason::InternalFault => "internal-fault",
            EStopReason::CollisionReflex => "collision-reflex",
            EStopReason::CommReflex => "comm-reflex",
            EStopReason::Watchdog => "watchdog",
            EStopReason::LowSuccessRate => "low-success-rate",
        }
    }
    pub fn from_code(c: u8) -> Option<Self> {
        Self::ALL.iter().copied().find(|r| *r as u8 == c)
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    Disarmed,
    Armed,
    Paused,
    EStop(EStopReason),
    /// After the reset of a contact e-stop (force, collision) while the contact is still
    /// there: only slow motion that reduces the contact force, until it is released.
    Retreat(EStopReason),
}

impl Mode {
    /// Stable one-byte code for atomics and logs: 0 Disarmed, 1 Armed, 2 Paused,
    /// 0x80 | reason for E-stop, 0x40 | reason for Retreat.
    pub fn code(self) -> u8 {
        match self {
            Mode::Disarmed => 0,
            Mode::Armed => 1,
            Mode::Paused => 2,
            Mode::EStop(r) => 0x80 | r as u8,
            Mode::Retreat(r) => 0x40 | r as u8,
        }
    }
    pub fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(Mode::Disarmed),
            1 => Some(Mode::Armed),
            2 => Some(Mode::Paused),
            c if c & 0x80 != 0 => EStopReason::from_code(c & 0x7f).map(Mode::EStop),
            c if c & 0x40 != 0 => EStopReason::from_code(c & 0x3f).map(Mode::Retreat),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Mode::Disarmed => "disarmed",
            Mode::Armed => "armed",
            Mode::Paused => "paused",
            Mode::EStop(_) => "e-stop",
            Mode::Retreat(_) => "retreat",
        }
    }
    /// Only Armed may produce motion.
    pub fn may_move(self) -> bool {
        matches!(self, Mode::Armed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_roundtrip() {
        for m in [Mode::Disarmed, Mode::Armed, Mode::Paused]
            .into_iter()
            .chain(EStopReason::ALL.iter().map(|r| Mode::EStop(*r)))
            .chain(EStopReason::ALL.iter().map(|r| Mode::Retreat(*r)))
        {
            assert_eq!(Mode::from_code(m.code()), Some(m));
        }
        assert_eq!(Mode::from_code(7), None);
    }
}
