//! Little-endian, packed field codec shared by every FCI message.
//!
//! libfranka declares its messages as `#pragma pack(1)` C++ structs and copies them to the
//! socket as they lie in memory (x86-64 and aarch64 are little-endian). We read and write
//! the same bytes field by field, so no `unsafe` transmutes and no alignment assumptions.
//! Every read is bounds-checked and returns [`CodecError`] instead of panicking.

use super::CodecError;

/// Cursor over a received message.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }

    pub fn position(&self) -> usize {
        self.pos
    }

    pub fn take<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let end = self.pos.checked_add(N).ok_or(CodecError::Truncated {
            needed: usize::MAX,
            got: self.buf.len(),
        })?;
        let bytes = self.buf.get(self.pos..end).ok_or(CodecError::Truncated {
            needed: end,
            got: self.buf.len(),
        })?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        self.pos = end;
        Ok(out)
    }
}

/// Cursor over an output buffer whose length the caller has already checked.
pub struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl<'a> Writer<'a> {
    /// Fails up front if `buf` cannot hold `len` bytes, so the field writes below never
    /// have to report errors.
    pub fn new(buf: &'a mut [u8], len: usize) -> Result<Self, CodecError> {
        if buf.len() < len {
            return Err(CodecError::BufferTooSmall {
                needed: len,
                got: buf.len(),
            });
        }
        Ok(Writer { buf, pos: 0 })
    }

    pub fn position(&self) -> usize {
        self.pos
    }

    pub fn put(&mut self, bytes: &[u8]) {
        // The constructor checked the total length; a short buffer here would be a bug in
        // a WireField::LEN, which the size tests pin. Stay panic-free anyway.
        let end = self.pos + bytes.len();
        if let Some(dst) = self.buf.get_mut(self.pos..end) {
            dst.copy_from_slice(bytes);
        }
        self.pos = end;
    }
}

/// A value with a fixed packed wire size.
pub trait WireField: Sized {
    const LEN: usize;
    /// The all-zero value (what a zero-filled buffer decodes to).
    const ZERO: Self;
    fn read(r: &mut Reader<'_>) -> Result<Self, CodecError>;
    fn write(&self, w: &mut Writer<'_>);
}

macro_rules! int_field {
    ($($t:ty),*) => {$(
        impl WireField for $t {
            const LEN: usize = core::mem::size_of::<$t>();
            const ZERO: Self = 0 as $t;
            fn read(r: &mut Reader<'_>) -> Result<Self, CodecError> {
                Ok(<$t>::from_le_bytes(r.take()?))
            }
            fn write(&self, w: &mut Writer<'_>) {
                w.put(&self.to_le_bytes());
            }
        }
    )*};
}
int_field!(u8, u16, u32, u64, i32, f32, f64);

/// C++ `bool` is one byte that must be 0 or 1; anything else is undefined behaviour on
/// the other side, so we refuse it rather than guess.
impl WireField for bool {
    const LEN: usize = 1;
    const ZERO: Self = false;
    fn read(r: &mut Reader<'_>) -> Result<Self, CodecError> {
        let offset = r.position();
        match r.take::<1>()?[0] {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(CodecError::InvalidBool { offset, value }),
        }
    }
    fn write(&self, w: &mut Writer<'_>) {
        w.put(&[*self as u8]);
    }
}

impl<T: WireField + Copy, const N: usize> WireField for [T; N] {
    const LEN: usize = T::LEN * N;
    const ZERO: Self = [T::ZERO; N];
    fn read(r: &mut Reader<'_>) -> Result<Self, CodecError> {
        let mut out = [T::ZERO; N];
        for slot in out.iter_mut() {
            *slot = T::read(r)?;
        }
        Ok(out)
    }
    fn write(&self, w: &mut Writer<'_>) {
        for v in self {
            v.write(w);
        }
    }
}

/// Defines a packed struct whose wire layout is its field order, with `WIRE_LEN`, a
/// field-offset table (so tests can pin offsets to the C++ headers) and the codec.
macro_rules! wire_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Copy, Clone, Debug, PartialEq)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $name {
            /// Packed size on the wire, in bytes.
            pub const WIRE_LEN: usize = 0 $( + <$ty as $crate::fci::wire::WireField>::LEN )*;
            const FIELD_NAMES: &'static [&'static str] = &[$( stringify!($field) ),*];
            const FIELD_LENS: &'static [usize] =
                &[$( <$ty as $crate::fci::wire::WireField>::LEN ),*];

            /// Byte offset of a field by its Rust name, for layout tests and tooling.
            pub fn field_offset(name: &str) -> Option<usize> {
                let mut off = 0;
                for (n, len) in Self::FIELD_NAMES.iter().zip(Self::FIELD_LENS) {
                    if *n == name {
                        return Some(off);
                    }
                    off += len;
                }
                None
            }
        }

        impl Default for $name {
            fn default() -> Self {
                <$name as $crate::fci::wire::WireField>::ZERO
            }
        }

        impl $crate::fci::wire::WireField for $name {
            const LEN: usize = $name::WIRE_LEN;
            const ZERO: Self =
                $name { $( $field: <$ty as $crate::fci::wire::WireField>::ZERO, )* };
            fn read(
                r: &mut $crate::fci::wire::Reader<'_>,
            ) -> Result<Self, $crate::fci::CodecError> {
                // Struct expressions evaluate their fields in the order written.
                Ok($name { $( $field: <$ty as $crate::fci::wire::WireField>::read(r)?, )* })
            }
            fn write(&self, w: &mut $crate::fci::wire::Writer<'_>) {
                $( $crate::fci::wire::WireField::write(&self.$field, w); )*
            }
        }
    };
}
pub(crate) use wire_struct;

/// Defines a C-like enum carried as a fixed-width integer; unknown values are a
/// [`CodecError::InvalidEnum`] naming the type. The first variant must be the zero value.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident : $repr:ty {
            $(#[$fvmeta:meta])* $first:ident = $fvalue:expr,
            $( $(#[$vmeta:meta])* $variant:ident = $value:expr, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Default)]
        #[repr($repr)]
        pub enum $name {
            $(#[$fvmeta])*
            #[default]
            $first = $fvalue,
            $( $(#[$vmeta])* $variant = $value, )*
        }

        impl $name {
            pub const ALL: &'static [$name] = &[$name::$first, $( $name::$variant ),*];

            pub fn from_wire(v: $repr) -> Option<Self> {
                match v {
                    x if x == $fvalue => Some($name::$first),
                    $( x if x == $value => Some($name::$variant), )*
                    _ => None,
                }
            }

            pub fn name(self) -> &'static str {
                match self {
                    $name::$first => stringify!($first),
                    $( $name::$variant => stringify!($variant), )*
                }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl $crate::fci::wire::WireField for $name {
            const LEN: usize = core::mem::size_of::<$repr>();
            const ZERO: Self = $name::$first;
            fn read(
                r: &mut $crate::fci::wire::Reader<'_>,
            ) -> Result<Self, $crate::fci::CodecError> {
                let v = <$repr as $crate::fci::wire::WireField>::read(r)?;
                $name::from_wire(v).ok_or($crate::fci::CodecError::InvalidEnum {
                    field: stringify!($name),
                    value: v as u32,
                })
            }
            fn write(&self, w: &mut $crate::fci::wire::Writer<'_>) {
                $crate::fci::wire::WireField::write(&(*self as $repr), w);
            }
        }
    };
}
pub(crate) use wire_enum;
