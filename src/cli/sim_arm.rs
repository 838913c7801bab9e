//! `dgui sim --robot fr3`: `--robot` takes an address (as before) or an arm name, so the
//! YCB session can run on an FR3 without naming an address.

use std::net::IpAddr;

use dgui_rt::arm_model::Arm;

/// Where `dgui sim` puts its robot when none is given.
const DEFAULT_ROBOT: [u8; 4] = [127, 0, 0, 120];

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RobotArg {
    Address(IpAddr),
    Arm(Arm),
}

impl RobotArg {
    pub fn address(self) -> IpAddr {
        match self {
            RobotArg::Address(a) => a,
            RobotArg::Arm(_) => IpAddr::from(DEFAULT_ROBOT),
        }
    }

    pub fn arm(self) -> Option<Arm> {
        match self {
            RobotArg::Address(_) => None,
            RobotArg::Arm(a) => Some(a),
        }
    }
}

pub fn parse_arm(s: &str) -> Result<Arm, String> {
    Arm::from_name(s).ok_or_else(|| format!("{s:?}: not an arm (panda, fr3)"))
}

pub fn parse_robot(s: &str) -> Result<RobotArg, String> {
    if let Ok(a) = s.parse::<IpAddr>() {
        return Ok(RobotArg::Address(a));
    }
    Arm::from_name(s)
        .map(RobotArg::Arm)
        .ok_or_else(|| format!("{s:?}: neither an IP address nor an arm (panda, fr3)"))
}
