//! The one typed walk over toml's spanned document tree, for dgui.toml, layouts,
//! calibrations and user profiles alike. serde's derive stops at the first error and loses
//! the other positions; this walk reports every mistake in a file at once as
//! `file:line:column: field: message`, a misspelt key with the key it most likely meant,
//! and keeps each value's span so later checks can point at the right place too.

use std::cell::RefCell;
use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;

use toml::de::{DeTable, DeValue};
use toml::Spanned;

use super::diagnostic::{line_col, ConfigErrors, Problem, Sink};
use super::toml_values::{describe, FieldError, FromToml};

/// Field path (`robot.collision.force_upper`) → span of its value in the source.
pub type SpanMap = HashMap<String, Range<usize>>;

/// The file being walked, the problems found so far and where each read value sits.
pub struct Ctx<'s> {
    src: &'s str,
    sink: RefCell<Sink<'s>>,
    spans: RefCell<SpanMap>,
}

impl<'s> Ctx<'s> {
    pub fn new(file: impl AsRef<Path>, src: &'s str) -> Self {
        Ctx {
            src,
            sink: RefCell::new(Sink::new(src, file)),
            spans: RefCell::new(SpanMap::new()),
        }
    }
    pub fn line(&self, span: &Range<usize>) -> usize {
        line_col(self.src, span.start).0
    }
    pub fn report(&self, problem: Problem, span: Option<Range<usize>>, field: &str, msg: String) {
        self.sink.borrow_mut().error(problem, span, field, msg);
    }
    /// A value the reader understood but cannot accept.
    pub fn err(&self, span: &Range<usize>, field: &str, msg: impl Into<String>) {
        self.report(Problem::OutOfRange, Some(span.clone()), field, msg.into());
    }
    pub fn has_errors(&self) -> bool {
        self.sink.borrow().has_errors()
    }
    pub fn into_errors(self) -> ConfigErrors {
        self.sink.into_inner().into_errors()
    }
    /// The sink (for checks that run after the walk) and the spans of every value read.
    pub fn into_parts(self) -> (Sink<'s>, SpanMap) {
        (self.sink.into_inner(), self.spans.into_inner())
    }

    /// The document as far as it parses, every syntax error reported.
    pub fn parse_recoverable(&self) -> Spanned<DeTable<'s>> {
        let (doc, syntax) = DeTable::parse_recoverable(self.src);
        for e in &syntax {
            let span = e.span();
            let field = span.as_ref().map_or("", |s| key_on_line(self.src, s.start));
            self.report(
                Problem::Syntax,
                span,
                field,
                format!("TOML syntax: {}", e.message().trim()),
            );
        }
        doc
    }

    /// The document, or `None` after a syntax error (a half-read layout is not walked, so
    /// its missing parts are not reported on top).
    pub fn parse(&self) -> Option<Spanned<DeTable<'s>>> {
        let doc = self.parse_recoverable();
        (!self.has_errors()).then_some(doc)
    }
}

/// The key on the line holding `offset`: toml reports syntax errors without a path.
fn key_on_line(src: &str, offset: usize) -> &str {
    let start = src[..offset.min(src.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let line = src[start..].lines().next().unwrap_or("");
    match line.split_once('=') {
        Some((k, _)) => k.trim(),
        None => "",
    }
}

/// A table in the document with its field path. Tracks which keys were asked for, so that
/// leftovers are reported as unknown (a misspelt key must not be silently ignored). An
/// absent table reads as empty: every field keeps its default.
pub struct Table<'c, 's> {
    ctx: &'c Ctx<'s>,
    table: Option<&'c DeTable<'s>>,
    span: Option<Range<usize>>,
    path: String,
    known: RefCell<Vec<String>>,
}

pub struct Value<'c, 's> {
    ctx: &'c Ctx<'s>,
    value: &'c Spanned<DeValue<'s>>,
    pub path: String,
}

impl<'c, 's> Table<'c, 's> {
    pub fn root(ctx: &'c Ctx<'s>, doc: &'c Spanned<DeTable<'s>>) -> Self {
        Table::new(ctx, Some(doc.get_ref()), Some(doc.span()), String::new())
    }

    fn new(
        ctx: &'c Ctx<'s>,
        table: Option<&'c DeTable<'s>>,
        span: Option<Range<usize>>,
        path: String,
    ) -> Self {
        Table {
            ctx,
            table,
            span,
            path,
            known: RefCell::new(Vec::new()),
        }
    }

    pub fn span(&self) -> Range<usize> {
        self.span.clone().unwrap_or(0..0)
    }

    fn child_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    pub fn get(&self, key: &str) -> Option<Value<'c, 's>> {
        self.known.borrow_mut().push(key.to_string());
        let v = self.table?.get(key)?;
        Some(Value {
            ctx: self.ctx,
            value: v,
            path: self.child_path(key),
        })
    }

    /// Record an error about this table's key (present or not).
    pub fn err(&self, key: &str, msg: impl Into<String>) {
        let span = self.table.and_then(|t| t.get(key)).map(|v| v.span());
        self.ctx.report(
            Problem::OutOfRange,
            span.or(self.span.clone()),
            &self.child_path(key),
            msg.into(),
        );
    }

    pub fn require(&self, key: &str) -> Option<Value<'c, 's>> {
        let v = self.get(key);
        if v.is_none() {
            self.ctx.report(
                Problem::MissingKey,
                self.span.clone(),
                &self.child_path(key),
                "missing".into(),
            );
        }
        v
    }

    pub fn f64(&self, key: &str) -> Option<f64> {
        self.require(key).and_then(|v| v.f64())
    }
    pub fn str(&self, key: &str) -> Option<&'c str> {
        self.require(key).and_then(|v| v.str())
    }
    pub fn opt_str(&self, key: &str) -> Option<&'c str> {
        self.get(key).and_then(|v| v.str())
    }
    pub fn int(&self, key: &str) -> Option<i64> {
        self.require(key).and_then(|v| v.int())
    }

    /// An array of tables (`[[key]]`), each with its indexed path `key[i]`.
    pub fn tables(&self, key: &str) -> Vec<Table<'c, 's>> {
        match self.get(key) {
            None => vec![],
            Some(v) => v.tables(),
        }
    }

    pub fn table(&self, key: &str) -> Option<Table<'c, 's>> {
        self.get(key).and_then(|v| v.table())
    }

    /// A sub-table that may be left out (then it reads as empty).
    pub fn section(&self, key: &str) -> Table<'c, 's> {
        let path = self.child_path(key);
        match self.get(key) {
            None => Table::new(self.ctx, None, None, path),
            Some(v) => match v.value.get_ref() {
                DeValue::Table(t) => {
                    let span = v.value.span();
                    self.ctx
                        .spans
                        .borrow_mut()
                        .insert(path.clone(), span.clone());
                    Table::new(self.ctx, Some(t), Some(span), path)
                }
                other => {
                    v.report(FieldError {
                        problem: Problem::WrongType,
                        span: Some(v.value.span()),
                        message: format!("expected a table [{path}], found {}", describe(other)),
                    });
                    Table::new(self.ctx, None, None, path)
                }
            },
        }
    }

    /// Overwrites `out` (a default) when the key is there and valid.
    pub fn field<T: FromToml>(&self, key: &str, out: &mut T) {
        if let Some(x) = self.get(key).and_then(|v| v.read::<T>()) {
            *out = x;
        }
    }

    /// Like `field`, but a key left out is an error (`why` says what to write): for values
    /// no default can be right for. Points at the table's header when the table is there.
    pub fn required_field<T: FromToml>(&self, key: &str, out: &mut T, why: &str) {
        match self.get(key) {
            None => self.ctx.report(
                Problem::MissingKey,
                self.span.clone(),
                &self.child_path(key),
                format!("missing: {why}"),
            ),
            Some(v) => {
                if let Some(x) = v.read::<T>() {
                    *out = x;
                }
            }
        }
    }

    pub fn opt_field<T: FromToml>(&self, key: &str, out: &mut Option<T>) {
        if let Some(x) = self.get(key).and_then(|v| v.read::<T>()) {
            *out = Some(x);
        }
    }

    /// Report every key that nobody asked for, with the known key it most likely meant.
    pub fn finish(self) {
        let Some(table) = self.table else { return };
        let known = std::mem::take(&mut *self.known.borrow_mut());
        for (k, _) in table.iter() {
            let name: &str = k.get_ref();
            if known.iter().any(|n| n == name) {
                continue;
            }
            let where_ = if self.path.is_empty() {
                "at the top level".to_string()
            } else {
                format!("in [{}]", self.path)
            };
            let hint = match closest(name, &known) {
                Some(s) => format!(" (did you mean '{s}'?)"),
                None => format!(" (known: {})", dedup(&known).join(", ")),
            };
            self.ctx.report(
                Problem::UnknownKey,
                Some(k.span()),
                &self.child_path(name),
                format!("unknown key '{name}' {where_}{hint}"),
            );
        }
    }
}

fn dedup(names: &[String]) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for n in names {
        if !out.contains(&n.as_str()) {
            out.push(n);
        }
    }
    out
}

/// The known key within a small edit distance (1–2, by length), if any: catches `dwel_ms`,
/// `a_offf`, `forcen` without suggesting `rt` for `x`.
fn closest<'k>(name: &str, known: &'k [String]) -> Option<&'k str> {
    known
        .iter()
        .map(|k| (strsim::levenshtein(name, k), k.as_str()))
        .filter(|(d, k)| *d <= (name.len().min(k.len()) / 3).clamp(1, 2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

impl<'c, 's> Value<'c, 's> {
    pub fn err(&self, msg: impl Into<String>) {
        self.ctx.err(&self.value.span(), &self.path, msg);
    }
    pub fn line(&self) -> usize {
        self.ctx.line(&self.value.span())
    }
    pub fn is_table(&self) -> bool {
        self.value.get_ref().is_table()
    }

    fn report(&self, e: FieldError) {
        self.ctx.report(e.problem, e.span, &self.path, e.message);
    }

    /// The value as a `T`, its span remembered; a wrong one is reported and gives `None`.
    pub fn read<T: FromToml>(&self) -> Option<T> {
        match T::from_toml(self.value) {
            Ok(x) => {
                let span = self.value.span();
                self.ctx.spans.borrow_mut().insert(self.path.clone(), span);
                Some(x)
            }
            Err(e) => {
                self.report(e);
                None
            }
        }
    }

    pub fn f64(&self) -> Option<f64> {
        self.read()
    }
    pub fn int(&self) -> Option<i64> {
        self.read()
    }
    pub fn bool(&self) -> Option<bool> {
        self.read()
    }
    /// Borrowed from the document (no copy, unlike `read::<String>`).
    pub fn str(&self) -> Option<&'c str> {
        match self.value.get_ref() {
            DeValue::String(s) => Some(s.as_ref()),
            _ => {
                self.report(FieldError::ty("a string", self.value));
                None
            }
        }
    }

    pub fn table(&self) -> Option<Table<'c, 's>> {
        match self.value.get_ref() {
            DeValue::Table(t) => Some(Table::new(
                self.ctx,
                Some(t),
                Some(self.value.span()),
                self.path.clone(),
            )),
            _ => {
                self.report(FieldError::ty("a table", self.value));
                None
            }
        }
    }

    pub fn array(&self) -> Option<Vec<Value<'c, 's>>> {
        match self.value.get_ref() {
            DeValue::Array(a) => Some(
                a.iter()
                    .enumerate()
                    .map(|(i, v)| Value {
                        ctx: self.ctx,
                        value: v,
                        path: format!("{}[{i}]", self.path),
                    })
                    .collect(),
            ),
            _ => {
                self.report(FieldError::ty("an array", self.value));
                None
            }
        }
    }

    pub fn tables(&self) -> Vec<Table<'c, 's>> {
        match self.array() {
            None => vec![],
            Some(items) => items.iter().filter_map(|v| v.table()).collect(),
        }
    }

    /// A fixed-length array of numbers, e.g. a position `[x, y, z]`.
    pub fn f64_array<const N: usize>(&self) -> Option<[f64; N]> {
        self.read()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_near_misses_only() {
        let known: Vec<String> = ["a_on", "a_off", "dwell_ms"].map(String::from).into();
        assert_eq!(closest("dwel_ms", &known), Some("dwell_ms"));
        assert_eq!(closest("a_offf", &known), Some("a_off"));
        assert_eq!(closest("colour", &known), None);
    }

    #[test]
    fn same_mistake_same_words_wherever_it_is_made() {
        let src = "[a]\nn = \"x\"\nnn = 1\n";
        let ctx = Ctx::new("f.toml", src);
        let doc = ctx.parse().unwrap();
        let root = Table::root(&ctx, &doc);
        let a = root.section("a");
        let mut n = 0u32;
        a.field("n", &mut n);
        a.finish();
        root.finish();
        let e = ctx.into_errors().to_string();
        assert_eq!(
            e,
            "f.toml:2:5: a.n: expected a non-negative integer, found string \"x\"\n\
             f.toml:3:1: a.nn: unknown key 'nn' in [a] (did you mean 'n'?)"
        );
    }
}
