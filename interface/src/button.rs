//! D-GUI buttons: what they do (a Joy axis with a sign, a Joy button carrying an action, or
//! an environment event), how they dwell, their gaze zone, and where they sit relative to
//! their parent markers.

use dgui_rt::intent::{Action, JoyAxis, JoyButton};
use nalgebra::Isometry3;

/// What looking at a button does.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum ButtonAction {
    /// Motion: adds ±activation to a Joy axis while active (`S1Y_+1`, `TL`).
    Axis { axis: JoyAxis, sign: f64 },
    /// One-shot: holds a Joy button while active and fires `action` on the rising edge.
    Button { button: JoyButton, action: Action },
    /// Environment device (a lamp, a piano key): fires the button's `event` name on the
    /// rising edge for the event outputs; never moves the arm nor touches the gripper.
    Event,
}

/// Which dwell profile a button uses.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum DwellKind {
    Discrete,
    Continuous,
    /// Long dwell for acts that must never happen by a passing glance (arm, reset).
    Deliberate,
}

impl DwellKind {
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "discrete" => Some(DwellKind::Discrete),
            "continuous" => Some(DwellKind::Continuous),
            "deliberate" => Some(DwellKind::Deliberate),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            DwellKind::Discrete => "discrete",
            DwellKind::Continuous => "continuous",
            DwellKind::Deliberate => "deliberate",
        }
    }
}

pub const ACTION_NAMES: [(Action, &str); 16] = [
    (Action::None, "none"),
    (Action::GripperOpen, "gripper_open"),
    (Action::GripperClose, "gripper_close"),
    (Action::Arm, "arm"),
    (Action::Disarm, "disarm"),
    (Action::Pause, "pause"),
    (Action::Resume, "resume"),
    (Action::TogglePause, "toggle_pause"),
    (Action::ResetEStop, "reset_estop"),
    (Action::SpeedSlow, "speed_slow"),
    (Action::SpeedNormal, "speed_normal"),
    (Action::SpeedFast, "speed_fast"),
    (Action::SpeedToggle, "speed_toggle"),
    (Action::Home, "home"),
    (Action::Stop, "stop"),
    (Action::EStop, "estop"),
];

pub fn action_from_name(s: &str) -> Option<Action> {
    ACTION_NAMES.iter().find(|(_, n)| *n == s).map(|(a, _)| *a)
}
pub fn action_name(a: Action) -> &'static str {
    if matches!(a, Action::Macro(_)) {
        return "macro";
    }
    ACTION_NAMES
        .iter()
        .find(|(x, _)| *x == a)
        .map_or("none", |(_, n)| n)
}

/// What a Joy button does when a file (the authors' CSV) names only the Joy button.
pub fn default_action_for(b: JoyButton) -> Action {
    match b {
        JoyButton::A => Action::GripperOpen,
        JoyButton::B => Action::GripperClose,
        JoyButton::X => Action::Arm,
        JoyButton::Y => Action::TogglePause,
        JoyButton::Select => Action::Disarm,
        JoyButton::Start => Action::ResetEStop,
        _ => Action::None,
    }
}

impl ButtonAction {
    /// Parse the authors' Button ID naming: `S1Y_+1` / `S1X_-1` (axis and sign), `TL`, `TR`
    /// (depth triggers, sign +1), or a Joy button name (`A`, `B`, … `RJ`).
    pub fn from_joy_name(s: &str) -> Result<Self, String> {
        let s = s.trim();
        if let Some((axis, sign)) = s.rsplit_once('_') {
            let axis = JoyAxis::from_name(axis)
                .ok_or_else(|| format!("unknown Joy axis '{axis}' in '{s}'"))?;
            let sign = match sign {
                "+1" | "1" => 1.0,
                "-1" => -1.0,
                _ => {
                    return Err(format!(
                        "axis sign must be +1 or -1, found '{sign}' in '{s}'"
                    ))
                }
            };
            return Ok(ButtonAction::Axis { axis, sign });
        }
        if let Some(axis) = JoyAxis::from_name(s) {
            return Ok(ButtonAction::Axis { axis, sign: 1.0 });
        }
        if let Some(b) = JoyButton::from_name(s) {
            return Ok(ButtonAction::Button {
                button: b,
                action: default_action_for(b),
            });
        }
        Err(format!(
            "'{s}' names no Joy axis (S1X_+1, TL, …) or button (A, B, …)"
        ))
    }

    /// The authors' Button ID: a Joy button or a Joy axis; an event button has none (its
    /// own id is written instead).
    pub fn joy_name(&self) -> String {
        match *self {
            ButtonAction::Event => String::new(),
            ButtonAction::Axis {
                axis: axis @ (JoyAxis::TL | JoyAxis::TR),
                sign,
            } if sign > 0.0 => axis.name().to_string(),
            ButtonAction::Axis { axis, sign } => {
                format!("{}_{}", axis.name(), if sign > 0.0 { "+1" } else { "-1" })
            }
            ButtonAction::Button { button, .. } => button.name().to_string(),
        }
    }

    pub fn default_dwell(&self) -> DwellKind {
        match self {
            ButtonAction::Axis { .. } => DwellKind::Continuous,
            ButtonAction::Button {
                action: Action::Arm | Action::ResetEStop | Action::Home | Action::Macro(_),
                ..
            } => DwellKind::Deliberate,
            ButtonAction::Button { .. } | ButtonAction::Event => DwellKind::Discrete,
        }
    }

    /// How the authors' CSV reads a Button ID: a Joy name, or (`None`) an event button.
    /// Ids written in the Joy axis syntax (`S1Q_+1`, `S1Y_+2`) are typos, not events.
    pub fn from_csv_id(s: &str) -> Result<Option<Self>, String> {
        match ButtonAction::from_joy_name(s) {
            Ok(a) => Ok(Some(a)),
            Err(m) if looks_like_axis(s) => Err(m),
            Err(_) => Ok(None),
        }
    }

    pub fn is_event(&self) -> bool {
        matches!(self, ButtonAction::Event)
    }
}

/// `NAME_+1`, `NAME_-1`, `NAME_2`, or a known axis before the last `_`.
fn looks_like_axis(s: &str) -> bool {
    let Some((axis, sign)) = s.trim().rsplit_once('_') else {
        return false;
    };
    let digits = sign.strip_prefix(['+', '-']).unwrap_or(sign);
    JoyAxis::from_name(axis).is_some()
        || (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
}

/// Gaze zone: a rectangle in the button plane about the button centre, in metres, given as
/// two opposite corners (the authors' `x0,y0,x1,y1`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Zone {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Zone {
    pub fn square(side_m: f64) -> Self {
        let h = side_m / 2.0;
        Zone {
            x0: h,
            y0: h,
            x1: -h,
            y1: -h,
        }
    }
    /// Corners going round the rectangle.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        [
            [self.x0, self.y0],
            [self.x1, self.y0],
            [self.x1, self.y1],
            [self.x0, self.y1],
        ]
    }
    pub fn width(&self) -> f64 {
        (self.x1 - self.x0).abs()
    }
    pub fn height(&self) -> f64 {
        (self.y1 - self.y0).abs()
    }
}

/// One parent marker of a button and where the button sits in that marker's frame: the
/// transform maps button-frame points into the marker frame (marker frame: x right, y up,
/// z out of the print, origin at the marker centre — as OpenCV's ArUco pose).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ParentLink {
    pub marker: u32,
    pub marker_t_button: Isometry3<f64>,
}

impl ParentLink {
    /// ‖ₘP_b‖, the distance the fusion weight falls off with.
    pub fn distance(&self) -> f64 {
        self.marker_t_button.translation.vector.norm()
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Button {
    pub id: String,
    pub action: ButtonAction,
    pub dwell: DwellKind,
    pub zone: Zone,
    /// Printed symbol side (for rendering and printing); the zone is usually larger.
    pub size_m: f64,
    pub label: Option<String>,
    pub parents: Vec<ParentLink>,
    /// Motion buttons only: one dwell starts the motion and it keeps going (without
    /// holding the gaze) until the button is looked at again, another motion button or
    /// stop fires, the gaze is lost, or the arm leaves Armed.
    pub latch: bool,
    /// `action = "macro:NAME"`: which of the user's macros it starts (resolved against
    /// the profile when the interface is loaded with one).
    pub macro_name: Option<String>,
    /// Event buttons (`ButtonAction::Event`) only: the event name the outputs receive.
    pub event: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn authors_button_ids_parse() {
        assert_eq!(
            ButtonAction::from_joy_name("S1Y_+1"),
            Ok(ButtonAction::Axis {
                axis: JoyAxis::S1Y,
                sign: 1.0
            })
        );
        assert_eq!(
            ButtonAction::from_joy_name("S1X_-1"),
            Ok(ButtonAction::Axis {
                axis: JoyAxis::S1X,
                sign: -1.0
            })
        );
        assert_eq!(
            ButtonAction::from_joy_name("TL"),
            Ok(ButtonAction::Axis {
                axis: JoyAxis::TL,
                sign: 1.0
            })
        );
        assert_eq!(
            ButtonAction::from_joy_name("B"),
            Ok(ButtonAction::Button {
                button: JoyButton::B,
                action: Action::GripperClose
            })
        );
        assert!(ButtonAction::from_joy_name("S1Y_+2").is_err());
        assert!(ButtonAction::from_joy_name("Q").is_err());
        for n in ["S1Y_+1", "S1X_-1", "TL", "TR", "A", "Start"] {
            assert_eq!(ButtonAction::from_joy_name(n).unwrap().joy_name(), n);
        }
    }

    #[test]
    fn csv_ids_that_name_no_joy_input_are_events_unless_they_look_like_axes() {
        assert_eq!(ButtonAction::from_csv_id("-12"), Ok(None));
        assert_eq!(ButtonAction::from_csv_id("L"), Ok(None));
        assert_eq!(ButtonAction::from_csv_id("lamp_on"), Ok(None));
        assert!(ButtonAction::from_csv_id("S1Q_+1").is_err());
        assert!(ButtonAction::from_csv_id("S1Y_+2").is_err());
        assert!(matches!(
            ButtonAction::from_csv_id("TR"),
            Ok(Some(ButtonAction::Axis { .. }))
        ));
        assert_eq!(ButtonAction::Event.default_dwell(), DwellKind::Discrete);
    }

    #[test]
    fn arming_defaults_to_a_deliberate_dwell() {
        let a = ButtonAction::from_joy_name("X").unwrap();
        assert_eq!(a.default_dwell(), DwellKind::Deliberate);
        assert_eq!(
            ButtonAction::from_joy_name("TR").unwrap().default_dwell(),
            DwellKind::Continuous
        );
    }
}
