//! What goes on paper: each rigid group's markers, button symbols, dashed zones and
//! captions in the group's own frame (mm, y down like paper), built from the same artwork
//! the renderer uses ([`crate::render::art`]), then a page of placed groups.

use anyhow::{Context, Result};
use clap::ValueEnum;
use opencv::core::{Mat, MatTraitConst};
use opencv::imgproc;

use super::geom::{apply, flip_y, piece_to_anchor, Aff, Bounds};
use crate::interface::{ButtonAction, Interface};
use crate::render::art::{button_texture, marker_texture};

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Paper {
    A4,
    Letter,
}

impl Paper {
    /// Portrait width and height in millimetres.
    pub fn size_mm(self) -> [f64; 2] {
        match self {
            Paper::A4 => [210.0, 297.0],
            Paper::Letter => [215.9, 279.4],
        }
    }
}

/// Which rigid groups to print: the end-effector plate (groups with motion arrows), the
/// table cards (groups with only discrete buttons), or every group.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum GroupFilter {
    Plate,
    Table,
    All,
}

/// A marker to print: `to_page` maps its artwork (mm from its centre, y down) to the page.
#[derive(Clone, Debug)]
pub struct MarkerArt {
    pub id: u32,
    /// Side of the black square.
    pub side_mm: f64,
    /// Cells across the black square (data bits plus the black border).
    pub cells: usize,
    /// Row-major over `cells × cells`, true = black.
    pub black: Vec<bool>,
    /// Grey artwork including the white quiet zone (one cell each side).
    pub texture: Mat,
    pub to_page: Aff,
}

impl MarkerArt {
    /// Side including the quiet zone.
    pub fn outer_mm(&self) -> f64 {
        self.side_mm * (self.cells + 2) as f64 / self.cells as f64
    }
}

/// A button's printed symbol (grey artwork, square of `size_mm`).
#[derive(Clone, Debug)]
pub struct ButtonArt {
    pub name: String,
    pub size_mm: f64,
    pub texture: Mat,
    pub to_page: Aff,
}

/// Line work and text, in page mm.
#[derive(Clone, Debug, PartialEq)]
pub enum Mark {
    /// A filled black axis-aligned rectangle.
    Rect { x: f64, y: f64, w: f64, h: f64 },
    Line {
        a: [f64; 2],
        b: [f64; 2],
        width: f64,
    },
    /// Text centred at `at`, capital height `h`.
    Text { at: [f64; 2], h: f64, s: String },
}

impl Mark {
    pub fn mapped(&self, m: &Aff) -> Mark {
        match self {
            Mark::Rect { x, y, w, h } => {
                let a = apply(m, [*x, *y]);
                let b = apply(m, [x + w, y + h]);
                Mark::Rect {
                    x: a[0].min(b[0]),
                    y: a[1].min(b[1]),
                    w: (b[0] - a[0]).abs(),
                    h: (b[1] - a[1]).abs(),
                }
            }
            Mark::Line { a, b, width } => Mark::Line {
                a: apply(m, *a),
                b: apply(m, *b),
                width: *width,
            },
            Mark::Text { at, h, s } => Mark::Text {
                at: apply(m, *at),
                h: *h,
                s: s.clone(),
            },
        }
    }

    /// Rough extent (text as ~0.75 h per character wide).
    pub fn bounds(&self) -> Bounds {
        let mut b = Bounds::EMPTY;
        match self {
            Mark::Rect { x, y, w, h } => {
                b.add([*x, *y]);
                b.add([x + w, y + h]);
            }
            Mark::Line { a, b: e, .. } => {
                b.add(*a);
                b.add(*e);
            }
            Mark::Text { at, h, s } => {
                let hw = 0.75 * h * s.chars().count() as f64 / 2.0;
                b.add([at[0] - hw, at[1] - h]);
                b.add([at[0] + hw, at[1] + h]);
            }
        }
        b
    }
}

#[derive(Clone, Debug, Default)]
pub struct Page {
    pub markers: Vec<MarkerArt>,
    pub buttons: Vec<ButtonArt>,
    pub marks: Vec<Mark>,
}

#[derive(Clone, Debug)]
pub struct Sheet {
    pub paper_mm: [f64; 2],
    pub pages: Vec<Page>,
}

/// One rigid group in its own frame: the anchor marker's plane, mm, y down.
#[derive(Clone, Debug)]
pub struct GroupArt {
    pub anchor: u32,
    pub is_plate: bool,
    pub page: Page,
}

pub const CAPTION_MM: f64 = 2.2;
const ZONE_LINE_MM: f64 = 0.25;
const DASH_MM: f64 = 2.0;
const GAP_MM: f64 = 1.5;

impl GroupArt {
    pub fn bounds(&self, m: &Aff) -> Bounds {
        let p = self.placed(m);
        let mut b = Bounds::EMPTY;
        for k in &p.markers {
            b.union(&Bounds::of_square(&k.to_page, k.outer_mm()));
        }
        for k in &p.buttons {
            b.union(&Bounds::of_square(&k.to_page, k.size_mm));
        }
        for k in &p.marks {
            b.union(&k.bounds());
        }
        b
    }

    /// The group's pieces mapped onto a page by `m` (a rigid map: rotation + translation),
    /// captions set upright under each piece wherever it ends up.
    pub fn placed(&self, m: &Aff) -> Page {
        let mut p = Page {
            markers: (self.page.markers.iter())
                .map(|k| MarkerArt {
                    to_page: m * k.to_page,
                    ..k.clone()
                })
                .collect(),
            buttons: (self.page.buttons.iter())
                .map(|k| ButtonArt {
                    to_page: m * k.to_page,
                    ..k.clone()
                })
                .collect(),
            marks: self.page.marks.iter().map(|k| k.mapped(m)).collect(),
        };
        let below = |b: Bounds, s: String| Mark::Text {
            at: [
                (b.min[0] + b.max[0]) / 2.0,
                b.max[1] + GAP_MM + CAPTION_MM / 2.0,
            ],
            h: CAPTION_MM,
            s,
        };
        for k in &p.markers {
            let b = Bounds::of_square(&k.to_page, k.outer_mm());
            p.marks.push(below(
                b,
                format!("marker {}, {} mm", k.id, fmt_mm(k.side_mm)),
            ));
        }
        for k in &p.buttons {
            let b = Bounds::of_square(&k.to_page, k.size_mm);
            p.marks.push(below(b, k.name.clone()));
        }
        p
    }
}

fn gray(bgr: &Mat) -> Result<Mat> {
    let mut g = Mat::default();
    imgproc::cvt_color(bgr, &mut g, imgproc::COLOR_BGR2GRAY, 0)?;
    Ok(g)
}

/// The black/white cells of a marker, read back from OpenCV's artwork at cell centres.
fn cells_of(texture: &Mat, cells: usize) -> Result<Vec<bool>> {
    let n = cells + 2;
    let px = texture.cols() as f64 / n as f64;
    let mut out = Vec::with_capacity(cells * cells);
    for r in 0..cells {
        for c in 0..cells {
            let at = |i: usize| ((i as f64 + 1.5) * px) as i32;
            out.push(*texture.at_2d::<u8>(at(r), at(c))? < 128);
        }
    }
    Ok(out)
}

/// A dashed closed polygon.
fn dashed(poly: &[[f64; 2]], out: &mut Vec<Mark>) {
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        // A whole number of dash+gap periods per edge, so every corner is drawn.
        let n = ((len - DASH_MM) / (2.0 * DASH_MM)).round().max(0.0) as usize;
        let period = if n == 0 {
            len
        } else {
            (len - DASH_MM) / n as f64
        };
        let at = |s: f64| {
            [
                a[0] + (b[0] - a[0]) * s / len,
                a[1] + (b[1] - a[1]) * s / len,
            ]
        };
        for k in 0..=n {
            let s0 = k as f64 * period;
            out.push(Mark::Line {
                a: at(s0),
                b: at((s0 + DASH_MM).min(len)),
                width: ZONE_LINE_MM,
            });
        }
    }
}

/// Every rigid group of `iface` in its own frame.
pub fn groups(iface: &Interface) -> Result<Vec<GroupArt>> {
    let dict = iface.markers.dictionary;
    let mut out = vec![];
    for g in iface.groups() {
        let mut page = Page::default();
        // Group frame = anchor plane seen from the printed side, y flipped to point down.
        let to_group = flip_y();
        for &(id, pose) in &g.markers {
            let side_m = iface.markers.side_of(id);
            let (tex, _) = marker_texture(dict, id, side_m)?;
            let texture = gray(tex.image())?;
            let cells = dict.cells() as usize;
            let to_page = to_group
                * piece_to_anchor(&pose, &format!("marker {id}"))
                    .with_context(|| format!("group of marker {}", g.anchor))?;
            let m = MarkerArt {
                id,
                side_mm: side_m * 1000.0,
                cells,
                black: cells_of(&texture, cells)?,
                texture,
                to_page,
            };
            page.markers.push(m);
        }
        let mut is_plate = false;
        for &(bi, pose) in &g.buttons {
            let b = &iface.buttons[bi];
            is_plate |= matches!(b.action, ButtonAction::Axis { .. });
            let to_page = to_group
                * piece_to_anchor(&pose, &format!("button '{}'", b.id))
                    .with_context(|| format!("group of marker {}", g.anchor))?;
            // Zone corners are in the button frame (y up); the artwork frame is y down.
            let zone: Vec<[f64; 2]> = (b.zone.corners().iter())
                .map(|&[x, y]| apply(&(to_page * flip_y()), [x * 1000.0, y * 1000.0]))
                .collect();
            dashed(&zone, &mut page.marks);
            let size_mm = b.size_m * 1000.0;
            page.buttons.push(ButtonArt {
                name: b.id.clone(),
                size_mm,
                texture: gray(button_texture(b)?.image())?,
                to_page,
            });
        }
        out.push(GroupArt {
            anchor: g.anchor,
            is_plate,
            page,
        });
    }
    Ok(out)
}

pub fn fmt_mm(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The 100 mm scale bar with mm ticks, its left end at `origin` (the bar's top edge).
pub fn scale_bar(origin: [f64; 2], out: &mut Vec<Mark>) {
    let [x0, y0] = origin;
    out.push(Mark::Rect {
        x: x0,
        y: y0,
        w: 100.0,
        h: 1.2,
    });
    for i in 0..=100 {
        let len = match i {
            _ if i % 10 == 0 => 3.5,
            _ if i % 5 == 0 => 2.5,
            _ => 1.5,
        };
        let x = x0 + i as f64;
        // A hair above the bar, so the bar's own length reads true in a scan of its rows.
        out.push(Mark::Line {
            a: [x, y0 - 0.25 - len],
            b: [x, y0 - 0.25],
            width: 0.15,
        });
    }
    for (i, s) in [(0, "0"), (50, "50"), (100, "100 mm")] {
        out.push(Mark::Text {
            at: [x0 + i as f64, y0 + 1.2 + GAP_MM + CAPTION_MM / 2.0],
            h: CAPTION_MM,
            s: s.to_string(),
        });
    }
}
