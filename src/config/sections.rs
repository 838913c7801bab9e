//! The whole-service configuration as plain structs. `Default` reproduces the paper's
//! parameters (design §3–§4). A file must still name what only its site can know — the
//! robot's address and the cage (`read_sections::SITE_FIELDS`) — and the two files only
//! the integrator can supply: the glasses' calibration and the layout.

use std::path::PathBuf;

use dgui_rt::dwell::DwellProfile;
use dgui_rt::intent::{UserFrame, V_REF};
use dgui_rt::time::Duration;

pub use crate::confirm::config::*;
pub use crate::events::config::*;
pub use crate::feedback::config::*;
pub use crate::gaze::config::*;
pub use crate::robot::config::*;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Config {
    pub robot: RobotConfig,
    pub gripper: GripperConfig,
    pub glasses: GlassesConfig,
    pub camera: CameraConfig,
    pub interface: InterfaceConfig,
    pub profile: ProfileConfig,
    pub limits: LimitsConfig,
    pub safety: SafetyConfig,
    pub cage: CageConfig,
    pub rt: RtConfig,
    pub log: LogConfig,
    pub control: ControlConfig,
    pub users: UsersConfig,
    pub confirm: ConfirmConfig,
    pub feedback: FeedbackConfig,
    pub events: EventsConfig,
    pub web: super::web::WebConfig,
}

/// Relative paths are resolved against the directory holding the config file.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraConfig {
    /// Scene-camera intrinsics and distortion of THIS pair of glasses.
    pub calibration: PathBuf,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            calibration: PathBuf::from("camera/tobii-g2-1080p.toml"),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct InterfaceConfig {
    /// Button map: the authors' CSV or dgui's TOML layout.
    pub layout: PathBuf,
}

impl Default for InterfaceConfig {
    fn default() -> Self {
        InterfaceConfig {
            layout: PathBuf::from("layouts/default.toml"),
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DwellConfig {
    pub dwell_ms: u64,
    pub a_on: f64,
    pub a_off: f64,
}

impl DwellConfig {
    pub const fn from_profile(p: DwellProfile) -> Self {
        DwellConfig {
            dwell_ms: p.dwell.as_micros() / 1000,
            a_on: p.a_on,
            a_off: p.a_off,
        }
    }
    pub fn profile(&self) -> DwellProfile {
        DwellProfile {
            dwell: Duration::from_millis(self.dwell_ms),
            a_on: self.a_on,
            a_off: self.a_off,
        }
    }
}

impl Default for DwellConfig {
    fn default() -> Self {
        DwellConfig::from_profile(DwellProfile::CONTINUOUS)
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum UserFrameChoice {
    /// The user sits in front of the robot, facing it.
    Facing,
    /// The user sits beside the robot, looking along base +x.
    Beside,
}

impl UserFrameChoice {
    pub const NAMES: [&'static str; 2] = ["facing", "beside"];
    pub fn name(self) -> &'static str {
        match self {
            UserFrameChoice::Facing => "facing",
            UserFrameChoice::Beside => "beside",
        }
    }
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "facing" => Some(UserFrameChoice::Facing),
            "beside" => Some(UserFrameChoice::Beside),
            _ => None,
        }
    }
    pub fn frame(self) -> UserFrame {
        match self {
            UserFrameChoice::Facing => UserFrame::FACING_ROBOT,
            UserFrameChoice::Beside => UserFrame::BESIDE_ROBOT,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ProfileConfig {
    /// Gripper open/close: T = 1000 ms, a_on = a_off = 0.8.
    pub discrete: DwellConfig,
    /// Motion arrows: T_c = 400 ms, a_on = 0.4, a_off = 0.2.
    pub continuous: DwellConfig,
    /// Arm / reset-estop buttons.
    pub deliberate: DwellConfig,
    /// Full speed along (left, forward, up) in the user's frame, m/s.
    pub v_ref: [f64; 3],
    pub user_frame: UserFrameChoice,
}

impl Default for ProfileConfig {
    fn default() -> Self {
        ProfileConfig {
            discrete: DwellConfig::from_profile(DwellProfile::DISCRETE),
            continuous: DwellConfig::from_profile(DwellProfile::CONTINUOUS),
            deliberate: DwellConfig::from_profile(DwellProfile::DELIBERATE),
            v_ref: V_REF,
            user_frame: UserFrameChoice::Facing,
        }
    }
}

/// Panda datasheet caps the configured limits may not exceed (design §6).
pub const PANDA_EE_SPEED_MAX: f64 = 1.7;

pub const PANDA_EE_ACCEL_MAX: f64 = 13.0;

#[derive(Clone, Debug, PartialEq)]
pub struct LimitsConfig {
    /// End-effector translational speed cap, m/s.
    pub ee_speed_max: f64,
    /// Per-joint speed cap, rad/s (applied to every joint).
    pub joint_speed_max: f64,
    /// Joints moving into this margin of their limits are halted.
    pub joint_margin_rad: f64,
    /// Jacobian condition number where slowing down starts / motion stops (MoveIt Servo).
    pub cond_lower: f64,
    pub cond_stop: f64,
    /// An Intent older than this decelerates the arm to zero.
    pub stale_ms: u64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        LimitsConfig {
            ee_speed_max: 0.6,
            joint_speed_max: 1.0,
            joint_margin_rad: 0.1,
            cond_lower: 17.0,
            cond_stop: 30.0,
            stale_ms: 100,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct SafetyConfig {
    /// External force (|O_F_ext_hat_K[0..3]|) that latches the e-stop, N.
    pub force_n: f64,
    /// Consecutive 1 ms samples above the threshold before it latches (rejects one-sample
    /// noise; the delay is this many milliseconds).
    pub force_filter_samples: u32,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            force_n: 30.0,
            force_filter_samples: 3,
        }
    }
}

/// Axis-aligned box in the robot base frame the TCP may not leave. Paper: about 40 cm deep,
/// 30 cm wide, 20 cm high over the table work area.
#[derive(Clone, Debug, PartialEq)]
pub struct CageConfig {
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// Deceleration used to brake before a wall, m/s².
    pub decel: f64,
    /// Crossing out of the box by more than this latches the cage-breach e-stop, mm.
    pub breach_tolerance_mm: f64,
}

impl Default for CageConfig {
    fn default() -> Self {
        // 40 × 30 × 20 cm from just above the table top. The ready pose (TCP z ≈ 0.49 m) is
        // above it: from there only motion back into the box is allowed.
        CageConfig {
            min: [0.30, -0.15, 0.03],
            max: [0.70, 0.15, 0.23],
            decel: 0.5,
            breach_tolerance_mm: 10.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct RtConfig {
    /// SCHED_FIFO priority of the RT thread: above the IRQ threads (50), below 99.
    /// Read as a wide signed number so `priority = -1` is told the real range (1..=99),
    /// not the storage type's.
    pub priority: i64,
    /// CPU to pin the RT thread to (an isolated one); none ⇒ not pinned.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) before the loop starts.
    pub mlock: bool,
}

impl Default for RtConfig {
    fn default() -> Self {
        RtConfig {
            priority: 80,
            cpu: None,
            mlock: true,
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LogLevel {
    Error,
    Warn,
    Info,
    Debug,
    Trace,
}

impl LogLevel {
    pub const NAMES: [&'static str; 5] = ["error", "warn", "info", "debug", "trace"];
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
    pub fn from_name(s: &str) -> Option<Self> {
        const ALL: [LogLevel; 5] = [
            LogLevel::Error,
            LogLevel::Warn,
            LogLevel::Info,
            LogLevel::Debug,
            LogLevel::Trace,
        ];
        Self::NAMES.iter().position(|n| *n == s).map(|i| ALL[i])
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct LogConfig {
    pub level: LogLevel,
    /// Directory for session recordings; none ⇒ nothing recorded.
    pub record: Option<PathBuf>,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig {
            level: LogLevel::Info,
            record: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ControlConfig {
    /// Unix stream socket for `dgui ctl`; mode 0660.
    pub socket: PathBuf,
    /// Group owning the socket; none ⇒ the service's primary group.
    pub group: Option<String>,
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            socket: PathBuf::from("/run/dgui/control"),
            group: None,
        }
    }
}

/// Per-user profiles (dwell, speeds, home, macros, layout), one TOML file per user,
/// switchable with `dgui ctl user NAME` while the RT loop runs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UsersConfig {
    /// Directory of `<name>.toml` profiles; none ⇒ only `[profile]` above, no switching.
    pub dir: Option<PathBuf>,
    /// The user at start; none ⇒ `[profile]` above until someone switches.
    pub active: Option<String>,
}
