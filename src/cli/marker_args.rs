//! `--dictionary` / `--marker-mm` for the layout tools: the authors' CSV does not say which
//! markers it was printed with, so a CSV given directly takes them from here (a TOML layout
//! says so itself, in `[markers]`).

use anyhow::{ensure, Result};

use crate::interface::{ArucoDict, MarkerSpec};

#[derive(clap::Args, Debug, Clone, Default)]
pub struct MarkerArgs {
    /// A CSV given directly: its marker dictionary (DICT_4X4_100, DICT_APRILTAG_36h11, …;
    /// default DICT_4X4_50).
    #[arg(long, value_parser = parse_dictionary)]
    pub dictionary: Option<ArucoDict>,
    /// A CSV given directly: the printed marker side in mm (default 40; the authors used 35
    /// and 44).
    #[arg(long)]
    pub marker_mm: Option<f64>,
}

fn parse_dictionary(s: &str) -> Result<ArucoDict, String> {
    ArucoDict::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = ArucoDict::names().collect();
        format!("unknown dictionary '{s}' (one of {})", names.join(", "))
    })
}

impl MarkerArgs {
    /// The marker spec for a CSV given directly, `None` when neither flag is set.
    pub fn spec(&self) -> Result<Option<MarkerSpec>> {
        if self.dictionary.is_none() && self.marker_mm.is_none() {
            return Ok(None);
        }
        let mut m = MarkerSpec::default();
        if let Some(d) = self.dictionary {
            m.dictionary = d;
        }
        if let Some(mm) = self.marker_mm {
            ensure!(
                mm.is_finite() && mm > 0.0,
                "--marker-mm {mm}: must be a size > 0"
            );
            m.side_m = mm * 1e-3;
        }
        Ok(Some(m))
    }

    pub fn load(&self, path: &std::path::Path) -> Result<crate::interface::VisionConfig> {
        let cfg = crate::exec::vision_input::load_with_markers(path, self.spec()?)?;
        for w in &cfg.warnings {
            eprintln!("{w}");
        }
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_make_a_marker_spec_only_when_given() {
        assert_eq!(MarkerArgs::default().spec().unwrap(), None);
        let a = MarkerArgs {
            dictionary: Some(ArucoDict::D4x4_100),
            marker_mm: Some(35.0),
        };
        let m = a.spec().unwrap().unwrap();
        assert_eq!((m.dictionary, m.side_m), (ArucoDict::D4x4_100, 0.035));
        assert!(parse_dictionary("DICT_9X9_1").is_err());
        assert!(MarkerArgs {
            marker_mm: Some(-1.0),
            ..MarkerArgs::default()
        }
        .spec()
        .is_err());
    }
}
