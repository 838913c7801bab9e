//! `dgui print-layout`: the printed sheet is at true size. Markers are detected back from
//! the PNG (and the PDF rasterised by pdftoppm) and measured in pixels, the scale bar is
//! measured, SVG rect sizes are read back in mm, the PDF structure is checked.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use dgui::interface::{Interface, VisionConfig};
use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;
use opencv::{aruco, imgcodecs};

const DPI: f64 = 300.0;

fn layout() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/layouts/default.toml")
}

fn interface() -> Interface {
    VisionConfig::load(&layout()).unwrap().interface
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dgui-print-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> anyhow::Result<std::process::ExitCode> {
    use clap::Parser;
    let mut v = vec!["dgui", "print-layout"];
    v.extend(args.iter().copied());
    let cli = dgui::cli::Cli::try_parse_from(v)?;
    let dgui::cli::Command::PrintLayout(a) = cli.command else {
        unreachable!("parsed as print-layout")
    };
    dgui::cli::print_layout::main(a)
}

/// Pages written for `out` (one file, or stem-1.ext, stem-2.ext, …).
fn pages(out: &Path) -> Vec<PathBuf> {
    if out.exists() {
        return vec![out.to_path_buf()];
    }
    let stem = out.file_stem().unwrap().to_str().unwrap();
    let ext = out.extension().unwrap().to_str().unwrap();
    (1..)
        .map(|i| out.with_file_name(format!("{stem}-{i}.{ext}")))
        .take_while(|p| p.exists())
        .collect()
}

struct Found {
    side_px: f64,
    centre: [f64; 2],
    page: usize,
}

/// Plain OpenCV ArUco with sub-pixel corners; threshold windows up to a cell of a 300 dpi
/// marker so large black cells don't break up.
fn detect(img: &Mat, page: usize, out: &mut BTreeMap<u32, Found>) {
    let iface = interface();
    let dict = aruco::get_predefined_dictionary_i32(iface.markers.dictionary.opencv_id()).unwrap();
    let mut p = aruco::DetectorParameters::create().unwrap();
    p.set_adaptive_thresh_win_size_min(3);
    p.set_adaptive_thresh_win_size_max(93);
    p.set_adaptive_thresh_win_size_step(10);
    p.set_corner_refinement_method(aruco::CORNER_REFINE_SUBPIX);
    p.set_corner_refinement_win_size(9);
    let mut corners: Vector<Vector<Point2f>> = Vector::new();
    let mut ids: Vector<i32> = Vector::new();
    let mut rejected: Vector<Vector<Point2f>> = Vector::new();
    aruco::detect_markers(img, &dict, &mut corners, &mut ids, &p, &mut rejected).unwrap();
    for (c, id) in corners.iter().zip(ids.iter()) {
        let q: Vec<[f64; 2]> = c.iter().map(|p| [p.x as f64, p.y as f64]).collect();
        let side = (0..4).map(|i| dist(q[i], q[(i + 1) % 4])).sum::<f64>() / 4.0;
        let centre = [
            q.iter().map(|p| p[0]).sum::<f64>() / 4.0,
            q.iter().map(|p| p[1]).sum::<f64>() / 4.0,
        ];
        let prev = out.insert(
            id as u32,
            Found {
                side_px: side,
                centre,
                page,
            },
        );
        assert!(prev.is_none(), "marker {id} printed twice");
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Every marker of the layout is found, at its true side, and markers of one rigid group
/// are as far apart on paper as the layout puts them.
fn check_true_size(found: &BTreeMap<u32, Found>, dpi: f64, tol: f64) {
    let iface = interface();
    let px_per_mm = dpi / 25.4;
    assert_eq!(
        found.keys().copied().collect::<BTreeSet<_>>(),
        iface.marker_ids(),
        "printed marker ids"
    );
    let mut worst = 0.0f64;
    for (id, f) in found {
        let want = iface.markers.side_of(*id) * 1000.0 * px_per_mm;
        worst = worst.max((f.side_px - want).abs() / want);
        assert!(
            (f.side_px - want).abs() <= tol * want,
            "marker {id}: side {:.1} px, want {want:.1} px",
            f.side_px
        );
    }
    eprintln!("worst marker side error {:.3} %", 100.0 * worst);
    for g in iface.groups() {
        for (a, pa) in &g.markers {
            for (b, pb) in &g.markers {
                if a >= b {
                    continue;
                }
                let (fa, fb) = (&found[a], &found[b]);
                assert_eq!(fa.page, fb.page, "markers {a} and {b} share a rigid group");
                let want =
                    (pa.translation.vector - pb.translation.vector).norm() * 1000.0 * px_per_mm;
                let got = dist(fa.centre, fb.centre);
                assert!(
                    (got - want).abs() <= 0.005 * want + 2.0,
                    "markers {a}–{b}: {got:.1} px apart, want {want:.1} px"
                );
            }
        }
    }
}

/// The longest horizontal run of dark pixels on the page: the 100 mm scale bar (nothing
/// else on the sheet is that long and solid).
fn longest_dark_run(img: &Mat) -> usize {
    let mut best = 0;
    for r in 0..img.rows() {
        let row = img.at_row::<u8>(r).unwrap();
        let mut run = 0;
        for &v in row {
            run = if v < 128 { run + 1 } else { 0 };
            best = best.max(run);
        }
    }
    best
}

#[test]
fn png_markers_are_printed_at_their_true_side_with_a_100mm_scale_bar() {
    let d = scratch("png");
    let out = d.join("sheet.png");
    run(&[
        "--config",
        layout().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let files = pages(&out);
    assert!(!files.is_empty(), "no PNG written");
    let mut found = BTreeMap::new();
    for (i, f) in files.iter().enumerate() {
        let img = imgcodecs::imread(f.to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
        // A4 at 300 dpi, and the PNG says so (pHYs, pixels per metre).
        assert_eq!((img.cols(), img.rows()), (2480, 3508), "{}", f.display());
        let ppm = dgui::print::png::pixels_per_metre(&std::fs::read(f).unwrap());
        assert_eq!(ppm, Some((11811, 11811)), "{}", f.display());
        detect(&img, i, &mut found);
        let bar = longest_dark_run(&img) as f64;
        let want = 100.0 / 25.4 * DPI;
        eprintln!("{}: scale bar {bar} px, want {want:.1}", f.display());
        assert!(
            (bar - want).abs() <= 0.01 * want,
            "{}: scale bar {bar} px, want {want:.1} px",
            f.display()
        );
    }
    check_true_size(&found, DPI, 0.01);
}

#[test]
fn group_option_prints_only_the_plate_or_only_the_table_card() {
    let d = scratch("groups");
    for (group, want) in [("plate", vec![0u32, 1, 2, 3]), ("table", vec![10, 11])] {
        let out = d.join(format!("{group}.png"));
        run(&[
            "--config",
            layout().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--dpi",
            "200",
            "--group",
            group,
        ])
        .unwrap();
        let files = pages(&out);
        assert_eq!(files.len(), 1, "{group} fits one page");
        let img =
            imgcodecs::imread(files[0].to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
        let mut found = BTreeMap::new();
        detect(&img, 0, &mut found);
        assert_eq!(found.keys().copied().collect::<Vec<_>>(), want, "{group}");
    }
}

/// A marker group read back from SVG: id, data-side-mm, transform, rects (x, y, w, h).
type SvgMarker = (u32, f64, [f64; 6], Vec<[f64; 4]>);

fn svg_markers(svg: &str) -> Vec<SvgMarker> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let k = format!(" {name}=\"");
        let i = tag.find(&k)? + k.len();
        Some(tag[i..i + tag[i..].find('"')?].to_string())
    };
    let num = |tag: &str, name: &str| attr(tag, name).unwrap().parse::<f64>().unwrap();
    let mut out = vec![];
    let mut rest = svg;
    while let Some(i) = rest.find("<g class=\"marker\"") {
        let body = &rest[i..];
        let end = body.find("</g>").unwrap();
        let g = &body[..end];
        let head = &g[..g.find('>').unwrap()];
        let t = attr(head, "transform").unwrap();
        let v: Vec<f64> = t["matrix(".len()..t.len() - 1]
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        let rects = g
            .split("<rect ")
            .skip(1)
            .filter(|r| !r.starts_with("class=\"quiet-zone\""))
            .map(|r| {
                let r = format!(" {r}");
                [
                    num(&r, "x"),
                    num(&r, "y"),
                    num(&r, "width"),
                    num(&r, "height"),
                ]
            })
            .collect();
        out.push((
            attr(head, "data-id").unwrap().parse().unwrap(),
            num(head, "data-side-mm"),
            [v[0], v[1], v[2], v[3], v[4], v[5]],
            rects,
        ));
        rest = &body[end..];
    }
    out
}

#[test]
fn svg_marker_cells_are_rects_of_the_true_size_in_mm() {
    let d = scratch("svg");
    let out = d.join("sheet.svg");
    run(&[
        "--config",
        layout().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let iface = interface();
    let cells = iface.markers.dictionary.cells() as f64;
    let mut ids = BTreeSet::new();
    for f in pages(&out) {
        let svg = std::fs::read_to_string(&f).unwrap();
        assert!(svg.contains(r#"width="210mm" height="297mm" viewBox="0 0 210 297""#));
        // The scale bar: a 100 mm long black rect.
        assert!(svg.contains(r#"width="100" height="1.2"/>"#), "scale bar");
        for (id, side_attr, m, rects) in svg_markers(&svg) {
            ids.insert(id);
            let side = iface.markers.side_of(id) * 1000.0;
            assert!((side_attr - side).abs() < 1e-9, "marker {id} data-side-mm");
            // A rotation (possibly a quarter turn), never a scale.
            assert!(
                (m[0].hypot(m[1]) - 1.0).abs() < 1e-9,
                "marker {id} scaled: {m:?}"
            );
            assert!(
                (m[0] * m[3] - m[1] * m[2] - 1.0).abs() < 1e-9,
                "marker {id} mirrored"
            );
            let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            for [x, y, w, h] in &rects {
                assert!(
                    (h - side / cells).abs() < 1e-9,
                    "marker {id}: cell height {h}"
                );
                let k = w / (side / cells);
                assert!((k - k.round()).abs() < 1e-9, "marker {id}: run width {w}");
                x0 = x0.min(*x);
                y0 = y0.min(*y);
                x1 = x1.max(x + w);
                y1 = y1.max(y + h);
            }
            assert!((x1 - x0 - side).abs() < 1e-9 && (y1 - y0 - side).abs() < 1e-9);
            // The black border: first and last rows are single full-width runs.
            assert!(rects
                .iter()
                .any(|r| (r[2] - side).abs() < 1e-9 && (r[1] - y0).abs() < 1e-9));
        }
    }
    assert_eq!(ids, iface.marker_ids());
}

struct Pdf {
    bytes: Vec<u8>,
}

impl Pdf {
    fn text(&self) -> String {
        // One char per byte, so byte offsets from the xref index the string.
        (self.bytes.iter())
            .map(|&b| if b.is_ascii() { b as char } else { '?' })
            .collect()
    }
    /// Checks the cross-reference table: every entry points at its `N 0 obj`.
    fn check_xref(&self) -> usize {
        let t = self.text();
        assert!(t.starts_with("%PDF-1.4\n"), "header");
        assert!(t.trim_end().ends_with("%%EOF"));
        let sx = t.rfind("startxref\n").expect("startxref") + "startxref\n".len();
        let off: usize = t[sx..].lines().next().unwrap().trim().parse().unwrap();
        assert!(t[off..].starts_with("xref\n0 "), "startxref points at xref");
        let mut lines = t[off..].lines().skip(1);
        let n: usize = lines.next().unwrap()[2..].parse().unwrap();
        assert_eq!(lines.next().unwrap(), "0000000000 65535 f ");
        for obj in 1..n {
            let e = lines.next().unwrap();
            assert_eq!(e.len(), 19, "xref entries are 20 bytes with the newline");
            let o: usize = e[..10].parse().unwrap();
            assert!(
                t[o..].starts_with(&format!("{obj} 0 obj\n")),
                "xref entry {obj} points at its object"
            );
        }
        assert_eq!(lines.next().unwrap(), "trailer");
        assert!(t.contains(&format!("/Size {n} /Root 1 0 R")));
        n
    }
}

fn pdf_for(paper: &str, group: &str, dir: &Path) -> (PathBuf, Pdf) {
    let out = dir.join(format!("sheet-{paper}-{group}.pdf"));
    run(&[
        "--config",
        layout().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--paper",
        paper,
        "--group",
        group,
    ])
    .unwrap();
    let bytes = std::fs::read(&out).unwrap();
    (out, Pdf { bytes })
}

#[test]
fn pdf_is_well_formed_with_the_paper_as_media_box() {
    let d = scratch("pdf");
    // The 253 mm table card does not fit Letter with the scale bar: plate only there.
    for (paper, group, mb) in [
        ("a4", "all", "595.276 841.890"),
        ("letter", "plate", "612.000 792.000"),
    ] {
        let (_, pdf) = pdf_for(paper, group, &d);
        pdf.check_xref();
        let t = pdf.text();
        let pages = t.matches("/Type /Page ").count();
        assert!(pages >= 1);
        assert_eq!(
            t.matches(&format!("/MediaBox [0 0 {mb}]")).count(),
            pages,
            "{paper}"
        );
        assert!(t.contains(&format!("/Count {pages}")));
        // Each image stream decodes to Width × Height grey bytes.
        for (i, _) in t.match_indices("/Subtype /Image") {
            let dict = &t[i..i + t[i..].find(">>").unwrap()];
            let get = |k: &str| -> usize {
                let j = dict.find(k).unwrap() + k.len() + 1;
                dict[j..]
                    .split_whitespace()
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap()
            };
            let (w, h, len) = (get("/Width"), get("/Height"), get("/Length"));
            let s = i + t[i..].find("stream\n").unwrap() + "stream\n".len();
            let raw = dgui::print::pdf::run_length_decode(&pdf.bytes[s..s + len]).unwrap();
            assert_eq!(raw.len(), w * h);
            assert_eq!(&pdf.bytes[s + len..s + len + 10], b"\nendstream");
        }
    }
}

#[test]
fn pdf_rasterised_by_pdftoppm_has_the_markers_at_true_size() {
    if std::process::Command::new("pdftoppm")
        .arg("-v")
        .output()
        .is_err()
    {
        eprintln!("pdftoppm not installed (apt poppler-utils): skipping the rasterised check");
        return;
    }
    let d = scratch("pdftoppm");
    let (pdf, _) = pdf_for("a4", "all", &d);
    let prefix = d.join("page");
    let st = std::process::Command::new("pdftoppm")
        .args(["-r", "300", "-gray", "-png"])
        .arg(&pdf)
        .arg(&prefix)
        .status()
        .unwrap();
    assert!(st.success(), "pdftoppm failed");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_str().unwrap().starts_with("page"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    let mut found = BTreeMap::new();
    for (i, f) in files.iter().enumerate() {
        let img = imgcodecs::imread(f.to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
        // pdftoppm rounds the 2480.3 px page width up.
        assert!(
            (img.cols() - 2480).abs() <= 1 && (img.rows() - 3508).abs() <= 1,
            "A4 at 300 dpi: {}×{}",
            img.cols(),
            img.rows()
        );
        detect(&img, i, &mut found);
    }
    check_true_size(&found, DPI, 0.01);
}

#[test]
fn table_card_on_letter_fails_naming_the_group_and_sizes() {
    let d = scratch("letter");
    let err = run(&[
        "--config",
        layout().to_str().unwrap(),
        "--out",
        d.join("x.pdf").to_str().unwrap(),
        "--paper",
        "letter",
    ])
    .unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("marker 10") && msg.contains("does not fit"),
        "{msg}"
    );
    assert!(!d.join("x.pdf").exists());
}

#[test]
fn bad_config_path_is_an_error_naming_the_file() {
    let d = scratch("bad");
    let missing = d.join("no-such-layout.toml");
    let err = run(&[
        "--config",
        missing.to_str().unwrap(),
        "--out",
        d.join("x.png").to_str().unwrap(),
    ])
    .unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("no-such-layout.toml"), "{msg}");
    assert!(!d.join("x.png").exists());
}

#[test]
fn unknown_output_extension_is_refused() {
    let d = scratch("ext");
    let err = run(&[
        "--config",
        layout().to_str().unwrap(),
        "--out",
        d.join("x.jpg").to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{err:#}").contains(".png, .svg or .pdf"));
}

#[test]
fn group_larger_than_the_paper_fails_with_its_size() {
    let d = scratch("big");
    let cfg = d.join("wide.toml");
    std::fs::write(
        &cfg,
        r#"
[markers]
dictionary = "DICT_4X4_50"
side_mm = 40

[[button]]
id = "gripper_open"
joy = "A"
action = "gripper_open"
dwell = "discrete"
zone_mm = [28, 28, -28, -28]
size_mm = 36
parents = [
  { marker = 0, position_mm = [200, 0, 0] },
  { marker = 1, position_mm = [-200, 0, 0] },
]
"#,
    )
    .unwrap();
    let err = run(&[
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        d.join("x.png").to_str().unwrap(),
    ])
    .unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("marker 0") && msg.contains("does not fit"),
        "{msg}"
    );
}
