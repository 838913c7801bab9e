//! `dgui export-csv --config layout.toml --out map.csv [--layout-out map.toml]`: our layout
//! as the authors' button-map CSV. Their loader reads the first twelve fields; the extra
//! `dgui` column keeps what our TOML says beyond their format, so `dgui` reads the CSV back
//! as the same model. A CSV does not name its markers: `--layout-out` writes a TOML layout
//! naming the CSV with the `[markers]` table, the pair then loads as the original.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use serde_json::json;

use crate::interface::csv_layout;

#[derive(clap::Args, Debug)]
#[command(about = "Write a layout as the authors' button-map CSV (and back without loss)")]
pub struct Args {
    /// Layout (.toml, .csv or the service's dgui.toml).
    #[arg(long)]
    config: PathBuf,
    /// The CSV to write.
    #[arg(long)]
    out: PathBuf,
    /// Also write a TOML layout naming the CSV, with the markers' dictionary and sizes.
    #[arg(long)]
    layout_out: Option<PathBuf>,
    #[command(flatten)]
    markers: super::marker_args::MarkerArgs,
}

pub fn main(a: Args) -> Result<ExitCode> {
    let cfg = a.markers.load(&a.config)?;
    let iface = &cfg.interface;
    std::fs::write(&a.out, csv_layout::write(iface))
        .with_context(|| format!("writing {}", a.out.display()))?;
    if let Some(t) = &a.layout_out {
        let csv_name = relative(&a.out, t);
        let m = &iface.markers;
        let mut s = format!(
            "# Written by dgui export-csv from {}: the buttons are in the CSV.\nbuttons_csv = {:?}\n\n[markers]\ndictionary = {:?}\nside_mm = {}\n",
            a.config.display(),
            csv_name,
            m.dictionary.name(),
            m.side_m * 1e3
        );
        if !m.side_by_id.is_empty() {
            let o: Vec<String> = (m.side_by_id.iter())
                .map(|(id, side)| format!("{{ id = {id}, side_mm = {} }}", side * 1e3))
                .collect();
            let _ = writeln!(s, "override = [{}]", o.join(", "));
        }
        std::fs::write(t, s).with_context(|| format!("writing {}", t.display()))?;
    }
    let rows: usize = iface.buttons.iter().map(|b| b.parents.len()).sum();
    println!(
        "{}",
        json!({"out": a.out.display().to_string(), "buttons": iface.buttons.len(), "rows": rows,
               "events": iface.buttons.iter().filter(|b| b.action.is_event()).count(),
               "layout_out": a.layout_out.as_ref().map(|p| p.display().to_string())})
    );
    Ok(ExitCode::SUCCESS)
}

/// The CSV as the TOML layout will name it: beside it, by file name; elsewhere, absolute.
fn relative(csv: &std::path::Path, toml: &std::path::Path) -> String {
    let same_dir =
        csv.parent().map(|p| p.canonicalize().ok()) == toml.parent().map(|p| p.canonicalize().ok());
    match (same_dir, csv.file_name()) {
        (true, Some(n)) => n.to_string_lossy().into_owned(),
        _ => std::path::absolute(csv)
            .unwrap_or_else(|_| csv.to_path_buf())
            .display()
            .to_string(),
    }
}
