//! [`FloatWidth`]: the precision a value is computed in, f32 (what a GPU computes, and
//! what constants are) or f64 (the reference).

use std::fmt;

/// The floating-point width an evaluation, a render or a report row runs in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FloatWidth {
    /// What a GPU computes.
    F32,
    /// The reference.
    F64,
}

impl FloatWidth {
    /// Both widths, f32 first.
    pub const ALL: [FloatWidth; 2] = [FloatWidth::F32, FloatWidth::F64];

    /// `"f32"` or `"f64"`.
    pub const fn name(self) -> &'static str {
        match self {
            FloatWidth::F32 => "f32",
            FloatWidth::F64 => "f64",
        }
    }

    /// f32 where `f32` is set (a command line's `--f32`), else f64.
    pub const fn f32_if(f32: bool) -> FloatWidth {
        if f32 {
            FloatWidth::F32
        } else {
            FloatWidth::F64
        }
    }

    pub const fn is_f32(self) -> bool {
        matches!(self, FloatWidth::F32)
    }
}

impl fmt::Display for FloatWidth {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Serialized as its name, `"f32"` or `"f64"`.
impl serde::Serialize for FloatWidth {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}
