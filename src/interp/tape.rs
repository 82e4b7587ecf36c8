//! The tape: a scene's field compiled to a flat list of scalar instructions, evaluated over
//! batches of points.
//!
//! [`Tape::new`] walks the field's graph once per precision, inlining every library call,
//! splitting each value into the four lanes [`super::value`] gives it (scalars splatted,
//! unused vector lanes zero) and emitting one scalar instruction per live lane operation.
//! On the way it folds constants (operations on constants become constants, kept as
//! immediates: an instruction may read one operand from the immediate table instead of a
//! register), drops lanes nobody reads, shares equal instructions, and finally allocates
//! registers by liveness, so a register is reused once its value is dead.
//!
//! Evaluation is structure-of-arrays: a register holds one value for each of up to
//! [`BATCH`] points, and each instruction is one plain loop over those slices, which the
//! compiler vectorises. Params are immediates that [`Tape::set_param`] overwrites.
//!
//! The tape follows the reference evaluator's floating-point operations exactly, in order:
//! in f64 its results are bit-for-bit those of [`super::Evaluator64`]. In f32 the reference
//! uses glam's SIMD `Vec4`, whose `dot` adds lanes pairwise and whose `floor`, `ceil` and
//! `trunc` return `+0.0` for `-0.0`; on x86 with SSE2 the f32 tape copies both, and is then
//! bit-for-bit equal to [`super::Evaluator32`] as well.

use std::collections::HashMap;
use std::ops::{Add, Div, Mul, Neg, Sub};

use rayon::prelude::*;

use crate::interp::EvalError;
use crate::ir::{BinaryOp, Body, MathFn, Op, Scene, Ty};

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
                    // glam's SSE2 floor: truncate through i32 below 2^23, else unchanged.
                    if <$R>::abs(self) < 8388608.0 {
                        let t = (self as i32) as $R;
                        if t > self {
                            t - 1.0
                        } else {
                            t
                        }
                    } else {
                        self
                    }
                } else {
                    <$R>::floor(self)
                }
            }
            #[inline(always)]
            fn ceil(self) -> Self {
                if $pairwise {
                    if <$R>::abs(self) < 8388608.0 {
                        let t = (self as i32) as $R;
                        if t < self {
                            t + 1.0
                        } else {
                            t
                        }
                    } else {
                        self
                    }
                } else {
                    <$R>::ceil(self)
                }
            }
            #[inline(always)]
            fn trunc(self) -> Self {
                if $pairwise {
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
    /// The registers the point's coordinates are copied into (`None`: unused).
    inputs: [Option<u32>; 3],
    output: Output,
    /// For each param, the immediates holding its components (`None`: no such component).
    params: Vec<[Option<u32>; 4]>,
}

impl<R: Real> Program<R> {
    pub fn instrs(&self) -> &[Instr] {
        &self.instrs
    }

    pub fn n_regs(&self) -> usize {
        self.n_regs
    }

    /// Evaluates at most [`BATCH`] points.
    fn run_batch(&self, ws: &mut Workspace<R>, inputs: [&[R]; 3], out: &mut [R]) {
        let n = out.len();
        ws.ensure(self.n_regs);
        let regs = &mut ws.regs;
        for (reg, xs) in self.inputs.iter().zip(inputs) {
            if let Some(r) = reg {
                regs[*r as usize][..n].copy_from_slice(&xs[..n]);
            }
        }
        for ins in &self.instrs {
            let mut o = std::mem::take(&mut regs[ins.out as usize]);
            exec(ins, &self.imms, regs, &mut o[..n], n);
            regs[ins.out as usize] = o;
        }
        match self.output {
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
            prog64: compile(scene),
            prog32: compile(scene),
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
                prog.run_batch(ws, [&xs[r.clone()], &ys[r.clone()], z], chunk);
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
        let zs = self.check_lengths(xs, ys, zs, out.len())?;
        let prog = R::program(self);
        for (i, chunk) in out.chunks_mut(BATCH).enumerate() {
            let r = i * BATCH..i * BATCH + chunk.len();
            let z = zs.map_or(&xs[r.clone()], |z| &z[r.clone()]);
            prog.run_batch(ws, [&xs[r.clone()], &ys[r.clone()], z], chunk);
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

// ---------------------------------------------------------------------------------------
// Compilation.

/// A scalar while compiling: an SSA value (the point's coordinates are 0, 1 and 2; the
/// result of instruction `k` is `3 + k`) or an immediate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum S {
    Val(u32),
    Imm(u32),
}

/// A value's four lanes.
type Lanes = [S; 4];

const N_INPUTS: u32 = 3;

struct Builder<'s, R> {
    scene: &'s Scene,
    /// SSA instructions; operands are `S` (an unused operand is `S::Imm(0)`).
    code: Vec<(Opcode, [S; 3])>,
    /// Per SSA value: it is never `-0.0` (so adding `+0.0` to it changes nothing).
    no_neg_zero: Vec<bool>,
    imms: Vec<R>,
    /// Per immediate: a constant (not a param), so it may be folded.
    is_const: Vec<bool>,
    consts: HashMap<u64, u32>,
    cse: HashMap<(Opcode, [S; 3]), S>,
    params: Vec<Lanes>,
    param_slots: Vec<[Option<u32>; 4]>,
}

fn compile<R: Real>(scene: &Scene) -> Program<R> {
    let mut b = Builder::<R> {
        scene,
        code: Vec::new(),
        no_neg_zero: vec![false; N_INPUTS as usize],
        imms: Vec::new(),
        is_const: Vec::new(),
        consts: HashMap::new(),
        cse: HashMap::new(),
        params: Vec::new(),
        param_slots: Vec::new(),
    };
    let zero = b.constant(R::ZERO);
    for p in &scene.params {
        let mut slots = [None; 4];
        let mut lanes = [zero; 4];
        for (j, (slot, lane)) in slots.iter_mut().zip(&mut lanes).enumerate() {
            if j < p.ty.width() {
                let k = b.imms.len() as u32;
                b.imms.push(R::from_f64(p.default[j]));
                b.is_const.push(false);
                *slot = Some(k);
                *lane = S::Imm(k);
            }
        }
        b.param_slots.push(slots);
        let lanes = b.fit(lanes, p.ty);
        b.params.push(lanes);
    }
    let z = if scene.dim == 3 { S::Val(2) } else { zero };
    let point = [S::Val(0), S::Val(1), z, zero];
    let result = b.body(&scene.field, &[point])[0];
    b.finish(result)
}

impl<R: Real> Builder<'_, R> {
    fn constant(&mut self, x: R) -> S {
        if let Some(&k) = self.consts.get(&x.bits()) {
            return S::Imm(k);
        }
        let k = self.imms.len() as u32;
        self.imms.push(x);
        self.is_const.push(true);
        self.consts.insert(x.bits(), k);
        S::Imm(k)
    }

    fn const_value(&self, s: S) -> Option<R> {
        match s {
            S::Imm(k) if self.is_const[k as usize] => Some(self.imms[k as usize]),
            _ => None,
        }
    }

    fn is_const_eq(&self, s: S, x: R) -> bool {
        self.const_value(s).is_some_and(|c| c.bits() == x.bits())
    }

    fn no_neg_zero(&self, s: S) -> bool {
        match s {
            S::Val(v) => self.no_neg_zero[v as usize],
            S::Imm(_) => self.const_value(s).is_some_and(|c| !c.is_neg_zero()),
        }
    }

    fn push(&mut self, op: Opcode, args: [S; 3], no_neg_zero: bool) -> S {
        if let Some(&s) = self.cse.get(&(op, args)) {
            return s;
        }
        let s = S::Val(N_INPUTS + self.code.len() as u32);
        self.code.push((op, args));
        self.no_neg_zero.push(no_neg_zero);
        self.cse.insert((op, args), s);
        s
    }

    /// A register holding `s`.
    fn in_reg(&mut self, s: S) -> S {
        match s {
            S::Val(_) => s,
            S::Imm(_) => {
                let nz = self.no_neg_zero(s);
                self.push(Opcode::Splat, [s, S::Imm(0), S::Imm(0)], nz)
            }
        }
    }

    fn un(&mut self, op: Unary, a: S) -> S {
        if let Some(x) = self.const_value(a) {
            return self.constant(unary(op, x));
        }
        let a = self.in_reg(a);
        let nz = match op {
            Unary::Square | Unary::Abs | Unary::Exp | Unary::Exp2 | Unary::Not => true,
            Unary::Sqrt => self.no_neg_zero(a),
            _ => false,
        };
        self.push(Opcode::Unary(op), [a, S::Imm(0), S::Imm(0)], nz)
    }

    fn bin(&mut self, op: Binary, a: S, b: S) -> S {
        if let (Some(x), Some(y)) = (self.const_value(a), self.const_value(b)) {
            return self.constant(binary(op, x, y));
        }
        // Identities that hold for every value, in both precisions.
        let neg_zero = -R::ZERO;
        match op {
            Binary::Add if self.is_const_eq(b, neg_zero) => return a,
            Binary::Add if self.is_const_eq(a, neg_zero) => return b,
            Binary::Add if self.is_const_eq(b, R::ZERO) && self.no_neg_zero(a) => return a,
            Binary::Add if self.is_const_eq(a, R::ZERO) && self.no_neg_zero(b) => return b,
            Binary::Sub if self.is_const_eq(b, R::ZERO) => return a,
            Binary::Mul | Binary::Div if self.is_const_eq(b, R::ONE) => return a,
            Binary::Mul if self.is_const_eq(a, R::ONE) => return b,
            _ => {}
        }
        if op == Binary::Mul && a == b {
            if let S::Val(_) = a {
                return self.push(
                    Opcode::Unary(Unary::Square),
                    [a, S::Imm(0), S::Imm(0)],
                    true,
                );
            }
        }
        let nz = match op {
            Binary::Add => self.no_neg_zero(a) || self.no_neg_zero(b),
            Binary::Mul => a == b,
            Binary::Min | Binary::Max => self.no_neg_zero(a) && self.no_neg_zero(b),
            Binary::Step
            | Binary::Lt
            | Binary::Le
            | Binary::Gt
            | Binary::Ge
            | Binary::Eq
            | Binary::Ne
            | Binary::And
            | Binary::Or => true,
            _ => false,
        };
        let commutes = matches!(
            op,
            Binary::Add | Binary::Mul | Binary::Eq | Binary::Ne | Binary::And | Binary::Or
        );
        let mirrored = match op {
            Binary::Lt => Some(Binary::Gt),
            Binary::Gt => Some(Binary::Lt),
            Binary::Le => Some(Binary::Ge),
            Binary::Ge => Some(Binary::Le),
            _ => None,
        };
        let (op, a, b) = match (a, b) {
            (S::Imm(_), S::Imm(_)) => (op, self.in_reg(a), b),
            (S::Imm(_), S::Val(_)) if commutes => (op, b, a),
            (S::Imm(_), S::Val(_)) if mirrored.is_some() => (mirrored.unwrap_or(op), b, a),
            (S::Val(x), S::Val(y)) if commutes && y < x => (op, b, a),
            _ => (op, a, b),
        };
        let mode = match (a, b) {
            (S::Val(_), S::Val(_)) => Mode::RegReg,
            (S::Val(_), S::Imm(_)) => Mode::RegImm,
            _ => Mode::ImmReg,
        };
        self.push(Opcode::Binary(op, mode), [a, b, S::Imm(0)], nz)
    }

    fn select(&mut self, c: S, a: S, b: S) -> S {
        if let Some(x) = self.const_value(c) {
            return if truth(x) { a } else { b };
        }
        if a == b {
            return a;
        }
        let c = self.in_reg(c);
        let nz = self.no_neg_zero(a) && self.no_neg_zero(b);
        let (a, b) = (self.in_reg(a), self.in_reg(b));
        self.push(Opcode::Select, [c, a, b], nz)
    }

    fn zero(&mut self) -> S {
        self.constant(R::ZERO)
    }

    fn fit(&mut self, v: Lanes, ty: Ty) -> Lanes {
        let z = self.zero();
        match ty.width() {
            1 => [v[0]; 4],
            2 => [v[0], v[1], z, z],
            3 => [v[0], v[1], v[2], z],
            _ => v,
        }
    }

    fn lanes_un(&mut self, op: Unary, a: Lanes) -> Lanes {
        a.map(|x| self.un(op, x))
    }

    fn lanes_bin(&mut self, op: Binary, a: Lanes, b: Lanes) -> Lanes {
        [0, 1, 2, 3].map(|i| self.bin(op, a[i], b[i]))
    }

    fn splat(&mut self, x: R) -> Lanes {
        [self.constant(x); 4]
    }

    /// glam's `dot` on four lanes, in the reference evaluator's order.
    fn dot(&mut self, a: Lanes, b: Lanes) -> S {
        let p = self.lanes_bin(Binary::Mul, a, b);
        if R::DOT_PAIRWISE {
            let xz = self.bin(Binary::Add, p[0], p[2]);
            let yw = self.bin(Binary::Add, p[1], p[3]);
            self.bin(Binary::Add, xz, yw)
        } else {
            let xy = self.bin(Binary::Add, p[0], p[1]);
            let xyz = self.bin(Binary::Add, xy, p[2]);
            self.bin(Binary::Add, xyz, p[3])
        }
    }

    fn len(&mut self, v: Lanes, ty: Ty) -> S {
        if ty.is_vector() {
            let d = self.dot(v, v);
            self.un(Unary::Sqrt, d)
        } else {
            self.un(Unary::Abs, v[0])
        }
    }

    /// Inlines `body` with the given arguments; its result's lanes.
    fn body(&mut self, body: &Body, args: &[Lanes]) -> Lanes {
        let g = &body.graph;
        let mut vals: Vec<Lanes> = Vec::with_capacity(g.len());
        for (_, node) in g.nodes() {
            let ty = node.ty;
            let v = match &node.op {
                Op::Const(x) => self.splat(R::from_f64(x.0)),
                Op::Bool(x) => self.splat(boolean(*x)),
                Op::Arg(i) => match args.get(*i as usize) {
                    Some(a) => *a,
                    None => self.splat(R::ZERO),
                },
                Op::Param(i) => match self.params.get(*i as usize) {
                    Some(p) => *p,
                    None => self.splat(R::ZERO),
                },
                Op::Neg(a) => self.lanes_un(Unary::Neg, vals[a.index()]),
                Op::Not(a) => [self.un(Unary::Not, vals[a.index()][0]); 4],
                Op::Binary(op, a, b) => self.binary_op(*op, vals[a.index()], vals[b.index()], ty),
                Op::Math(f, a) => {
                    let z = self.splat(R::ZERO);
                    let arg = |i: usize| a.get(i).map_or(z, |id| vals[id.index()]);
                    let a_ty = a.first().map_or(Ty::F32, |id| g.node(*id).ty);
                    self.math(*f, [arg(0), arg(1), arg(2)], a_ty, ty)
                }
                Op::Compose(parts) => {
                    let z = self.zero();
                    let mut out = [z; 4];
                    if let [p] = &parts[..] {
                        if g.node(*p).ty == Ty::F32 {
                            let x = vals[p.index()][0];
                            vals.push(self.fit([x; 4], ty));
                            continue;
                        }
                    }
                    let mut k = 0;
                    for p in parts.iter().take(4) {
                        let lanes = vals[p.index()];
                        for &x in lanes.iter().take(g.node(*p).ty.width()) {
                            if k < 4 {
                                out[k] = x;
                            }
                            k += 1;
                        }
                    }
                    self.fit(out, ty)
                }
                Op::Swizzle(a, s) => {
                    let v = vals[a.index()];
                    let mut out = [self.zero(); 4];
                    for (o, &i) in out.iter_mut().zip(s.lanes()) {
                        *o = v[(i & 3) as usize];
                    }
                    self.fit(out, ty)
                }
                Op::Select(c, a, b) => {
                    let (c, a, b) = (vals[c.index()][0], vals[a.index()], vals[b.index()]);
                    [0, 1, 2, 3].map(|i| self.select(c, a[i], b[i]))
                }
                Op::Call(f, a) => {
                    let args: Vec<Lanes> = a.iter().take(8).map(|id| vals[id.index()]).collect();
                    let scene = self.scene;
                    self.body(&scene.function(*f).body, &args)
                }
            };
            vals.push(v);
        }
        match vals.get(body.result.index()) {
            Some(v) => *v,
            None => self.splat(R::ZERO),
        }
    }

    fn binary_op(&mut self, op: BinaryOp, a: Lanes, b: Lanes, ty: Ty) -> Lanes {
        let lanewise = |this: &mut Self, op: Binary| {
            let v = this.lanes_bin(op, a, b);
            this.fit(v, ty)
        };
        let first = |this: &mut Self, op: Binary| [this.bin(op, a[0], b[0]); 4];
        match op {
            BinaryOp::Add => lanewise(self, Binary::Add),
            BinaryOp::Sub => lanewise(self, Binary::Sub),
            BinaryOp::Mul => lanewise(self, Binary::Mul),
            BinaryOp::Div => lanewise(self, Binary::Div),
            BinaryOp::Lt => first(self, Binary::Lt),
            BinaryOp::Le => first(self, Binary::Le),
            BinaryOp::Gt => first(self, Binary::Gt),
            BinaryOp::Ge => first(self, Binary::Ge),
            BinaryOp::Eq => first(self, Binary::Eq),
            BinaryOp::Ne => first(self, Binary::Ne),
            BinaryOp::And => first(self, Binary::And),
            BinaryOp::Or => first(self, Binary::Or),
        }
    }

    /// A built-in function, following [`super::value`]'s `math` lane for lane.
    fn math(&mut self, f: MathFn, [a, b, c]: [Lanes; 3], a_ty: Ty, ty: Ty) -> Lanes {
        use Binary as B;
        use Unary as U;
        let r = match f {
            MathFn::Abs => self.lanes_un(U::Abs, a),
            MathFn::Sign => self.lanes_un(U::Sign, a),
            MathFn::Floor => self.lanes_un(U::Floor, a),
            MathFn::Ceil => self.lanes_un(U::Ceil, a),
            MathFn::Round => self.lanes_un(U::Round, a),
            MathFn::Trunc => self.lanes_un(U::Trunc, a),
            MathFn::Fract => {
                let fl = self.lanes_un(U::Floor, a);
                self.lanes_bin(B::Sub, a, fl)
            }
            MathFn::Sqrt => self.lanes_un(U::Sqrt, a),
            MathFn::InverseSqrt => {
                let s = self.lanes_un(U::Sqrt, a);
                let one = self.splat(R::ONE);
                self.lanes_bin(B::Div, one, s)
            }
            MathFn::Exp => self.lanes_un(U::Exp, a),
            MathFn::Exp2 => self.lanes_un(U::Exp2, a),
            MathFn::Log => self.lanes_un(U::Ln, a),
            MathFn::Log2 => self.lanes_un(U::Log2, a),
            MathFn::Sin => self.lanes_un(U::Sin, a),
            MathFn::Cos => self.lanes_un(U::Cos, a),
            MathFn::Tan => self.lanes_un(U::Tan, a),
            MathFn::Asin => self.lanes_un(U::Asin, a),
            MathFn::Acos => self.lanes_un(U::Acos, a),
            MathFn::Atan => self.lanes_un(U::Atan, a),
            MathFn::Radians => {
                let k = self.splat(R::radians_factor());
                self.lanes_bin(B::Mul, a, k)
            }
            MathFn::Degrees => {
                let k = self.splat(R::degrees_factor());
                self.lanes_bin(B::Mul, a, k)
            }
            MathFn::Normalize => {
                let l = self.len(a, a_ty);
                self.lanes_bin(B::Div, a, [l; 4])
            }
            MathFn::Length => [self.len(a, a_ty); 4],
            MathFn::Distance => {
                let d = self.lanes_bin(B::Sub, a, b);
                [self.len(d, a_ty); 4]
            }
            MathFn::Dot => [self.dot(a, b); 4],
            MathFn::Cross => {
                let mut lane = |i: usize, j: usize| {
                    let p = self.bin(B::Mul, a[i], b[j]);
                    let q = self.bin(B::Mul, a[j], b[i]);
                    self.bin(B::Sub, p, q)
                };
                let (x, y, z) = (lane(1, 2), lane(2, 0), lane(0, 1));
                [x, y, z, self.zero()]
            }
            MathFn::Min => self.lanes_bin(B::Min, a, b),
            MathFn::Max => self.lanes_bin(B::Max, a, b),
            MathFn::Mod => {
                let q = self.lanes_bin(B::Div, a, b);
                let fl = self.lanes_un(U::Floor, q);
                let m = self.lanes_bin(B::Mul, b, fl);
                self.lanes_bin(B::Sub, a, m)
            }
            MathFn::Pow => self.lanes_bin(B::Pow, a, b),
            MathFn::Step => self.lanes_bin(B::Step, a, b),
            MathFn::Atan2 => self.lanes_bin(B::Atan2, a, b),
            MathFn::Clamp => {
                let hi = self.lanes_bin(B::Max, a, b);
                self.lanes_bin(B::Min, hi, c)
            }
            MathFn::Mix => {
                let one = self.splat(R::ONE);
                let w = self.lanes_bin(B::Sub, one, c);
                let l = self.lanes_bin(B::Mul, a, w);
                let r = self.lanes_bin(B::Mul, b, c);
                self.lanes_bin(B::Add, l, r)
            }
            MathFn::Smoothstep => {
                let num = self.lanes_bin(B::Sub, c, a);
                let den = self.lanes_bin(B::Sub, b, a);
                let q = self.lanes_bin(B::Div, num, den);
                let zero = self.splat(R::ZERO);
                let one = self.splat(R::ONE);
                let lo = self.lanes_bin(B::Max, q, zero);
                let t = self.lanes_bin(B::Min, lo, one);
                let tt = self.lanes_bin(B::Mul, t, t);
                let two = self.splat(R::from_f64(2.0));
                let three = self.splat(R::from_f64(3.0));
                let t2 = self.lanes_bin(B::Mul, t, two);
                let w = self.lanes_bin(B::Sub, three, t2);
                self.lanes_bin(B::Mul, tt, w)
            }
        };
        self.fit(r, ty)
    }

    /// Drops dead instructions and allocates registers by liveness.
    fn finish(self, result: S) -> Program<R> {
        let n_vals = N_INPUTS as usize + self.code.len();
        let vals_of = |args: &[S; 3]| {
            let mut out = [None; 3];
            for (o, a) in out.iter_mut().zip(args) {
                if let S::Val(v) = a {
                    *o = Some(*v as usize);
                }
            }
            out
        };
        // Schedule depth-first from the result, operands in order, so that one subtree is
        // finished before the next begins and few values are live at once (source order
        // would compute every primitive of a CSG tree before combining any). Instructions
        // the result does not depend on are never reached.
        let n_in = N_INPUTS as usize;
        let mut done = vec![false; n_vals];
        let mut order: Vec<usize> = Vec::new();
        if let S::Val(root) = result {
            let mut stack: Vec<(usize, usize)> = vec![(root as usize, 0)];
            while let Some(top) = stack.last_mut() {
                let (v, i) = *top;
                if v < n_in {
                    done[v] = true;
                    stack.pop();
                } else if i < 3 {
                    top.1 += 1;
                    if let Some(a) = vals_of(&self.code[v - n_in].1)[i] {
                        if !done[a] {
                            stack.push((a, 0));
                        }
                    }
                } else {
                    done[v] = true;
                    order.push(v - n_in);
                    stack.pop();
                }
            }
        }
        // Liveness: the position in `order` of the last instruction reading each value.
        let mut last_use = vec![usize::MAX; n_vals];
        for (pos, &k) in order.iter().enumerate() {
            for v in vals_of(&self.code[k].1).into_iter().flatten() {
                last_use[v] = pos;
            }
        }
        if let S::Val(v) = result {
            last_use[v as usize] = usize::MAX;
        }
        let mut reg_of = vec![u32::MAX; n_vals];
        let mut free: Vec<u32> = Vec::new();
        let mut n_regs = 0u32;
        let mut alloc = |free: &mut Vec<u32>| {
            free.pop().unwrap_or_else(|| {
                n_regs += 1;
                n_regs - 1
            })
        };
        let mut inputs = [None; 3];
        for (i, input) in inputs.iter_mut().enumerate() {
            if done[i] {
                let r = alloc(&mut free);
                reg_of[i] = r;
                *input = Some(r);
            }
        }
        let mut instrs = Vec::with_capacity(order.len());
        for (pos, &k) in order.iter().enumerate() {
            let (op, args) = &self.code[k];
            let out = alloc(&mut free);
            reg_of[n_in + k] = out;
            let operand = |s: S| match s {
                S::Val(v) => reg_of[v as usize],
                S::Imm(k) => k,
            };
            instrs.push(Instr {
                op: *op,
                out,
                a: operand(args[0]),
                b: operand(args[1]),
                c: operand(args[2]),
            });
            let mut seen = [usize::MAX; 3];
            for (j, a) in vals_of(args).into_iter().enumerate() {
                if let Some(a) = a {
                    if last_use[a] == pos && !seen.contains(&a) {
                        free.push(reg_of[a]);
                    }
                    seen[j] = a;
                }
            }
        }
        let output = match result {
            S::Val(v) => Output::Reg(reg_of[v as usize]),
            S::Imm(k) => Output::Imm(k),
        };
        Program {
            instrs,
            imms: self.imms,
            n_regs: n_regs as usize,
            inputs,
            output,
            params: self.param_slots,
        }
    }
}
