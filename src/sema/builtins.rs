//! Typing rules of operators and built-in functions (GLSL semantics).

use crate::ir::{BinaryOp, MathFn, Swizzle, Ty};

/// The result type of `a op b`, or `None` when the operands do not fit the operator.
pub fn binary_result(op: BinaryOp, a: Ty, b: Ty) -> Option<Ty> {
    match op {
        BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::Div => {
            if !a.is_numeric() || !b.is_numeric() {
                None
            } else if a == b {
                Some(a)
            } else if a == Ty::F32 {
                Some(b)
            } else if b == Ty::F32 {
                Some(a)
            } else {
                None
            }
        }
        BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge => {
            (a == Ty::F32 && b == Ty::F32).then_some(Ty::Bool)
        }
        BinaryOp::Eq | BinaryOp::Ne => {
            (a == b && (a == Ty::F32 || a == Ty::Bool)).then_some(Ty::Bool)
        }
        BinaryOp::And | BinaryOp::Or => (a == Ty::Bool && b == Ty::Bool).then_some(Ty::Bool),
    }
}

/// What a binary operator needs, for error notes.
pub fn binary_requirement(op: BinaryOp) -> &'static str {
    match op {
        BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::Div => {
            "arithmetic needs two values of the same type, or a vector and an `f32`"
        }
        BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge => {
            "comparisons take two `f32` values; compare vector components one by one, e.g. `a.x < b.x`"
        }
        BinaryOp::Eq | BinaryOp::Ne => "`==` and `!=` take two `f32` or two `bool` values",
        BinaryOp::And | BinaryOp::Or => "`&&` and `||` take two `bool` values",
    }
}

/// The result type of a built-in math function applied to `args`, if they fit.
pub fn math_result(f: MathFn, args: &[Ty]) -> Option<Ty> {
    if args.len() != f.arity() || args.iter().any(|t| !t.is_numeric()) {
        return None;
    }
    let a = args[0];
    match f {
        MathFn::Normalize => a.is_vector().then_some(a),
        MathFn::Length => Some(Ty::F32),
        MathFn::Distance => (args[1] == a).then_some(Ty::F32),
        MathFn::Dot => (a.is_vector() && args[1] == a).then_some(Ty::F32),
        MathFn::Cross => (a == Ty::Vec3 && args[1] == Ty::Vec3).then_some(Ty::Vec3),
        MathFn::Min | MathFn::Max | MathFn::Mod | MathFn::Pow => {
            (args[1] == a || args[1] == Ty::F32).then_some(a)
        }
        MathFn::Atan2 => (args[1] == a).then_some(a),
        MathFn::Step => {
            let x = args[1];
            (a == x || a == Ty::F32).then_some(x)
        }
        MathFn::Clamp => {
            let ok = (args[1] == a && args[2] == a) || (args[1] == Ty::F32 && args[2] == Ty::F32);
            ok.then_some(a)
        }
        MathFn::Mix => (args[1] == a && (args[2] == a || args[2] == Ty::F32)).then_some(a),
        MathFn::Smoothstep => {
            let x = args[2];
            let ok = (a == x && args[1] == x) || (a == Ty::F32 && args[1] == Ty::F32);
            ok.then_some(x)
        }
        _ => Some(a),
    }
}

/// The accepted forms of a built-in, for error notes. `T` is `f32` or a vector.
pub fn math_signature(f: MathFn) -> String {
    let n = f.name();
    match f {
        MathFn::Normalize => format!("{n}(v: vecN) -> vecN"),
        MathFn::Length => format!("{n}(x: T) -> f32"),
        MathFn::Distance => format!("{n}(a: T, b: T) -> f32"),
        MathFn::Dot => format!("{n}(a: vecN, b: vecN) -> f32"),
        MathFn::Cross => format!("{n}(a: vec3, b: vec3) -> vec3"),
        MathFn::Min | MathFn::Max | MathFn::Mod | MathFn::Pow => {
            format!("{n}(a: T, b: T) -> T, or {n}(a: T, b: f32) -> T")
        }
        MathFn::Atan2 => format!("{n}(y: T, x: T) -> T"),
        MathFn::Step => format!("{n}(edge: T, x: T) -> T, or {n}(edge: f32, x: T) -> T"),
        MathFn::Clamp => {
            format!("{n}(x: T, lo: T, hi: T) -> T, or {n}(x: T, lo: f32, hi: f32) -> T")
        }
        MathFn::Mix => format!("{n}(a: T, b: T, t: T) -> T, or {n}(a: T, b: T, t: f32) -> T"),
        MathFn::Smoothstep => {
            format!("{n}(e0: T, e1: T, x: T) -> T, or {n}(e0: f32, e1: f32, x: T) -> T")
        }
        _ => format!("{n}(x: T) -> T"),
    }
}

/// Parses a swizzle such as `xz` or `rgb` against a value of type `base`.
pub fn swizzle(base: Ty, field: &str) -> Result<(Swizzle, Ty), SwizzleError> {
    if !base.is_vector() {
        return Err(SwizzleError::NotAVector);
    }
    let len = field.chars().count();
    if len == 0 || len > 4 {
        return Err(SwizzleError::Length(len));
    }
    let set_of = |c: char| match c {
        'x' | 'y' | 'z' | 'w' => Some(0),
        'r' | 'g' | 'b' | 'a' => Some(1),
        _ => None,
    };
    let lane_of = |c: char| match c {
        'x' | 'r' => 0u8,
        'y' | 'g' => 1,
        'z' | 'b' => 2,
        _ => 3,
    };
    let mut lanes = [0u8; 4];
    let mut set = None;
    for (i, c) in field.chars().enumerate() {
        let s = set_of(c).ok_or(SwizzleError::BadLetter(c))?;
        if *set.get_or_insert(s) != s {
            return Err(SwizzleError::MixedSets);
        }
        let lane = lane_of(c);
        if lane as usize >= base.width() {
            return Err(SwizzleError::OutOfRange(c));
        }
        lanes[i] = lane;
    }
    let ty = Ty::float(len).ok_or(SwizzleError::Length(len))?;
    Ok((
        Swizzle {
            len: len as u8,
            lanes,
        },
        ty,
    ))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SwizzleError {
    NotAVector,
    Length(usize),
    BadLetter(char),
    MixedSets,
    OutOfRange(char),
}
