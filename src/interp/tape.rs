//! The tape: a scene's field compiled to a flat list of scalar instructions, evaluated over
//! batches of points.
//!
//! [`Tape::new`] walks the field's graph once per precision, inlining every library call,
//! splitting each value into the four lanes [`super::value`] gives it (scalars splatted,
//! unused vector lanes zero) and emitting one scalar instruction per live lane operation.
//! On the way it folds constants (operations on constants become constants, kept as
//! immediates: an instruction may read one operand from the immediate table instead of a
//! register), drops lanes nobody reads and shares equal instructions. Finally it orders the
//! instructions depth-first from the result and allocates registers by liveness, so a
//! register is reused once its value is dead and a CSG tree needs registers for one path.
//!
//! What the evaluator runs is the tape's fused form ([`Program::steps`], `tape/fuse.rs`):
//! before registers are allocated, chains that `length`, `p - c`, rotations and unions
//! lower to (`min(d, sqrt((x - a)² + (y - b)² + (z - c)²) - r)` is eleven instructions)
//! become one [`Step`] each, a single pass over the batch that keeps the intermediates in
//! the CPU's registers; the rest stay single instructions. [`Tape::eval_unfused`] runs
//! the instructions one by one instead, with the same results.
//!
//! The compilation lives in `tape/build.rs`; this file holds the instruction set, its
//! meaning and the evaluator.
//!
//! Evaluation is structure-of-arrays: a register holds one value for each of up to
//! [`BATCH`] points, and each step is one plain loop over those slices, which the
//! compiler vectorises. Params are immediates that [`Tape::set_param`] overwrites.
//!
//! The tape, fused or not, follows the reference evaluator's floating-point operations
//! exactly, in order: in f64 its results are bit-for-bit those of [`super::Evaluator64`]. In f32 the reference
//! uses glam's SIMD `Vec4`, whose `dot` adds lanes pairwise and whose `floor`, `ceil` and
//! `trunc` return `+0.0` for `-0.0`; on x86 with SSE2 the f32 tape copies both, and is then
//! bit-for-bit equal to [`super::Evaluator32`] as well.

use std::ops::{Add, Div, Mul, Neg, Sub};

use rayon::prelude::*;

use crate::interp::EvalError;
use crate::ir::Scene;

mod build;
mod fuse;

pub use fuse::{Comb, Step};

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

/// A float type the tape evaluates in, with the scalar meaning of every instruction.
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
    /// Whether `dot` adds lanes pairwise, `(x + z) + (y + w)`, as glam's SSE2 `Vec4` does,
    /// rather than in order, `((x + y) + z) + w`.
    const DOT_PAIRWISE: bool;
    fn from_f64(x: f64) -> Self;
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
    ($R:ty, $pairwise:expr, $field:ident) => {
        impl Real for $R {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const DOT_PAIRWISE: bool = $pairwise;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $R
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

real_impl!(f64, false, prog64);
real_impl!(f32, GLAM_SSE2, prog32);

#[inline(always)]
fn truth<R: Real>(x: R) -> bool {
    x != R::ZERO
}

#[inline(always)]
fn boolean<R: Real>(b: bool) -> R {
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

/// A compiled field in one precision.
#[derive(Clone, Debug)]
pub struct Program<R> {
    instrs: Vec<Instr>,
    imms: Vec<R>,
    n_regs: usize,
    /// For each param, the immediates holding its components (`None`: no such component).
    params: Vec<[Option<u32>; 4]>,
    /// The registers `instrs` need (its `steps` are empty: `instrs` are they).
    plain: fuse::Allocated,
    /// What the evaluator runs: the same computation with common chains fused, and its
    /// own registers.
    fused: fuse::Allocated,
}

impl<R: Real> Program<R> {
    pub fn instrs(&self) -> &[Instr] {
        &self.instrs
    }

    pub fn n_regs(&self) -> usize {
        self.n_regs
    }

    /// The immediates [`Self::instrs`] and [`Self::steps`] read: constants and params.
    pub fn imms(&self) -> &[R] {
        &self.imms
    }

    /// The registers [`Self::instrs`] find the point's x, y and z in (`None`: not read).
    pub fn inputs(&self) -> [Option<u32>; 3] {
        self.plain.inputs
    }

    /// Where [`Self::instrs`] leave the field's value.
    pub fn output(&self) -> Output {
        self.plain.output
    }

    /// The fused form the evaluator runs: as many steps as passes over a batch.
    pub fn steps(&self) -> &[Step] {
        &self.fused.steps
    }

    /// The registers the fused form needs.
    pub fn steps_n_regs(&self) -> usize {
        self.fused.n_regs
    }

    /// Evaluates at most [`BATCH`] points, fused or not.
    fn run_batch(&self, fused: bool, ws: &mut Workspace<R>, inputs: [&[R]; 3], out: &mut [R]) {
        let n = out.len();
        let f = if fused { &self.fused } else { &self.plain };
        ws.ensure(f.n_regs);
        let regs = &mut ws.regs;
        for (reg, xs) in f.inputs.iter().zip(inputs) {
            if let Some(r) = reg {
                regs[*r as usize][..n].copy_from_slice(&xs[..n]);
            }
        }
        if fused {
            for step in &f.steps {
                let out = fuse::step_out(step) as usize;
                let mut o = std::mem::take(&mut regs[out]);
                match step {
                    Step::Op(ins) => exec(ins, &self.imms, regs, &mut o[..n], n),
                    _ => exec_fused(step, &self.imms, regs, &mut o[..n], n),
                }
                regs[out] = o;
            }
        } else {
            for ins in &self.instrs {
                let out = ins.out as usize;
                let mut o = std::mem::take(&mut regs[out]);
                exec(ins, &self.imms, regs, &mut o[..n], n);
                regs[out] = o;
            }
        }
        match f.output {
            Output::Reg(r) => out.copy_from_slice(&regs[r as usize][..n]),
            Output::Imm(k) => out.fill(self.imms[k as usize]),
        }
    }
}

#[inline(always)]
fn map1<R: Real>(o: &mut [R], a: &[R], f: impl Fn(R) -> R) {
    for (o, &a) in o.iter_mut().zip(a) {
        *o = f(a);
    }
}

#[inline(always)]
fn map2<R: Real>(o: &mut [R], a: &[R], b: &[R], f: impl Fn(R, R) -> R) {
    for ((o, &a), &b) in o.iter_mut().zip(a).zip(b) {
        *o = f(a, b);
    }
}

macro_rules! unary_arms {
    ($op:expr, $o:expr, $a:expr; $($v:ident),*) => {
        match $op {
            $(Unary::$v => map1($o, $a, |x| unary(Unary::$v, x)),)*
        }
    };
}

macro_rules! binary_arms {
    ($op:expr, $o:expr, $a:expr, $b:expr; $($v:ident),*) => {
        match $op {
            $(Binary::$v => map2($o, $a, $b, |x, y| binary(Binary::$v, x, y)),)*
        }
    };
}

macro_rules! binary_imm_arms {
    ($op:expr, $o:expr, $a:expr, $k:expr, $imm_first:expr; $($v:ident),*) => {
        match ($op, $imm_first) {
            $(
                (Binary::$v, false) => map1($o, $a, |x| binary(Binary::$v, x, $k)),
                (Binary::$v, true) => map1($o, $a, |y| binary(Binary::$v, $k, y)),
            )*
        }
    };
}

/// One instruction over `n` points; `o` is the output register (taken out of `regs`).
#[inline(never)]
fn exec<R: Real>(ins: &Instr, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    let reg = |r: u32| &regs[r as usize][..n];
    match ins.op {
        Opcode::Unary(op) => unary_arms!(op, o, reg(ins.a);
            Neg, Square, Abs, Sign, Floor, Ceil, Round, Trunc, Sqrt, Exp, Exp2, Ln, Log2, Sin, Cos, Tan,
            Asin, Acos, Atan, Not),
        Opcode::Binary(op, Mode::RegReg) => binary_arms!(op, o, reg(ins.a), reg(ins.b);
            Add, Sub, Mul, Div, Min, Max, Pow, Atan2, Step, Lt, Le, Gt, Ge, Eq, Ne, And, Or),
        Opcode::Binary(op, mode) => {
            let imm_first = mode == Mode::ImmReg;
            let (r, k) = if imm_first {
                (ins.b, imms[ins.a as usize])
            } else {
                (ins.a, imms[ins.b as usize])
            };
            binary_imm_arms!(op, o, reg(r), k, imm_first;
                Add, Sub, Mul, Div, Min, Max, Pow, Atan2, Step, Lt, Le, Gt, Ge, Eq, Ne, And, Or)
        }
        Opcode::Splat => o.fill(imms[ins.a as usize]),
        Opcode::Select => {
            let (c, a, b) = (reg(ins.a), reg(ins.b), reg(ins.c));
            for (((o, &c), &a), &b) in o.iter_mut().zip(c).zip(a).zip(b) {
                *o = if truth(c) { a } else { b };
            }
        }
    }
}

/// `o[i] = comb(v(i))` for every point.
#[inline(always)]
fn with_comb<R: Real>(comb: Comb, regs: &[Vec<R>], o: &mut [R], v: impl Fn(usize) -> R) {
    let n = o.len();
    match comb {
        Comb::None => {
            for (i, o) in o.iter_mut().enumerate() {
                *o = v(i);
            }
        }
        Comb::MaxNeg { reg, reg_first } => {
            let c = &regs[reg as usize][..n];
            if reg_first {
                for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                    *o = binary(Binary::Max, c, -v(i));
                }
            } else {
                for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                    *o = binary(Binary::Max, -v(i), c);
                }
            }
        }
        Comb::Min { reg, reg_first } | Comb::Max { reg, reg_first } => {
            let c = &regs[reg as usize][..n];
            let op = match comb {
                Comb::Min { .. } => Binary::Min,
                _ => Binary::Max,
            };
            // Four loops, so that each has its operation and operand order fixed.
            match (op, reg_first) {
                (Binary::Min, true) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Min, c, v(i));
                    }
                }
                (Binary::Min, false) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Min, v(i), c);
                    }
                }
                (_, true) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Max, c, v(i));
                    }
                }
                (_, false) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Max, v(i), c);
                    }
                }
            }
        }
    }
}

/// As [`with_comb`], in two passes: `v` at every point, then the `min` or `max` with it.
/// For steps too large to be inlined into each of [`with_comb`]'s loops, where `v` would
/// stay a call per point.
#[inline(always)]
fn with_comb_after<R: Real>(comb: Comb, regs: &[Vec<R>], o: &mut [R], v: impl Fn(usize) -> R) {
    let mut tmp = [R::ZERO; BATCH];
    let n = o.len();
    let target = if comb == Comb::None {
        &mut *o
    } else {
        &mut tmp[..n]
    };
    for (i, t) in target.iter_mut().enumerate() {
        *t = v(i);
    }
    if comb != Comb::None {
        with_comb(comb, regs, o, |i| tmp[i]);
    }
}

/// One fused step over `o.len()` points; `o` is the output register (taken out of `regs`).
#[inline(never)]
fn exec_fused<R: Real>(step: &Step, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    let reg = |r: u32| &regs[r as usize][..n];
    match *step {
        Step::Op(ins) => exec(&ins, imms, regs, o, n),
        Step::SubSq { a, k, .. } => {
            let (a, k) = (reg(a), imms[k as usize]);
            map1(o, a, |x| {
                let t = x - k;
                t * t
            });
        }
        Step::Dist {
            n: lanes,
            x,
            k,
            lo,
            post,
            comb,
            ..
        } => {
            let k = k.map(|k| imms[k as usize]);
            let lo = lo.map(|k| imms[k as usize]);
            let post = imms[post as usize];
            let max = |t: R, lo: R| binary(Binary::Max, t, lo);
            let (x0, x1) = (reg(x[0]), reg(x[1]));
            if lanes == 2 {
                with_comb(comb, regs, o, |i| {
                    let a = max(x0[i] - k[0], lo[0]);
                    let b = max(x1[i] - k[1], lo[1]);
                    (a * a + b * b).sqrt() - post
                });
            } else {
                let x2 = reg(x[2]);
                with_comb(comb, regs, o, |i| {
                    let a = max(x0[i] - k[0], lo[0]);
                    let b = max(x1[i] - k[1], lo[1]);
                    let c = max(x2[i] - k[2], lo[2]);
                    (a * a + b * b + c * c).sqrt() - post
                });
            }
        }
        Step::Lin2 {
            a,
            oa,
            ka,
            b,
            ob,
            kb,
            sub,
            comb,
            ..
        } => {
            let (a, b) = (reg(a), reg(b));
            let [oa, ka, ob, kb] = [oa, ka, ob, kb].map(|k| imms[k as usize]);
            if sub {
                with_comb(comb, regs, o, |i| (a[i] - oa) * ka - (b[i] - ob) * kb);
            } else {
                with_comb(comb, regs, o, |i| (a[i] - oa) * ka + (b[i] - ob) * kb);
            }
        }
        Step::Box {
            n: lanes,
            last,
            x,
            a,
            b,
            lo,
            c,
            comb,
            ..
        } => {
            let [a, b, lo] = [a, b, lo].map(|ks| ks.map(|k| imms[k as usize]));
            let c = imms[c as usize];
            let (min, max) = (
                |x: R, y: R| binary(Binary::Min, x, y),
                |x: R, y: R| binary(Binary::Max, x, y),
            );
            let t = |x: R, l: usize| unary(Unary::Abs, x - a[l]) - b[l];
            let (x0, x1) = (reg(x[0]), reg(x[1]));
            if lanes == 2 {
                with_comb_after(comb, regs, o, |i| {
                    let (t0, t1) = (t(x0[i], 0), t(x1[i], 1));
                    let (m0, m1) = (max(t0, lo[0]), max(t1, lo[1]));
                    (m0 * m0 + m1 * m1).sqrt() + min(max(t0, t1), c)
                });
            } else {
                let x2 = reg(x[2]);
                // One loop per order of the sum, so that each is fixed in its loop.
                let lane = |i: usize| {
                    let (t0, t1, t2) = (t(x0[i], 0), t(x1[i], 1), t(x2[i], 2));
                    let m = [max(t0, lo[0]), max(t1, lo[1]), max(t2, lo[2])];
                    (m.map(|m| m * m), min(max(t0, max(t1, t2)), c))
                };
                match last {
                    2 => with_comb_after(comb, regs, o, |i| {
                        let ([s0, s1, s2], inside) = lane(i);
                        (s0 + s1 + s2).sqrt() + inside
                    }),
                    1 => with_comb_after(comb, regs, o, |i| {
                        let ([s0, s1, s2], inside) = lane(i);
                        (s0 + s2 + s1).sqrt() + inside
                    }),
                    _ => with_comb_after(comb, regs, o, |i| {
                        let ([s0, s1, s2], inside) = lane(i);
                        (s1 + s2 + s0).sqrt() + inside
                    }),
                }
            }
        }
        Step::Capsule {
            x,
            c,
            b,
            m,
            w,
            dd,
            lo,
            hi,
            post,
            pairwise,
            comb,
            ..
        } => {
            let [c, b, m] = [c, b, m].map(|ks| ks.map(|k| imms[k as usize]));
            let [w, dd, lo, hi, post] = [w, dd, lo, hi, post].map(|k| imms[k as usize]);
            let (x0, x1, x2) = (reg(x[0]), reg(x[1]), reg(x[2]));
            #[inline(always)]
            fn lane<R: Real, const PAIRWISE: bool>(
                p: [R; 3],
                [c, b, m]: [[R; 3]; 3],
                [w, dd, lo, hi, post]: [R; 5],
            ) -> R {
                let p = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                let q = [p[0] * b[0], p[1] * b[1], p[2] * b[2]];
                let d = if PAIRWISE {
                    (q[0] + q[1]) + (q[2] + w)
                } else {
                    ((q[0] + q[1]) + q[2]) + w
                };
                let h = binary(Binary::Min, binary(Binary::Max, d / dd, lo), hi);
                let v = [p[0] - h * m[0], p[1] - h * m[1], p[2] - h * m[2]];
                (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - post
            }
            let k = [w, dd, lo, hi, post];
            if pairwise {
                with_comb_after(comb, regs, o, |i| {
                    lane::<R, true>([x0[i], x1[i], x2[i]], [c, b, m], k)
                });
            } else {
                with_comb_after(comb, regs, o, |i| {
                    lane::<R, false>([x0[i], x1[i], x2[i]], [c, b, m], k)
                });
            }
        }
        Step::Smooth {
            a,
            b,
            max: is_max,
            k,
            lo,
            kd,
            k2,
            q,
            comb,
            ..
        } => {
            let (a, b) = (reg(a), reg(b));
            let [k, lo, kd, k2, q] = [k, lo, kd, k2, q].map(|k| imms[k as usize]);
            let s = |x: R, y: R| {
                let h = binary(Binary::Max, k - unary(Unary::Abs, x - y), lo) / kd;
                h * h * k2 * q
            };
            if is_max {
                with_comb_after(comb, regs, o, |i| {
                    binary(Binary::Max, a[i], b[i]) + s(a[i], b[i])
                });
            } else {
                with_comb_after(comb, regs, o, |i| {
                    binary(Binary::Min, a[i], b[i]) - s(a[i], b[i])
                });
            }
        }
    }
}

/// Scratch registers for one thread's evaluation; reusable across calls and tapes.
#[derive(Clone, Debug, Default)]
pub struct Workspace<R> {
    regs: Vec<Vec<R>>,
}

pub type Workspace64 = Workspace<f64>;
pub type Workspace32 = Workspace<f32>;

impl<R: Real> Workspace<R> {
    pub fn new() -> Self {
        Workspace { regs: Vec::new() }
    }

    fn ensure(&mut self, n_regs: usize) {
        while self.regs.len() < n_regs {
            self.regs.push(vec![R::ZERO; BATCH]);
        }
    }
}

/// A scene's field compiled for batched evaluation in f64 and f32.
#[derive(Clone, Debug)]
pub struct Tape {
    dim: usize,
    prog64: Program<f64>,
    prog32: Program<f32>,
}

impl Tape {
    /// Compiles `scene`'s field, with the params at their defaults.
    pub fn new(scene: &Scene) -> Tape {
        Tape {
            dim: scene.dim,
            prog64: build::compile(scene),
            prog32: build::compile(scene),
        }
    }

    /// The scene's dimension (2 or 3).
    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn program64(&self) -> &Program<f64> {
        &self.prog64
    }

    pub fn program32(&self) -> &Program<f32> {
        &self.prog32
    }

    /// Sets param `index` (its unused components are ignored), as
    /// [`super::Evaluator64::set_param`] does.
    pub fn set_param(&mut self, index: usize, value: [f64; 4]) {
        set_param(&mut self.prog64, index, value);
        set_param(&mut self.prog32, index, value);
    }

    /// The field at `out.len()` points in f64, on this thread. For a 2D scene `zs` is
    /// ignored.
    pub fn eval_f64(
        &self,
        ws: &mut Workspace64,
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalError> {
        self.eval(ws, xs, ys, zs, out)
    }

    /// The field at `out.len()` points in f32, on this thread.
    pub fn eval_f32(
        &self,
        ws: &mut Workspace32,
        xs: &[f32],
        ys: &[f32],
        zs: &[f32],
        out: &mut [f32],
    ) -> Result<(), EvalError> {
        self.eval(ws, xs, ys, zs, out)
    }

    /// The field at many points, batches spread over rayon's threads.
    pub fn eval_many<R: Real>(
        &self,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        let zs = self.check_lengths(xs, ys, zs, out.len())?;
        let prog = R::program(self);
        out.par_chunks_mut(BATCH)
            .enumerate()
            .for_each_init(Workspace::new, |ws, (i, chunk)| {
                let r = i * BATCH..i * BATCH + chunk.len();
                let z = zs.map_or(&xs[r.clone()], |z| &z[r.clone()]);
                prog.run_batch(true, ws, [&xs[r.clone()], &ys[r.clone()], z], chunk);
            });
        Ok(())
    }

    /// The field at `out.len()` points, on this thread, in either precision.
    pub fn eval<R: Real>(
        &self,
        ws: &mut Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        self.eval_with(true, ws, xs, ys, zs, out)
    }

    /// As [`Self::eval`], running the tape's instructions one by one instead of its fused
    /// steps (the same results): what fusing gains, measured.
    pub fn eval_unfused<R: Real>(
        &self,
        ws: &mut Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        self.eval_with(false, ws, xs, ys, zs, out)
    }

    fn eval_with<R: Real>(
        &self,
        fused: bool,
        ws: &mut Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        let zs = self.check_lengths(xs, ys, zs, out.len())?;
        let prog = R::program(self);
        for (i, chunk) in out.chunks_mut(BATCH).enumerate() {
            let r = i * BATCH..i * BATCH + chunk.len();
            let z = zs.map_or(&xs[r.clone()], |z| &z[r.clone()]);
            prog.run_batch(fused, ws, [&xs[r.clone()], &ys[r.clone()], z], chunk);
        }
        Ok(())
    }

    /// `zs` if the scene reads it.
    fn check_lengths<'a, R>(
        &self,
        xs: &[R],
        ys: &[R],
        zs: &'a [R],
        n: usize,
    ) -> Result<Option<&'a [R]>, EvalError> {
        let z_len = if self.dim == 3 { zs.len() } else { n };
        for got in [xs.len(), ys.len(), z_len] {
            if got != n {
                return Err(EvalError::Length { expected: n, got });
            }
        }
        Ok((self.dim == 3).then_some(zs))
    }
}

fn set_param<R: Real>(prog: &mut Program<R>, index: usize, value: [f64; 4]) {
    if let Some(slots) = prog.params.get(index) {
        for (slot, v) in slots.iter().zip(value) {
            if let Some(k) = slot {
                prog.imms[*k as usize] = R::from_f64(v);
            }
        }
    }
}
