//! `dgui print-layout --config FILE --out sheet.png|svg|pdf [--dpi 300] [--paper a4|letter]
//! [--group plate|table|all]`: the interface at true size for printing on cardstock.
//! Several pages are written as `sheet-1.png`, `sheet-2.png`, … (SVG likewise); a PDF
//! holds them all. Prints one JSON line per file written.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, ensure, Context, Result};
use serde_json::json;

use crate::print::sheet::{groups, GroupFilter, Paper, Sheet};
use crate::print::{pack, pdf, png, raster, svg};

#[derive(clap::Args, Debug)]
#[command(about = "Lay out the D-GUI interface at true size for printing")]
pub struct Args {
    /// Layout (.toml) or the authors' button map (.csv).
    #[arg(long)]
    config: PathBuf,
    /// Output file; its extension picks the format: .png, .svg or .pdf.
    #[arg(long)]
    out: PathBuf,
    /// Raster resolution for PNG and PDF.
    #[arg(long, default_value_t = 300.0)]
    dpi: f64,
    #[arg(long, value_enum, default_value_t = Paper::A4)]
    paper: Paper,
    #[arg(long, value_enum, default_value_t = GroupFilter::All)]
    group: GroupFilter,
    #[command(flatten)]
    markers: super::marker_args::MarkerArgs,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Format {
    Png,
    Svg,
    Pdf,
}

/// The sheet for a layout file: every selected group placed on pages of `paper`.
pub fn build(config: &Path, paper: Paper, filter: GroupFilter) -> Result<Sheet> {
    build_with(
        config,
        &super::marker_args::MarkerArgs::default(),
        paper,
        filter,
    )
}

/// As [`build`], a CSV given directly printed with `markers`' dictionary and size.
pub fn build_with(
    config: &Path,
    markers: &super::marker_args::MarkerArgs,
    paper: Paper,
    filter: GroupFilter,
) -> Result<Sheet> {
    let cfg = markers
        .load(config)
        .with_context(|| format!("cannot load layout {}", config.display()))?;
    let all =
        groups(&cfg.interface).with_context(|| format!("cannot lay out {}", config.display()))?;
    let chosen: Vec<_> = all
        .into_iter()
        .filter(|g| match filter {
            GroupFilter::All => true,
            GroupFilter::Plate => g.is_plate,
            GroupFilter::Table => !g.is_plate,
        })
        .collect();
    ensure!(
        !chosen.is_empty(),
        "{} has no {filter:?} group to print",
        config.display()
    );
    let name = config.file_name().map_or_else(
        || config.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    pack::pack(&chosen, paper.size_mm(), &format!("dgui {name}"))
}

/// File names for `n` pages: `out` itself for one, `stem-1.ext`, … for several.
pub fn page_paths(out: &Path, n: usize) -> Vec<PathBuf> {
    if n == 1 {
        return vec![out.to_path_buf()];
    }
    let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned());
    let ext = out.extension().map(|s| s.to_string_lossy().into_owned());
    (1..=n)
        .map(|i| {
            let name = format!(
                "{}-{i}.{}",
                stem.as_deref().unwrap_or("sheet"),
                ext.as_deref().unwrap_or("")
            );
            out.with_file_name(name)
        })
        .collect()
}

pub fn main(a: Args) -> Result<ExitCode> {
    let format = match a
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Format::Png,
        Some("svg") => Format::Svg,
        Some("pdf") => Format::Pdf,
        _ => bail!(
            "--out {}: the extension must be .png, .svg or .pdf",
            a.out.display()
        ),
    };
    ensure!(
        (50.0..=1200.0).contains(&a.dpi),
        "--dpi {}: use 50 to 1200",
        a.dpi
    );
    let sheet = build_with(&a.config, &a.markers, a.paper, a.group)?;
    let paper = sheet.paper_mm;
    let report = |path: &Path, page: usize| {
        println!(
            "{}",
            json!({"file": path.display().to_string(), "page": page,
                   "pages": sheet.pages.len(), "paper_mm": paper, "dpi": a.dpi})
        );
    };
    match format {
        Format::Png => {
            for (i, (p, path)) in sheet
                .pages
                .iter()
                .zip(page_paths(&a.out, sheet.pages.len()))
                .enumerate()
            {
                let img = raster::render(p, paper, a.dpi)?;
                std::fs::write(&path, png::encode(&img, a.dpi)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                report(&path, i + 1);
            }
        }
        Format::Svg => {
            for (i, (p, path)) in sheet
                .pages
                .iter()
                .zip(page_paths(&a.out, sheet.pages.len()))
                .enumerate()
            {
                std::fs::write(&path, svg::render(p, paper)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                report(&path, i + 1);
            }
        }
        Format::Pdf => {
            let imgs = (sheet.pages.iter())
                .map(|p| raster::render(p, paper, a.dpi))
                .collect::<Result<Vec<_>>>()?;
            std::fs::write(&a.out, pdf::write(&imgs, paper)?)
                .with_context(|| format!("writing {}", a.out.display()))?;
            report(&a.out, sheet.pages.len());
        }
    }
    Ok(ExitCode::SUCCESS)
}
