//! The interface model loads the same from the authors' CSV and our TOML, and bad files say
//! where they are wrong.

use std::path::Path;

use dgui::interface::{csv_layout, ButtonAction, DwellKind, MarkerSpec, VisionConfig};
use dgui_rt::intent::{Action, JoyAxis};

fn root(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn csv_and_toml_fixtures_load_into_the_same_model() {
    let csv = VisionConfig::load(&root("config/layouts/ojoy.csv")).unwrap();
    let toml = VisionConfig::load(&root("config/layouts/default.toml")).unwrap();
    assert_eq!(csv.interface.buttons.len(), 6);
    assert_eq!(toml.interface.buttons.len(), 10);
    assert_eq!(csv.interface.markers, toml.interface.markers);
    assert_eq!(
        csv.camera, toml.camera,
        "the camera file holds the authors' calibration"
    );
    for b in &csv.interface.buttons {
        let t = toml
            .interface
            .buttons
            .iter()
            .find(|t| t.action == b.action)
            .unwrap_or_else(|| panic!("{} missing in the TOML", b.id));
        assert_eq!(t.zone, b.zone, "{}", b.id);
        assert_eq!(t.dwell, b.dwell);
        assert!((t.size_m - 0.036).abs() < 1e-9 && (b.size_m - 0.036).abs() < 1e-9);
        assert_eq!(t.parents.len(), b.parents.len());
        for (p, q) in t.parents.iter().zip(&b.parents) {
            assert_eq!(p.marker, q.marker);
            let d = (p.marker_t_button.translation.vector - q.marker_t_button.translation.vector)
                .norm();
            assert!(d < 1e-12, "{}: parent {} differs by {d} m", b.id, p.marker);
            assert!(
                p.marker_t_button
                    .rotation
                    .angle_to(&q.marker_t_button.rotation)
                    < 1e-12
            );
        }
    }
    let left = csv.interface.button("S1X_+1").unwrap();
    assert_eq!(
        left.action,
        ButtonAction::Axis {
            axis: JoyAxis::S1X,
            sign: 1.0
        }
    );
    // Marker 0 sits at (-60, 60) mm on the plate, the left arrow at (-60, 0): the button is
    // 60 mm below the marker in the marker's frame (the CSV stores the negation).
    let p0 = left.parents.iter().find(|p| p.marker == 0).unwrap();
    assert!(
        (p0.marker_t_button.translation.vector - nalgebra::Vector3::new(0.0, -0.060, 0.0)).norm()
            < 1e-12
    );
    let arm = toml.interface.button("arm").unwrap();
    assert_eq!(arm.dwell, DwellKind::Deliberate);
    assert!(matches!(
        arm.action,
        ButtonAction::Button {
            action: Action::Arm,
            ..
        }
    ));
    let pause = toml.interface.button("pause").unwrap();
    assert!(matches!(
        pause.action,
        ButtonAction::Button {
            action: Action::TogglePause,
            ..
        }
    ));
}

#[test]
fn csv_roundtrips_through_the_writer() {
    let a = VisionConfig::load(&root("config/layouts/ojoy.csv"))
        .unwrap()
        .interface;
    let text = csv_layout::write(&a);
    let b = csv_layout::parse("again.csv", &text, MarkerSpec::default()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn rigid_groups_recover_the_plate_and_the_table_card() {
    let i = VisionConfig::load(&root("config/layouts/default.toml"))
        .unwrap()
        .interface;
    let g = i.groups();
    assert_eq!(g.len(), 2);
    assert_eq!(g[0].anchor, 0);
    assert_eq!(g[0].markers.len(), 4);
    assert_eq!(g[0].buttons.len(), 6);
    assert_eq!(g[1].anchor, 10);
    assert_eq!(g[1].markers.len(), 2);
    // Marker 2 is 120 mm right and 120 mm down of marker 0.
    let m2 = g[0].markers.iter().find(|(m, _)| *m == 2).unwrap().1;
    assert!((m2.translation.vector - nalgebra::Vector3::new(0.12, -0.12, 0.0)).norm() < 1e-12);
}

/// Found by the fuzzer: an empty Button ID named only by the `dgui` column's `id=` was an
/// event with an empty name, which the writer wrote as `event=` and the reader refused.
#[test]
fn a_button_named_only_in_the_dgui_column_roundtrips_through_the_writer() {
    let text = "Button ID,x0,y0,x1,y1,Parent ID,xp,yp,zp,q1,q2,q3,q4,Idx,Joy,Label,dgui\n\
,28,28,-28,-28,3,-60,-120,0,1,0,0,0,0,S1Y_+1,,id=up;dwell=continuous;size_mm=36;label=ARM\n";
    let a = csv_layout::parse("named.csv", text, MarkerSpec::default()).unwrap();
    let b = csv_layout::parse("again.csv", &csv_layout::write(&a), MarkerSpec::default())
        .unwrap_or_else(|e| panic!("the writer's own output is refused:\n{e}"));
    assert_eq!(a, b);
    assert_eq!(b.buttons[0].event.as_deref(), Some("up"));
    // An empty name in the dgui column is refused by name, not as an unknown key.
    let e = csv_errors(
        "Button ID,x0,y0,x1,y1,Parent ID,xp,yp,zp,q1,q2,q3,q4,Idx,Joy,Label,dgui\n\
n1,28,28,-28,-28,3,-60,-120,0,1,0,0,0,0,,,event=\n",
    );
    assert!(
        e.contains("bad.csv:2:") && e.contains("event: empty"),
        "{e}"
    );
}

fn csv_errors(text: &str) -> String {
    csv_layout::parse("bad.csv", text, MarkerSpec::default())
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_csv_reports_file_line_and_field_for_each_mistake() {
    let text = "Button ID,x0,y0,x1,y1,Parent ID,xp,yp,zp,q1,q2,q3,q4,Idx,\n\
S1Y_+1,28,28,-28,-28,0,-60,0,0,1,0,0,0,0,\n\
S1Q_+1,28,28,-28,-28,0,-60,0,0,1,0,0,0,1,\n\
S1X_+1,28,abc,-28,-28,0,-60,0,0,1,0,0,0,2,\n\
S1X_-1,28,28,-28,-28,x7,-60,0,0,1,0,0,0,3,\n\
TL,28,28,-28,-28,0,-60,0,0\n\
TR,28,28,-28,-28,0,-60,0,0,0,0,0,0,5,\n\
S1Y_+1,20,20,-20,-20,1,60,0,0,1,0,0,0,0,\n\
A,28,28,-28,-28,77,-60,0,0,1,0,0,0,6,\n";
    let e = csv_errors(text);
    for want in [
        "bad.csv:3:1: Button ID: unknown Joy axis 'S1Q'",
        "bad.csv:4:11: y0: not a number: 'abc'",
        "bad.csv:5:22: Parent ID: not a marker id: 'x7'",
        "bad.csv:6:26: row: expected at least 12 columns (Button ID … q3), found 9",
        "bad.csv:7:28: q1: rotation q1..q4 is zero",
        "bad.csv:8:8: x0: zone of 'S1Y_+1' differs from line 2",
        "bad.csv:9:17: Parent ID: marker 77 is not in DICT_4X4_50",
    ] {
        assert!(e.contains(want), "missing «{want}» in:\n{e}");
    }
    assert_eq!(e.lines().count(), 7, "{e}");
    let e = csv_errors("Button,x0\nS1Y_+1,1\n");
    assert!(
        e.starts_with("bad.csv:1:1: header: expected 'Button ID,x0,"),
        "{e}"
    );
}

fn toml_errors(text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("dgui-vision-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.toml");
    std::fs::write(&p, text).unwrap();
    let e = VisionConfig::load(&p).unwrap_err().to_string();
    e.replace(&format!("{}/", dir.display()), "")
}

#[test]
fn bad_toml_reports_file_line_and_field_for_each_mistake() {
    let text = r#"camera = "nowhere.toml"
[markers]
dictionary = "DICT_9X9_50"
side_mm = -4

[[button]]
id = "left"
joy = "S1X_+2"
zone_mm = [28, 28, -28]
parents = [{ marker = 0, position_mm = [0, -60, 0] }]

[[button]]
id = "open"
joy = "A"
action = "gripper_opne"
dwell = "slow"
zone_mm = [28, 28, -28, -28]
colour = "red"
parents = [
  { marker = 10, position_mm = [68, 32] },
  { marker = "ten", position_mm = [68, 32, 0] },
]
"#;
    let e = toml_errors(text);
    for want in [
        "bad.toml:3:14: markers.dictionary: unknown dictionary 'DICT_9X9_50'",
        "bad.toml:4:11: markers.side_mm: must be > 0",
        "bad.toml:8:7: button[0].joy: axis sign must be +1 or -1",
        "bad.toml:9:11: button[0].zone_mm: expected an array of 4 numbers, found array of 3",
        "bad.toml:15:10: button[1].action: unknown action 'gripper_opne'",
        "bad.toml:16:9: button[1].dwell: unknown dwell 'slow'",
        "bad.toml:18:1: button[1].colour: unknown key 'colour' in [button[1]] (known: id,",
        "bad.toml:20:32: button[1].parents[0].position_mm: expected an array of 3 numbers, found array of 2",
        "bad.toml:21:14: button[1].parents[1].marker: expected an integer, found string \"ten\"",
        "bad.toml:1: camera: ",
    ] {
        assert!(e.contains(want), "missing «{want}» in:\n{e}");
    }
    let e = toml_errors("[[button]]\nid = \"x\"\nzone_mm = [1, 2, 3, 4\n");
    assert!(
        e.starts_with("bad.toml:3:22: zone_mm: TOML syntax: "),
        "{e}"
    );
}

#[test]
fn duplicate_ids_and_unknown_markers_point_at_the_button() {
    let text = r#"
[[button]]
id = "up"
joy = "S1Y_+1"
zone_mm = [28, 28, -28, -28]
parents = [{ marker = 0, position_mm = [0, 0, 0] }]

[[button]]
id = "up"
joy = "S1Y_-1"
zone_mm = [28, 28, -28, -28]
parents = [{ marker = 60, position_mm = [0, 0, 0] }]
"#;
    let e = toml_errors(text);
    assert!(
        e.contains("bad.toml:8: id: button 'up' already defined at line 2"),
        "{e}"
    );
    assert!(
        e.contains("bad.toml:8: marker: marker 60 is not in DICT_4X4_50"),
        "{e}"
    );
}

#[test]
fn service_hooks_load_parts_and_report_messages() {
    use dgui::interface::{validate_calibration_file, validate_layout_file, Profile};
    let csv = root("config/layouts/ojoy.csv");
    let cam = root("config/camera/tobii-g2-1080p.toml");
    let c = VisionConfig::from_parts(&csv, &cam, Profile::default()).unwrap();
    assert_eq!(c.camera.fx, 1103.5);
    assert!(validate_layout_file(&root("config/layouts/default.toml")).is_ok());
    assert!(validate_calibration_file(&cam).is_ok());
    let e = validate_calibration_file(&csv).unwrap_err();
    assert!(e[0].contains("ojoy.csv:1:"), "{e:?}");
    let e = VisionConfig::from_parts(
        &root("nowhere.csv"),
        &root("nowhere.toml"),
        Profile::default(),
    )
    .unwrap_err();
    assert_eq!(e.len(), 2, "both missing files reported: {e}");
}
