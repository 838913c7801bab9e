//! Fuzz the authors' button-map CSV importer: any text, no panic. A refusal names the file,
//! a line that exists and a field for every mistake; an accepted map holds only finite
//! poses and zones, within the model's fixed sizes, and survives the writer and a re-read.
#![no_main]

use dgui_interface::csv_layout::{parse, write};
use dgui_interface::{MarkerSpec, MAX_BUTTONS};
use libfuzzer_sys::fuzz_target;

const FILE: &str = "fuzz.csv";

fuzz_target!(|data: &[u8]| {
    // The loader reads files as UTF-8 (read_text refuses anything else), so only text can
    // reach the parser.
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let lines = src.lines().count().max(1);
    match parse(FILE, src, MarkerSpec::default()) {
        Err(errs) => {
            assert!(!errs.errors.is_empty(), "a refusal without a reason");
            for d in &errs.errors {
                assert_eq!(d.file.to_str(), Some(FILE), "{d}");
                let line = d.line.unwrap_or_else(|| panic!("no line: {d}"));
                assert!((1..=lines).contains(&line), "line {line} of {lines}: {d}");
                assert!(!d.field.is_empty(), "no field: {d}");
                assert!(!d.message.is_empty(), "no message: {d}");
            }
        }
        Ok(iface) => {
            assert!((1..=MAX_BUTTONS).contains(&iface.buttons.len()));
            for b in &iface.buttons {
                let z = &b.zone;
                assert!([z.x0, z.y0, z.x1, z.y1, b.size_m]
                    .iter()
                    .all(|v| v.is_finite()));
                assert!(b.size_m > 0.0, "{}: size {}", b.id, b.size_m);
                for p in &b.parents {
                    let t = &p.marker_t_button;
                    assert!(t.translation.vector.iter().all(|v| v.is_finite()), "{t:?}");
                    assert!(t.rotation.coords.iter().all(|v| v.is_finite()), "{t:?}");
                }
            }
            let again = parse("again.csv", &write(&iface), MarkerSpec::default())
                .unwrap_or_else(|e| panic!("the writer's own output is refused:\n{e}"));
            assert_eq!(again.buttons.len(), iface.buttons.len());
            for (a, b) in iface.buttons.iter().zip(&again.buttons) {
                assert_eq!(a.action, b.action);
                let ma: Vec<u32> = a.parents.iter().map(|p| p.marker).collect();
                let mb: Vec<u32> = b.parents.iter().map(|p| p.marker).collect();
                assert_eq!(ma, mb);
            }
        }
    }
});
