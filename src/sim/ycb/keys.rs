//! Which printed button does what, read from the interface the user was given (not from
//! the controller): the motion arrows per user axis and sign, and the table buttons.

use dgui_rt::intent::{Action, JoyAxis};

use crate::interface::{ButtonAction, Interface};

/// A motion arrow: moving along user axis `axis` (0 left, 1 forward, 2 up) with `sign`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Arrow {
    pub button: usize,
    pub axis: usize,
    pub sign: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Keys {
    pub arrows: Vec<Arrow>,
    pub close: usize,
    pub open: usize,
    pub arm: usize,
    pub pause: usize,
    /// The e-stop reset, if the layout has one (the shipped card has none).
    pub reset: Option<usize>,
}

/// A button's bit in an activation mask (none for indices past 31).
pub fn bit(button: usize) -> u32 {
    if button < 32 {
        1 << button
    } else {
        0
    }
}

impl Keys {
    /// The motion arrows (bit per button index).
    pub fn arrow_mask(&self) -> u32 {
        self.arrows.iter().fold(0, |m, a| m | bit(a.button))
    }

    /// The table card's buttons (bit per button index).
    pub fn card_mask(&self) -> u32 {
        [self.open, self.close, self.arm, self.pause]
            .into_iter()
            .chain(self.reset)
            .fold(0, |m, b| m | bit(b))
    }

    pub fn from_interface(iface: &Interface) -> anyhow::Result<Keys> {
        let mut arrows = vec![];
        let (mut close, mut open, mut arm, mut pause, mut reset) = (None, None, None, None, None);
        for (i, b) in iface.buttons.iter().enumerate() {
            match b.action {
                ButtonAction::Axis { axis, sign } => {
                    let (k, s) = match axis {
                        JoyAxis::S1X => (0, sign),
                        JoyAxis::S1Y => (2, sign),
                        JoyAxis::TL => (1, sign),
                        JoyAxis::TR => (1, -sign),
                        _ => continue,
                    };
                    arrows.push(Arrow {
                        button: i,
                        axis: k,
                        sign: s.signum(),
                    });
                }
                ButtonAction::Button { action, .. } => match action {
                    Action::GripperClose => close = Some(i),
                    Action::GripperOpen => open = Some(i),
                    Action::Arm => arm = Some(i),
                    Action::TogglePause | Action::Pause => pause = pause.or(Some(i)),
                    Action::ResetEStop => reset = reset.or(Some(i)),
                    _ => {}
                },
                ButtonAction::Event => {}
            }
        }
        let need = |o: Option<usize>, what: &str| {
            o.ok_or_else(|| anyhow::anyhow!("the layout has no {what} button"))
        };
        let keys = Keys {
            close: need(close, "gripper close")?,
            open: need(open, "gripper open")?,
            arm: need(arm, "arm")?,
            pause: need(pause, "pause")?,
            reset,
            arrows,
        };
        for k in 0..3 {
            for s in [1.0, -1.0] {
                anyhow::ensure!(
                    keys.arrow(k, s).is_some(),
                    "the layout has no arrow for user axis {k} sign {s}"
                );
            }
        }
        Ok(keys)
    }

    pub fn arrow(&self, axis: usize, sign: f64) -> Option<Arrow> {
        self.arrows
            .iter()
            .copied()
            .find(|a| a.axis == axis && a.sign == sign.signum())
    }
}
