//! Our layout written as the authors' button-map CSV (`dgui export-csv`): the first twelve
//! fields as their loader reads them, then `Idx`, the Joy name, the label, and a `dgui`
//! column with what our TOML says beyond their format, so reading the file back gives the
//! same model, bit for bit (markers are not in a CSV: the TOML naming it keeps them).

use super::button::{action_name, ButtonAction};
use super::csv_cells::{escape, quote};
use super::csv_layout::{DGUI_COLUMN, HEADER, MM};
use super::layout::Interface;
use dgui_rt::intent::Action;

pub fn write(iface: &Interface) -> String {
    let mut s = HEADER.join(",");
    s.push_str(&format!(",Idx,Joy,Label,{DGUI_COLUMN}\n"));
    for (bi, b) in iface.buttons.iter().enumerate() {
        let joy = b.action.joy_name();
        let id = if b.action.is_event() { &b.id } else { &joy };
        let mut extras = vec![format!("id={}", escape(&b.id))];
        match b.action {
            ButtonAction::Button {
                action: Action::Macro(_),
                ..
            } => extras.push(format!(
                "macro={}",
                escape(b.macro_name.as_deref().unwrap_or("macro"))
            )),
            ButtonAction::Button { action, .. } => {
                extras.push(format!("action={}", action_name(action)))
            }
            ButtonAction::Event => extras.push(format!(
                "event={}",
                escape(b.event.as_deref().unwrap_or(&b.id))
            )),
            ButtonAction::Axis { .. } => {}
        }
        extras.push(format!("dwell={}", b.dwell.name()));
        // A size computed from the zone may have no millimetre figure that reads back.
        extras.push(match mm_exact(b.size_m) {
            Some(v) => format!("size_mm={v}"),
            None => format!("size_m={}", b.size_m),
        });
        if b.latch {
            extras.push("latch=1".into());
        }
        if let Some(l) = &b.label {
            extras.push(format!("label={}", escape(l)));
        }
        let label = b.label.as_deref().map(printable).unwrap_or_default();
        for p in &b.parents {
            let t = p.marker_t_button.translation.vector;
            let q = p.marker_t_button.rotation.quaternion();
            let cells = [
                quote(&printable(id)),
                mm(b.zone.x0),
                mm(b.zone.y0),
                mm(b.zone.x1),
                mm(b.zone.y1),
                p.marker.to_string(),
                mm(-t.x),
                mm(-t.y),
                mm(-t.z),
                q.w.to_string(),
                q.i.to_string(),
                q.j.to_string(),
                q.k.to_string(),
                bi.to_string(),
                joy.clone(),
                quote(&label),
                extras.join(";"),
            ];
            s.push_str(&cells.join(","));
            s.push('\n');
        }
    }
    s
}

/// Control characters cannot sit in a CSV cell (the `dgui` column keeps the exact text).
fn printable(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// Metres as the shortest millimetre figure that reads back (× 1e-3) to the same bits.
fn mm(x: f64) -> String {
    mm_exact(x).unwrap_or_else(|| tidy(x / MM))
}

fn mm_exact(x: f64) -> Option<String> {
    let v = x / MM;
    for digits in 0..=17 {
        let c: f64 = format!("{v:.digits$}").parse().unwrap_or(v);
        if c * MM == x {
            return Some(tidy(c));
        }
    }
    // Division and multiplication may not invert: step to a neighbour that does.
    let mut lo = v;
    let mut hi = v;
    for _ in 0..8 {
        lo = lo.next_down();
        hi = hi.next_up();
        for c in [lo, hi] {
            if c * MM == x {
                return Some(tidy(c));
            }
        }
    }
    None
}

fn tidy(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x}")
    }
}
