//! How the drivers' own config types are spelled in dgui.toml. Here rather than with the
//! walker: the walker lives in `interface`, below the drivers, and cannot name their types.

use toml::de::DeValue;
use toml::Spanned;

use crate::interface::toml_values::{integer, named, FieldError, FromToml};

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
    crate::gaze::kind::GlassesKind,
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
