//! The tape's instruction set and what each instruction means, in the one scalar trait
//! [`Real`] every evaluator shares.

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Program, Tape};
use crate::ir::FloatWidth;

/// Points per batch: every register is a slice of this many values.
pub const BATCH: usize = 256;

/// A one-operand instruction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Unary {
    Neg,
    /// `x * x` (one operand stream instead of two).
    Square,
    Abs,
    Sign,
    Floor,
    Ceil,
    Round,
    Trunc,
    Sqrt,
    Exp,
    Exp2,
    Ln,
    Log2,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    /// `1` if the operand is `0`, else `0` (`!` on a truth value).
    Not,
}

/// A two-operand instruction. Comparisons and `And`/`Or` give `1` or `0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Binary {
    Add,
    Sub,
    Mul,
    Div,
    Min,
    Max,
    Pow,
    /// `atan2(a, b)` with `a` the `y` coordinate.
    Atan2,
    /// `step(edge = a, x = b)`.
    Step,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

/// Where a two-operand instruction's operands come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// `a` and `b` are registers.
    RegReg,
    /// `a` is a register, `b` an immediate.
    RegImm,
    /// `a` is an immediate, `b` a register.
    ImmReg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Opcode {
    Unary(Unary),
    Binary(Binary, Mode),
    /// `out = imm[a]`.
    Splat,
    /// `out = if a != 0 { b } else { c }`, all registers.
    Select,
}

/// One instruction: the hot type of the evaluator's loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Instr {
    pub op: Opcode,
    pub out: u32,
    pub a: u32,
    pub b: u32,
    pub c: u32,
}

/// Where the result lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    Reg(u32),
    Imm(u32),
}

/// The one scalar trait of every evaluator, the tracers and the renders: f64 (the
/// reference) and f32 (what a GPU computes), with the scalar meaning of every instruction.
pub trait Real:
    Copy
    + Send
    + Sync
    + PartialOrd
    + Default
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + 'static
{
    const ZERO: Self;
    const ONE: Self;
    /// Machine epsilon (the spacing of numbers at 1).
    const EPS: f64;
    /// The width: f32 or f64.
    const WIDTH: FloatWidth;
    /// `"f32"` or `"f64"`: [`Self::WIDTH`]'s name.
    const NAME: &'static str = Self::WIDTH.name();
    /// Whether `dot` adds lanes pairwise, `(x + z) + (y + w)`, as glam's SSE2 `Vec4` does,
    /// rather than in order, `((x + y) + z) + w`.
    const DOT_PAIRWISE: bool;
    fn from_f64(x: f64) -> Self;
    fn to_f64(self) -> f64;
    fn is_finite(self) -> bool;
    /// The next value towards +∞ (−∞): what interval ends are widened by.
    fn next_up(self) -> Self;
    fn next_down(self) -> Self;
    fn bits(self) -> u64;
    fn is_neg_zero(self) -> bool;
    fn abs(self) -> Self;
    /// `floor`, `ceil` and `trunc` as the reference evaluator's vector type computes them.
    fn floor(self) -> Self;
    fn ceil(self) -> Self;
    fn trunc(self) -> Self;
    fn round(self) -> Self;
    fn sqrt(self) -> Self;
    fn exp(self) -> Self;
    fn exp2(self) -> Self;
    fn ln(self) -> Self;
    fn log2(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn tan(self) -> Self;
    fn asin(self) -> Self;
    fn acos(self) -> Self;
    fn atan(self) -> Self;
    fn powf(self, y: Self) -> Self;
    fn atan2(self, x: Self) -> Self;
    /// The factors `radians` and `degrees` multiply by.
    fn radians_factor() -> Self;
    fn degrees_factor() -> Self;
    fn program(tape: &Tape) -> &Program<Self>;
}

/// Whether glam's `Vec4` is the SSE2 one here (its `dot` and rounding differ from scalar).
const GLAM_SSE2: bool = cfg!(all(
    any(target_arch = "x86", target_arch = "x86_64"),
    target_feature = "sse2"
));

macro_rules! real_impl {
    ($R:ty, $width:ident, $pairwise:expr, $field:ident) => {
        impl Real for $R {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const DOT_PAIRWISE: bool = $pairwise;
            const EPS: f64 = <$R>::EPSILON as f64;
            const WIDTH: FloatWidth = FloatWidth::$width;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $R
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$R>::is_finite(self)
            }
            fn next_up(self) -> Self {
                <$R>::next_up(self)
            }
            fn next_down(self) -> Self {
                <$R>::next_down(self)
            }
            fn bits(self) -> u64 {
                self.to_bits() as u64
            }
            fn is_neg_zero(self) -> bool {
                self == 0.0 && self.is_sign_negative()
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$R>::abs(self)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                if $pairwise {
                    // glam's SSE2 floor: its truncation (below), one less where that rounded up.
                    let t = Real::trunc(self);
                    if t > self {
                        t - 1.0
                    } else {
                        t
                    }
                } else {
                    <$R>::floor(self)
                }
            }
            #[inline(always)]
            fn ceil(self) -> Self {
                if $pairwise {
                    let t = Real::trunc(self);
                    if t < self {
                        t + 1.0
                    } else {
                        t
                    }
                } else {
                    <$R>::ceil(self)
                }
            }
            #[inline(always)]
            fn trunc(self) -> Self {
                if $pairwise {
                    // Through i32 below 2^23; larger values (and NaN) are already integral.
                    if <$R>::abs(self) < 8388608.0 {
                        (self as i32) as $R
                    } else {
                        self
                    }
                } else {
                    <$R>::trunc(self)
                }
            }
            #[inline(always)]
            fn round(self) -> Self {
                self.round_ties_even()
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$R>::sqrt(self)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$R>::exp(self)
            }
            #[inline(always)]
            fn exp2(self) -> Self {
                <$R>::exp2(self)
            }
            #[inline(always)]
            fn ln(self) -> Self {
                <$R>::ln(self)
            }
            #[inline(always)]
            fn log2(self) -> Self {
                <$R>::log2(self)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                <$R>::sin(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                <$R>::cos(self)
            }
            #[inline(always)]
            fn tan(self) -> Self {
                <$R>::tan(self)
            }
            #[inline(always)]
            fn asin(self) -> Self {
                <$R>::asin(self)
            }
            #[inline(always)]
            fn acos(self) -> Self {
                <$R>::acos(self)
            }
            #[inline(always)]
            fn atan(self) -> Self {
                <$R>::atan(self)
            }
            #[inline(always)]
            fn powf(self, y: Self) -> Self {
                <$R>::powf(self, y)
            }
            #[inline(always)]
            fn atan2(self, x: Self) -> Self {
                <$R>::atan2(self, x)
            }
            fn radians_factor() -> Self {
                std::f64::consts::PI as $R / 180.0
            }
            fn degrees_factor() -> Self {
                180.0 / std::f64::consts::PI as $R
            }
            fn program(tape: &Tape) -> &Program<Self> {
                &tape.$field
            }
        }
    };
}

real_impl!(f64, F64, false, prog64);
real_impl!(f32, F32, GLAM_SSE2, prog32);

#[inline(always)]
pub(super) fn truth<R: Real>(x: R) -> bool {
    x != R::ZERO
}

#[inline(always)]
pub(super) fn boolean<R: Real>(b: bool) -> R {
    if b {
        R::ONE
    } else {
        R::ZERO
    }
}

/// What a one-operand instruction computes (as [`super::value`] does, lane by lane).
#[inline(always)]
pub fn unary<R: Real>(op: Unary, x: R) -> R {
    match op {
        Unary::Neg => -x,
        Unary::Square => x * x,
        Unary::Abs => x.abs(),
        Unary::Sign => {
            if x > R::ZERO {
                R::ONE
            } else if x < R::ZERO {
                -R::ONE
            } else {
                x
            }
        }
        Unary::Floor => x.floor(),
        Unary::Ceil => x.ceil(),
        Unary::Round => x.round(),
        Unary::Trunc => x.trunc(),
        Unary::Sqrt => x.sqrt(),
        Unary::Exp => x.exp(),
        Unary::Exp2 => x.exp2(),
        Unary::Ln => x.ln(),
        Unary::Log2 => x.log2(),
        Unary::Sin => x.sin(),
        Unary::Cos => x.cos(),
        Unary::Tan => x.tan(),
        Unary::Asin => x.asin(),
        Unary::Acos => x.acos(),
        Unary::Atan => x.atan(),
        Unary::Not => boolean(!truth(x)),
    }
}

/// What a two-operand instruction computes.
#[inline(always)]
pub fn binary<R: Real>(op: Binary, x: R, y: R) -> R {
    match op {
        Binary::Add => x + y,
        Binary::Sub => x - y,
        Binary::Mul => x * y,
        Binary::Div => x / y,
        Binary::Min => {
            if y < x {
                y
            } else {
                x
            }
        }
        Binary::Max => {
            if y > x {
                y
            } else {
                x
            }
        }
        Binary::Pow => x.powf(y),
        Binary::Atan2 => x.atan2(y),
        Binary::Step => {
            if y < x {
                R::ZERO
            } else {
                R::ONE
            }
        }
        Binary::Lt => boolean(x < y),
        Binary::Le => boolean(x <= y),
        Binary::Gt => boolean(x > y),
        Binary::Ge => boolean(x >= y),
        Binary::Eq => boolean(x == y),
        Binary::Ne => boolean(x != y),
        Binary::And => boolean(truth(x) && truth(y)),
        Binary::Or => boolean(truth(x) || truth(y)),
    }
}
