//! The authors' button-map CSV under hostile edits: whatever is done to a real map, the
//! importer never panics; a refusal names the file, a line of it and a field for every
//! mistake; an accepted map holds only finite poses. (The fuzz target `csv_layout` checks
//! the same over arbitrary bytes when a nightly toolchain is present.)

use dgui_interface::csv_layout::{parse, write};
use dgui_interface::{Interface, MarkerSpec, MAX_BUTTONS};
use proptest::prelude::*;

const OJOY: &str = include_str!("../../config/layouts/ojoy.csv");

fn check(src: &str) -> Result<Interface, String> {
    let lines = src.lines().count().max(1);
    match parse("map.csv", src, MarkerSpec::default()) {
        Err(errs) => {
            assert!(!errs.errors.is_empty());
            for d in &errs.errors {
                assert_eq!(d.file.to_str(), Some("map.csv"), "{d}");
                let line = d.line.unwrap_or_else(|| panic!("no line: {d}"));
                assert!((1..=lines).contains(&line), "line {line} of {lines}: {d}");
                assert!(!d.field.is_empty() && !d.message.is_empty(), "{d}");
            }
            Err(errs.to_string())
        }
        Ok(iface) => {
            assert!((1..=MAX_BUTTONS).contains(&iface.buttons.len()));
            for b in &iface.buttons {
                let z = &b.zone;
                assert!([z.x0, z.y0, z.x1, z.y1, b.size_m]
                    .iter()
                    .all(|v| v.is_finite()));
                for p in &b.parents {
                    let t = &p.marker_t_button;
                    assert!(t.translation.vector.iter().all(|v| v.is_finite()), "{t:?}");
                    assert!(t.rotation.coords.iter().all(|v| v.is_finite()), "{t:?}");
                }
            }
            let again = parse("again.csv", &write(&iface), MarkerSpec::default());
            assert!(
                again.is_ok(),
                "the writer's own output is refused: {again:?}"
            );
            Ok(iface)
        }
    }
}

/// Found by the fuzz target: "S1Y" and "S1Y_+1" are one action, so the map held two buttons
/// fighting over one axis, and the writer merged them into one.
#[test]
fn one_action_spelt_two_ways_is_refused_naming_both_lines() {
    let src = format!("{OJOY}S1Y,28,28,-28,-28,0,-60,0,0,1,0,0,0,0,\n");
    let n = src.lines().count();
    let e = check(&src).unwrap_err();
    assert!(
        e.contains(&format!(
            "map.csv:{n}:1: Button ID: 'S1Y' is the same action as 'S1Y_+1' on line 2"
        )),
        "{e}"
    );
}

#[test]
fn a_rotation_too_large_to_normalise_is_refused() {
    let src = format!("{OJOY}A,28,28,-28,-28,0,-60,0,0,1e300,1e300,0,0,0,\n");
    let e = check(&src).unwrap_err();
    assert!(
        e.contains("q1: rotation q1..q4 is too large to normalise"),
        "{e}"
    );
}

#[test]
fn the_shipped_map_is_accepted() {
    assert_eq!(check(OJOY).unwrap().buttons.len(), 6);
}

/// Cells a hostile or careless editor puts in a spreadsheet.
fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(String::new()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-1e308".to_string()),
        Just("1e309".to_string()),
        Just("0".to_string()),
        Just("4294967296".to_string()),
        Just("-1".to_string()),
        Just("S1Y".to_string()),
        Just("TL_+1".to_string()),
        Just("A".to_string()),
        Just("\u{2028}".to_string()),
        Just("\"28\"".to_string()),
        (-1e4f64..1e4).prop_map(|x| x.to_string()),
        "[ -~]{0,6}",
    ]
}

#[derive(Clone, Debug)]
enum Edit {
    Cell(usize, usize, String),
    DropLine(usize),
    DupLine(usize),
    DropColumn(usize, usize),
    AddColumn(usize, String),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (0..30usize, 0..16usize, cell()).prop_map(|(l, c, v)| Edit::Cell(l, c, v)),
        1 => (0..30usize).prop_map(Edit::DropLine),
        1 => (0..30usize).prop_map(Edit::DupLine),
        1 => (0..30usize, 0..16usize).prop_map(|(l, c)| Edit::DropColumn(l, c)),
        1 => (0..30usize, cell()).prop_map(|(l, v)| Edit::AddColumn(l, v)),
    ]
}

fn apply(src: &str, edits: &[Edit]) -> String {
    let mut rows: Vec<Vec<String>> = src
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    for e in edits {
        let n = rows.len().max(1);
        match e {
            Edit::Cell(l, c, v) => {
                if let Some(r) = rows.get_mut(l % n) {
                    let k = c % r.len().max(1);
                    if let Some(x) = r.get_mut(k) {
                        *x = v.clone();
                    }
                }
            }
            Edit::DropLine(l) if !rows.is_empty() => {
                rows.remove(l % n);
            }
            Edit::DupLine(l) if !rows.is_empty() => {
                let r = rows[l % n].clone();
                rows.insert(l % n, r);
            }
            Edit::DropColumn(l, c) => {
                if let Some(r) = rows.get_mut(l % n) {
                    if !r.is_empty() {
                        let k = c % r.len();
                        r.remove(k);
                    }
                }
            }
            Edit::AddColumn(l, v) => {
                if let Some(r) = rows.get_mut(l % n) {
                    r.push(v.clone());
                }
            }
            _ => {}
        }
    }
    rows.iter().map(|r| r.join(",") + "\n").collect()
}

proptest! {
    #[test]
    fn malformed_csv_never_panics_and_names_file_line_and_field(
        edits in proptest::collection::vec(edit(), 1..8)
    ) {
        let _ = check(&apply(OJOY, &edits));
    }
}
