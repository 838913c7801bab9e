//! The D-GUI interface model: markers, buttons, zones, camera calibration, user profile;
//! loaded from our TOML or the authors' button-map CSV into the same model.

pub mod button;
pub mod camera;
pub mod csv_cells;
pub mod csv_layout;
pub mod csv_write;
pub mod diagnostic;
pub mod event;
pub mod gaze_profile;
pub mod layout;
pub mod marker;
pub mod profile;
pub mod toml_layout;
pub mod toml_values;
pub mod tomlwalk;
pub mod user;

use std::path::{Path, PathBuf};

pub use button::{Button, ButtonAction, DwellKind, ParentLink, Zone};
pub use camera::CameraModel;
pub use diagnostic::{ConfigErrors, Diagnostic, Problem, Severity};
pub use event::EventActivation;
pub use gaze_profile::GazeRobust;
pub use layout::{Interface, RigidGroup, MAX_BUTTONS, MAX_PARENTS};
pub use marker::{ArucoDict, MarkerSpec};
pub use profile::Profile;

/// Everything the vision side needs: the interface, the scene camera, the user's profile.
#[derive(Clone, Debug, PartialEq)]
pub struct VisionConfig {
    pub interface: Interface,
    pub camera: CameraModel,
    pub profile: Profile,
    pub source: PathBuf,
    /// What loading noticed but accepted (the CSV importer's summary warnings).
    pub warnings: Vec<Diagnostic>,
}

impl VisionConfig {
    /// `.toml`: our layout (may name a camera and profile file, or a CSV for the buttons).
    /// `.csv`: the authors' button map with default markers (DICT_4X4_50, 40 mm), the
    /// authors' camera calibration and the paper's profile.
    pub fn load(path: &Path) -> Result<Self, ConfigErrors> {
        Self::load_with_markers(path, None)
    }

    /// As [`VisionConfig::load`]; a CSV given directly uses `markers` (the caller's
    /// `--dictionary` / `--marker-mm`) instead of the defaults. A TOML layout has its own.
    pub fn load_with_markers(
        path: &Path,
        markers: Option<MarkerSpec>,
    ) -> Result<Self, ConfigErrors> {
        let file = path.display().to_string();
        let src = crate::diagnostic::read_text(path)
            .map_err(|e| ConfigErrors::one(Diagnostic::unreadable(path, &e)))?;
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("csv") => {
                let (interface, warnings) =
                    csv_layout::parse_with_warnings(&file, &src, markers.unwrap_or_default())?;
                Ok(VisionConfig {
                    interface,
                    camera: CameraModel::tobii_g2_1080p(),
                    profile: Profile::default(),
                    source: path.to_path_buf(),
                    warnings,
                })
            }
            _ => toml_layout::parse(path, &src),
        }
    }

    /// The service's way in: layout and calibration from separate files (dgui.toml names
    /// them), the profile built from its own `[profile]` section.
    pub fn from_parts(
        layout: &Path,
        calibration: &Path,
        profile: Profile,
    ) -> Result<Self, ConfigErrors> {
        let mut errs = ConfigErrors::new(layout);
        let interface = Interface::load(layout).map_err(|e| errs.extend(e)).ok();
        let camera = CameraModel::from_toml_file(calibration)
            .map_err(|e| errs.extend(e))
            .ok();
        match (interface, camera) {
            (Some(interface), Some(camera)) if errs.is_empty() => Ok(VisionConfig {
                interface,
                camera,
                profile,
                source: layout.to_path_buf(),
                warnings: vec![],
            }),
            _ => Err(errs),
        }
    }
}

/// `check-config` hook (`FileChecks::layout`): every mistake as `file:line:column: field: message`.
pub fn validate_layout_file(path: &Path) -> Result<(), Vec<String>> {
    Interface::load(path)
        .map(|_| ())
        .map_err(ConfigErrors::into_messages)
}

/// `check-config` hook (`FileChecks::calibration`).
pub fn validate_calibration_file(path: &Path) -> Result<(), Vec<String>> {
    CameraModel::from_toml_file(path)
        .map(|_| ())
        .map_err(ConfigErrors::into_messages)
}
