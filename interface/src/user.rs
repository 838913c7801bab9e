//! A user's profile file: the dwell profile (`[profile]`), speed modes and boost
//! (`[speed]`), the home position (`[home]`), macros (`[[macro]]`) and optionally their own
//! layout. Switching users swaps all of it while the RT loop runs; a file with any mistake
//! is refused as a whole, every mistake named by file, line and field.

use std::path::{Path, PathBuf};

use dgui_rt::cage::Cage;
use dgui_rt::settings::{Boost, Settings};

use super::diagnostic::{ConfigErrors, Diagnostic};
use super::profile::Profile;
use super::tomlwalk::{Ctx, Table};

/// Most steps a macro may have (each is one straight move, a gripper action or a wait).
pub const MAX_MACRO_STEPS: usize = 64;
/// Most macros a profile may carry (their number travels in `Action::Macro(u8)`).
pub const MAX_MACROS: usize = 32;

#[derive(Copy, Clone, Debug, PartialEq)]
pub enum MacroStep {
    /// Straight to this TCP position (base frame, m), at the profile's autonomous speed.
    MoveTo([f64; 3]),
    GripperOpen,
    GripperClose,
    Wait {
        ms: u64,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct MacroDef {
    pub name: String,
    pub steps: Vec<MacroStep>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct UserProfile {
    pub name: String,
    pub profile: Profile,
    pub settings: Settings,
    pub macros: Vec<MacroDef>,
    /// This user's own layout (relative paths resolve against the profile file).
    pub layout: Option<PathBuf>,
    pub source: PathBuf,
}

impl UserProfile {
    pub fn macro_index(&self, name: &str) -> Option<u8> {
        self.macros
            .iter()
            .position(|m| m.name == name)
            .map(|i| i as u8)
    }

    /// `cage` is the service's cage: homes and macro points outside it are refused here,
    /// before anything is switched.
    pub fn from_file(path: &Path, cage: &Cage) -> Result<Self, ConfigErrors> {
        let file = path.display().to_string();
        let src = crate::diagnostic::read_text(path)
            .map_err(|e| ConfigErrors::one(Diagnostic::unreadable(path, &e)))?;
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("user")
            .to_string();
        let mut u = Self::from_str(&file, &src, cage)?;
        u.name = name;
        u.source = path.to_path_buf();
        if let Some(l) = &u.layout {
            if l.is_relative() {
                u.layout = Some(path.parent().unwrap_or(Path::new(".")).join(l));
            }
        }
        Ok(u)
    }

    pub fn from_str(file: &str, src: &str, cage: &Cage) -> Result<Self, ConfigErrors> {
        let ctx = Ctx::new(file, src);
        let Some(doc) = ctx.parse() else {
            return Err(ctx.into_errors());
        };
        let root = Table::root(&ctx, &doc);
        let profile = match root.table("profile") {
            Some(t) => {
                let p = Profile::from_table(&t);
                t.finish();
                p
            }
            None => Some(Profile::default()),
        };
        let mut settings = Settings::DEFAULT;
        if let Some(t) = root.table("speed") {
            speed(&t, &mut settings);
            t.finish();
        }
        if let Some(t) = root.table("home") {
            if let Some(v) = t.require("position_m") {
                if let Some(p) = v.f64_array::<3>() {
                    if cage.contains(&p, 0.0) {
                        settings.home = Some(p);
                    } else {
                        v.err(format!(
                            "{p:?} is outside the cage {:?}–{:?}",
                            cage.min, cage.max
                        ));
                    }
                }
            }
            t.finish();
        }
        let mut macros: Vec<MacroDef> = Vec::new();
        let tables = root.tables("macro");
        if tables.len() > MAX_MACROS {
            root.err("macro", format!("at most {MAX_MACROS} macros"));
        }
        for t in tables {
            if let Some(m) = macro_def(&t, cage) {
                if macros.iter().any(|x| x.name == m.name) {
                    t.err("name", format!("macro '{}' is defined twice", m.name));
                } else {
                    macros.push(m);
                }
            }
            t.finish();
        }
        let layout = root.opt_str("layout").map(PathBuf::from);
        root.finish();
        if let Err(e) = settings.check(cage) {
            ctx.err(&(0..0), "speed", e.to_string());
        }
        match profile {
            Some(profile) if !ctx.has_errors() => Ok(UserProfile {
                name: String::new(),
                profile,
                settings,
                macros,
                layout,
                source: PathBuf::new(),
            }),
            _ => Err(ctx.into_errors()),
        }
    }
}

fn speed(t: &Table, s: &mut Settings) {
    let ranged = |key: &str, lo: f64, hi: f64, slot: &mut f64| {
        if let Some(v) = t.get(key) {
            match v.f64() {
                Some(x) if x.is_finite() && x >= lo && x <= hi => *slot = x,
                Some(_) => v.err(format!("must be in [{lo}, {hi}]")),
                None => {}
            }
        }
    };
    ranged("slow", 0.05, 1.0, &mut s.speed_slow);
    ranged("fast", 1.0, 10.0, &mut s.speed_fast);
    ranged("auto_mps", 0.005, 0.25, &mut s.auto_speed);
    let mut b = s.boost;
    if let Some(v) = t.get("boost") {
        match v.str() {
            Some("on") => b.enabled = true,
            Some("off") => b.enabled = false,
            Some(x) => v.err(format!("'{x}': on or off")),
            None => {}
        }
    }
    ranged("boost_per_s", 0.01, 10.0, &mut b.rate);
    ranged("boost_max", 1.0, 10.0, &mut b.max_gain);
    s.boost = Boost { ..b };
}

fn macro_def(t: &Table, cage: &Cage) -> Option<MacroDef> {
    let name = t.str("name").map(str::to_string);
    if let Some(n) = &name {
        if n.is_empty()
            || !n
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            t.err("name", "letters, digits, '_' and '-' only");
        }
    }
    let steps_v = t.require("steps")?;
    let items = steps_v.array()?;
    if items.is_empty() || items.len() > MAX_MACRO_STEPS {
        steps_v.err(format!("1 to {MAX_MACRO_STEPS} steps"));
        return None;
    }
    let mut steps = Vec::new();
    let mut ok = true;
    for item in items {
        let Some(st) = item.table() else {
            ok = false;
            continue;
        };
        let step = if let Some(v) = st.get("move_to_m") {
            v.f64_array::<3>().and_then(|p| {
                if cage.contains(&p, 0.0) {
                    Some(MacroStep::MoveTo(p))
                } else {
                    v.err(format!("{p:?} is outside the cage"));
                    None
                }
            })
        } else if let Some(v) = st.get("gripper") {
            match v.str() {
                Some("open") => Some(MacroStep::GripperOpen),
                Some("close") => Some(MacroStep::GripperClose),
                Some(x) => {
                    v.err(format!("'{x}': open or close"));
                    None
                }
                None => None,
            }
        } else if let Some(v) = st.get("wait_ms") {
            match v.int() {
                Some(ms) if (1..=60_000).contains(&ms) => Some(MacroStep::Wait { ms: ms as u64 }),
                Some(_) => {
                    v.err("must be in [1, 60000]");
                    None
                }
                None => None,
            }
        } else {
            item.err("a step is { move_to_m = [x, y, z] }, { gripper = \"open\"|\"close\" } or { wait_ms = N }");
            None
        };
        st.finish();
        match step {
            Some(s) => steps.push(s),
            None => ok = false,
        }
    }
    Some(MacroDef { name: name?, steps }).filter(|_| ok)
}

/// The profile files of a users directory, by name (file stem), sorted.
pub fn list_users(dir: &Path) -> std::io::Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        if p.extension().and_then(|x| x.to_str()) == Some("toml") {
            if let Some(n) = p.file_stem().and_then(|s| s.to_str()) {
                out.push((n.to_string(), p.clone()));
            }
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[profile.continuous]
dwell_ms = 300

[speed]
slow = 0.3
fast = 2.5
boost = "on"
boost_max = 2.0

[home]
position_m = [0.5, 0.0, 0.15]

[[macro]]
name = "drink"
steps = [
  { move_to_m = [0.45, 0.05, 0.18] },
  { gripper = "close" },
  { wait_ms = 800 },
  { move_to_m = [0.5, 0.0, 0.15] },
]
"#;

    #[test]
    fn a_full_user_profile_parses() {
        let u = UserProfile::from_str("alice.toml", GOOD, &Cage::PAPER).unwrap();
        assert_eq!(u.settings.speed_slow, 0.3);
        assert_eq!(u.settings.speed_fast, 2.5);
        assert!(u.settings.boost.enabled);
        assert_eq!(u.settings.boost.max_gain, 2.0);
        assert_eq!(u.settings.home, Some([0.5, 0.0, 0.15]));
        assert_eq!(u.macros[0].steps.len(), 4);
        assert_eq!(u.macros[0].steps[1], MacroStep::GripperClose);
        assert_eq!(u.macro_index("drink"), Some(0));
        assert_eq!(
            u.profile.continuous.dwell,
            dgui_rt::time::Duration::from_millis(300)
        );
    }

    #[test]
    fn every_mistake_is_named_by_line_and_field() {
        let src = "[speed]\nslow = 3.0\n[home]\nposition_m = [2.0, 0.0, 0.1]\n[[macro]]\nname = \"x\"\nsteps = [ { move_to_m = [0.5, 0.0, 0.9] }, { gripper = \"twist\" }, { jump = 1 } ]\n";
        let e = UserProfile::from_str("bob.toml", src, &Cage::PAPER)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bob.toml:2:8: speed.slow: must be in"), "{e}");
        assert!(e.contains("bob.toml:4:14: home.position_m:"), "{e}");
        assert!(e.contains("outside the cage"), "{e}");
        assert!(e.contains("bob.toml:7:25: macro[0].steps"), "{e}");
        assert!(e.contains("twist"), "{e}");
    }
}
