//! Configuration problems, each pinned to `file:line:column: field`, so an integrator editing
//! `/etc/dgui/dgui.toml`, a layout or a user profile can jump straight to the mistake. One
//! type for every file the service reads, so the same mistake reads the same everywhere.

use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    Error,
    Warning,
}

/// What kind of mistake; lets tests and tools tell them apart without matching text.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Problem {
    Syntax,
    UnknownKey,
    MissingKey,
    WrongType,
    OutOfRange,
    Inconsistent,
    MissingFile,
    BadFile,
    Host,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub problem: Problem,
    pub file: PathBuf,
    /// 1-based; `None` when the field was not written (a default is involved).
    pub line: Option<usize>,
    pub column: Option<usize>,
    /// Dotted path, e.g. `profile.continuous.a_off`; empty for file-level problems.
    pub field: String,
    pub message: String,
}

impl Diagnostic {
    /// A problem known only to its line (a CSV row, a button found by line); `line` 0 is
    /// the whole file.
    pub fn at_line(
        problem: Problem,
        file: impl AsRef<Path>,
        line: usize,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Diagnostic {
            severity: Severity::Error,
            problem,
            file: file.as_ref().to_path_buf(),
            line: (line > 0).then_some(line),
            column: None,
            field: field.into(),
            message: message.into(),
        }
    }

    pub fn unreadable(file: impl AsRef<Path>, e: &std::io::Error) -> Self {
        Diagnostic::at_line(
            Problem::MissingFile,
            file,
            0,
            "",
            format!("cannot read: {e}"),
        )
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:", self.file.display())?;
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{l}:{c}:")?,
            (Some(l), None) => write!(f, "{l}:")?,
            _ => {}
        }
        if self.severity == Severity::Warning {
            write!(f, " warning:")?;
        }
        if self.field.is_empty() {
            write!(f, " {}", self.message)
        } else if self.line.is_none() && self.problem != Problem::MissingKey {
            write!(f, " {} (default): {}", self.field, self.message)
        } else {
            write!(f, " {}: {}", self.field, self.message)
        }
    }
}

/// Every error found in one pass (never just the first), so a caregiver fixes a file once,
/// not once per error. `file` names the file the pass started from, for the count line.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ConfigErrors {
    pub file: PathBuf,
    pub errors: Vec<Diagnostic>,
    pub warnings: Vec<Diagnostic>,
}

impl ConfigErrors {
    pub fn new(file: impl AsRef<Path>) -> Self {
        ConfigErrors {
            file: file.as_ref().to_path_buf(),
            ..ConfigErrors::default()
        }
    }
    pub fn one(d: Diagnostic) -> Self {
        ConfigErrors {
            file: d.file.clone(),
            errors: vec![d],
            warnings: Vec::new(),
        }
    }
    pub fn push(&mut self, d: Diagnostic) {
        self.errors.push(d);
    }
    pub fn extend(&mut self, other: ConfigErrors) {
        self.errors.extend(other.errors);
        self.warnings.extend(other.warnings);
    }
    pub fn is_empty(&self) -> bool {
        self.errors.is_empty()
    }
    pub fn len(&self) -> usize {
        self.errors.len()
    }
    pub fn iter(&self) -> impl Iterator<Item = &Diagnostic> {
        self.errors.iter()
    }
    /// `Ok(v)` when no error was recorded.
    pub fn into_result<T>(self, v: T) -> Result<T, ConfigErrors> {
        if self.errors.is_empty() {
            Ok(v)
        } else {
            Err(self)
        }
    }
    pub fn into_messages(self) -> Vec<String> {
        self.errors.iter().map(|e| e.to_string()).collect()
    }
    /// `file: N errors`, the last line of a report on a terminal.
    pub fn count_line(&self) -> String {
        let n = self.errors.len();
        format!(
            "{}: {n} error{}",
            self.file.display(),
            if n == 1 { "" } else { "s" }
        )
    }
}

/// One error a line, in file order.
impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigErrors {}

/// Byte offset → (line, column), both 1-based; columns count characters.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = &src[..floor_char_boundary(src, offset)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Collects diagnostics against one source text.
pub struct Sink<'a> {
    pub src: &'a str,
    pub file: PathBuf,
    pub list: Vec<Diagnostic>,
}

impl<'a> Sink<'a> {
    pub fn new(src: &'a str, file: impl AsRef<Path>) -> Self {
        Sink {
            src,
            file: file.as_ref().to_path_buf(),
            list: Vec::new(),
        }
    }

    pub fn has_errors(&self) -> bool {
        self.list.iter().any(|d| d.severity == Severity::Error)
    }

    /// Errors and warnings apart, each in file order (a default-valued field, with no
    /// line, last).
    pub fn into_errors(self) -> ConfigErrors {
        let (mut errors, mut warnings): (Vec<_>, Vec<_>) = self
            .list
            .into_iter()
            .partition(|d| d.severity == Severity::Error);
        let order = |d: &Diagnostic| (d.line.unwrap_or(usize::MAX), d.column.unwrap_or(0));
        errors.sort_by_key(order);
        warnings.sort_by_key(order);
        ConfigErrors {
            file: self.file,
            errors,
            warnings,
        }
    }

    pub fn push(
        &mut self,
        severity: Severity,
        problem: Problem,
        span: Option<std::ops::Range<usize>>,
        field: &str,
        message: String,
    ) {
        let (line, column) = match span {
            Some(s) => {
                let (l, c) = line_col(self.src, s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        self.list.push(Diagnostic {
            severity,
            problem,
            file: self.file.clone(),
            line,
            column,
            field: field.to_string(),
            message,
        });
    }

    pub fn error(
        &mut self,
        p: Problem,
        span: Option<std::ops::Range<usize>>,
        field: &str,
        m: String,
    ) {
        self.push(Severity::Error, p, span, field, m);
    }

    pub fn warn(
        &mut self,
        p: Problem,
        span: Option<std::ops::Range<usize>>,
        field: &str,
        m: String,
    ) {
        self.push(Severity::Warning, p, span, field, m);
    }
}

/// Largest configuration, layout, calibration or profile file read. Real ones are a few
/// kB; anything this large is a mistake (or an attack) and is refused before parsing, so a
/// huge file cannot balloon memory in the TOML parser.
pub const MAX_TEXT_FILE: u64 = 1024 * 1024;

/// `std::fs::read_to_string`, refusing files over [`MAX_TEXT_FILE`] before reading them
/// (and stopping at the limit should the file grow meanwhile).
pub fn read_text(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let too_big = |n: u64| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "{n} bytes is more than any configuration needs (at most {} KiB are read)",
                MAX_TEXT_FILE / 1024
            ),
        )
    };
    let len = f.metadata()?.len();
    if len > MAX_TEXT_FILE {
        return Err(too_big(len));
    }
    let mut s = String::new();
    f.take(MAX_TEXT_FILE + 1).read_to_string(&mut s)?;
    if s.len() as u64 > MAX_TEXT_FILE {
        return Err(too_big(s.len() as u64));
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        let s = "a = 1\n[x]\nb = é2\n";
        assert_eq!(line_col(s, 0), (1, 1));
        assert_eq!(line_col(s, 6), (2, 1));
        let i = s.find('2').unwrap();
        assert_eq!(line_col(s, i), (3, 6));
        assert_eq!(line_col(s, 10_000).0, 4);
    }
}
