//! Configuration problems, each pinned to `file:line:column: field`, so an integrator editing
//! `/etc/dgui/dgui.toml` can jump straight to the mistake.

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
        } else if self.line.is_none() {
            write!(f, " {} (default): {}", self.field, self.message)
        } else {
            write!(f, " {}: {}", self.field, self.message)
        }
    }
}

/// Every error found in one file (never just the first).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigErrors {
    pub file: PathBuf,
    pub errors: Vec<Diagnostic>,
    pub warnings: Vec<Diagnostic>,
}

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.errors {
            writeln!(f, "{d}")?;
        }
        let n = self.errors.len();
        write!(
            f,
            "{}: {n} error{}",
            self.file.display(),
            if n == 1 { "" } else { "s" }
        )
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
    pub file: &'a Path,
    pub list: Vec<Diagnostic>,
}

impl<'a> Sink<'a> {
    pub fn new(src: &'a str, file: &'a Path) -> Self {
        Sink {
            src,
            file,
            list: Vec::new(),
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
            file: self.file.to_path_buf(),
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
