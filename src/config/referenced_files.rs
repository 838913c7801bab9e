//! Files the config points at. Their loaders belong to the interface and vision modules;
//! the checks here are the seams they plug into (`FileChecks`), so `check-config` and
//! `dgui run` refuse a setup whose files are missing or unreadable before anything connects.

use std::path::{Path, PathBuf};

use super::diagnostic::Problem;
use super::sections::Config;
use super::validate::Checker;

/// Content checks for referenced files, called only once the file exists. Each returns
/// every problem it finds, as text (the caller pins them to the config field).
#[derive(Copy, Clone)]
pub struct FileChecks {
    pub layout: fn(&Path) -> Result<(), Vec<String>>,
    pub calibration: fn(&Path) -> Result<(), Vec<String>>,
}

impl Default for FileChecks {
    fn default() -> Self {
        // The real loaders: a layout or calibration that `dgui run` could not use is
        // refused by `check-config` too, with every mistake located.
        FileChecks {
            layout: crate::interface::validate_layout_file,
            calibration: crate::interface::validate_calibration_file,
        }
    }
}

/// The authors' button-map header (design §3); a trailing empty column may follow.
pub const AUTHORS_CSV_HEADER: &str = "Button ID,x0,y0,x1,y1,Parent ID,xp,yp,zp,q1,q2,q3,q4,Idx";

/// HOOK for the interface loader: replace the body with a call to the real loader
/// (e.g. `crate::interface::load(path).map(|_| ()).map_err(|e| e.into_messages())`), or pass
/// it in `FileChecks::layout`. Until then this checks what can be checked without it: the
/// format by extension, the CSV header the authors' loader expects, TOML syntax.
pub fn validate_layout(path: &Path) -> Result<(), Vec<String>> {
    let text = crate::interface::diagnostic::read_text(path)
        .map_err(|e| vec![format!("cannot read: {e}")])?;
    match path.extension().and_then(|e| e.to_str()) {
        Some("csv") => {
            let header = text
                .lines()
                .next()
                .unwrap_or("")
                .trim_end_matches(['\r', ',']);
            if header.trim() != AUTHORS_CSV_HEADER {
                return Err(vec![format!(
                    "CSV header is \"{header}\", expected \"{AUTHORS_CSV_HEADER}\""
                )]);
            }
            if text.lines().skip(1).all(|l| l.trim().is_empty()) {
                return Err(vec!["CSV has no button rows".into()]);
            }
            Ok(())
        }
        Some("toml") => toml::de::DeTable::parse(&text)
            .map(|_| ())
            .map_err(|e| vec![format!("not valid TOML: {}", e.message())]),
        _ => Err(vec![
            "layout must be a .csv (authors' button map) or .toml file".into(),
        ]),
    }
}

/// HOOK for the vision module's calibration loader (same contract as `validate_layout`).
pub fn validate_calibration(path: &Path) -> Result<(), Vec<String>> {
    let meta = std::fs::metadata(path).map_err(|e| vec![format!("cannot stat: {e}")])?;
    std::fs::File::open(path).map_err(|e| vec![format!("cannot read: {e}")])?;
    if meta.len() == 0 {
        return Err(vec!["file is empty".into()]);
    }
    Ok(())
}

/// `p` relative to the config file's directory.
pub fn resolve(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

pub fn check(c: &Config, k: &mut Checker<'_, '_>, checks: &FileChecks) {
    input_file(
        k,
        "camera.calibration",
        &c.camera.calibration,
        checks.calibration,
    );
    input_file(k, "interface.layout", &c.interface.layout, checks.layout);
    users(c, k);
    if let Some(dir) = &c.log.record {
        if dir.exists() {
            if !dir.is_dir() {
                k.error(
                    Problem::BadFile,
                    "log.record",
                    format!("{} is not a directory", dir.display()),
                );
            }
        } else if !dir
            .parent()
            .is_some_and(|p| p.as_os_str().is_empty() || p.is_dir())
        {
            k.error(
                Problem::MissingFile,
                "log.record",
                format!("neither {} nor its parent directory exists", dir.display()),
            );
        }
    }
}

fn input_file(
    k: &mut Checker<'_, '_>,
    field: &str,
    path: &Path,
    content: fn(&Path) -> Result<(), Vec<String>>,
) {
    if !path.exists() {
        k.error(
            Problem::MissingFile,
            field,
            format!("{} does not exist", path.display()),
        );
        return;
    }
    if !path.is_file() {
        k.error(
            Problem::BadFile,
            field,
            format!("{} is not a regular file", path.display()),
        );
        return;
    }
    if let Err(problems) = content(path) {
        for p in problems {
            k.error(Problem::BadFile, field, format!("{}: {p}", path.display()));
        }
    }
}

/// Every user profile must load (a switch to a broken one would be refused at the worst
/// moment), and the active one must exist.
fn users(c: &Config, k: &mut Checker<'_, '_>) {
    let Some(dir) = &c.users.dir else {
        if c.users.active.is_some() {
            k.error(
                Problem::Inconsistent,
                "users.active",
                "needs users.dir".into(),
            );
        }
        return;
    };
    let list = match crate::interface::user::list_users(dir) {
        Ok(l) => l,
        Err(e) => {
            k.error(
                Problem::MissingFile,
                "users.dir",
                format!("{}: {e}", dir.display()),
            );
            return;
        }
    };
    let cage = crate::config::rt_map::plan_cage(c);
    for (_, path) in &list {
        if let Err(errs) = crate::interface::user::UserProfile::from_file(path, &cage) {
            for m in errs.into_messages() {
                k.error(Problem::BadFile, "users.dir", m);
            }
        }
    }
    if let Some(a) = &c.users.active {
        if !list.iter().any(|(n, _)| n == a) {
            let names: Vec<&str> = list.iter().map(|(n, _)| n.as_str()).collect();
            k.error(
                Problem::Inconsistent,
                "users.active",
                format!(
                    "no profile {a}.toml in {} (have: {})",
                    dir.display(),
                    names.join(", ")
                ),
            );
        }
    }
}
