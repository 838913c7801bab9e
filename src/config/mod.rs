//! Whole-service configuration (`dgui.toml`): serde structs whose defaults are the paper's
//! parameters, read from a spanned TOML document so every mistake — syntax, unknown key,
//! wrong type, out-of-range value, inconsistent pair, missing file — is reported at once as
//! `file:line:column: field: message`, before anything connects.

pub mod diagnostic;
pub mod read_sections;
pub mod referenced_files;
pub mod rt_map;
pub mod sections;
pub mod spanned_reader;
pub mod summary;
pub mod unix_group;
pub mod validate;

use std::path::{Path, PathBuf};

pub use diagnostic::{ConfigErrors, Diagnostic, Problem, Severity};
pub use referenced_files::{validate_calibration, validate_layout, FileChecks};
pub use sections::*;

use diagnostic::Sink;
use spanned_reader::{Reader, Section, SpanMap};

/// A config that passed every check, with the warnings that did not stop it.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub config: Config,
    pub file: PathBuf,
    pub warnings: Vec<Diagnostic>,
}

pub fn load(path: &Path) -> Result<Loaded, ConfigErrors> {
    load_with(path, &FileChecks::default())
}

pub fn load_with(path: &Path, checks: &FileChecks) -> Result<Loaded, ConfigErrors> {
    let src = std::fs::read_to_string(path).map_err(|e| ConfigErrors {
        file: path.to_path_buf(),
        errors: vec![Diagnostic {
            severity: Severity::Error,
            problem: Problem::MissingFile,
            file: path.to_path_buf(),
            line: None,
            column: None,
            field: String::new(),
            message: format!("cannot read the configuration: {e}"),
        }],
        warnings: Vec::new(),
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_str(&src, path, &base, checks)
}

/// Parses and validates `src` as if read from `file`; relative paths resolve against `base`.
pub fn parse_str(
    src: &str,
    file: &Path,
    base: &Path,
    checks: &FileChecks,
) -> Result<Loaded, ConfigErrors> {
    let mut sink = Sink::new(src, file);
    let mut spans = SpanMap::new();
    let (doc, syntax) = toml::de::DeTable::parse_recoverable(src);
    for e in &syntax {
        sink.error(
            Problem::Syntax,
            e.span(),
            "",
            format!("TOML syntax: {}", e.message().trim()),
        );
    }
    let mut config = {
        let mut rd = Reader {
            sink: &mut sink,
            spans: &mut spans,
        };
        let mut root = Section::root(doc.get_ref());
        let c = read_sections::read_config(&mut root, &mut rd);
        root.finish(&mut rd);
        c
    };
    resolve_paths(&mut config, base);
    {
        let mut k = validate::Checker {
            sink: &mut sink,
            spans: &spans,
        };
        validate::check(&config, &mut k);
        referenced_files::check(&config, &mut k, checks);
    }
    let (mut errors, mut warnings): (Vec<_>, Vec<_>) = sink
        .list
        .into_iter()
        .partition(|d| d.severity == Severity::Error);
    let order = |d: &Diagnostic| (d.line.unwrap_or(usize::MAX), d.column.unwrap_or(0));
    errors.sort_by_key(order);
    warnings.sort_by_key(order);
    if errors.is_empty() {
        Ok(Loaded {
            config,
            file: file.to_path_buf(),
            warnings,
        })
    } else {
        Err(ConfigErrors {
            file: file.to_path_buf(),
            errors,
            warnings,
        })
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
}
