//! Our own layout format (TOML). Everything the CSV says, plus marker sizes, printed sizes,
//! labels, dwell kinds, actions for Joy buttons, and references to the camera and profile.
//!
//! ```toml
//! camera = "../camera/tobii-g2-1080p.toml"   # or an inline [camera] table
//! profile = "../profiles/default.toml"       # or an inline [profile] table
//! [markers]
//! dictionary = "DICT_4X4_50"
//! side_mm = 40
//! override = [{ id = 10, side_mm = 50 }]
//! [[button]]
//! id = "left"                 # free name; `joy` defaults to it
//! joy = "S1X_+1"              # Joy axis with sign, TL/TR, or a Joy button (A, B, …)
//! action = "gripper_open"     # Joy buttons only; default from the Joy button
//!                             # "event:lamp": an environment button (no `joy`), see below
//! dwell = "continuous"        # discrete | continuous | deliberate; default from the action
//! zone_mm = [28, 28, -28, -28]
//! size_mm = 36
//! parents = [{ marker = 0, position_mm = [0, -60, 0], rotation_wxyz = [1, 0, 0, 0] }]
//! ```
//! An event button (`action = "event:NAME"`) drives no Joy input: on its rising edge the
//! vision side names it in `GazeOutput::fired_events` for the event outputs; its dwell is
//! discrete unless `dwell` says otherwise, and it never moves the arm.
//!
//! `buttons_csv = "ojoy.csv"` takes the buttons from an authors' CSV instead (relative paths
//! are relative to this file).

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::button::{
    action_from_name, Button, ButtonAction, DwellKind, ParentLink, Zone, ACTION_NAMES,
};
use super::camera::CameraModel;
use super::diagnostic::{ConfigErrors, Diagnostic, Problem};
use super::layout::Interface;
use super::marker::{ArucoDict, MarkerSpec};
use super::profile::Profile;
use super::tomlwalk::{Ctx, Table};
use super::VisionConfig;
use dgui_rt::intent::Action;

const MM: f64 = 1e-3;

enum Ref<T> {
    Inline(T),
    File(PathBuf, usize),
}

pub fn parse(path: &Path, src: &str) -> Result<VisionConfig, ConfigErrors> {
    let file = path.display().to_string();
    let dir = path.parent().unwrap_or(Path::new("."));
    let ctx = Ctx::new(&file, src);
    let Some(doc) = ctx.parse() else {
        return Err(ctx.into_errors());
    };
    let root = Table::root(&ctx, &doc);

    let markers = match root.table("markers") {
        Some(t) => {
            let m = markers(&t);
            t.finish();
            m
        }
        None => Some(MarkerSpec::default()),
    };

    let camera = match root.get("camera") {
        None => Some(Ref::Inline(CameraModel::tobii_g2_1080p())),
        Some(v) => match v.str() {
            Some(p) => Some(Ref::File(dir.join(p), v.line())),
            None => v.table().and_then(|t| {
                let c = CameraModel::from_table(&t);
                t.finish();
                c.map(Ref::Inline)
            }),
        },
    };
    let profile = match root.get("profile") {
        None => Some(Ref::Inline(Profile::default())),
        Some(v) => match v.str() {
            Some(p) => Some(Ref::File(dir.join(p), v.line())),
            None => v.table().and_then(|t| {
                let p = Profile::from_table(&t);
                t.finish();
                p.map(Ref::Inline)
            }),
        },
    };

    let csv = root
        .get("buttons_csv")
        .and_then(|v| v.str().map(|p| (dir.join(p), v.line())));
    let tables = root.tables("button");
    let mut lines = vec![];
    let mut buttons = vec![];
    if csv.is_some() && !tables.is_empty() {
        root.err(
            "button",
            "give buttons either as [[button]] tables or by buttons_csv, not both",
        );
    }
    for t in &tables {
        lines.push(ctx.line(&t.span()));
        if let Some(b) = button(t) {
            buttons.push(b);
        }
    }
    for t in tables {
        t.finish();
    }
    root.finish();

    let had_errors = ctx.has_errors();
    let mut errs = ctx.into_errors();
    let mut warnings = vec![];
    let camera =
        camera.and_then(|c| resolve(c, &file, "camera", &mut errs, CameraModel::from_toml_file));
    let profile =
        profile.and_then(|p| resolve(p, &file, "profile", &mut errs, Profile::from_toml_file));
    let interface = match (markers, csv) {
        (None, _) => None,
        (Some(markers), Some((p, line))) => match crate::diagnostic::read_text(&p) {
            Ok(s) => {
                match super::csv_layout::parse_with_warnings(&p.display().to_string(), &s, markers)
                {
                    Ok((i, w)) => {
                        warnings = w;
                        Some(i)
                    }
                    Err(e) => {
                        errs.extend(e);
                        None
                    }
                }
            }
            Err(e) => {
                errs.push(Diagnostic::at_line(
                    Problem::MissingFile,
                    &file,
                    line,
                    "buttons_csv",
                    format!("{}: {e}", p.display()),
                ));
                None
            }
        },
        (Some(markers), None) => {
            let i = Interface { markers, buttons };
            if !had_errors {
                errs.extend(i.check(&file, &|k| lines.get(k).copied().unwrap_or(1)));
            }
            Some(i)
        }
    };
    match (interface, camera, profile) {
        (Some(interface), Some(camera), Some(profile)) if errs.is_empty() => Ok(VisionConfig {
            interface,
            camera,
            profile,
            source: path.to_path_buf(),
            warnings,
        }),
        _ => Err(errs),
    }
}

fn resolve<T>(
    r: Ref<T>,
    file: &str,
    field: &str,
    errs: &mut ConfigErrors,
    load: fn(&Path) -> Result<T, ConfigErrors>,
) -> Option<T> {
    match r {
        Ref::Inline(t) => Some(t),
        Ref::File(p, line) => match load(&p) {
            Ok(t) => Some(t),
            Err(e) => {
                // A missing file is reported where it is named; its contents' errors in place.
                for mut x in e.errors {
                    if x.line.is_none() {
                        x = Diagnostic::at_line(
                            x.problem,
                            file,
                            line,
                            field,
                            format!("{}: {}", p.display(), x.message),
                        );
                    }
                    errs.push(x);
                }
                None
            }
        },
    }
}

fn markers(t: &Table) -> Option<MarkerSpec> {
    let mut spec = MarkerSpec::default();
    let mut ok = true;
    if let Some(v) = t.get("dictionary") {
        match v.str().map(|s| (s, ArucoDict::from_name(s))) {
            Some((_, Some(d))) => spec.dictionary = d,
            Some((s, None)) => {
                v.err(format!(
                    "unknown dictionary '{s}' (e.g. DICT_4X4_50, DICT_5X5_100)"
                ));
                ok = false;
            }
            None => ok = false,
        }
    }
    match t.get("side_mm").map(|v| (v.f64(), v)) {
        Some((Some(s), _)) if s > 0.0 => spec.side_m = s * MM,
        Some((Some(_), v)) => {
            v.err("must be > 0");
            ok = false;
        }
        Some((None, _)) => ok = false,
        None => {}
    }
    for o in t.tables("override") {
        let id = o.int("id");
        let side = o.f64("side_mm");
        if let Some(s) = side.filter(|s| *s <= 0.0) {
            o.err("side_mm", format!("{s} must be > 0"));
            ok = false;
        } else if let (Some(id), Some(side)) = (id, side) {
            if id < 0 || id as u32 >= spec.dictionary.len() {
                o.err(
                    "id",
                    format!("marker {id} is not in {}", spec.dictionary.name()),
                );
                ok = false;
            } else {
                spec.side_by_id.insert(id as u32, side * MM);
            }
        } else {
            ok = false;
        }
        o.finish();
    }
    ok.then_some(spec)
}

fn button(t: &Table) -> Option<Button> {
    let id = t.str("id");
    let joy_v = t.get("joy");
    let event = event_action(t);
    if let Some(Some(_)) = &event {
        if let Some(v) = &joy_v {
            v.err("event buttons (action = \"event:NAME\") press no Joy input");
        }
    }
    let action = match (&joy_v, id) {
        _ if event.is_some() => event
            .as_ref()
            .and_then(|e| e.as_ref())
            .map(|_| ButtonAction::Event),
        (Some(v), _) => v
            .str()
            .and_then(|s| ButtonAction::from_joy_name(s).map_err(|m| v.err(m)).ok()),
        (None, Some(id)) => ButtonAction::from_joy_name(id)
            .map_err(|m| t.err("joy", format!("missing, and the id is no Joy name: {m}")))
            .ok(),
        (None, None) => None,
    };
    let mut macro_name = None;
    let action = match (action, t.get("action")) {
        (Some(ButtonAction::Button { button, .. }), Some(v)) => v.str().and_then(|s| {
            if let Some(m) = s.strip_prefix("macro:") {
                if m.is_empty() {
                    v.err("macro: needs the macro's name (macro:drink)");
                    return None;
                }
                macro_name = Some(m.to_string());
                // The number is the macro's place in the user's profile, set on load.
                return Some(ButtonAction::Button {
                    button,
                    action: Action::Macro(0),
                });
            }
            match action_from_name(s) {
                Some(a) => Some(ButtonAction::Button { button, action: a }),
                None => {
                    let names: Vec<&str> = ACTION_NAMES.iter().map(|(_, n)| *n).collect();
                    v.err(format!(
                        "unknown action '{s}' (one of {}, macro:NAME, event:NAME)",
                        names.join(", ")
                    ));
                    None
                }
            }
        }),
        (Some(ButtonAction::Axis { .. }), Some(v)) => {
            v.err("motion buttons (Joy axes) take no action");
            None
        }
        (Some(ButtonAction::Event), _) => Some(ButtonAction::Event),
        (a, _) => a,
    };
    let dwell = match t.get("dwell") {
        None => action.map(|a| a.default_dwell()),
        Some(v) => v.str().and_then(|s| {
            DwellKind::from_name(s).or_else(|| {
                v.err(format!(
                    "unknown dwell '{s}' (discrete, continuous, deliberate)"
                ));
                None
            })
        }),
    };
    let zone = t.require("zone_mm").and_then(|v| {
        let z = v.f64_array::<4>()?;
        let zone = Zone {
            x0: z[0] * MM,
            y0: z[1] * MM,
            x1: z[2] * MM,
            y1: z[3] * MM,
        };
        if zone.width() < 1e-3 || zone.height() < 1e-3 {
            v.err("zone is empty (x0 = x1 or y0 = y1)");
            return None;
        }
        Some(zone)
    });
    let size = match t.get("size_mm") {
        Some(v) => v.f64().and_then(|s| {
            if s > 0.0 {
                Some(s * MM)
            } else {
                v.err("must be > 0");
                None
            }
        }),
        None => {
            zone.map(|z| (z.width().min(z.height()) - 0.020).max(0.5 * z.width().min(z.height())))
        }
    };
    let label = t.opt_str("label").map(str::to_string);
    let mut parents = vec![];
    let mut parents_ok = true;
    match t.require("parents").and_then(|v| v.array().map(|a| (a, v))) {
        Some((items, v)) => {
            if items.is_empty() {
                v.err("a button needs at least one parent marker");
                parents_ok = false;
            }
            for item in items {
                match item.table().and_then(|p| {
                    let l = parent(&p);
                    p.finish();
                    l
                }) {
                    Some(l) => parents.push(l),
                    None => parents_ok = false,
                }
            }
        }
        None => parents_ok = false,
    }
    let (id, action, dwell, zone, size_m) = (id?, action?, dwell?, zone?, size?);
    let latch = match t.get("latch") {
        None => false,
        Some(v) => match (v.bool(), action) {
            (Some(true), ButtonAction::Button { .. } | ButtonAction::Event) => {
                v.err("only motion buttons (Joy axes) latch");
                return None;
            }
            (Some(b), _) => b,
            (None, _) => return None,
        },
    };
    parents_ok.then(|| Button {
        id: id.to_string(),
        action,
        dwell,
        zone,
        size_m,
        label,
        parents,
        latch,
        macro_name,
        event: event.flatten(),
    })
}

/// `action = "event:NAME"`: `None` when the action is something else (or absent),
/// `Some(None)` when it is a malformed event action (reported).
fn event_action(t: &Table) -> Option<Option<String>> {
    let v = t.get("action")?;
    let name = v.str()?.strip_prefix("event:")?;
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_alphanumeric() || "_-.#+/".contains(c));
    if !ok {
        v.err("event: needs the event's name, letters, digits and _-.#+/ only (event:lamp)");
        return Some(None);
    }
    Some(Some(name.to_string()))
}

fn parent(p: &Table) -> Option<ParentLink> {
    let marker = p.int("marker").and_then(|m| {
        if m < 0 {
            p.err("marker", "marker ids are >= 0");
            None
        } else {
            Some(m as u32)
        }
    });
    let pos = p.require("position_mm").and_then(|v| v.f64_array::<3>());
    let rot = match p.get("rotation_wxyz") {
        None => Some(UnitQuaternion::identity()),
        Some(v) => v.f64_array::<4>().and_then(|q| {
            let q = Quaternion::new(q[0], q[1], q[2], q[3]);
            if q.norm() < 1e-6 {
                v.err("rotation is zero");
                None
            } else {
                Some(UnitQuaternion::from_quaternion(q))
            }
        }),
    };
    let t = Translation3::from(Vector3::from(pos?) * MM);
    Some(ParentLink {
        marker: marker?,
        marker_t_button: Isometry3::from_parts(t, rot?),
    })
}
