//! The environment card of `dgui sim --env-card`: a LAMP event button on the table card
//! (the paper's future work: markers in the environment driving home devices), which the
//! synthetic user presses once — before starting the task, as someone switches on the
//! light first — and the session summary reports: when the user pressed it, and (virtual
//! clock) how often the controller's vision fired it. Without the flag the session, its
//! layout and its scores are as before.

use serde::Serialize;

use super::eye::Target;
use super::policy::{Look, Obs};
use crate::interface::{ButtonAction, Interface};

/// The event the card's button sends.
pub const LAMP_EVENT: &str = "lamp";

/// Above the card's middle, mirroring RESET below it, on the card's two markers.
const LAMP_BUTTON: &str = r#"
[[button]]
id = "lamp"
action = "event:lamp"
label = "LAMP"
zone_mm = [28, 28, -28, -28]
size_mm = 36
parents = [
  { marker = 10, position_mm = [100, 96, 0] },
  { marker = 11, position_mm = [-100, 96, 0] },
]
"#;

/// The YCB layout, with the lamp when `env_card`.
pub fn layout_text(env_card: bool) -> String {
    let mut s = super::config_gen::ycb_layout_text();
    if env_card {
        s.push('\n');
        s.push_str(LAMP_BUTTON);
    }
    s
}

/// One press of an environment button, as the summary shows it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EnvPress {
    pub event: String,
    /// Task time when the user finished holding the gaze on it.
    pub user_pressed_at_s: f64,
    /// Rising edges the controller's vision pipeline saw (virtual clock; `None` when the
    /// controller runs on its own threads).
    pub fired_by_controller: Option<u32>,
}

#[derive(Copy, Clone, Debug, PartialEq)]
enum State {
    Waiting,
    Looking,
    Done,
}

/// The user's one lamp press, ahead of the task policy.
pub struct EnvCard {
    button: usize,
    /// Fixation the user holds on the lamp: the discrete dwell plus a margin for samples
    /// lost to noise.
    hold_s: f64,
    state: State,
    pressed_at: Option<f64>,
}

impl EnvCard {
    /// The card's lamp in `iface`, if the layout has one.
    pub fn from_interface(iface: &Interface, discrete_hold_s: f64) -> Option<EnvCard> {
        let button = iface.buttons.iter().position(|b| {
            b.action == ButtonAction::Event && b.event.as_deref() == Some(LAMP_EVENT)
        })?;
        Some(EnvCard {
            button,
            hold_s: discrete_hold_s + 0.8,
            state: State::Waiting,
            pressed_at: None,
        })
    }

    pub fn button(&self) -> usize {
        self.button
    }

    /// What the eye does this sample, or `None` to let the task policy decide.
    pub fn look(&mut self, o: &Obs) -> Option<Look> {
        let target = Target::Button(self.button);
        match self.state {
            State::Done => None,
            State::Waiting => {
                self.state = State::Looking;
                Some(Look::At(target))
            }
            State::Looking if o.on == target && o.t - o.since >= self.hold_s => {
                self.state = State::Done;
                self.pressed_at = Some(o.t);
                // Back to the hand: the task starts.
                Some(Look::At(Target::Plate))
            }
            State::Looking => Some(Look::Keep),
        }
    }

    /// The press once done, for the summary.
    pub fn take_press(&mut self) -> Option<f64> {
        self.pressed_at.take()
    }
}

/// The presses the user made, with the controller's count when known.
pub fn presses(shared: &super::user::UserShared, fired: Option<u32>) -> Vec<EnvPress> {
    let p = shared.env_presses.lock().unwrap_or_else(|e| e.into_inner());
    p.iter()
        .map(|&t| EnvPress {
            event: LAMP_EVENT.to_string(),
            user_pressed_at_s: t,
            fired_by_controller: fired,
        })
        .collect()
}

/// `environment:` lines of the text summary.
pub fn print(presses: &[EnvPress]) {
    for p in presses {
        let fired = match p.fired_by_controller {
            Some(n) => format!(", the controller fired it {n}×"),
            None => String::new(),
        };
        println!(
            "environment: the user pressed '{}' at {:.1} s{fired}",
            p.event, p.user_pressed_at_s
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn obs(t: f64, on: Target, since: f64) -> Obs {
        Obs {
            t,
            tcp: Vector3::zeros(),
            vel: Vector3::zeros(),
            width: 0.08,
            grasped: false,
            blocks: vec![],
            on,
            since,
            pressed: Vector3::zeros(),
            paused: None,
            clicks: None,
        }
    }

    #[test]
    fn the_lamp_is_only_in_the_env_card_layout_and_pressed_once() {
        let dir = std::env::temp_dir().join(format!("dgui-env-card-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let load = |card: bool| {
            let p = dir.join(format!("l{card}.toml"));
            std::fs::write(&p, layout_text(card)).unwrap();
            Interface::load(&p).unwrap()
        };
        assert!(EnvCard::from_interface(&load(false), 0.8).is_none());
        let iface = load(true);
        let mut c = EnvCard::from_interface(&iface, 0.8).unwrap();
        let lamp = Target::Button(c.button());
        assert_eq!(c.look(&obs(0.0, Target::Plate, 0.0)), Some(Look::At(lamp)));
        assert_eq!(c.look(&obs(0.3, lamp, 0.2)), Some(Look::Keep));
        assert_eq!(c.look(&obs(1.9, lamp, 0.2)), Some(Look::At(Target::Plate)));
        assert_eq!(c.take_press(), Some(1.9));
        assert_eq!(c.look(&obs(2.0, Target::Plate, 1.95)), None);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
