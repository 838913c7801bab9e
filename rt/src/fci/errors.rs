//! The 41 error / reflex_reason flags of a v5 RobotState (`research_interface/robot/
//! error.h` order), with the names `franka::Errors` prints (libfranka 0.9). Three of
//! those are longer than the enum names: 35 instability_detected, 37
//! cartesian_spline_motion_generator_violation, 38
//! joint_via_motion_generator_planning_joint_limit_violation.

/// Number of error flags in a v5 state.
pub const ERROR_COUNT: usize = 41;

macro_rules! franka_errors {
    ($( $variant:ident = $idx:expr => $name:literal, )*) => {
        /// One error flag; the discriminant is its index in `errors` / `reflex_reason`.
        #[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum FrankaError {
            $( $variant = $idx, )*
        }

        impl FrankaError {
            pub const ALL: [FrankaError; ERROR_COUNT] = [$( FrankaError::$variant ),*];

            /// libfranka's snake_case name.
            pub fn name(self) -> &'static str {
                match self {
                    $( FrankaError::$variant => $name, )*
                }
            }
        }
    };
}

franka_errors! {
    JointPositionLimitsViolation = 0 => "joint_position_limits_violation",
    CartesianPositionLimitsViolation = 1 => "cartesian_position_limits_violation",
    SelfCollisionAvoidanceViolation = 2 => "self_collision_avoidance_violation",
    JointVelocityViolation = 3 => "joint_velocity_violation",
    CartesianVelocityViolation = 4 => "cartesian_velocity_violation",
    ForceControlSafetyViolation = 5 => "force_control_safety_violation",
    JointReflex = 6 => "joint_reflex",
    CartesianReflex = 7 => "cartesian_reflex",
    MaxGoalPoseDeviationViolation = 8 => "max_goal_pose_deviation_violation",
    MaxPathPoseDeviationViolation = 9 => "max_path_pose_deviation_violation",
    CartesianVelocityProfileSafetyViolation = 10 => "cartesian_velocity_profile_safety_violation",
    JointPositionMotionGeneratorStartPoseInvalid = 11 => "joint_position_motion_generator_start_pose_invalid",
    JointMotionGeneratorPositionLimitsViolation = 12 => "joint_motion_generator_position_limits_violation",
    JointMotionGeneratorVelocityLimitsViolation = 13 => "joint_motion_generator_velocity_limits_violation",
    JointMotionGeneratorVelocityDiscontinuity = 14 => "joint_motion_generator_velocity_discontinuity",
    JointMotionGeneratorAccelerationDiscontinuity = 15 => "joint_motion_generator_acceleration_discontinuity",
    CartesianPositionMotionGeneratorStartPoseInvalid = 16 => "cartesian_position_motion_generator_start_pose_invalid",
    CartesianMotionGeneratorElbowLimitViolation = 17 => "cartesian_motion_generator_elbow_limit_violation",
    CartesianMotionGeneratorVelocityLimitsViolation = 18 => "cartesian_motion_generator_velocity_limits_violation",
    CartesianMotionGeneratorVelocityDiscontinuity = 19 => "cartesian_motion_generator_velocity_discontinuity",
    CartesianMotionGeneratorAccelerationDiscontinuity = 20 => "cartesian_motion_generator_acceleration_discontinuity",
    CartesianMotionGeneratorElbowSignInconsistent = 21 => "cartesian_motion_generator_elbow_sign_inconsistent",
    CartesianMotionGeneratorStartElbowInvalid = 22 => "cartesian_motion_generator_start_elbow_invalid",
    ForceControllerDesiredForceToleranceViolation = 23 => "force_controller_desired_force_tolerance_violation",
    StartElbowSignInconsistent = 24 => "start_elbow_sign_inconsistent",
    CommunicationConstraintsViolation = 25 => "communication_constraints_violation",
    PowerLimitViolation = 26 => "power_limit_violation",
    CartesianMotionGeneratorJointPositionLimitsViolation = 27 => "cartesian_motion_generator_joint_position_limits_violation",
    CartesianMotionGeneratorJointVelocityLimitsViolation = 28 => "cartesian_motion_generator_joint_velocity_limits_violation",
    CartesianMotionGeneratorJointVelocityDiscontinuity = 29 => "cartesian_motion_generator_joint_velocity_discontinuity",
    CartesianMotionGeneratorJointAccelerationDiscontinuity = 30 => "cartesian_motion_generator_joint_acceleration_discontinuity",
    CartesianPositionMotionGeneratorInvalidFrame = 31 => "cartesian_position_motion_generator_invalid_frame",
    ControllerTorqueDiscontinuity = 32 => "controller_torque_discontinuity",
    JointP2PInsufficientTorqueForPlanning = 33 => "joint_p2p_insufficient_torque_for_planning",
    TauJRangeViolation = 34 => "tau_j_range_violation",
    InstabilityDetection = 35 => "instability_detected",
    JointMoveInWrongDirection = 36 => "joint_move_in_wrong_direction",
    CartesianSplineViolation = 37 => "cartesian_spline_motion_generator_violation",
    JointViaPlanLimitViolation = 38 => "joint_via_motion_generator_planning_joint_limit_violation",
    BaseAccelerationInitializationTimeout = 39 => "base_acceleration_initialization_timeout",
    BaseAccelerationInvalidReading = 40 => "base_acceleration_invalid_reading",
}

impl FrankaError {
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> Option<FrankaError> {
        Self::ALL.get(i).copied()
    }

    /// Bit of this error in [`error_mask`].
    pub fn bit(self) -> u64 {
        1u64 << (self as u8)
    }
}

impl core::fmt::Display for FrankaError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// What the robot's errors mean for the e-stop policy (`estop_policy`): a collision must
/// not be recovered without a reset, a communication reflex may be.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ReflexClass {
    #[default]
    None = 0,
    Other = 1,
    Collision = 2,
    Communication = 3,
}

impl ReflexClass {
    /// From `errors | reflex_reason` as a mask. A collision wins over the rest: it is the
    /// one whose recovery needs a person's reset.
    pub fn classify(mask: u64) -> Self {
        let collision = FrankaError::CartesianReflex.bit() | FrankaError::JointReflex.bit();
        if mask & collision != 0 {
            ReflexClass::Collision
        } else if mask & !FrankaError::CommunicationConstraintsViolation.bit() != 0 {
            ReflexClass::Other
        } else if mask != 0 {
            ReflexClass::Communication
        } else {
            ReflexClass::None
        }
    }
    pub fn from_code(c: u8) -> Self {
        match c {
            0 => ReflexClass::None,
            2 => ReflexClass::Collision,
            3 => ReflexClass::Communication,
            _ => ReflexClass::Other,
        }
    }
}

/// Packs flags into a mask (bit i = flag i).
pub fn error_mask(flags: &[bool; ERROR_COUNT]) -> u64 {
    flags
        .iter()
        .enumerate()
        .fold(0u64, |m, (i, &b)| if b { m | (1u64 << i) } else { m })
}

/// Unpacks a mask into flags; bits above 40 are ignored.
pub fn flags_from_mask(mask: u64) -> [bool; ERROR_COUNT] {
    let mut out = [false; ERROR_COUNT];
    for (i, slot) in out.iter_mut().enumerate() {
        *slot = mask & (1u64 << i) != 0;
    }
    out
}

/// The set flags of an `errors` / `reflex_reason` array, displayed as
/// `joint_reflex, cartesian_reflex` (or `none`).
#[derive(Copy, Clone, Debug)]
pub struct ErrorList<'a>(pub &'a [bool; ERROR_COUNT]);

impl ErrorList<'_> {
    pub fn iter(&self) -> impl Iterator<Item = FrankaError> + '_ {
        FrankaError::ALL
            .iter()
            .copied()
            .filter(|e| self.0[e.index()])
    }
    pub fn is_empty(&self) -> bool {
        !self.0.iter().any(|&b| b)
    }
}

/// A mask formatted like [`ErrorList`].
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct ErrorMask(pub u64);

impl core::fmt::Display for ErrorMask {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        ErrorList(&flags_from_mask(self.0)).fmt(f)
    }
}

impl core::fmt::Display for ErrorList<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut first = true;
        for e in self.iter() {
            if !first {
                f.write_str(", ")?;
            }
            f.write_str(e.name())?;
            first = false;
        }
        if first {
            f.write_str("none")?;
        }
        Ok(())
    }
}
