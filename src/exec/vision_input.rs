//! What the layout tools (`print-layout`, `inspect`, `render-test-frame`, `bench vision`)
//! accept as `--config`: a layout (TOML or the authors' CSV) or the service's own
//! `dgui.toml` — the file a user knows. Given the service config, a tool sees exactly what
//! the running service would: its layout and calibration, its `[profile]`, and the active
//! user's profile (dwell times, their own layout) when `[users] active` names one.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};

use crate::config;
use crate::interface::user::UserProfile;
use crate::interface::{MarkerSpec, VisionConfig};

/// Tables only a service config has at its top level (a layout has `marker`, `button`, …).
const SERVICE_TABLES: [&str; 6] = ["robot", "interface", "glasses", "camera", "safety", "cage"];

/// True when `src` parses as TOML whose top level has a service-only table.
pub fn looks_like_service_config(src: &str) -> bool {
    let Ok(doc) = src.parse::<toml::Table>() else {
        return false;
    };
    SERVICE_TABLES
        .iter()
        .any(|k| doc.get(*k).is_some_and(|v| v.is_table()))
}

pub fn load(path: &Path) -> Result<VisionConfig> {
    load_with_markers(path, None)
}

/// As [`load`]; `markers` (`--dictionary`, `--marker-mm`) apply to a CSV given directly
/// and are refused for a TOML, which names its own.
pub fn load_with_markers(path: &Path, markers: Option<MarkerSpec>) -> Result<VisionConfig> {
    let is_csv = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if markers.is_some() && !is_csv {
        bail!(
            "{}: --dictionary and --marker-mm apply to a button-map CSV given directly; a TOML layout says them in [markers]",
            path.display()
        );
    }
    if is_csv {
        return VisionConfig::load_with_markers(path, markers).map_err(|e| anyhow!("{e}"));
    }
    let is_toml = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let src = if is_toml {
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?
    } else {
        String::new()
    };
    if is_toml && looks_like_service_config(&src) {
        from_service_config(path)
    } else {
        VisionConfig::load(path).map_err(|e| anyhow!("{e}"))
    }
}

fn from_service_config(path: &Path) -> Result<VisionConfig> {
    let loaded = config::load_for_layout_tools(path).map_err(|e| anyhow!("{e}"))?;
    let cfg = &loaded.config;
    let base = super::vision_hook::vision_config(cfg)?;
    let user = match (&cfg.users.dir, &cfg.users.active) {
        (Some(dir), Some(name)) => {
            let p = dir.join(format!("{name}.toml"));
            let cage = crate::config::rt_map::plan_cage(cfg);
            Some(
                UserProfile::from_file(&p, &cage)
                    .map_err(|e| anyhow!("{}", e.into_messages().join("\n")))?,
            )
        }
        _ => None,
    };
    super::user_side::vision_config_for(cfg, user.as_ref(), &base).map_err(|e| anyhow!(e))
}
