//! What the vision thread keeps per user besides the pipeline: the active profile (and
//! switching it), the macro player and recorder, and the answers to control-socket
//! requests about them. Everything that moves the arm still goes through the executive.

use std::path::{Path, PathBuf};

use dgui_rt::cage::Cage;
use dgui_rt::health::Health;
use dgui_rt::intent::Action;
use dgui_rt::mode::Mode;
use dgui_rt::queue::Tx;
use dgui_rt::settings::Settings;
use dgui_rt::time::Instant;

use super::macro_player::{MacroPlayer, MacroRecorder, Observed, Progress};
use crate::config::Config;
use crate::contract::engine::CommandSink;
use crate::interface::user::{list_users, UserProfile};
use crate::interface::{ButtonAction, VisionConfig};
use dgui_wire::control::HostRequest;

/// The vision configuration a user profile asks for: the service's layout and camera
/// (or the user's own layout), the user's dwell profile, macro buttons resolved.
pub fn vision_config_for(
    cfg: &Config,
    user: Option<&UserProfile>,
    base: &VisionConfig,
) -> Result<VisionConfig, String> {
    let mut vc = base.clone();
    if let Some(u) = user {
        if let Some(l) = &u.layout {
            vc = VisionConfig::from_parts(l, &cfg.camera.calibration, u.profile)
                .map_err(|e| e.into_messages().join("\n"))?;
        }
        vc.profile = u.profile;
    }
    resolve_macros(&mut vc, user)?;
    Ok(vc)
}

/// `macro:NAME` buttons get the number of that macro in the user's profile; a name the
/// profile does not define refuses the whole switch.
fn resolve_macros(vc: &mut VisionConfig, user: Option<&UserProfile>) -> Result<(), String> {
    for b in vc.interface.buttons.iter_mut() {
        let Some(name) = &b.macro_name else { continue };
        let idx = user.and_then(|u| u.macro_index(name)).ok_or_else(|| {
            format!(
                "{}: button '{}' starts macro '{name}', which {} does not define",
                vc.source.display(),
                b.id,
                user.map_or("the profile".to_string(), |u| u
                    .source
                    .display()
                    .to_string())
            )
        })?;
        if let ButtonAction::Button { button, .. } = b.action {
            b.action = ButtonAction::Button {
                button,
                action: Action::Macro(idx),
            };
        }
    }
    Ok(())
}

pub struct UserSide {
    dir: Option<PathBuf>,
    cage: Cage,
    pub user: Option<UserProfile>,
    player: Option<MacroPlayer>,
    recorder: Option<MacroRecorder>,
    settings: Tx<Settings>,
}

impl UserSide {
    pub fn new(cfg: &Config, settings: Tx<Settings>) -> Self {
        UserSide {
            dir: cfg.users.dir.clone(),
            cage: crate::config::rt_map::plan_cage(cfg),
            user: None,
            player: None,
            recorder: None,
            settings,
        }
    }

    pub fn name(&self) -> &str {
        self.user
            .as_ref()
            .map_or("(service profile)", |u| u.name.as_str())
    }

    fn path_of(&self, name: &str) -> Result<PathBuf, String> {
        let dir = self
            .dir
            .as_ref()
            .ok_or("no users.dir configured: nothing to switch to")?;
        Ok(dir.join(format!("{name}.toml")))
    }

    /// Load and check a user's profile; nothing changes unless it is entirely valid.
    pub fn load(&self, name: &str) -> Result<UserProfile, String> {
        let p = self.path_of(name)?;
        if !p.is_file() {
            return Err(format!("no user '{name}' ({} does not exist)", p.display()));
        }
        UserProfile::from_file(&p, &self.cage).map_err(|e| e.into_messages().join("\n"))
    }

    /// Make `u` the active user: its settings go to the executive.
    pub fn activate(&mut self, u: UserProfile) -> Result<(), String> {
        if !self.settings.push(u.settings) {
            return Err("the RT settings queue is full; try again".into());
        }
        self.player = None;
        self.recorder = None;
        self.user = Some(u);
        Ok(())
    }

    pub fn list(&self) -> Result<String, String> {
        let dir = self.dir.as_ref().ok_or("no users.dir configured")?;
        let names: Vec<String> = list_users(dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        Ok(format!(
            "active {}; users: {}",
            self.name(),
            names.join(", ")
        ))
    }

    /// An action the pipeline fired (already through the confirm gate).
    pub fn on_action(&mut self, a: Action) -> Option<String> {
        if let Some(r) = self.recorder.as_mut() {
            if let Some(res) = r.on_action(a) {
                return Some(match res {
                    Ok(n) => format!("macro {}: step {n} recorded ({a:?})", r.name),
                    Err(e) => e,
                });
            }
        }
        if let Action::Macro(i) = a {
            return Some(self.start_macro_index(i as usize));
        }
        if a.is_stop() && self.player.take().is_some() {
            return Some("macro stopped".into());
        }
        None
    }

    fn start_macro_index(&mut self, i: usize) -> String {
        match self.user.as_ref().and_then(|u| u.macros.get(i)) {
            Some(m) => {
                self.player = Some(MacroPlayer::new(m.clone()));
                format!("macro {} started", m.name)
            }
            None => format!("no macro number {i} in the active profile"),
        }
    }

    /// Drive the macro player; returns an action to send to the executive and, when the
    /// macro ends, what to log.
    pub fn poll(
        &mut self,
        health: &Health,
        user_moving: bool,
        now: Instant,
    ) -> (Option<Action>, Option<String>) {
        let Some(p) = self.player.as_mut() else {
            return (None, None);
        };
        let o = Observed {
            mode: health.mode(),
            auto: health.auto(),
            user_moving,
        };
        match p.step(&o, now) {
            Progress::Send(a) => (Some(a), None),
            Progress::Busy => (None, None),
            Progress::Done => {
                let n = p.name().to_string();
                self.player = None;
                (None, Some(format!("macro {n} done")))
            }
            Progress::Aborted(why) => {
                self.player = None;
                (None, Some(why))
            }
        }
    }

    /// A control-socket request; `switch` is called with a new user to rebuild the vision
    /// side, and must refuse (Err) without changing anything if it cannot.
    pub fn handle(
        &mut self,
        r: HostRequest,
        health: &Health,
        commands: &dyn CommandSink,
        switch: &mut dyn FnMut(&UserProfile) -> Result<(), String>,
    ) -> Result<String, String> {
        match r {
            HostRequest::User(None) => self.list(),
            HostRequest::User(Some(name)) => {
                let u = self.load(&name)?;
                // A switch drops every dwell (the new layout or thresholds say nothing
                // about the old activations): motion decays to rest on its own.
                switch(&u)?;
                self.activate(u)?;
                Ok(format!("user {name} active"))
            }
            HostRequest::RunMacro(name) => {
                let i = self
                    .user
                    .as_ref()
                    .and_then(|u| u.macro_index(&name))
                    .ok_or_else(|| format!("the active profile has no macro '{name}'"))?;
                if health.mode() != Mode::Armed {
                    return Err(format!(
                        "macros run only when armed (mode {})",
                        health.mode().name()
                    ));
                }
                let msg = self.start_macro_index(i as usize);
                // The executive sees it too, so the recording shows it.
                let _ = commands.send(Action::Macro(i));
                Ok(msg)
            }
            HostRequest::RecordMacro(name) => {
                self.path_of(&name)?; // users.dir must exist to save into
                self.recorder = Some(MacroRecorder::new(&name));
                Ok(format!("recording macro {name}: drive, then macro-point at each waypoint; gripper actions are recorded as they happen"))
            }
            HostRequest::MacroPoint => {
                let r = self
                    .recorder
                    .as_mut()
                    .ok_or("not recording (macro-record NAME first)")?;
                let p = health.tcp();
                let n = r.point(p)?;
                Ok(format!(
                    "step {n}: move to [{:.3}, {:.3}, {:.3}]",
                    p[0], p[1], p[2]
                ))
            }
            HostRequest::CancelMacro => {
                let had = self.recorder.take().is_some() | self.player.take().is_some();
                let _ = commands.send(Action::Stop);
                Ok(if had {
                    "cancelled"
                } else {
                    "nothing to cancel"
                }
                .into())
            }
            HostRequest::SaveMacro => self.save_recording(),
            HostRequest::Recalibrate => Err("recalibration is the vision side's".into()),
        }
    }

    /// Append the recording to the active user's profile file — written to a temporary
    /// file, the whole file checked, then renamed over: a bad save changes nothing.
    fn save_recording(&mut self) -> Result<String, String> {
        let r = self.recorder.as_ref().ok_or("not recording")?;
        if r.steps.is_empty() {
            return Err("the recording has no steps".into());
        }
        let u = self
            .user
            .as_ref()
            .ok_or("no active user profile to save into")?;
        if u.macro_index(&r.name).is_some() {
            return Err(format!(
                "{} already has a macro '{}'",
                u.source.display(),
                r.name
            ));
        }
        let path = u.source.clone();
        let mut text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        text.push_str(&r.to_toml());
        let tmp = tmp_path(&path);
        std::fs::write(&tmp, &text).map_err(|e| format!("{}: {e}", tmp.display()))?;
        let checked = UserProfile::from_str(&path.display().to_string(), &text, &self.cage);
        let nu = match checked {
            Ok(mut nu) => {
                nu.name = u.name.clone();
                nu.source = u.source.clone();
                nu.layout = u.layout.clone();
                nu
            }
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(e.into_messages().join("\n"));
            }
        };
        std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
        let name = r.name.clone();
        let steps = r.steps.len();
        self.recorder = None;
        self.user = Some(nu);
        Ok(format!(
            "macro {name} saved to {} ({steps} steps)",
            path.display()
        ))
    }
}

fn tmp_path(p: &Path) -> PathBuf {
    let mut s = p.as_os_str().to_owned();
    s.push(".saving");
    PathBuf::from(s)
}
