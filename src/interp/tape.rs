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
        let avx2 = !ws.portable && has_avx2();
        let regs = &mut ws.regs;
        for (reg, xs) in f.inputs.iter().zip(inputs) {
            if let Some(r) = reg {
                regs[*r as usize][..n].copy_from_slice(&xs[..n]);
            }
        }
        let imms = &self.imms;
        if fused {
            for step in &f.steps {
                let out = fuse::step_out(step) as usize;
                let mut o = std::mem::take(&mut regs[out]);
                let o_n = &mut o[..n];
                match (step, avx2) {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `avx2` only where the CPU has it.
                    (Step::Op(ins), true) => unsafe { exec_avx2(ins, imms, regs, o_n, n) },
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: as above.
                    (_, true) => unsafe { exec_fused_avx2(step, imms, regs, o_n, n) },
                    (Step::Op(ins), _) => exec(ins, imms, regs, o_n, n),
                    _ => exec_fused(step, imms, regs, o_n, n),
                }
                regs[out] = o;
            }
        } else {
            for ins in &self.instrs {
                let out = ins.out as usize;
                let mut o = std::mem::take(&mut regs[out]);
                let o_n = &mut o[..n];
                match avx2 {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `avx2` only where the CPU has it.
                    true => unsafe { exec_avx2(ins, imms, regs, o_n, n) },
                    _ => exec(ins, imms, regs, o_n, n),
                }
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
    exec_body(ins, imms, regs, o, n)
}

/// One fused step over `o.len()` points; `o` is the output register (taken out of `regs`).
#[inline(never)]
fn exec_fused<R: Real>(step: &Step, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    exec_fused_body(step, imms, regs, o, n)
}

/// [`exec`] compiled for AVX2: twice the lanes per vector, the same operations (the
/// compiler never contracts a multiply and an add, and every other operation is exactly
/// rounded in either instruction set), so the same bits.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn exec_avx2<R: Real>(ins: &Instr, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    exec_body(ins, imms, regs, o, n)
}

/// [`exec_fused`] compiled for AVX2, as [`exec_avx2`].
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn exec_fused_avx2<R: Real>(
    step: &Step,
    imms: &[R],
    regs: &[Vec<R>],
    o: &mut [R],
    n: usize,
) {
    exec_fused_body(step, imms, regs, o, n)
}

/// Whether this CPU runs the AVX2 copies of the loops (checked once, then cached by std).
#[inline]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[inline(always)]
fn exec_body<R: Real>(ins: &Instr, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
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

#[inline(always)]
fn exec_fused_body<R: Real>(step: &Step, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    let reg = |r: u32| &regs[r as usize][..n];
    match *step {
        // Not reached from `run_batch`, which gives instructions to `exec` (inlining it
        // here too would make this function too large for its loops' closures to be
        // inlined, and so vectorised).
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
            let k = BoxK {
                a: a.map(|k| imms[k as usize]),
                b: b.map(|k| imms[k as usize]),
                lo: lo.map(|k| imms[k as usize]),
                c: imms[c as usize],
            };
            let (x0, x1) = (reg(x[0]), reg(x[1]));
            let x2 = if lanes == 3 { reg(x[2]) } else { x0 };
            into_comb!(comb, regs, o, |t| match (lanes, last) {
                (2, _) => {
                    for ((t, &p), &q) in t.iter_mut().zip(x0).zip(x1) {
                        *t = box2(p, q, &k);
                    }
                }
                (_, 2) => box3_loop::<R, 2>(t, [x0, x1, x2], &k),
                (_, 1) => box3_loop::<R, 1>(t, [x0, x1, x2], &k),
                _ => box3_loop::<R, 0>(t, [x0, x1, x2], &k),
            });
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
            let k = CapsuleK {
                c,
                b,
                m,
                w,
                dd,
                lo,
                hi,
                post,
            };
            let xs = [reg(x[0]), reg(x[1]), reg(x[2])];
            into_comb!(comb, regs, o, |t| if pairwise {
                capsule_loop::<R, true>(t, xs, &k)
            } else {
                capsule_loop::<R, false>(t, xs, &k)
            });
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
            let k = [k, lo, kd, k2, q].map(|k| imms[k as usize]);
            into_comb!(comb, regs, o, |t| if is_max {
                for ((t, &x), &y) in t.iter_mut().zip(a).zip(b) {
                    *t = smooth::<R, true>(x, y, k);
                }
            } else {
                for ((t, &x), &y) in t.iter_mut().zip(a).zip(b) {
                    *t = smooth::<R, false>(x, y, k);
                }
            });
        }
    }
}

// The larger steps' values at one point, as functions (always inlined) rather than
// closures: a closure this large is not always inlined into its loop, which then calls it
// at every point instead of being vectorised (and, in the AVX2 copy, is not compiled for
// AVX2).

/// `body` writes the step's value into `t`, which is `o` itself, or a scratch buffer
/// whose values are then combined (`min`/`max`) into `o`.
macro_rules! into_comb {
    ($comb:expr, $regs:expr, $o:expr, |$t:ident| $body:expr) => {{
        let mut tmp = [R::ZERO; BATCH];
        let n = $o.len();
        {
            let $t: &mut [R] = if $comb == Comb::None {
                &mut *$o
            } else {
                &mut tmp[..n]
            };
            $body;
        }
        if $comb != Comb::None {
            with_comb($comb, $regs, $o, |i| tmp[i]);
        }
    }};
}
use into_comb;

/// The constants of a [`Step::Box`].
struct BoxK<R> {
    a: [R; 3],
    b: [R; 3],
    lo: [R; 3],
    c: R,
}

/// `abs(x - a) - b` for lane `l` of a box.
#[inline(always)]
fn box_t<R: Real>(x: R, l: usize, k: &BoxK<R>) -> R {
    unary(Unary::Abs, x - k.a[l]) - k.b[l]
}

#[inline(always)]
fn box2<R: Real>(x0: R, x1: R, k: &BoxK<R>) -> R {
    let (t0, t1) = (box_t(x0, 0, k), box_t(x1, 1, k));
    let (m0, m1) = (
        binary(Binary::Max, t0, k.lo[0]),
        binary(Binary::Max, t1, k.lo[1]),
    );
    (m0 * m0 + m1 * m1).sqrt() + binary(Binary::Min, binary(Binary::Max, t0, t1), k.c)
}

/// A three-lane box whose sum of squares adds lane `LAST` last.
#[inline(always)]
fn box3<R: Real, const LAST: usize>(x: [R; 3], k: &BoxK<R>) -> R {
    let (t0, t1, t2) = (box_t(x[0], 0, k), box_t(x[1], 1, k), box_t(x[2], 2, k));
    let max = |x: R, y: R| binary(Binary::Max, x, y);
    let [s0, s1, s2] = [(t0, 0), (t1, 1), (t2, 2)].map(|(t, l)| {
        let m = max(t, k.lo[l]);
        m * m
    });
    let sum = match LAST {
        2 => s0 + s1 + s2,
        1 => s0 + s2 + s1,
        _ => s1 + s2 + s0,
    };
    sum.sqrt() + binary(Binary::Min, max(t0, max(t1, t2)), k.c)
}

#[inline(always)]
fn box3_loop<R: Real, const LAST: usize>(t: &mut [R], [x0, x1, x2]: [&[R]; 3], k: &BoxK<R>) {
    for (((t, &p), &q), &r) in t.iter_mut().zip(x0).zip(x1).zip(x2) {
        *t = box3::<R, LAST>([p, q, r], k);
    }
}

/// The constants of a [`Step::Capsule`].
struct CapsuleK<R> {
    c: [R; 3],
    b: [R; 3],
    m: [R; 3],
    w: R,
    dd: R,
    lo: R,
    hi: R,
    post: R,
}

#[inline(always)]
fn capsule<R: Real, const PAIRWISE: bool>(p: [R; 3], k: &CapsuleK<R>) -> R {
    let p = [p[0] - k.c[0], p[1] - k.c[1], p[2] - k.c[2]];
    let q = [p[0] * k.b[0], p[1] * k.b[1], p[2] * k.b[2]];
    let d = if PAIRWISE {
        (q[0] + q[1]) + (q[2] + k.w)
    } else {
        ((q[0] + q[1]) + q[2]) + k.w
    };
    let h = binary(Binary::Min, binary(Binary::Max, d / k.dd, k.lo), k.hi);
    let v = [p[0] - h * k.m[0], p[1] - h * k.m[1], p[2] - h * k.m[2]];
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - k.post
}

#[inline(always)]
fn capsule_loop<R: Real, const PAIRWISE: bool>(
    t: &mut [R],
    [x0, x1, x2]: [&[R]; 3],
    k: &CapsuleK<R>,
) {
    for (((t, &p), &q), &r) in t.iter_mut().zip(x0).zip(x1).zip(x2) {
        *t = capsule::<R, PAIRWISE>([p, q, r], k);
    }
}

/// The polynomial smooth minimum (or maximum) of `x` and `y`, `k` = `[k, lo, kd, k2, q]`.
#[inline(always)]
fn smooth<R: Real, const MAX: bool>(x: R, y: R, [k, lo, kd, k2, q]: [R; 5]) -> R {
    let h = binary(Binary::Max, k - unary(Unary::Abs, x - y), lo) / kd;
    let s = h * h * k2 * q;
    if MAX {
        binary(Binary::Max, x, y) + s
    } else {
        binary(Binary::Min, x, y) - s
    }
}

/// Scratch registers for one thread's evaluation; reusable across calls and tapes.
///
/// Where the CPU has AVX2 (x86-64, detected at run time), the evaluator runs copies of its
/// loops compiled for it, with the same results; a [`Workspace::portable`] one keeps to
/// the instruction set the crate was compiled for.
#[derive(Clone, Debug, Default)]
pub struct Workspace<R> {
    regs: Vec<Vec<R>>,
    portable: bool,
}

pub type Workspace64 = Workspace<f64>;
pub type Workspace32 = Workspace<f32>;

impl<R: Real> Workspace<R> {
    pub fn new() -> Self {
        Workspace {
            regs: Vec::new(),
            portable: false,
        }
    }

    /// A workspace whose evaluations use only the instruction set the crate was compiled
    /// for (SSE2 on x86-64 by default), even where the CPU has wider vectors: to measure
    /// or test that path.
    pub fn portable() -> Self {
        Workspace {
            regs: Vec::new(),
            portable: true,
        }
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
