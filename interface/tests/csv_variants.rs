//! The authors' button maps as published (written here as fixtures of our own, after the
//! real files' shapes): symbol names and a repeated Joy column, a piano with numeric ids
//! and note names, a header ending in `X,`, one with `,,,`. Each loads with the expected
//! buttons, parents and zones; a broken number names its line and column; our TOML
//! exported to CSV reads back as the same model.

use dgui_interface::csv_layout::{parse, parse_with_warnings, write};
use dgui_interface::{ArucoDict, ButtonAction, DwellKind, Interface, MarkerSpec, Zone};
use dgui_rt::intent::{Action, JoyAxis, JoyButton};
use proptest::prelude::*;

fn fixture(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/fixtures/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

fn markers(d: ArucoDict) -> MarkerSpec {
    MarkerSpec {
        dictionary: d,
        side_m: 0.035,
        ..MarkerSpec::default()
    }
}

fn zone_mm(x0: f64, y0: f64, x1: f64, y1: f64) -> Zone {
    Zone {
        x0: x0 * 1e-3,
        y0: y0 * 1e-3,
        x1: x1 * 1e-3,
        y1: y1 * 1e-3,
    }
}

fn parents(i: &Interface, id: &str) -> Vec<u32> {
    i.button(id)
        .unwrap()
        .parents
        .iter()
        .map(|p| p.marker)
        .collect()
}

#[test]
fn robot_map_with_symbol_names_and_a_repeated_joy_column_loads() {
    let src = fixture("robot-symbols.csv");
    let (i, warnings) =
        parse_with_warnings("robot.csv", &src, markers(ArucoDict::D4x4_250)).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let ids: Vec<&str> = i.buttons.iter().map(|b| b.id.as_str()).collect();
    assert_eq!(ids, ["S1Y_+1", "S1Y_-1", "TL", "A", "B"]);
    let up = i.button("S1Y_+1").unwrap();
    assert_eq!(
        up.action,
        ButtonAction::Axis {
            axis: JoyAxis::S1Y,
            sign: 1.0
        }
    );
    assert_eq!(up.zone, zone_mm(30.0, 22.0, -22.0, -30.0));
    assert_eq!(up.label.as_deref(), Some("Robot Up"));
    assert_eq!(parents(&i, "S1Y_+1"), [0, 1]);
    // xp,yp,zp is the marker seen from the button: negated, the button in the marker frame.
    let t = up.parents[0].marker_t_button.translation.vector;
    assert!(
        (t - nalgebra::Vector3::new(0.060, 0.0, 0.0)).norm() < 1e-12,
        "{t}"
    );
    assert_eq!(parents(&i, "S1Y_-1"), [0, 1]);
    assert_eq!(i.button("TL").unwrap().label, None);
    assert_eq!(parents(&i, "B"), [120, 249]);
    assert_eq!(
        i.button("A").unwrap().action,
        ButtonAction::Button {
            button: JoyButton::A,
            action: Action::GripperOpen
        }
    );
    assert!(i.buttons.iter().all(|b| !b.action.is_event()));
}

#[test]
fn markers_beyond_the_dictionary_are_refused_naming_line_column_and_a_dictionary_that_holds_them() {
    let src = fixture("robot-symbols.csv");
    let e = parse("robot.csv", &src, markers(ArucoDict::D4x4_100))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("robot.csv:7:17: Parent ID: marker 120 is not in DICT_4X4_100 (ids 0..99); DICT_4X4_250 holds it"),
        "{e}"
    );
    assert!(e.contains("robot.csv:9:"), "{e}");
    let e = parse("robot.csv", &src, markers(ArucoDict::April16h5))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("marker 120 is not in DICT_APRILTAG_16h5 (ids 0..29)"),
        "{e}"
    );
}

#[test]
fn piano_map_with_numeric_ids_and_note_names_is_all_event_buttons() {
    let src = fixture("piano.csv");
    let i = parse("piano.csv", &src, markers(ArucoDict::D4x4_250)).unwrap();
    let keys: Vec<(&str, &str)> = i
        .buttons
        .iter()
        .map(|b| (b.id.as_str(), b.event.as_deref().unwrap()))
        .collect();
    assert_eq!(keys, [("-12", "C3"), ("-10", "D3"), ("-8", "E3")]);
    for b in &i.buttons {
        assert_eq!(b.action, ButtonAction::Event);
        assert_eq!(b.dwell, DwellKind::Discrete);
        assert_eq!(b.zone, zone_mm(10.0, 30.0, -10.0, -30.0));
    }
    assert_eq!(parents(&i, "-8"), [200, 201]);
    assert_eq!(i.button("-12").unwrap().label.as_deref(), Some("C3"));
}

#[test]
fn header_ending_in_x_loads_with_an_event_button_named_by_its_id() {
    let i = parse(
        "x.csv",
        &fixture("header-x.csv"),
        markers(ArucoDict::D4x4_50),
    )
    .unwrap();
    assert_eq!(i.buttons.len(), 3);
    let lamp = i.button("L").unwrap();
    assert_eq!(lamp.action, ButtonAction::Event);
    assert_eq!(lamp.event.as_deref(), Some("L"));
    assert_eq!(lamp.label.as_deref(), Some("Lamp"));
    assert_eq!(parents(&i, "L"), [7]);
}

#[test]
fn header_with_trailing_commas_loads_and_warns_once_about_unknown_values() {
    let (i, w) = parse_with_warnings(
        "commas.csv",
        &fixture("header-commas.csv"),
        markers(ArucoDict::D4x4_50),
    )
    .unwrap();
    assert_eq!(parents(&i, "TR"), [3, 2]);
    assert_eq!(i.button("X").unwrap().label.as_deref(), Some("Arm"));
    assert_eq!(i.button("X").unwrap().dwell, DwellKind::Deliberate);
    assert_eq!(i.button("Y").unwrap().label.as_deref(), Some("Pause"));
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(
        w[0].to_string(),
        "commas.csv:4:44: warning: extra: 3 value(s) after the label in 2 row(s) ignored (first: 'spare')"
    );
}

#[test]
fn a_broken_number_names_its_line_column_and_field() {
    let src =
        fixture("piano.csv").replace("-10,10,30,-10,-30,200,0,0,", "-10,10,30,-10,-30,200,0,2O,");
    let e = parse("piano.csv", &src, markers(ArucoDict::D4x4_250))
        .unwrap_err()
        .to_string();
    assert!(e.contains("piano.csv:3:25: yp: not a number: '2O'"), "{e}");
    let src = fixture("header-x.csv").replace("S1X_-1,28,28,-28", "S1X_-1,28,28,-2x8");
    let e = parse("x.csv", &src, markers(ArucoDict::D4x4_50))
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.csv:3:14: x1: not a number: '-2x8'"), "{e}");
}

/// Our TOML layout, with what the authors' format cannot say (free ids, actions, dwell,
/// sizes, labels with commas and quotes, latches, macros, events, rotations).
const RICH: &str = r#"
[markers]
dictionary = "DICT_APRILTAG_36h11"
side_mm = 44
[[button]]
id = "up"
joy = "S1Y_+1"
zone_mm = [30, 22, -22.5, -30.125]
size_mm = 36.3
latch = true
label = "Robot \"Up\", fast"
parents = [{ marker = 0, position_mm = [60.1, 0, 0.3] }, { marker = 300, position_mm = [-60, 0.07, 0], rotation_wxyz = [0.9, 0.1, -0.3, 0.2] }]
[[button]]
id = "open"
joy = "A"
action = "gripper_close"
dwell = "deliberate"
zone_mm = [28, 28, -28, -28]
parents = [{ marker = 12, position_mm = [0, -33.333, 0] }]
[[button]]
id = "drink"
joy = "RB"
action = "macro:drink"
zone_mm = [28, 28, -28, -28]
parents = [{ marker = 12, position_mm = [40, -33.333, 0] }]
[[button]]
id = "lamp"
action = "event:lamp"
label = "Lamp;kitchen=1\nsecond line"
zone_mm = [20, 20, -20, -20]
parents = [{ marker = 13, position_mm = [0, 0, 0] }]
[[button]]
id = "C3"
action = "event:note-C3"
dwell = "continuous"
zone_mm = [10, 30, -10, -30]
parents = [{ marker = 14, position_mm = [-20, 0, 0] }]
"#;

#[test]
fn toml_layout_exported_to_csv_reads_back_as_the_same_model() {
    let dir = std::env::temp_dir().join(format!("dgui-csv-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("rich.toml");
    std::fs::write(&p, RICH).unwrap();
    let a = dgui_interface::VisionConfig::load(&p).unwrap().interface;
    assert_eq!(a.buttons.len(), 5);
    assert_eq!(a.button("lamp").unwrap().event.as_deref(), Some("lamp"));
    let text = write(&a);
    let (b, w) = parse_with_warnings("rich.csv", &text, a.markers.clone()).unwrap();
    assert!(w.is_empty(), "{w:?}");
    assert_eq!(a, b, "\n{text}");
    // The authors' loader reads the first twelve fields: Joy names where we have them.
    let ids: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(ids, ["S1Y_+1", "S1Y_+1", "A", "RB", "lamp", "C3"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// (kind, zone, parents (marker, position, rotation), label).
type ButtonSpec = (u8, [f64; 4], Vec<(u32, [f64; 3], [f64; 4])>, String);

fn any_button() -> impl Strategy<Value = ButtonSpec> {
    (
        0u8..6,
        [0.5f64..80.0, 0.5f64..80.0, -80.0f64..-0.5, -80.0f64..-0.5],
        proptest::collection::vec(
            (
                0u32..1000,
                [-500.0f64..500.0, -500.0f64..500.0, -50.0f64..50.0],
                [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.1f64..1.0],
            ),
            1..4,
        ),
        "[ -~äü\n]{0,12}",
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Whatever our model holds, the CSV export reads back equal.
    #[test]
    fn any_interface_survives_export_and_import(
        specs in proptest::collection::vec(any_button(), 1..8)
    ) {
        let mut toml = String::from("[markers]\ndictionary = \"DICT_4X4_1000\"\n");
        for (k, (kind, z, ps, label)) in specs.iter().enumerate() {
            let (joy, action) = match kind {
                0 => ("joy = \"S1X_+1\"", ""),
                1 => ("joy = \"TL\"", ""),
                2 => ("joy = \"A\"", "action = \"pause\""),
                3 => ("joy = \"B\"", "action = \"macro:m1\""),
                _ => ("", "action = \"event:ev\""),
            };
            let mut seen = std::collections::BTreeSet::new();
            let parents: Vec<String> = ps.iter().filter(|p| seen.insert(p.0)).map(|(m, t, q)| format!(
                "{{ marker = {m}, position_mm = [{}, {}, {}], rotation_wxyz = [{}, {}, {}, {}] }}",
                t[0], t[1], t[2], q[3], q[0], q[1], q[2])).collect();
            toml.push_str(&format!(
                "[[button]]\nid = \"b{k}\"\n{joy}\n{action}\nlabel = {label:?}\nzone_mm = [{}, {}, {}, {}]\nparents = [{}]\n",
                z[0], z[1], z[2], z[3], parents.join(", ")));
        }
        // A layout of our own (each button its own id, one action per Joy input) through
        // the TOML reader first, so the model is one a user can have.
        let dir = std::env::temp_dir().join(format!("dgui-csv-prop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("l.toml");
        std::fs::write(&p, &toml).unwrap();
        let a = match dgui_interface::VisionConfig::load(&p) {
            Ok(c) => c.interface,
            Err(e) => panic!("{e}\n{toml}"),
        };
        let text = write(&a);
        let b = parse("l.csv", &text, a.markers.clone()).unwrap();
        prop_assert_eq!(a, b);
    }
}

#[test]
fn toml_event_buttons_take_a_name_and_no_joy_input_nor_latch() {
    let dir = std::env::temp_dir().join(format!("dgui-toml-ev-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("ev.toml");
    let one = |extra: &str| {
        std::fs::write(
            &p,
            format!(
                "[[button]]\nid = \"lamp\"\n{extra}\nzone_mm = [20, 20, -20, -20]\nparents = [{{ marker = 1, position_mm = [0, 0, 0] }}]\n"
            ),
        )
        .unwrap();
        dgui_interface::VisionConfig::load(&p).map(|c| c.interface)
    };
    let i = one("action = \"event:lamp\"").unwrap();
    let b = i.button("lamp").unwrap();
    assert_eq!(
        (b.action, b.dwell),
        (ButtonAction::Event, DwellKind::Discrete)
    );
    assert_eq!(b.event.as_deref(), Some("lamp"));
    let b = one("action = \"event:lamp\"\ndwell = \"deliberate\"").unwrap();
    assert_eq!(b.buttons[0].dwell, DwellKind::Deliberate);
    for (extra, want) in [
        ("action = \"event:lamp\"\njoy = \"A\"", "press no Joy input"),
        (
            "action = \"event:lamp\"\nlatch = true",
            "only motion buttons (Joy axes) latch",
        ),
        ("action = \"event:\"", "event: needs the event's name"),
        ("action = \"event:a b\"", "event: needs the event's name"),
    ] {
        let e = one(extra).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("ev.toml:"), "{extra}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
