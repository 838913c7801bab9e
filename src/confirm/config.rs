//! `[confirm]`: which switch confirms discrete actions, and which actions wait for it.

use dgui_rt::intent::Action;
use std::path::PathBuf;

use super::gate::ActionSet;

/// Which switch confirms discrete actions.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum SwitchKind {
    /// A key or button on a Linux input device (`/dev/input/…`).
    Evdev,
    /// A GPIO line (`/dev/gpiochipN`, uAPI v2).
    Gpio,
}

impl SwitchKind {
    pub const NAMES: [&'static str; 2] = ["evdev", "gpio"];
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "evdev" => Some(SwitchKind::Evdev),
            "gpio" => Some(SwitchKind::Gpio),
            _ => None,
        }
    }
}

/// An input key code, written as a name (`"KEY_ENTER"`, `"BTN_0"`, …) or a number.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct KeyCode(pub u16);

/// The actions that wait for the switch, written as a list of action names.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct ConfirmActions(pub ActionSet);

/// Why an action name cannot be in `confirm.actions`.
pub fn confirm_action(name: &str) -> Result<dgui_rt::intent::Action, String> {
    use crate::interface::button::{action_from_name, ACTION_NAMES};
    match action_from_name(name) {
        Some(dgui_rt::intent::Action::None) => Err("\"none\" is not an action".into()),
        Some(a) if a.is_stop() => Err(format!(
            "\"{name}\" stops the arm: stops never wait for a switch"
        )),
        Some(a) => Ok(a),
        None => {
            let known: Vec<String> = ACTION_NAMES
                .iter()
                .map(|(_, n)| *n)
                .filter(|n| confirm_action(n).is_ok())
                .map(|n| format!("\"{n}\""))
                .collect();
            Err(format!(
                "unknown action \"{name}\" (known: {})",
                known.join(", ")
            ))
        }
    }
}

/// Multimodal confirm: discrete actions chosen by gaze wait for a switch press (Midas touch).
#[derive(Clone, Debug, PartialEq)]
pub struct ConfirmConfig {
    pub enabled: bool,
    /// How long after the look a press still confirms.
    pub window_ms: u64,
    pub actions: ConfirmActions,
    pub source: SwitchKind,
    pub evdev: EvdevSwitchConfig,
    pub gpio: GpioSwitchConfig,
}

impl Default for ConfirmConfig {
    fn default() -> Self {
        ConfirmConfig {
            enabled: false,
            window_ms: 3000,
            // The acts a misplaced look must not trigger; speed, home and macros (which a
            // look at another button or a stop ends) are the user's to add.
            actions: ConfirmActions(ActionSet::from_actions(&[
                Action::GripperOpen,
                Action::GripperClose,
                Action::Arm,
                Action::Resume,
                Action::ResetEStop,
            ])),
            source: SwitchKind::Evdev,
            evdev: EvdevSwitchConfig::default(),
            gpio: GpioSwitchConfig::default(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct EvdevSwitchConfig {
    /// `/dev/input/by-id/…-event-kbd` (stable across reboots) or `/dev/input/eventN`.
    pub device: Option<PathBuf>,
    pub key: KeyCode,
    /// EVIOCGRAB: the press reaches only dgui, not the console or a desktop session.
    pub grab: bool,
}

impl Default for EvdevSwitchConfig {
    fn default() -> Self {
        EvdevSwitchConfig {
            device: None,
            key: KeyCode(28),
            grab: true,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct GpioSwitchConfig {
    pub chip: PathBuf,
    /// Line offset on the chip; required when `source = "gpio"`.
    pub line: Option<u32>,
    pub active_low: bool,
    /// Which logical edge is the press (after `active_low`).
    pub edge: crate::confirm::gpio::Edge,
    pub bias: crate::confirm::gpio::Bias,
    /// Edges within this long of the previous accepted one are contact bounce.
    pub debounce_ms: u64,
}

impl Default for GpioSwitchConfig {
    fn default() -> Self {
        GpioSwitchConfig {
            chip: PathBuf::from("/dev/gpiochip0"),
            line: None,
            active_low: false,
            edge: crate::confirm::gpio::Edge::Rising,
            bias: crate::confirm::gpio::Bias::AsIs,
            debounce_ms: 20,
        }
    }
}
