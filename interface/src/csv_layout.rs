//! The authors' button-map CSV: one row per (button, parent marker) pair.
//!
//! `Button ID,x0,y0,x1,y1,Parent ID,xp,yp,zp,q1,q2,q3,q4,Idx` (a trailing empty column may
//! follow), millimetres. `x0..y1` are zone corners about the button centre; `xp,yp,zp` is
//! the marker's position seen from the button — negated, as the authors' loader does, it is
//! the button's position in the marker frame; `q1..q4` (w, x, y, z) is the button's rotation
//! in the marker frame (the authors never use it: identity `1,0,0,0`). `Idx` is kept for
//! compatibility and not used.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::button::{Button, ButtonAction, ParentLink, Zone};
use super::diagnostic::{ConfigErrors, Diagnostic, Problem};
use super::layout::Interface;
use super::marker::MarkerSpec;

pub const HEADER: [&str; 14] = [
    "Button ID",
    "x0",
    "y0",
    "x1",
    "y1",
    "Parent ID",
    "xp",
    "yp",
    "zp",
    "q1",
    "q2",
    "q3",
    "q4",
    "Idx",
];

const MM: f64 = 1e-3;

/// Parse a button map. Markers (dictionary, sizes) are not in the CSV: the caller says.
pub fn parse(file: &str, src: &str, markers: MarkerSpec) -> Result<Interface, ConfigErrors> {
    let mut errs = ConfigErrors::new(file);
    let mut lines = src
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let header = lines.find(|(_, l)| !l.trim().is_empty());
    let Some((hline, header)) = header else {
        return Err(ConfigErrors::one(Diagnostic::at_line(
            Problem::OutOfRange,
            file,
            1,
            "header",
            "empty file",
        )));
    };
    let cols = split(header);
    if !columns_ok(&cols, |i, c| c == HEADER[i]) {
        return Err(ConfigErrors::one(Diagnostic::at_line(
            Problem::OutOfRange,
            file,
            hline,
            "header",
            format!(
                "expected '{}' (optionally a trailing ','), found '{}'",
                HEADER.join(","),
                header.trim()
            ),
        )));
    }

    let mut buttons: Vec<Button> = vec![];
    let mut first_line: Vec<usize> = vec![];
    for (line, text) in lines {
        if text.trim().is_empty() {
            continue;
        }
        let f = split(text);
        if !columns_ok(&f, |_, _| true) {
            errs.push(Diagnostic::at_line(
                Problem::OutOfRange,
                file,
                line,
                "row",
                format!("expected {} columns, found {}", HEADER.len(), f.len()),
            ));
            continue;
        }
        let before = errs.len();
        let num = |i: usize, errs: &mut ConfigErrors| -> f64 {
            match f[i].parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                _ => {
                    errs.push(Diagnostic::at_line(
                        Problem::OutOfRange,
                        file,
                        line,
                        HEADER[i],
                        format!("not a number: '{}'", f[i]),
                    ));
                    0.0
                }
            }
        };
        let id = f[0].to_string();
        let action = match ButtonAction::from_joy_name(&id) {
            Ok(a) => Some(a),
            Err(m) => {
                errs.push(Diagnostic::at_line(
                    Problem::OutOfRange,
                    file,
                    line,
                    HEADER[0],
                    m,
                ));
                None
            }
        };
        let zone = Zone {
            x0: num(1, &mut errs) * MM,
            y0: num(2, &mut errs) * MM,
            x1: num(3, &mut errs) * MM,
            y1: num(4, &mut errs) * MM,
        };
        let parent = match f[5].parse::<u32>() {
            Ok(p) => p,
            Err(_) => {
                errs.push(Diagnostic::at_line(
                    Problem::OutOfRange,
                    file,
                    line,
                    HEADER[5],
                    format!("not a marker id: '{}'", f[5]),
                ));
                0
            }
        };
        let p = Vector3::new(num(6, &mut errs), num(7, &mut errs), num(8, &mut errs)) * MM;
        let q = Quaternion::new(
            num(9, &mut errs),
            num(10, &mut errs),
            num(11, &mut errs),
            num(12, &mut errs),
        );
        if f[13].parse::<i64>().is_err() {
            errs.push(Diagnostic::at_line(
                Problem::OutOfRange,
                file,
                line,
                HEADER[13],
                format!("not an integer: '{}'", f[13]),
            ));
        }
        if errs.len() == before && q.norm() < 1e-6 {
            errs.push(Diagnostic::at_line(
                Problem::OutOfRange,
                file,
                line,
                "q1",
                "rotation q1..q4 is zero",
            ));
        }
        // Components near f64::MAX overflow the norm: normalising would give NaN poses.
        if errs.len() == before && !q.norm().is_finite() {
            errs.push(Diagnostic::at_line(
                Problem::OutOfRange,
                file,
                line,
                "q1",
                "rotation q1..q4 is too large to normalise",
            ));
        }
        if errs.len() > before {
            continue;
        }
        let rot = UnitQuaternion::from_quaternion(q);
        let link = ParentLink {
            marker: parent,
            marker_t_button: Isometry3::from_parts(Translation3::from(-p), rot),
        };
        let action = action.expect("checked above");
        let same_action = buttons.iter().position(|b| b.action == action);
        match (buttons.iter().position(|b| b.id == id), same_action) {
            (Some(bi), _) => {
                if buttons[bi].zone != zone {
                    errs.push(Diagnostic::at_line(
                        Problem::OutOfRange,
                        file,
                        line,
                        "x0",
                        format!("zone of '{id}' differs from line {}", first_line[bi]),
                    ));
                }
                buttons[bi].parents.push(link);
            }
            // The Button ID is the action, so a second spelling of one action ("S1Y" after
            // "S1Y_+1") is a typo, not a second button: two would fight over the axis, and
            // the writer, which spells each action one way, would merge them.
            (None, Some(bi)) => {
                errs.push(Diagnostic::at_line(
                    Problem::Inconsistent,
                    file,
                    line,
                    HEADER[0],
                    format!(
                        "'{id}' is the same action as '{}' on line {}: give every row of a button the same Button ID",
                        buttons[bi].id, first_line[bi]
                    ),
                ));
            }
            (None, None) => {
                buttons.push(Button {
                    id: id.clone(),
                    action,
                    dwell: action.default_dwell(),
                    zone,
                    // The CSV has no printed size: the paper's 36 mm button in a 56 mm zone
                    // means the symbol is the zone less 10 mm a side.
                    size_m: (zone.width().min(zone.height()) - 0.020)
                        .max(0.5 * zone.width().min(zone.height())),
                    label: None,
                    parents: vec![link],
                    latch: false,
                    macro_name: None,
                });
                first_line.push(line);
            }
        }
    }
    let iface = Interface { markers, buttons };
    let more = iface.check(file, &|i| first_line.get(i).copied().unwrap_or(hline));
    errs.extend(more);
    errs.into_result(iface)
}

fn split(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

/// 14 columns, or 15 with an empty last one.
fn columns_ok(cols: &[&str], each: impl Fn(usize, &str) -> bool) -> bool {
    let n = match cols.len() {
        14 => 14,
        15 if cols[14].is_empty() => 14,
        _ => return false,
    };
    cols[..n].iter().enumerate().all(|(i, c)| each(i, c))
}

/// Write an interface back as the authors' CSV (rotations as w,x,y,z).
pub fn write(iface: &Interface) -> String {
    let mut s = HEADER.join(",");
    s.push_str(",\n");
    for (bi, b) in iface.buttons.iter().enumerate() {
        for p in &b.parents {
            let t = -p.marker_t_button.translation.vector / MM;
            let q = p.marker_t_button.rotation.quaternion();
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},\n",
                b.action.joy_name(),
                fmt(b.zone.x0 / MM),
                fmt(b.zone.y0 / MM),
                fmt(b.zone.x1 / MM),
                fmt(b.zone.y1 / MM),
                p.marker,
                fmt(t.x),
                fmt(t.y),
                fmt(t.z),
                fmt(q.w),
                fmt(q.i),
                fmt(q.j),
                fmt(q.k),
                bi
            ));
        }
    }
    s
}

fn fmt(x: f64) -> String {
    let r = (x * 1e6).round() / 1e6;
    if r == 0.0 {
        "0".into()
    } else {
        format!("{r}")
    }
}
