//! `dgui replay --events dgui.toml RECORD`: the environment buttons' record replayed
//! through fresh gates built from the configuration; every decision must come out as
//! recorded (rate limits, mode settings, confirm passes).

use std::path::Path;
use std::process::ExitCode;

pub fn main(config: &Path, record: &Path, json: bool) -> anyhow::Result<ExitCode> {
    let loaded = crate::config::load(config).map_err(|e| anyhow::anyhow!("{e}"))?;
    let lines = crate::events::record::read(record)?;
    let bad = crate::events::record::replay(&loaded.config.events, &lines);
    if json {
        println!(
            "{}",
            serde_json::json!({"deliveries": lines.len(), "mismatches": bad.len(), "lines": bad})
        );
    } else {
        println!(
            "{}: {} deliveries replayed, {} mismatches",
            record.display(),
            lines.len(),
            bad.len()
        );
        if let Some(l) = bad.first() {
            println!("first mismatch at line {l}");
        }
    }
    Ok(if bad.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
