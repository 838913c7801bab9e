//! `[robot] model` and `fci_version` together: which arm, and a wire format dgui speaks
//! for it. A Panda runs system images up to FCI v5; a current FR3 speaks v10. Versions 6/7
//! (FR3 with libfranka 0.10–0.13) are known but their layouts are not implemented, so they
//! are refused here rather than failing at the first packet.

use dgui_rt::arm_model::Arm;
use dgui_rt::fci::ProtocolVersion;

use super::diagnostic::Problem;
use super::validate::Checker;
use crate::robot::config::RobotConfig;

pub(super) fn arm(r: &RobotConfig, k: &mut Checker<'_, '_>) {
    let Some(arm) = Arm::from_name(&r.model) else {
        k.error(
            Problem::OutOfRange,
            "robot.model",
            format!(
                "{:?} is not a known arm (known: \"panda\", \"fr3\")",
                r.model
            ),
        );
        return;
    };
    let known = super::super::robot::config::KNOWN_FCI_VERSIONS.contains(&r.fci_version);
    if known && ProtocolVersion::from_server_version(r.fci_version).is_none() {
        k.error(
            Problem::OutOfRange,
            "robot.fci_version",
            format!(
                "version {} is known but not implemented (implemented: 5 for the Panda, 10 for \
                 the FR3)",
                r.fci_version
            ),
        );
        return;
    }
    if known && r.fci_version != arm.default_fci_version() {
        k.error(
            Problem::Inconsistent,
            "robot.fci_version",
            format!(
                "{} speaks FCI version {}, not {} (set model or fci_version to match)",
                r.model,
                arm.default_fci_version(),
                r.fci_version
            ),
        );
    }
}
