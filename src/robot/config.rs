//! `[robot]` and `[gripper]`: where the arm's control box is and how dgui talks to it.

/// FCI server versions with a known wire format (design §5).
pub const KNOWN_FCI_VERSIONS: [u16; 4] = [5, 6, 7, 10];

/// The FCI command port is fixed by the robot; parallel simulators use distinct loopback
/// addresses instead of ports.
pub const FCI_PORT: u16 = 1337;

pub const GRIPPER_PORT: u16 = 1338;

#[derive(Clone, Debug, PartialEq)]
pub struct RobotConfig {
    /// Host name or IP of the robot's control box (FCI on port 1337).
    pub address: String,
    pub fci_version: u16,
    /// Which arm: "panda" (FCI v5) or "fr3" (FCI v10); see [`dgui_rt::arm_model`].
    pub model: String,
    /// No robot state for this long ⇒ e-stop (link loss).
    pub link_timeout_ms: u64,
    /// Flange → TCP translation (m) in the flange frame.
    pub tcp: [f64; 3],
    /// Flange → TCP rotation about the flange z axis (degrees).
    pub tcp_yaw_deg: f64,
    pub collision: CollisionConfig,
    /// The robot's `control_command_success_rate` under this while armed and moving
    /// stops motion (`low-success-rate`); 0 disables the stop.
    pub min_success_rate: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            address: "172.16.0.2".into(),
            fci_version: 5,
            model: "panda".into(),
            link_timeout_ms: 20,
            tcp: [0.0, 0.0, 0.1034],
            tcp_yaw_deg: -45.0,
            collision: CollisionConfig::default(),
            min_success_rate: dgui_rt::executive::DEFAULT_MIN_SUCCESS_RATE,
        }
    }
}

/// The robot's own collision reflex thresholds, sent with SetCollisionBehavior at connect
/// (defence in depth below the 30 N software e-stop). The same values are used for the
/// "acceleration" and "nominal" phases.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionConfig {
    /// Joint torque thresholds (Nm), J1..J7: contact above `lower`, reflex above `upper`.
    pub torque_lower: [f64; 7],
    pub torque_upper: [f64; 7],
    /// Cartesian thresholds: x, y, z force (N) then x, y, z torque (Nm).
    pub force_lower: [f64; 6],
    pub force_upper: [f64; 6],
}

impl Default for CollisionConfig {
    fn default() -> Self {
        CollisionConfig {
            // libfranka's example thresholds for J1–J4; J5–J7 brought under their 12 Nm
            // limit so that the reflex can actually fire there.
            torque_lower: [20.0, 20.0, 18.0, 18.0, 10.0, 8.0, 8.0],
            torque_upper: [25.0, 25.0, 22.0, 20.0, 12.0, 10.0, 10.0],
            force_lower: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0],
            force_upper: [35.0, 35.0, 35.0, 25.0, 25.0, 25.0],
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct GripperConfig {
    pub enabled: bool,
    /// Defaults to the robot's address (the Franka Hand is served by the same box, :1338).
    pub address: Option<String>,
    pub speed_mps: f64,
    pub force_n: f64,
    pub open_width_m: f64,
}

impl Default for GripperConfig {
    fn default() -> Self {
        GripperConfig {
            enabled: true,
            address: None,
            speed_mps: 0.05,
            force_n: 20.0,
            open_width_m: 0.08,
        }
    }
}

impl RobotConfig {
    pub fn gripper_host<'a>(&'a self, g: &'a GripperConfig) -> &'a str {
        g.address.as_deref().unwrap_or(&self.address)
    }
}
