//! The whole interface: markers and buttons, however they were loaded, and the rigid
//! groups they form (markers tied together by buttons that name several of them).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use nalgebra::Isometry3;

use super::button::Button;
use super::diagnostic::{ConfigErrors, Diagnostic, Problem};
use super::marker::MarkerSpec;

/// Per-sample state is kept in fixed arrays of this size (no allocation per gaze sample).
pub const MAX_BUTTONS: usize = 32;
/// Parents one button may name.
pub const MAX_PARENTS: usize = 8;

#[derive(Clone, Debug, PartialEq)]
pub struct Interface {
    pub markers: MarkerSpec,
    pub buttons: Vec<Button>,
}

/// Markers (and the buttons on them) whose relative placement is fixed: e.g. the
/// end-effector plate, or a card on the table. Poses are relative to the anchor marker.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidGroup {
    pub anchor: u32,
    /// (marker id, anchor_T_marker), anchor first.
    pub markers: Vec<(u32, Isometry3<f64>)>,
    /// (button index, anchor_T_button).
    pub buttons: Vec<(usize, Isometry3<f64>)>,
}

impl Interface {
    /// Load by extension: `.csv` (the authors' button map, with default markers) or `.toml`.
    pub fn load(path: &Path) -> Result<Interface, ConfigErrors> {
        super::VisionConfig::load(path).map(|c| c.interface)
    }

    pub fn button_index(&self, id: &str) -> Option<usize> {
        self.buttons.iter().position(|b| b.id == id)
    }
    pub fn button(&self, id: &str) -> Option<&Button> {
        self.buttons.iter().find(|b| b.id == id)
    }

    /// Every marker some button names as a parent.
    pub fn marker_ids(&self) -> BTreeSet<u32> {
        self.buttons
            .iter()
            .flat_map(|b| b.parents.iter().map(|p| p.marker))
            .collect()
    }

    /// Shared checks for every input format; `line_of_button(i)` gives the line a button was
    /// defined on so errors point back into the file.
    pub(crate) fn check(
        &self,
        file: &str,
        line_of_button: &dyn Fn(usize) -> usize,
    ) -> ConfigErrors {
        let mut errs = ConfigErrors::new(file);
        if self.buttons.is_empty() {
            errs.push(Diagnostic::at_line(
                Problem::Inconsistent,
                file,
                1,
                "button",
                "no buttons defined",
            ));
        }
        if self.buttons.len() > MAX_BUTTONS {
            errs.push(Diagnostic::at_line(
                Problem::Inconsistent,
                file,
                line_of_button(MAX_BUTTONS),
                "button",
                format!(
                    "{} buttons; at most {MAX_BUTTONS} are supported",
                    self.buttons.len()
                ),
            ));
        }
        let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
        let n_ids = self.markers.dictionary.len();
        for (i, b) in self.buttons.iter().enumerate() {
            let line = line_of_button(i);
            if let Some(&j) = seen.get(b.id.as_str()) {
                errs.push(Diagnostic::at_line(
                    Problem::Inconsistent,
                    file,
                    line,
                    "id",
                    format!(
                        "button '{}' already defined at line {}",
                        b.id,
                        line_of_button(j)
                    ),
                ));
            } else {
                seen.insert(&b.id, i);
            }
            if b.parents.len() > MAX_PARENTS {
                errs.push(Diagnostic::at_line(
                    Problem::Inconsistent,
                    file,
                    line,
                    "parents",
                    format!(
                        "button '{}' has {} parents; at most {MAX_PARENTS}",
                        b.id,
                        b.parents.len()
                    ),
                ));
            }
            let mut parents = BTreeSet::new();
            for p in &b.parents {
                if p.marker >= n_ids {
                    errs.push(Diagnostic::at_line(
                        Problem::Inconsistent,
                        file,
                        line,
                        "marker",
                        format!(
                            "marker {} is not in {} (ids 0..{})",
                            p.marker,
                            self.markers.dictionary.name(),
                            n_ids - 1
                        ),
                    ));
                }
                if !parents.insert(p.marker) {
                    errs.push(Diagnostic::at_line(
                        Problem::Inconsistent,
                        file,
                        line,
                        "marker",
                        format!("button '{}' names marker {} twice", b.id, p.marker),
                    ));
                }
            }
            if b.zone.width() < 1e-3 || b.zone.height() < 1e-3 {
                errs.push(Diagnostic::at_line(
                    Problem::Inconsistent,
                    file,
                    line,
                    "zone",
                    format!("button '{}' has an empty zone", b.id),
                ));
            }
        }
        errs
    }

    /// Connected components of the marker–button graph, each placed relative to its
    /// lowest-numbered marker. A marker's placement is taken from the first button linking
    /// it (files from a careful measurement agree to a millimetre or so).
    pub fn groups(&self) -> Vec<RigidGroup> {
        let all = self.marker_ids();
        let mut placed: BTreeMap<u32, Isometry3<f64>> = BTreeMap::new();
        let mut groups = vec![];
        let mut button_done = vec![false; self.buttons.len()];
        for &anchor in &all {
            if placed.contains_key(&anchor) {
                continue;
            }
            let mut g = RigidGroup {
                anchor,
                markers: vec![(anchor, Isometry3::identity())],
                buttons: vec![],
            };
            placed.insert(anchor, Isometry3::identity());
            loop {
                let mut progress = false;
                for (bi, b) in self.buttons.iter().enumerate() {
                    if button_done[bi] {
                        continue;
                    }
                    let Some(link) = b
                        .parents
                        .iter()
                        .find(|p| g.markers.iter().any(|(m, _)| *m == p.marker))
                    else {
                        continue;
                    };
                    let a_t_m = g.markers.iter().find(|(m, _)| *m == link.marker).unwrap().1;
                    let a_t_b = a_t_m * link.marker_t_button;
                    g.buttons.push((bi, a_t_b));
                    button_done[bi] = true;
                    progress = true;
                    for p in &b.parents {
                        if let std::collections::btree_map::Entry::Vacant(e) =
                            placed.entry(p.marker)
                        {
                            let a_t_p = a_t_b * p.marker_t_button.inverse();
                            e.insert(a_t_p);
                            g.markers.push((p.marker, a_t_p));
                        }
                    }
                }
                if !progress {
                    break;
                }
            }
            groups.push(g);
        }
        groups
    }
}
