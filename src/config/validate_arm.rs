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

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::config::read_sections::Site;
    use crate::config::referenced_files::FileChecks;
    use crate::config::{parse_str, Problem};

    fn ok(_: &Path) -> Result<(), Vec<String>> {
        Ok(())
    }

    fn errors(robot: &str) -> Vec<crate::config::Diagnostic> {
        let src = format!("[robot]\naddress = \"127.0.7.9\"\n{robot}");
        let checks = FileChecks {
            layout: ok,
            calibration: ok,
        };
        match parse_str(
            &src,
            Path::new("dgui.toml"),
            Path::new("."),
            &checks,
            Site::MayDefault,
        ) {
            Ok(_) => Vec::new(),
            Err(e) => e.errors,
        }
    }

    fn arm_errors(robot: &str) -> Vec<crate::config::Diagnostic> {
        errors(robot)
            .into_iter()
            .filter(|d| d.field.starts_with("robot.model") || d.field == "robot.fci_version")
            .collect()
    }

    #[test]
    fn model_and_fci_version_are_validated_together_with_file_line_and_field() {
        assert!(arm_errors("model = \"fr3\"\nfci_version = 10\n").is_empty());
        assert!(arm_errors("model = \"panda\"\nfci_version = 5\n").is_empty());
        assert!(arm_errors("").is_empty(), "default: a Panda at v5");

        let e = arm_errors("model = \"ur5\"\n");
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(e[0].field, "robot.model");
        assert_eq!(e[0].line, Some(3));
        assert_eq!(e[0].problem, Problem::OutOfRange);
        assert!(e[0].message.contains("\"fr3\""), "{}", e[0]);

        let e = arm_errors("model = \"fr3\"\nfci_version = 5\n");
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(
            (e[0].field.as_str(), e[0].line),
            ("robot.fci_version", Some(4))
        );
        assert_eq!(e[0].problem, Problem::Inconsistent);
        assert!(e[0].message.contains("version 10"), "{}", e[0]);
        assert!(e[0].file.ends_with("dgui.toml"));

        let e = arm_errors("model = \"fr3\"\nfci_version = 7\n");
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(e[0].message.contains("not implemented"), "{}", e[0]);
    }
}
