//! Whole-service configuration (`dgui.toml`): plain structs whose defaults are the paper's
//! parameters, read from a spanned TOML document so every mistake — syntax, unknown key,
//! wrong type, out-of-range value, inconsistent pair, missing file — is reported at once as
//! `file:line:column: field: message`, before anything connects.

pub mod events;
pub mod field_types;
pub mod read_sections;
pub mod referenced_files;
pub mod rt_map;
pub mod sections;
pub mod summary;
pub mod unix_group;
pub mod validate;
mod validate_arm;
pub mod web;

use std::path::{Path, PathBuf};

pub use crate::interface::diagnostic;
pub use diagnostic::{ConfigErrors, Diagnostic, Problem, Severity};
pub use read_sections::{Site, SITE_FIELDS};
pub use referenced_files::{validate_calibration, validate_layout, FileChecks};
pub use sections::*;

use crate::interface::tomlwalk::{Ctx, Table};

/// A config that passed every check, with the warnings that did not stop it.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub config: Config,
    pub file: PathBuf,
    pub warnings: Vec<Diagnostic>,
}

/// The service's file (`dgui run`, `check-config`, `dgui sim`): the robot's address and
/// the cage must be written in it.
pub fn load(path: &Path) -> Result<Loaded, ConfigErrors> {
    load_with(path, &FileChecks::default())
}

pub fn load_with(path: &Path, checks: &FileChecks) -> Result<Loaded, ConfigErrors> {
    load_for(path, checks, Site::Required)
}

/// For tools that only read the layout, camera and profile the service file names
/// (`inspect`, `print-layout`): a file whose site values are still to be filled in is
/// accepted, with the defaults. Never for anything that moves the arm.
pub fn load_for_layout_tools(path: &Path) -> Result<Loaded, ConfigErrors> {
    load_for(path, &FileChecks::default(), Site::MayDefault)
}

fn load_for(path: &Path, checks: &FileChecks, site: Site) -> Result<Loaded, ConfigErrors> {
    let src = crate::interface::diagnostic::read_text(path).map_err(|e| {
        ConfigErrors::one(Diagnostic::at_line(
            Problem::MissingFile,
            path,
            0,
            "",
            format!("cannot read the configuration: {e}"),
        ))
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_str(&src, path, &base, checks, site)
}

/// Parses and validates `src` as if read from `file`; relative paths resolve against `base`.
pub fn parse_str(
    src: &str,
    file: &Path,
    base: &Path,
    checks: &FileChecks,
    site: Site,
) -> Result<Loaded, ConfigErrors> {
    let ctx = Ctx::new(file, src);
    let doc = ctx.parse_recoverable();
    let mut config = {
        let root = Table::root(&ctx, &doc);
        let c = read_sections::read_config(&root, site);
        root.finish();
        c
    };
    let (mut sink, spans) = ctx.into_parts();
    resolve_paths(&mut config, base);
    {
        let mut k = validate::Checker {
            sink: &mut sink,
            spans: &spans,
        };
        validate::check(&config, &mut k);
        referenced_files::check(&config, &mut k, checks);
    }
    let errs = sink.into_errors();
    if errs.is_empty() {
        Ok(Loaded {
            config,
            file: file.to_path_buf(),
            warnings: errs.warnings,
        })
    } else {
        Err(errs)
    }
}

fn resolve_paths(c: &mut Config, base: &Path) {
    use referenced_files::resolve;
    c.camera.calibration = resolve(base, &c.camera.calibration);
    c.interface.layout = resolve(base, &c.interface.layout);
    if let Some(r) = &c.log.record {
        c.log.record = Some(resolve(base, r));
    }
    if let Some(d) = &c.users.dir {
        c.users.dir = Some(resolve(base, d));
    }
    if let Some(p) = &c.feedback.lights.command {
        c.feedback.lights.command = Some(resolve(base, p));
    }
    events::resolve_paths(&mut c.events, base);
    web::resolve_paths(&mut c.web, base);
}
