//! How one TOML value becomes one Rust value, with the message a wrong one gets. Shared by
//! every file the service reads (dgui.toml, layouts, calibrations, user profiles), so the
//! same mistake is worded the same wherever it is made.

use std::ops::Range;
use std::path::PathBuf;

use toml::de::DeValue;
use toml::Spanned;

use super::diagnostic::Problem;

pub struct FieldError {
    pub problem: Problem,
    /// Narrower than the value's span when one array element is at fault.
    pub span: Option<Range<usize>>,
    pub message: String,
}

impl FieldError {
    pub fn ty(expected: &str, v: &Spanned<DeValue<'_>>) -> Self {
        FieldError {
            problem: Problem::WrongType,
            span: Some(v.span()),
            message: format!("expected {expected}, found {}", describe(v.get_ref())),
        }
    }
    pub fn range(v: &Spanned<DeValue<'_>>, message: String) -> Self {
        FieldError {
            problem: Problem::OutOfRange,
            span: Some(v.span()),
            message,
        }
    }
    fn in_element(mut self, i: usize) -> Self {
        self.message = format!("element {i}: {}", self.message);
        self
    }
}

/// The value as the user wrote it, so "found" says what is actually there.
pub fn describe(v: &DeValue<'_>) -> String {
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

/// A TOML value that can be read into a field.
pub trait FromToml: Sized {
    fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError>;
}

/// Any integer TOML can spell, widened so range checks see the real number.
pub fn integer(v: &Spanned<DeValue<'_>>, expected: &str) -> Result<i128, FieldError> {
    match v.get_ref() {
        DeValue::Integer(i) => i128::from_str_radix(i.as_str(), i.radix())
            .map_err(|_| FieldError::range(v, format!("integer {i} is too large"))),
        _ => Err(FieldError::ty(expected, v)),
    }
}

macro_rules! integers {
    ($($t:ty => $what:literal),*) => {$(
        impl FromToml for $t {
            fn from_toml(v: &Spanned<DeValue<'_>>) -> Result<Self, FieldError> {
                let i = integer(v, $what)?;
                <$t>::try_from(i).map_err(|_| {
                    FieldError::range(
                        v,
                        format!("{i} is out of range {}..={}", <$t>::MIN, <$t>::MAX),
                    )
                })
            }
        }
    )*};
}
integers!(u8 => "an integer 0..=255", u16 => "an integer 0..=65535",
          u32 => "a non-negative integer", u64 => "a non-negative integer",
          usize => "a non-negative integer", i64 => "an integer");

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
            DeValue::Array(a) if a.len() == N => a,
            _ => return Err(FieldError::ty(&what, v)),
        };
        let mut out = [0.0; N];
        for (i, item) in arr.iter().enumerate() {
            out[i] = f64::from_toml(item).map_err(|e| e.in_element(i))?;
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
            .map(|(i, item)| T::from_toml(item).map_err(|e| e.in_element(i)))
            .collect()
    }
}

/// Enums spelled as one of a fixed set of names.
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
