//! A user's profile: dwell times and thresholds per button kind, reference speeds, how the
//! user sits relative to the robot, and how old a zone may get before it is ignored.

use std::path::Path;

use dgui_rt::dwell::DwellProfile;
use dgui_rt::intent::{UserFrame, V_REF};
use dgui_rt::time::Duration;
use nalgebra::Vector3;

use super::button::DwellKind;
use super::diagnostic::{ConfigErrors, Diagnostic};
use super::gaze_profile::GazeRobust;
use super::tomlwalk::{Ctx, Table};

/// Reference speeds above the end-effector limit (design §4: 0.6 m/s) are refused.
pub const V_REF_MAX: f64 = 0.6;

#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Profile {
    pub discrete: DwellProfile,
    pub continuous: DwellProfile,
    pub deliberate: DwellProfile,
    /// Full-activation speeds (m/s) along the user's (left, forward, up).
    pub v_ref: [f64; 3],
    pub user_frame: UserFrame,
    /// Zones computed from a scene frame older than this are dropped: the head may have
    /// moved, so an old zone no longer says what the user looks at.
    pub max_zone_age: Duration,
    /// Robust selection (`[profile.gaze]`; all off unless the profile says so).
    pub gaze: GazeRobust,
}

impl Default for Profile {
    /// The paper's parameters, the user facing the robot.
    fn default() -> Self {
        Profile {
            discrete: DwellProfile::DISCRETE,
            continuous: DwellProfile::CONTINUOUS,
            deliberate: DwellProfile::DELIBERATE,
            v_ref: V_REF,
            user_frame: UserFrame::FACING_ROBOT,
            max_zone_age: Duration::from_millis(200),
            gaze: GazeRobust::OFF,
        }
    }
}

impl Profile {
    pub fn dwell(&self, k: DwellKind) -> &DwellProfile {
        match k {
            DwellKind::Discrete => &self.discrete,
            DwellKind::Continuous => &self.continuous,
            DwellKind::Deliberate => &self.deliberate,
        }
    }

    pub fn from_toml_file(path: &Path) -> Result<Self, ConfigErrors> {
        let file = path.display().to_string();
        let src = crate::diagnostic::read_text(path)
            .map_err(|e| ConfigErrors::one(Diagnostic::unreadable(path, &e)))?;
        Self::from_toml_str(&file, &src)
    }

    /// A `[profile]` table; every key optional (paper defaults).
    pub fn from_toml_str(file: &str, src: &str) -> Result<Self, ConfigErrors> {
        let ctx = Ctx::new(file, src);
        let Some(doc) = ctx.parse() else {
            return Err(ctx.into_errors());
        };
        let root = Table::root(&ctx, &doc);
        let p = match root.table("profile") {
            Some(t) => {
                let p = Self::from_table(&t);
                t.finish();
                p
            }
            None => {
                root.err("profile", "missing [profile] table");
                None
            }
        };
        // A user profile file carries more (speed modes, home, macros, own layout): read
        // and checked by `user::UserProfile`, which knows the cage; only the dwell part
        // is needed here.
        for k in ["speed", "home", "macro", "layout"] {
            let _ = root.get(k);
        }
        root.finish();
        match p {
            Some(p) if !ctx.has_errors() => Ok(p),
            _ => Err(ctx.into_errors()),
        }
    }

    pub(crate) fn from_table(t: &Table) -> Option<Self> {
        let d = Profile::default();
        let discrete = dwell(t, "discrete", d.discrete);
        let continuous = dwell(t, "continuous", d.continuous);
        let deliberate = dwell(t, "deliberate", d.deliberate);
        let v_ref = match t.get("v_ref") {
            None => Some(d.v_ref),
            Some(v) => v.f64_array::<3>().and_then(|a| {
                if a.iter().all(|&x| x > 0.0 && x <= V_REF_MAX) {
                    Some(a)
                } else {
                    v.err(format!("each speed must be in (0, {V_REF_MAX}] m/s"));
                    None
                }
            }),
        };
        let user_frame = match t.get("user_frame") {
            None => Some(d.user_frame),
            Some(v) if v.is_table() => v.table().and_then(|ft| {
                let f = user_frame_table(&ft);
                ft.finish();
                f.and_then(|f| match check_user_frame(&f) {
                    Ok(()) => Some(f),
                    Err(m) => {
                        v.err(m);
                        None
                    }
                })
            }),
            Some(v) => match v.str() {
                Some("facing_robot" | "facing") => Some(UserFrame::FACING_ROBOT),
                Some("beside_robot" | "beside") => Some(UserFrame::BESIDE_ROBOT),
                Some(s) => {
                    v.err(format!(
                        "unknown user frame '{s}' (facing_robot, beside_robot, or a table)"
                    ));
                    None
                }
                None => None,
            },
        };
        let max_zone_age = match t.get("max_zone_age_ms") {
            None => Some(d.max_zone_age),
            Some(v) => v.f64().and_then(|ms| {
                if ms > 0.0 && ms <= 2000.0 {
                    Some(Duration::from_secs_f64(ms * 1e-3))
                } else {
                    v.err("must be in (0, 2000] ms");
                    None
                }
            }),
        };
        let gaze = match t.table("gaze") {
            Some(g) => {
                let r = GazeRobust::from_table(&g);
                g.finish();
                r
            }
            None if t.get("gaze").is_some() => None,
            None => Some(d.gaze),
        };
        Some(Profile {
            gaze: gaze?,
            discrete: discrete?,
            continuous: continuous?,
            deliberate: deliberate?,
            v_ref: v_ref?,
            user_frame: user_frame?,
            max_zone_age: max_zone_age?,
        })
    }
}

/// `user_frame = { left = [..], forward = [..], up = [..] }`: base-frame unit vectors.
fn user_frame_table(t: &Table) -> Option<UserFrame> {
    let l = t.require("left").and_then(|v| v.f64_array::<3>());
    let f = t.require("forward").and_then(|v| v.f64_array::<3>());
    let u = t.require("up").and_then(|v| v.f64_array::<3>());
    Some(UserFrame {
        left: l?,
        forward: f?,
        up: u?,
    })
}

fn dwell(t: &Table, key: &str, default: DwellProfile) -> Option<DwellProfile> {
    let Some(d) = t.table(key) else {
        return if t.get(key).is_some() {
            None
        } else {
            Some(default)
        };
    };
    let mut p = default;
    let mut ok = true;
    if let Some(v) = d.get("dwell_ms") {
        match v.f64() {
            Some(ms) if ms > 0.0 && ms <= 10_000.0 => p.dwell = Duration::from_secs_f64(ms * 1e-3),
            Some(_) => {
                v.err("must be in (0, 10000] ms");
                ok = false;
            }
            None => ok = false,
        }
    }
    for (k, slot) in [("a_on", &mut p.a_on), ("a_off", &mut p.a_off)] {
        if let Some(v) = d.get(k) {
            match v.f64() {
                Some(x) => *slot = x,
                None => ok = false,
            }
        }
    }
    if ok {
        if let Err(e) = p.validate() {
            d.err(
                "a_off",
                format!("{e:?}: need 0 < a_on <= 1 and 0 <= a_off <= a_on"),
            );
            ok = false;
        }
    }
    d.finish();
    ok.then_some(p)
}

/// Check a custom user frame: unit axes, orthogonal, forward × left = up.
pub fn check_user_frame(f: &UserFrame) -> Result<(), String> {
    let l = Vector3::from(f.left);
    let fw = Vector3::from(f.forward);
    let u = Vector3::from(f.up);
    for (n, v) in [("left", l), ("forward", fw), ("up", u)] {
        if (v.norm() - 1.0).abs() > 1e-3 {
            return Err(format!("{n} is not a unit vector"));
        }
    }
    if l.dot(&fw).abs() > 1e-3 || l.dot(&u).abs() > 1e-3 || fw.dot(&u).abs() > 1e-3 {
        return Err("axes are not orthogonal".into());
    }
    if (fw.cross(&l) - u).norm() > 1e-3 {
        return Err("axes are not right-handed (forward × left must be up)".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_user_frames_are_valid() {
        check_user_frame(&UserFrame::FACING_ROBOT).unwrap();
        check_user_frame(&UserFrame::BESIDE_ROBOT).unwrap();
    }

    #[test]
    fn profile_toml_defaults_and_errors() {
        let p = Profile::from_toml_str("p.toml", "[profile]\n").unwrap();
        assert_eq!(p, Profile::default());
        let src = "[profile]\nv_ref = [0.1, 0.06, 0.9]\n[profile.continuous]\ndwell_ms = 300\na_on = 0.2\na_off = 0.4\n";
        let e = Profile::from_toml_str("p.toml", src)
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.toml:2:9: profile.v_ref: each speed"), "{e}");
        assert!(
            e.contains("p.toml:6:9: profile.continuous.a_off: OffAboveOn"),
            "{e}"
        );
        let src =
            "[profile]\nuser_frame = \"beside_robot\"\n[profile.continuous]\ndwell_ms = 300\n";
        let p = Profile::from_toml_str("p.toml", src).unwrap();
        assert_eq!(p.continuous.dwell, Duration::from_millis(300));
        assert_eq!(p.user_frame, UserFrame::BESIDE_ROBOT);
    }
}
