//! The authors' button-map CSV: one row per (button, parent marker) pair, as their published
//! files have it.
//!
//! Header `Button ID,x0,y0,x1,y1,Parent ID,xp,yp,zp,q1,q2,q3,q4,` then a 14th name, `Idx`
//! or `X` (or none), then any further names (usually empty: `,,,`). Millimetres.
//!
//! - `Button ID`: a Joy name (`S1Y_+1`, `TL`, `A`) is that Joy input; any other string
//!   (`-12`, `L`, `lamp`) is an **event button** (an environment device). Ids in the Joy
//!   axis syntax that name no axis or sign (`S1Q_+1`, `S1Y_+2`) are refused as typos.
//! - `x0..y1`: zone corners about the button centre, possibly asymmetric (`30,22,-22,-30`).
//! - `Parent ID`: the marker; it must exist in the dictionary (which the CSV does not say:
//!   the TOML layout naming the CSV, or `--dictionary`, does).
//! - `xp,yp,zp`: the marker seen from the button; negated, as the authors' loader does, it
//!   is the button in the marker frame.
//! - `q1..q4`: read as (w, x, y, z) of the button's rotation in the marker frame. Every
//!   published file has the identity `1,0,0,0`, which the authors' loader (it reads only the
//!   first twelve fields, negates q1..q3 and never uses q4) and ours agree on; a missing or
//!   empty `q4` is 0. A file not written by dgui with another rotation gets one warning.
//! - Column 14 (`Idx`/`X`): an index, the printed symbol's name (`UpCondensed`) or empty;
//!   not used (our artwork is drawn from the action).
//! - Further columns: a repeat of the Button ID (the Joy column) or empty is skipped; the
//!   first other value is the button's **label** (`Robot Up`, a piano key's `C3`); any more
//!   are ignored with one summary warning. A column headed `dgui` holds what our TOML says
//!   beyond the authors' format (`id=up;dwell=continuous;size_mm=36;…`, percent-escaped),
//!   so a layout exported by `dgui export-csv` reads back unchanged.
//!
//! An event button's event name is the row's note name when its label (or, lacking one,
//! column 14) is one (`C3`, `F#4`), else its Button ID; `dgui` `event=` overrides both.
//! Event buttons dwell discretely unless `dwell=` says otherwise.
//!
//! Strict where it matters: every number, parent id and zone must parse, or the error
//! names `file:line:column` and the field.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::button::{
    action_from_name, Button, ButtonAction, DwellKind, ParentLink, Zone, ACTION_NAMES,
};
use super::csv_cells::{is_note_name, split, unescape, Cell};
use super::diagnostic::{ConfigErrors, Diagnostic, Problem, Severity};
use super::layout::Interface;
use super::marker::{ArucoDict, MarkerSpec};
use dgui_rt::intent::Action;

pub use super::csv_write::write;

/// The columns every row has (q4 may be left empty).
pub const HEADER: [&str; 13] = [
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
];
/// Names the authors give the 14th column.
pub const INDEX_NAMES: [&str; 2] = ["Idx", "X"];
/// The column of dgui's own extras.
pub const DGUI_COLUMN: &str = "dgui";

pub(crate) const MM: f64 = 1e-3;

/// Parse a button map. Markers (dictionary, sizes) are not in the CSV: the caller says.
pub fn parse(file: &str, src: &str, markers: MarkerSpec) -> Result<Interface, ConfigErrors> {
    parse_with_warnings(file, src, markers).map(|(i, _)| i)
}

/// What one row says about its button beyond the parent link.
#[derive(Default)]
struct Extras {
    id: Option<String>,
    action: Option<Action>,
    macro_name: Option<String>,
    dwell: Option<DwellKind>,
    size_m: Option<f64>,
    latch: Option<bool>,
    event: Option<String>,
    label: Option<String>,
}

/// As [`parse`], with the warnings of an accepted file (unknown trailing values, rotations
/// the authors' loader would read differently), one per kind.
pub fn parse_with_warnings(
    file: &str,
    src: &str,
    markers: MarkerSpec,
) -> Result<(Interface, Vec<Diagnostic>), ConfigErrors> {
    let mut errs = ConfigErrors::new(file);
    let mut lines = src
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let Some((hline, header)) = lines.find(|(_, l)| !l.trim().is_empty()) else {
        return Err(ConfigErrors::one(Diagnostic::at_line(
            Problem::OutOfRange,
            file,
            1,
            "header",
            "empty file",
        )));
    };
    let cols = split(header);
    let dgui_col = match check_header(&cols) {
        Ok(c) => c,
        Err(col) => {
            return Err(ConfigErrors::one(at(
                file,
                hline,
                col,
                "header",
                format!(
                    "expected '{},' then Idx or X (further columns may follow), found '{}'",
                    HEADER.join(","),
                    header.trim()
                ),
            )))
        }
    };

    let mut buttons: Vec<Button> = vec![];
    let mut first_line: Vec<usize> = vec![];
    // Per button: its key (dgui id or Button ID) and whether a dgui id named it.
    let mut keys: Vec<(String, bool)> = vec![];
    let mut ignored: Vec<(usize, usize, String)> = vec![];
    let mut rotated: Vec<usize> = vec![];
    for (line, text) in lines {
        if text.trim().is_empty() {
            continue;
        }
        let f = split(text);
        if f.len() < 12 {
            errs.push(at(
                file,
                line,
                f.last().map_or(1, |c| c.col),
                "row",
                format!(
                    "expected at least 12 columns (Button ID … q3), found {}",
                    f.len()
                ),
            ));
            continue;
        }
        let before = errs.len();
        let num = |i: usize, errs: &mut ConfigErrors| -> f64 {
            match f.get(i) {
                None => 0.0,
                Some(c) if i == 12 && c.text.is_empty() => 0.0,
                Some(c) => match c.text.parse::<f64>() {
                    Ok(x) if x.is_finite() => x,
                    _ => {
                        errs.push(at(
                            file,
                            line,
                            c.col,
                            HEADER[i],
                            format!("not a number: '{}'", c.text),
                        ));
                        0.0
                    }
                },
            }
        };
        let zone = Zone {
            x0: num(1, &mut errs) * MM,
            y0: num(2, &mut errs) * MM,
            x1: num(3, &mut errs) * MM,
            y1: num(4, &mut errs) * MM,
        };
        let parent = parent_id(file, line, &f[5], &markers, &mut errs);
        let p = Vector3::new(num(6, &mut errs), num(7, &mut errs), num(8, &mut errs)) * MM;
        let q = Quaternion::new(
            num(9, &mut errs),
            num(10, &mut errs),
            num(11, &mut errs),
            num(12, &mut errs),
        );
        let mut ex = Extras::default();
        if let Some(c) = dgui_col.and_then(|k| f.get(k)) {
            dgui_extras(file, line, c, &mut ex, &mut errs);
        }
        // Trailing values: the Joy repeat and blanks skipped, the first other one the label.
        let id = f[0].text.clone();
        for (k, c) in f.iter().enumerate().skip(14) {
            if Some(k) == dgui_col || c.text.is_empty() || c.text == id {
                continue;
            }
            if ex.label.is_none() {
                ex.label = Some(c.text.clone());
            } else if ex.id.is_none() {
                ignored.push((line, c.col, c.text.clone()));
            }
        }
        let action = if ex.event.is_some() {
            Some(ButtonAction::Event)
        } else {
            match ButtonAction::from_csv_id(&id) {
                Ok(a) => Some(a.unwrap_or(ButtonAction::Event)),
                Err(m) => {
                    errs.push(at(file, line, f[0].col, HEADER[0], m));
                    None
                }
            }
        };
        if id.is_empty() && ex.id.is_none() {
            errs.push(at(file, line, 1, HEADER[0], "empty Button ID"));
        }
        if errs.len() == before && q.norm() < 1e-6 {
            errs.push(at(file, line, f[9].col, "q1", "rotation q1..q4 is zero"));
        }
        // Components near f64::MAX overflow the norm: normalising would give NaN poses.
        if errs.len() == before && !q.norm().is_finite() {
            errs.push(at(
                file,
                line,
                f[9].col,
                "q1",
                "rotation q1..q4 is too large to normalise",
            ));
        }
        let (Some(mut action), true) = (action, errs.len() == before) else {
            continue;
        };
        // A unit quaternion read back from our own export stays bit-identical.
        let rot = if (q.norm() - 1.0).abs() < 1e-12 {
            UnitQuaternion::new_unchecked(q)
        } else {
            UnitQuaternion::from_quaternion(q)
        };
        if dgui_col.is_none() && rot.angle() > 1e-9 {
            rotated.push(line);
        }
        let link = ParentLink {
            marker: parent,
            marker_t_button: Isometry3::from_parts(Translation3::from(-p), rot),
        };
        if let (ButtonAction::Button { button, .. }, Some(a)) = (action, ex.action) {
            action = ButtonAction::Button { button, action: a };
        }
        let key = ex.id.clone().unwrap_or_else(|| id.clone());
        let same_action = (ex.id.is_none() && !action.is_event())
            .then(|| {
                buttons
                    .iter()
                    .zip(&keys)
                    .position(|(b, (_, named))| !named && b.action == action)
            })
            .flatten();
        match (keys.iter().position(|(k, _)| *k == key), same_action) {
            (Some(bi), _) => {
                if buttons[bi].zone != zone {
                    errs.push(at(
                        file,
                        line,
                        f[1].col,
                        "x0",
                        format!("zone of '{key}' differs from line {}", first_line[bi]),
                    ));
                }
                buttons[bi].parents.push(link);
            }
            // The Button ID is the action, so a second spelling of one action ("S1Y" after
            // "S1Y_+1") is a typo, not a second button: two would fight over the axis, and
            // the writer, which spells each action one way, would merge them.
            (None, Some(bi)) => {
                errs.push(at(
                    file,
                    line,
                    f[0].col,
                    HEADER[0],
                    format!(
                        "'{id}' is the same action as '{}' on line {}: give every row of a button the same Button ID",
                        buttons[bi].id, first_line[bi]
                    ),
                ));
            }
            (None, None) => {
                let event = action.is_event().then(|| {
                    ex.event.clone().unwrap_or_else(|| {
                        let idx = f.get(13).map(|c| c.text.as_str());
                        match (ex.label.as_deref(), idx) {
                            (Some(l), _) if is_note_name(l) => l.to_string(),
                            (None, Some(n)) if is_note_name(n) => n.to_string(),
                            // An empty Button ID named by the `dgui` column's id: an
                            // event named "" could not be written back.
                            _ if id.is_empty() => key.clone(),
                            _ => id.clone(),
                        }
                    })
                });
                let side = zone.width().min(zone.height());
                buttons.push(Button {
                    id: key.clone(),
                    action,
                    dwell: ex.dwell.unwrap_or(action.default_dwell()),
                    zone,
                    // The CSV has no printed size: the paper's 36 mm button in a 56 mm zone
                    // means the symbol is the zone less 10 mm a side.
                    size_m: ex.size_m.unwrap_or((side - 0.020).max(0.5 * side)),
                    label: ex.label.clone(),
                    parents: vec![link],
                    latch: ex.latch.unwrap_or(false),
                    macro_name: ex.macro_name.clone(),
                    event,
                });
                first_line.push(line);
                keys.push((key, ex.id.is_some()));
            }
        }
    }
    let iface = Interface { markers, buttons };
    let more = iface.check(file, &|i| first_line.get(i).copied().unwrap_or(hline));
    errs.extend(more);
    let mut warnings = vec![];
    if let Some((line, col, text)) = ignored.first() {
        let rows: std::collections::BTreeSet<usize> = ignored.iter().map(|x| x.0).collect();
        warnings.push(warn(
            file,
            *line,
            *col,
            "extra",
            format!(
                "{} value(s) after the label in {} row(s) ignored (first: '{text}')",
                ignored.len(),
                rows.len()
            ),
        ));
    }
    if let Some(line) = rotated.first() {
        warnings.push(warn(
            file,
            *line,
            10,
            "q1",
            format!(
                "{} row(s) rotate the button: dgui reads q1..q4 as w,x,y,z, the authors' loader negates q1..q3 and ignores q4; check the zones with dgui inspect",
                rotated.len()
            ),
        ));
    }
    errs.into_result((iface, warnings))
}

/// `Some(column of dgui's extras)` when the header names one; `Err(column)` at a mismatch.
fn check_header(cols: &[Cell]) -> Result<Option<usize>, usize> {
    for (i, want) in HEADER.iter().enumerate() {
        match cols.get(i) {
            Some(c) if c.text.eq_ignore_ascii_case(want) => {}
            Some(c) => return Err(c.col),
            None => return Err(cols.last().map_or(1, |c| c.col)),
        }
    }
    if let Some(c) = cols.get(13) {
        let ok = c.text.is_empty() || INDEX_NAMES.iter().any(|n| c.text.eq_ignore_ascii_case(n));
        if !ok {
            return Err(c.col);
        }
    }
    Ok(cols
        .iter()
        .skip(14)
        .position(|c| c.text.eq_ignore_ascii_case(DGUI_COLUMN))
        .map(|k| k + 14))
}

fn parent_id(
    file: &str,
    line: usize,
    c: &Cell,
    markers: &MarkerSpec,
    errs: &mut ConfigErrors,
) -> u32 {
    let dict = markers.dictionary;
    match c.text.parse::<u32>() {
        Ok(p) if p < dict.len() => p,
        Ok(p) => {
            let hint = match bigger_dictionary(dict, p) {
                Some(d) => format!(
                    "; {} holds it: say so in the TOML layout naming this CSV ([markers] dictionary) or with --dictionary",
                    d.name()
                ),
                None => String::new(),
            };
            errs.push(at(
                file,
                line,
                c.col,
                HEADER[5],
                format!(
                    "marker {p} is not in {} (ids 0..{}){hint}",
                    dict.name(),
                    dict.len() - 1
                ),
            ));
            0
        }
        Err(_) => {
            errs.push(at(
                file,
                line,
                c.col,
                HEADER[5],
                format!("not a marker id: '{}'", c.text),
            ));
            0
        }
    }
}

/// The smallest dictionary of the same family (same bits) that holds `id`.
fn bigger_dictionary(d: ArucoDict, id: u32) -> Option<ArucoDict> {
    if d.is_apriltag() || d == ArucoDict::Original {
        return None;
    }
    ArucoDict::names()
        .filter_map(ArucoDict::from_name)
        .filter(|x| !x.is_apriltag() && *x != ArucoDict::Original)
        .find(|x| x.bits() == d.bits() && x.len() > id)
}

/// `key=value;…` from dgui's own column (strict: it is our format).
fn dgui_extras(file: &str, line: usize, c: &Cell, ex: &mut Extras, errs: &mut ConfigErrors) {
    for item in c.text.split(';').filter(|s| !s.trim().is_empty()) {
        let mut bad = |m: String| errs.push(at(file, line, c.col, DGUI_COLUMN, m));
        let Some((k, v)) = item.split_once('=') else {
            bad(format!("'{item}' is not key=value"));
            continue;
        };
        let v = match unescape(v) {
            Ok(v) => v,
            Err(m) => {
                bad(format!("{k}: {m}"));
                continue;
            }
        };
        match k.trim() {
            k @ ("id" | "event" | "macro") if v.is_empty() => {
                bad(format!("{k}: empty (a name is needed)"))
            }
            "id" => ex.id = Some(v),
            "label" => ex.label = Some(v),
            "event" => ex.event = Some(v),
            "macro" => {
                ex.macro_name = Some(v);
                ex.action = Some(Action::Macro(0));
            }
            "action" => match action_from_name(&v) {
                Some(a) => ex.action = Some(a),
                None => {
                    let names: Vec<&str> = ACTION_NAMES.iter().map(|(_, n)| *n).collect();
                    bad(format!(
                        "unknown action '{v}' (one of {})",
                        names.join(", ")
                    ))
                }
            },
            "dwell" => match DwellKind::from_name(&v) {
                Some(d) => ex.dwell = Some(d),
                None => bad(format!(
                    "unknown dwell '{v}' (discrete, continuous, deliberate)"
                )),
            },
            "size_mm" | "size_m" => match v.parse::<f64>() {
                Ok(s) if s.is_finite() && s > 0.0 => {
                    ex.size_m = Some(if k.trim() == "size_m" { s } else { s * MM })
                }
                _ => bad(format!("{}: not a size: '{v}'", k.trim())),
            },
            "latch" => match v.as_str() {
                "1" | "true" => ex.latch = Some(true),
                "0" | "false" => ex.latch = Some(false),
                _ => bad(format!("latch: expected 1 or 0, found '{v}'")),
            },
            other => bad(format!(
                "unknown key '{other}' (id, label, event, macro, action, dwell, size_mm, size_m, latch)"
            )),
        }
    }
}

fn at(file: &str, line: usize, col: usize, field: &str, message: impl Into<String>) -> Diagnostic {
    let mut d = Diagnostic::at_line(Problem::OutOfRange, file, line, field, message);
    d.column = Some(col.max(1));
    d
}

fn warn(file: &str, line: usize, col: usize, field: &str, message: String) -> Diagnostic {
    let mut d = at(file, line, col, field, message);
    d.severity = Severity::Warning;
    d
}
