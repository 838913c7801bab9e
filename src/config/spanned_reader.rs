//! Reads the spanned TOML document field by field into the serde structs, collecting every
//! problem instead of stopping at the first (serde's derive stops at the first error and
//! loses the other positions). Each value's span is kept so later range checks can point
//! at the right line too.

use std::collections::HashMap;
use std::ops::Range;
use std::path::PathBuf;

use toml::de::{DeTable, DeValue};
use toml::Spanned;

use super::diagnostic::{Problem, Sink};

/// Field path (`robot.collision.force_upper`) → span of its value in the source.
pub type SpanMap = HashMap<String, Range<usize>>;

pub struct FieldError {
    pub problem: Problem,
    /// Narrower than the value's span when one array element is at fault.
    pub span: Option<Range<usize>>,
    pub message: String,
}

impl FieldError {
    fn ty(expected: &str, v: &Spanned<DeValue<'_>>) -> Self {
        FieldError {
            problem: Problem::WrongType,
            span: Some(v.span()),
            message: format!("expected {expected}, found {}", describe(v.get_ref())),
        }
    }
    fn range(v: &Spanned<DeValue<'_>>, message: String) -> Self {
        FieldError {
            problem: Problem::OutOfRange,
            span: Some(v.span()),
            message,
        }
    }
}

fn describe(v: &DeValue<'_>) -> String {
    match v {
        DeValue::String(s) => format!("string \"{s}\""),
        DeValue::Integer(i) => format!("integer {i}"),
        DeValue::Float(f) => format!("float {f}"),
        DeValue::Boolean(b) => format!("boolean {b}"),
        DeValue::Datetime(d) => format!("datetime {d}"),
        DeValue::Array(a) => format!("array of {}", a.len()),
        DeValue::Table(_) => "table".to_string(),
    }
}

/// A TOML value that can be read into a config field.
pub trait FromToml: Sized {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError>;
}

fn integer(v: &Spanned<DeValue<'_>>, expected: &str) -> Result<i128, FieldError> {
    match v.get_ref() {
        DeValue::Integer(i) => i128::from_str_radix(i.as_str(), i.radix())
            .map_err(|_| FieldError::range(v, format!("integer {i} is too large"))),
        _ => Err(FieldError::ty(expected, v)),
    }
}

macro_rules! unsigned {
    ($($t:ty => $what:literal),*) => {$(
        impl FromToml for $t {
            fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
                let i = integer(v, $what)?;
                <$t>::try_from(i).map_err(|_| {
                    FieldError::range(v, format!("{i} is out of range 0..={}", <$t>::MAX))
                })
            }
        }
    )*};
}
unsigned!(u8 => "an integer 0..=255", u16 => "an integer 0..=65535",
          u32 => "a non-negative integer", u64 => "a non-negative integer",
          usize => "a non-negative integer");

impl FromToml for f64 {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        let x = match v.get_ref() {
            DeValue::Float(f) => f.as_str().parse::<f64>().ok(),
            DeValue::Integer(_) => Some(integer(v, "a number")? as f64),
            _ => return Err(FieldError::ty("a number", v)),
        };
        match x {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(FieldError::range(v, "must be a finite number".into())),
        }
    }
}

impl FromToml for bool {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        v.get_ref()
            .as_bool()
            .ok_or_else(|| FieldError::ty("true or false", v))
    }
}

impl FromToml for String {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        match v.get_ref() {
            DeValue::String(s) => Ok(s.to_string()),
            _ => Err(FieldError::ty("a string", v)),
        }
    }
}

impl FromToml for PathBuf {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        let s = match v.get_ref() {
            DeValue::String(s) => s,
            _ => return Err(FieldError::ty("a path string", v)),
        };
        if s.is_empty() {
            return Err(FieldError::range(v, "path is empty".into()));
        }
        Ok(PathBuf::from(s.as_ref()))
    }
}

impl<const N: usize> FromToml for [f64; N] {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        let what = format!("an array of {N} numbers");
        let arr = match v.get_ref() {
            DeValue::Array(a) => a,
            _ => return Err(FieldError::ty(&what, v)),
        };
        if arr.len() != N {
            return Err(FieldError {
                problem: Problem::WrongType,
                span: Some(v.span()),
                message: format!("expected {what}, found {}", arr.len()),
            });
        }
        let mut out = [0.0; N];
        for (i, item) in arr.iter().enumerate() {
            out[i] = f64::from_toml(item).map_err(|mut e| {
                e.message = format!("element {i}: {}", e.message);
                e
            })?;
        }
        Ok(out)
    }
}

impl<T: FromToml> FromToml for Vec<T> {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        let arr = match v.get_ref() {
            DeValue::Array(a) => a,
            _ => return Err(FieldError::ty("an array", v)),
        };
        arr.iter()
            .enumerate()
            .map(|(i, item)| {
                T::from_toml(item).map_err(|mut e| {
                    e.message = format!("element {i}: {}", e.message);
                    e
                })
            })
            .collect()
    }
}

/// Enums spelled as one of a fixed set of lowercase names.
pub fn named<T>(
    v: &Spanned<DeValue<'_>>,
    names: &[&str],
    from: impl Fn(&str) -> Option<T>,
) -> Result<T, FieldError> {
    let expected = names
        .iter()
        .map(|n| format!("\"{n}\""))
        .collect::<Vec<_>>()
        .join(" or ");
    match v.get_ref() {
        DeValue::String(s) => from(s).ok_or_else(|| FieldError {
            problem: Problem::OutOfRange,
            span: Some(v.span()),
            message: format!("expected {expected}, found \"{s}\""),
        }),
        _ => Err(FieldError::ty(&expected, v)),
    }
}

macro_rules! named_enum {
    ($($t:ty),*) => {$(
        impl FromToml for $t {
            fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
                named(v, &<$t>::NAMES, <$t>::from_name)
            }
        }
    )*};
}
named_enum!(
    super::sections::VideoTransport,
    super::sections::UserFrameChoice,
    super::sections::LogLevel,
    super::sections::SwitchKind,
    crate::confirm::gpio::Edge,
    crate::confirm::gpio::Bias,
    super::sections::FeedbackCue
);

impl FromToml for super::sections::KeyCode {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        use crate::confirm::evdev::{key_from_name, KEY_MAX, KEY_NAMES};
        let code = match v.get_ref() {
            DeValue::String(s) => key_from_name(s).ok_or_else(|| {
                let names: Vec<&str> = KEY_NAMES.iter().map(|(n, _)| *n).collect();
                FieldError::range(
                    v,
                    format!(
                        "unknown key \"{s}\" (give a code 0..={KEY_MAX} or one of {})",
                        names.join(", ")
                    ),
                )
            })?,
            DeValue::Integer(_) => {
                let i = integer(v, "a key name or code")?;
                u16::try_from(i)
                    .ok()
                    .filter(|c| *c <= KEY_MAX)
                    .ok_or_else(|| {
                        FieldError::range(v, format!("{i} is out of range 0..={KEY_MAX}"))
                    })?
            }
            _ => return Err(FieldError::ty("a key name (\"KEY_ENTER\") or code", v)),
        };
        Ok(super::sections::KeyCode(code))
    }
}

impl FromToml for super::sections::ConfirmActions {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
        let DeValue::Array(arr) = v.get_ref() else {
            return Err(FieldError::ty("an array of action names", v));
        };
        let mut set = crate::confirm::gate::ActionSet::EMPTY;
        for (i, item) in arr.iter().enumerate() {
            let DeValue::String(name) = item.get_ref() else {
                let mut e = FieldError::ty("an action name", item);
                e.message = format!("element {i}: {}", e.message);
                return Err(e);
            };
            let a = super::sections::confirm_action(name)
                .map_err(|m| FieldError::range(item, format!("element {i}: {m}")))?;
            set = set.with(a);
        }
        Ok(super::sections::ConfirmActions(set))
    }
}

/// Diagnostics and spans shared by every section reader.
pub struct Reader<'s, 'a> {
    pub sink: &'s mut Sink<'a>,
    pub spans: &'s mut SpanMap,
}

/// One `[section]` (or the root). Absent sections read as empty: every field keeps its default.
pub struct Section<'t, 'i> {
    path: String,
    table: Option<&'t DeTable<'i>>,
    known: Vec<&'static str>,
}

impl<'t, 'i> Section<'t, 'i> {
    pub fn root(table: &'t DeTable<'i>) -> Self {
        Section {
            path: String::new(),
            table: Some(table),
            known: Vec::new(),
        }
    }

    fn field_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    fn lookup(&mut self, key: &'static str) -> Option<&'t Spanned<DeValue<'i>>> {
        self.known.push(key);
        self.table?.get(key)
    }

    pub fn section(&mut self, rd: &mut Reader<'_, '_>, key: &'static str) -> Section<'t, 'i> {
        let path = self.field_path(key);
        let table = match self.lookup(key) {
            None => None,
            Some(v) => match v.get_ref() {
                DeValue::Table(t) => {
                    rd.spans.insert(path.clone(), v.span());
                    Some(t)
                }
                other => {
                    rd.sink.error(
                        Problem::WrongType,
                        Some(v.span()),
                        &path,
                        format!("expected a table [{path}], found {}", describe(other)),
                    );
                    None
                }
            },
        };
        Section {
            path,
            table,
            known: Vec::new(),
        }
    }

    pub fn field<T: FromToml>(&mut self, rd: &mut Reader<'_, '_>, key: &'static str, out: &mut T) {
        if let Some(v) = self.lookup(key) {
            let path = self.field_path(key);
            match T::from_toml(v) {
                Ok(x) => {
                    *out = x;
                    rd.spans.insert(path, v.span());
                }
                Err(e) => rd.sink.error(e.problem, e.span, &path, e.message),
            }
        }
    }

    pub fn opt_field<T: FromToml>(
        &mut self,
        rd: &mut Reader<'_, '_>,
        key: &'static str,
        out: &mut Option<T>,
    ) {
        if let Some(v) = self.lookup(key) {
            let path = self.field_path(key);
            match T::from_toml(v) {
                Ok(x) => {
                    *out = Some(x);
                    rd.spans.insert(path, v.span());
                }
                Err(e) => rd.sink.error(e.problem, e.span, &path, e.message),
            }
        }
    }

    /// Reports every key that no reader asked for.
    pub fn finish(self, rd: &mut Reader<'_, '_>) {
        let Some(table) = self.table else { return };
        for (k, _) in table.iter() {
            let name: &str = k.get_ref();
            if self.known.contains(&name) {
                continue;
            }
            let where_ = if self.path.is_empty() {
                "at the top level".to_string()
            } else {
                format!("in [{}]", self.path)
            };
            let hint = match closest(name, &self.known) {
                Some(s) => format!(" (did you mean '{s}'?)"),
                None => format!(" (known: {})", self.known.join(", ")),
            };
            rd.sink.error(
                Problem::UnknownKey,
                Some(k.span()),
                &self.field_path(name),
                format!("unknown key '{name}' {where_}{hint}"),
            );
        }
    }
}

/// The known key within a small edit distance (1–2, by length), if any: catches `dwel_ms`,
/// `a_offf`, `forcen` without suggesting `rt` for `x`.
fn closest<'k>(name: &str, known: &[&'k str]) -> Option<&'k str> {
    known
        .iter()
        .map(|k| (edit_distance(name, k), *k))
        .filter(|(d, k)| *d <= (name.len().min(k.len()) / 3).clamp(1, 2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_suggests_near_misses_only() {
        assert_eq!(edit_distance("dwel_ms", "dwell_ms"), 1);
        assert_eq!(
            closest("a_offf", &["a_on", "a_off", "dwell_ms"]),
            Some("a_off")
        );
        assert_eq!(closest("colour", &["a_on", "a_off"]), None);
    }
}
