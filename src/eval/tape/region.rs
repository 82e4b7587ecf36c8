//! Evaluation over boxes, and the tape simplified for a box.
//!
//! [`Program::eval_region`] runs the program's SSA instructions on intervals: each value is
//! an [`Interval`] that holds every value the point evaluator can return for any point of
//! the box (its own rounding included), and a flag for whether it may be NaN. Params enter
//! as their value, or as their declared range ([`Region::set_param_range`]).
//!
//! Why no outward rounding is needed for `+ - * /`, `sqrt` and the other exactly rounded
//! operations: the interval's ends are computed in the program's own precision with the
//! same round-to-nearest as the point evaluator, and rounding is monotone, so for `x` in
//! `[a, b]` and `y` in `[c, d]`, `fl(x + y)` lies in `[fl(a + c), fl(b + d)]` (the same for
//! the corners of a product or a quotient). The library's `exp`, `ln`, `sin` and the other
//! transcendental functions are not exactly rounded; their ends are widened by
//! [`LIBM_ULPS`] units in the last place, sound while the platform's functions are within
//! 1.5 units of the exact value (they are within 1 on the platforms this runs on).
//!
//! Operations that may produce NaN or an infinity over part of a box (`sqrt` of a range
//! reaching below 0, a division by a range holding 0, `ln`, `pow`, `inf - inf`) set the
//! NaN flag and give the whole line where the ends are unknown, never a narrower answer.
//!
//! Each `min`, `max` and select records a [`Choice`]: whether one operand decided it at
//! every point of the box. [`Program::simplify`] then rewrites the program for that box:
//! a decided operation becomes its operand, the instructions nothing reads any more are
//! dropped (with the immediates nothing reads), and the rest is fused and allocated afresh.
//! [`Program::simplified`] stops before fusing: a [`Simplified`] program can be evaluated
//! over smaller boxes and simplified again, and is fused only where it is run
//! ([`Simplified::assemble`]), since fusing costs more than the other two steps together. For every point of the box the
//! simplified program performs the same operations on the same values as the full one,
//! so it gives the same bits.

use super::isa::{Binary, Instr, Mode, Opcode, Output, Real, Unary};
use super::Program;

/// Units in the last place the ends of a transcendental function's range are widened by.
pub const LIBM_ULPS: u32 = 4;

/// A closed range of values `[lo, hi]`, and whether NaN is among them too.
///
/// `lo` and `hi` bound the values that are not NaN; a value that is only ever NaN is the
/// whole line with `nan` set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval<R> {
    pub lo: R,
    pub hi: R,
    pub nan: bool,
}

fn is_nan<R: Real>(x: R) -> bool {
    x.partial_cmp(&x).is_none()
}

fn inf<R: Real>() -> R {
    R::from_f64(f64::INFINITY)
}

fn min2<R: Real>(a: R, b: R) -> R {
    if b < a {
        b
    } else {
        a
    }
}

fn max2<R: Real>(a: R, b: R) -> R {
    if b > a {
        b
    } else {
        a
    }
}

fn down<R: Real>(mut x: R, n: u32) -> R {
    for _ in 0..n {
        x = x.next_down();
    }
    x
}

fn up<R: Real>(mut x: R, n: u32) -> R {
    for _ in 0..n {
        x = x.next_up();
    }
    x
}

impl<R: Real> Interval<R> {
    /// Every value, and NaN if `nan`.
    pub fn whole(nan: bool) -> Self {
        Interval {
            lo: -inf::<R>(),
            hi: inf::<R>(),
            nan,
        }
    }

    /// One value (NaN gives the whole line, flagged).
    pub fn point(x: R) -> Self {
        if is_nan(x) {
            Self::whole(true)
        } else {
            Interval {
                lo: x,
                hi: x,
                nan: false,
            }
        }
    }

    /// `[lo, hi]`; ends that are NaN widen to the whole line on their side.
    pub fn new(lo: R, hi: R) -> Self {
        let lo = if is_nan(lo) { -inf::<R>() } else { lo };
        let hi = if is_nan(hi) { inf::<R>() } else { hi };
        Interval { lo, hi, nan: false }
    }

    fn with_nan(mut self, nan: bool) -> Self {
        self.nan |= nan;
        self
    }

    /// Whether `x` is one of the values.
    pub fn contains(&self, x: R) -> bool {
        if is_nan(x) {
            self.nan
        } else {
            self.lo <= x && x <= self.hi
        }
    }

    /// Whether 0 lies in the range.
    pub fn has_zero(&self) -> bool {
        self.lo <= R::ZERO && self.hi >= R::ZERO
    }

    fn unbounded(&self) -> bool {
        self.lo == -inf::<R>() || self.hi == inf::<R>()
    }

    /// The smallest range holding both.
    pub fn hull(self, o: Self) -> Self {
        Interval {
            lo: min2(self.lo, o.lo),
            hi: max2(self.hi, o.hi),
            nan: self.nan || o.nan,
        }
    }

    /// Widened by `n` units in the last place on each side.
    fn widen(self, n: u32) -> Self {
        Interval {
            lo: down(self.lo, n),
            hi: up(self.hi, n),
            nan: self.nan,
        }
    }

    fn truthy(&self) -> bool {
        // NaN is true (`x != 0`).
        self.lo > R::ZERO || self.hi < R::ZERO
    }

    fn falsy(&self) -> bool {
        !self.nan && self.lo == R::ZERO && self.hi == R::ZERO
    }
}

fn boolean<R: Real>(t: bool, f: bool) -> Interval<R> {
    match (t, f) {
        (true, _) => Interval::point(R::ONE),
        (_, true) => Interval::point(R::ZERO),
        _ => Interval::new(R::ZERO, R::ONE),
    }
}

/// The hull of the products (or quotients) of the corners, NaN corners left out.
fn corners<R: Real>(vals: [R; 4], nan: bool) -> Interval<R> {
    let mut lo = inf::<R>();
    let mut hi = -inf::<R>();
    let mut any = false;
    for v in vals {
        if !is_nan(v) {
            any = true;
            lo = min2(lo, v);
            hi = max2(hi, v);
        }
    }
    if any {
        Interval { lo, hi, nan }
    } else {
        Interval::whole(true)
    }
}

/// A monotone function applied to the ends (`increasing` or not), widened for the
/// library's rounding.
fn monotone<R: Real>(x: Interval<R>, f: impl Fn(R) -> R, increasing: bool) -> Interval<R> {
    let (a, b) = (f(x.lo), f(x.hi));
    let (lo, hi) = if increasing { (a, b) } else { (b, a) };
    Interval::new(lo, hi).widen(LIBM_ULPS).with_nan(x.nan)
}

fn clamp_to<R: Real>(x: Interval<R>, lo: f64, hi: f64) -> Interval<R> {
    Interval {
        lo: max2(x.lo, R::from_f64(lo)),
        hi: min2(x.hi, R::from_f64(hi)),
        nan: x.nan,
    }
}

/// Whether `[a, b]` holds a point `c + k·period` (with a small margin for the rounding of
/// the test itself).
fn holds_phase(a: f64, b: f64, c: f64, period: f64) -> bool {
    let margin = 1e-9 * (1.0 + a.abs().max(b.abs()));
    let k = ((a - margin - c) / period).ceil();
    c + k * period <= b + margin
}

fn trig<R: Real>(x: Interval<R>, sin: bool) -> Interval<R> {
    let f = |v: R| if sin { v.sin() } else { v.cos() };
    let (a, b) = (x.lo.to_f64(), x.hi.to_f64());
    if !(a.is_finite() && b.is_finite()) || b - a >= std::f64::consts::TAU || a.abs() > 1e6 {
        // Infinite arguments give NaN.
        return Interval::new(-R::ONE, R::ONE).with_nan(x.nan || x.unbounded());
    }
    let half_pi = std::f64::consts::FRAC_PI_2;
    let (top, bottom) = if sin {
        (half_pi, -half_pi)
    } else {
        (0.0, std::f64::consts::PI)
    };
    let (fa, fb) = (f(x.lo), f(x.hi));
    let mut r = Interval::new(min2(fa, fb), max2(fa, fb)).widen(LIBM_ULPS);
    if holds_phase(a, b, top, std::f64::consts::TAU) {
        r.hi = R::ONE;
    }
    if holds_phase(a, b, bottom, std::f64::consts::TAU) {
        r.lo = -R::ONE;
    }
    clamp_to(r, -1.0, 1.0).with_nan(x.nan)
}

/// The interval of a unary operation over `x`.
#[inline]
pub(super) fn unary<R: Real>(op: Unary, x: Interval<R>) -> Interval<R> {
    unary_in(op, x)
}

/// [`unary`], inlined into the region evaluator's loop.
#[inline(always)]
fn unary_in<R: Real>(op: Unary, x: Interval<R>) -> Interval<R> {
    let zero = R::ZERO;
    match op {
        Unary::Neg => Interval {
            lo: -x.hi,
            hi: -x.lo,
            nan: x.nan,
        },
        Unary::Abs => {
            let (a, b) = (x.lo.abs(), x.hi.abs());
            let lo = if x.has_zero() { zero } else { min2(a, b) };
            Interval {
                lo,
                hi: max2(a, b),
                nan: x.nan,
            }
        }
        Unary::Square => {
            let (a, b) = (x.lo.abs(), x.hi.abs());
            let m = min2(a, b);
            let lo = if x.has_zero() { zero } else { m * m };
            let n = max2(a, b);
            Interval {
                lo,
                hi: n * n,
                nan: x.nan,
            }
        }
        Unary::Sign => {
            let mut r: Option<Interval<R>> = None;
            let mut add = |v: R| {
                let p = Interval::point(v);
                r = Some(r.map_or(p, |q| q.hull(p)));
            };
            if x.hi > zero {
                add(R::ONE);
            }
            if x.lo < zero {
                add(-R::ONE);
            }
            if x.has_zero() {
                add(zero);
            }
            r.unwrap_or(Interval::whole(true)).with_nan(x.nan)
        }
        Unary::Floor => Interval::new(x.lo.floor(), x.hi.floor()).with_nan(x.nan),
        Unary::Ceil => Interval::new(x.lo.ceil(), x.hi.ceil()).with_nan(x.nan),
        Unary::Round => Interval::new(x.lo.round(), x.hi.round()).with_nan(x.nan),
        Unary::Trunc => Interval::new(x.lo.trunc(), x.hi.trunc()).with_nan(x.nan),
        Unary::Sqrt => {
            if x.hi < zero {
                return Interval::whole(true);
            }
            let lo = if x.lo < zero { zero } else { x.lo.sqrt() };
            Interval {
                lo,
                hi: x.hi.sqrt(),
                nan: x.nan || x.lo < zero,
            }
        }
        Unary::Exp => clamp_to(monotone(x, |v| v.exp(), true), 0.0, f64::INFINITY),
        Unary::Exp2 => clamp_to(monotone(x, |v| v.exp2(), true), 0.0, f64::INFINITY),
        Unary::Ln | Unary::Log2 => {
            if x.hi < zero {
                return Interval::whole(true);
            }
            let f = |v: R| if op == Unary::Ln { v.ln() } else { v.log2() };
            let lo = if x.lo <= zero {
                -inf::<R>()
            } else {
                down(f(x.lo), LIBM_ULPS)
            };
            Interval {
                lo,
                hi: up(f(x.hi), LIBM_ULPS),
                nan: x.nan || x.lo < zero,
            }
        }
        Unary::Sin => trig(x, true),
        Unary::Cos => trig(x, false),
        Unary::Tan => {
            let (a, b) = (x.lo.to_f64(), x.hi.to_f64());
            let pi = std::f64::consts::PI;
            if !(a.is_finite() && b.is_finite())
                || b - a >= pi
                || a.abs() > 1e6
                || holds_phase(a, b, std::f64::consts::FRAC_PI_2, pi)
            {
                return Interval::whole(x.nan || x.unbounded());
            }
            monotone(x, |v| v.tan(), true)
        }
        Unary::Asin | Unary::Acos => {
            let one = R::ONE;
            if x.hi < -one || x.lo > one {
                return Interval::whole(true);
            }
            let outside = x.lo < -one || x.hi > one;
            let d = clamp_to(x, -1.0, 1.0);
            let r = if op == Unary::Asin {
                monotone(d, |v| v.asin(), true)
            } else {
                monotone(d, |v| v.acos(), false)
            };
            r.with_nan(outside)
        }
        Unary::Atan => {
            let h = std::f64::consts::FRAC_PI_2;
            clamp_to(monotone(x, |v| v.atan(), true), -h - 1e-6, h + 1e-6)
        }
        Unary::Not => boolean(x.falsy(), x.truthy()),
    }
}

/// The kind of tree a value's threshold in [`Parts::decide_trees`] belongs to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Tree {
    #[default]
    None,
    Min,
    Max,
}

/// Which operand decided a `min`, `max` or select at every point of a box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// Either may win somewhere (or the instruction chooses nothing).
    Both,
    /// Always the first operand (`min`/`max`: `a`; select: its `then` value).
    First,
    /// Always the second (`min`/`max`: `b`; select: its `else` value).
    Second,
}

/// The interval of a binary operation over `x` and `y`, and which operand decided a
/// `min` or `max`.
#[inline]
pub(super) fn binary<R: Real>(op: Binary, x: Interval<R>, y: Interval<R>) -> (Interval<R>, Choice) {
    binary_in(op, x, y)
}

/// [`binary`], inlined into the region evaluator's loop.
#[inline(always)]
fn binary_in<R: Real>(op: Binary, x: Interval<R>, y: Interval<R>) -> (Interval<R>, Choice) {
    let nan = x.nan || y.nan;
    let ninf = -inf::<R>();
    let pinf = inf::<R>();
    let r = match op {
        Binary::Add => {
            let bad = (x.lo == ninf && y.hi == pinf) || (x.hi == pinf && y.lo == ninf);
            Interval::new(x.lo + y.lo, x.hi + y.hi).with_nan(nan || bad)
        }
        Binary::Sub => {
            let bad = (x.hi == pinf && y.hi == pinf) || (x.lo == ninf && y.lo == ninf);
            Interval::new(x.lo - y.hi, x.hi - y.lo).with_nan(nan || bad)
        }
        Binary::Mul => {
            let bad = (x.has_zero() && y.unbounded()) || (y.has_zero() && x.unbounded());
            corners(
                [x.lo * y.lo, x.lo * y.hi, x.hi * y.lo, x.hi * y.hi],
                nan || bad,
            )
        }
        Binary::Div => {
            if y.has_zero() {
                Interval::whole(true)
            } else {
                let bad = x.unbounded() && y.unbounded();
                corners(
                    [x.lo / y.lo, x.lo / y.hi, x.hi / y.lo, x.hi / y.hi],
                    nan || bad,
                )
            }
        }
        Binary::Min => {
            // `if y < x { y } else { x }`: NaN in either keeps `x`.
            let mut r = Interval {
                lo: min2(x.lo, y.lo),
                hi: min2(x.hi, y.hi),
                nan: x.nan,
            };
            if y.nan {
                r = r.hull(Interval { nan: false, ..x });
            }
            let choice = if x.hi <= y.lo {
                Choice::First
            } else if !nan && y.hi < x.lo {
                Choice::Second
            } else {
                Choice::Both
            };
            return (r, choice);
        }
        Binary::Max => {
            let mut r = Interval {
                lo: max2(x.lo, y.lo),
                hi: max2(x.hi, y.hi),
                nan: x.nan,
            };
            if y.nan {
                r = r.hull(Interval { nan: false, ..x });
            }
            let choice = if x.lo >= y.hi {
                Choice::First
            } else if !nan && y.lo > x.hi {
                Choice::Second
            } else {
                Choice::Both
            };
            return (r, choice);
        }
        Binary::Pow => {
            if x.lo > R::ZERO && !x.unbounded() && !y.unbounded() {
                let p = |a: R, b: R| a.powf(b);
                let c = corners(
                    [p(x.lo, y.lo), p(x.lo, y.hi), p(x.hi, y.lo), p(x.hi, y.hi)],
                    nan,
                );
                clamp_to(c.widen(LIBM_ULPS), 0.0, f64::INFINITY)
            } else {
                Interval::whole(true)
            }
        }
        Binary::Atan2 => {
            // `atan2(y = x, x = y)`: monotone along every edge of a box right of the axis.
            let pi = std::f64::consts::PI;
            if y.lo > R::ZERO && !x.unbounded() && !y.unbounded() {
                let p = |a: R, b: R| a.atan2(b);
                corners(
                    [p(x.lo, y.lo), p(x.lo, y.hi), p(x.hi, y.lo), p(x.hi, y.hi)],
                    nan,
                )
                .widen(LIBM_ULPS)
            } else {
                Interval::new(R::from_f64(-pi), R::from_f64(pi))
                    .widen(LIBM_ULPS)
                    .with_nan(nan)
            }
        }
        Binary::Step => {
            // `if y < x { 0 } else { 1 }`.
            let zero = !nan && y.hi < x.lo;
            let one = x.hi <= y.lo;
            boolean(one, zero)
        }
        Binary::Lt => boolean(!nan && x.hi < y.lo, x.lo >= y.hi),
        Binary::Le => boolean(!nan && x.hi <= y.lo, x.lo > y.hi),
        Binary::Gt => boolean(!nan && x.lo > y.hi, x.hi <= y.lo),
        Binary::Ge => boolean(!nan && x.lo >= y.hi, x.hi < y.lo),
        Binary::Eq => {
            let single = x.lo == x.hi && y.lo == y.hi && x.lo == y.lo;
            boolean(!nan && single, x.hi < y.lo || y.hi < x.lo)
        }
        Binary::Ne => {
            let single = x.lo == x.hi && y.lo == y.hi && x.lo == y.lo;
            boolean(x.hi < y.lo || y.hi < x.lo, !nan && single)
        }
        Binary::And => boolean(x.truthy() && y.truthy(), x.falsy() || y.falsy()),
        Binary::Or => boolean(x.truthy() || y.truthy(), x.falsy() && y.falsy()),
    };
    (r, Choice::Both)
}

/// Scratch space for evaluating programs over boxes, and what the last evaluation chose.
#[derive(Clone, Debug, Default)]
pub struct Region<R> {
    vals: Vec<Interval<R>>,
    imms: Vec<Interval<R>>,
    choices: Vec<Choice>,
    /// Params taken as a range instead of their value: (index, low, high).
    ranges: Vec<(usize, f64, f64)>,
    /// Scratch of [`Parts::decide_trees`]: reads of each value (saturating), and each
    /// value's threshold in the tree of `min`s or `max`s it belongs to.
    uses: Vec<u8>,
    bound: Vec<(Tree, R)>,
}

impl<R: Real> Region<R> {
    pub fn new() -> Self {
        Region {
            vals: Vec::new(),
            imms: Vec::new(),
            choices: Vec::new(),
            ranges: Vec::new(),
            uses: Vec::new(),
            bound: Vec::new(),
        }
    }

    /// Takes param `index` as every value in `[lo, hi]` (each component), so that an
    /// evaluation, and a program simplified from it, hold for every value in the range.
    pub fn set_param_range(&mut self, index: usize, lo: f64, hi: f64) {
        self.ranges.retain(|r| r.0 != index);
        self.ranges.push((index, lo, hi));
    }

    /// What the last evaluation chose, one entry per SSA instruction.
    pub fn choices(&self) -> &[Choice] {
        &self.choices
    }

    /// How many `min`, `max` and selects the last evaluation decided.
    pub fn decided(&self) -> usize {
        self.choices.iter().filter(|c| **c != Choice::Both).count()
    }
}

/// Where a simplified instruction finds an operand: an SSA value or an immediate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Src {
    Val(u32),
    Imm(u32),
}

impl<R: Real> Program<R> {
    /// The field at `out.len()` points on this thread, running the fused steps: how a
    /// simplified program is evaluated. Each coordinate slice must be at least that long
    /// (`zs` is not read by a 2D program; pass any slice).
    pub fn eval_points(
        &self,
        ws: &mut super::Workspace<R>,
        [xs, ys, zs]: [&[R]; 3],
        out: &mut [R],
    ) -> Result<(), super::EvalError> {
        let n = out.len();
        for got in [xs.len(), ys.len()] {
            if got < n {
                return Err(super::EvalError::Length { expected: n, got });
            }
        }
        let zs = if self.plain.inputs[2].is_some() || self.fused.inputs[2].is_some() {
            if zs.len() < n {
                return Err(super::EvalError::Length {
                    expected: n,
                    got: zs.len(),
                });
            }
            zs
        } else {
            xs
        };
        for (i, chunk) in out.chunks_mut(super::BATCH).enumerate() {
            let r = i * super::BATCH..i * super::BATCH + chunk.len();
            self.run_batch(true, ws, [&xs[r.clone()], &ys[r.clone()], &zs[r]], chunk);
        }
        Ok(())
    }

    /// The number of SSA instructions (what region evaluation and simplification walk).
    pub fn ssa_len(&self) -> usize {
        self.ssa.len()
    }

    /// The field over the box `bx` (`[low, high]` per axis; a 2D program ignores z), with
    /// the choices recorded in `region` for [`Self::simplify`].
    pub fn eval_region(&self, region: &mut Region<R>, bx: [[R; 2]; 3]) -> Interval<R> {
        self.parts().eval_region(region, bx)
    }

    /// The SSA form and what it reads, borrowed.
    fn parts(&self) -> Parts<'_, R> {
        Parts {
            ssa: &self.ssa,
            n_vals: self.n_vals,
            output: self.ssa_output,
            imms: &self.imms,
            params: &self.params,
            param_imms: &self.param_imms,
        }
    }

    /// This program simplified for the box `region` was last evaluated over (with this
    /// program), not yet fused and allocated: cheaper where it only serves to evaluate and
    /// simplify smaller boxes; [`Simplified::assemble`] makes it runnable.
    pub fn simplified(&self, region: &Region<R>) -> Simplified<R> {
        self.parts().simplified(region)
    }

    /// This program simplified for the box `region` was last evaluated over (with this
    /// program): every decided `min`, `max` and select replaced by its operand, dead
    /// instructions dropped, fused and allocated afresh. At every point of that box it
    /// returns the same bits as `self`.
    pub fn simplify(&self, region: &Region<R>) -> Program<R> {
        self.simplified(region).assemble()
    }
}

/// A program's SSA form and what it reads, borrowed.
#[derive(Clone, Copy)]
struct Parts<'a, R> {
    ssa: &'a [Instr],
    n_vals: usize,
    output: Output,
    imms: &'a [R],
    params: &'a [[Option<u32>; 4]],
    param_imms: &'a [u32],
}

/// A program simplified for a box ([`Program::simplified`]), in SSA form only: it can be
/// evaluated over (smaller) boxes and simplified again, and [`Self::assemble`]d into a
/// runnable [`Program`] with the same bits.
#[derive(Clone, Debug)]
pub struct Simplified<R> {
    ssa: Vec<Instr>,
    n_vals: usize,
    output: Output,
    imms: Vec<R>,
    params: Vec<[Option<u32>; 4]>,
    param_imms: Vec<u32>,
}

impl<R: Real> Simplified<R> {
    fn parts(&self) -> Parts<'_, R> {
        Parts {
            ssa: &self.ssa,
            n_vals: self.n_vals,
            output: self.output,
            imms: &self.imms,
            params: &self.params,
            param_imms: &self.param_imms,
        }
    }

    /// As [`Program::eval_region`].
    pub fn eval_region(&self, region: &mut Region<R>, bx: [[R; 2]; 3]) -> Interval<R> {
        self.parts().eval_region(region, bx)
    }

    /// As [`Program::simplified`].
    pub fn simplified(&self, region: &Region<R>) -> Simplified<R> {
        self.parts().simplified(region)
    }

    /// The number of SSA instructions.
    pub fn ssa_len(&self) -> usize {
        self.ssa.len()
    }

    /// A hash of the whole program (instructions, immediates' bits, params): equal
    /// programs hash equal.
    pub fn content_hash(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = rustc_hash::FxHasher::default();
        for ins in &self.ssa {
            (ins.op, ins.out, ins.a, ins.b, ins.c).hash(&mut h);
        }
        self.n_vals.hash(&mut h);
        match self.output {
            Output::Reg(v) => (0u8, v).hash(&mut h),
            Output::Imm(k) => (1u8, k).hash(&mut h),
        }
        for v in &self.imms {
            v.bits().hash(&mut h);
        }
        self.params.hash(&mut h);
        self.param_imms.hash(&mut h);
        h.finish()
    }

    /// Whether `other` is the same program (immediates compared by their bits).
    pub fn same(&self, other: &Simplified<R>) -> bool {
        self.ssa == other.ssa
            && self.n_vals == other.n_vals
            && self.output == other.output
            && self.imms.len() == other.imms.len()
            && self
                .imms
                .iter()
                .zip(&other.imms)
                .all(|(a, b)| a.bits() == b.bits())
            && self.params == other.params
            && self.param_imms == other.param_imms
    }

    /// The runnable program: fused and allocated.
    pub fn assemble(self) -> Program<R> {
        Program::assemble_fused(
            self.ssa,
            self.n_vals,
            self.output,
            self.imms,
            self.params,
            self.param_imms,
        )
    }
}

impl<R: Real> Parts<'_, R> {
    /// The field over the box `bx` (`[low, high]` per axis; a 2D program ignores z), with
    /// the choices recorded in `region` for [`Self::simplify`].
    fn eval_region(&self, region: &mut Region<R>, bx: [[R; 2]; 3]) -> Interval<R> {
        let Region {
            vals,
            imms,
            choices,
            ranges,
            uses,
            bound,
        } = region;
        imms.clear();
        imms.extend(self.imms.iter().map(|&v| Interval::point(v)));
        for &(index, lo, hi) in ranges.iter() {
            for slot in self.params.get(index).into_iter().flatten().flatten() {
                if let Some(iv) = imms.get_mut(*slot as usize) {
                    *iv = Interval::new(R::from_f64(lo), R::from_f64(hi));
                }
            }
        }
        vals.clear();
        vals.resize(self.n_vals, Interval::whole(true));
        for (v, [lo, hi]) in vals.iter_mut().zip(bx) {
            *v = Interval::new(lo, hi);
        }
        choices.clear();
        choices.reserve(self.ssa.len());
        let whole = Interval::whole(true);
        // The SSA is built by the compiler: every operand names an earlier value or an
        // immediate, and every output a value below `n_vals`.
        for ins in self.ssa {
            let val = |k: u32| vals[k as usize];
            let imm = |k: u32| imms[k as usize];
            let (iv, choice) = match ins.op {
                Opcode::Unary(u) => (unary_in(u, val(ins.a)), Choice::Both),
                Opcode::Binary(b, mode) => {
                    let (x, y) = match mode {
                        Mode::RegReg => (val(ins.a), val(ins.b)),
                        Mode::RegImm => (val(ins.a), imm(ins.b)),
                        Mode::ImmReg => (imm(ins.a), val(ins.b)),
                    };
                    binary_in(b, x, y)
                }
                Opcode::Splat => (imm(ins.a), Choice::Both),
                Opcode::Select => {
                    let (c, t, e) = (val(ins.a), val(ins.b), val(ins.c));
                    if c.truthy() {
                        (t, Choice::First)
                    } else if c.falsy() {
                        (e, Choice::Second)
                    } else {
                        (t.hull(e), Choice::Both)
                    }
                }
            };
            vals[ins.out as usize] = iv;
            choices.push(choice);
        }
        self.decide_trees(vals, imms, choices, uses, bound);
        match self.output {
            Output::Reg(v) => vals.get(v as usize).copied().unwrap_or(whole),
            Output::Imm(k) => imms.get(k as usize).copied().unwrap_or(whole),
        }
    }

    /// Decides more of the `min`s and `max`s than each one's operands alone can: in a tree
    /// of `min`s (each inner one read by its parent only), the value is the least of the
    /// tree's leaves, so a leaf whose low end lies above the high end of another leaf
    /// never gives it, wherever it sits in the tree (`max` trees likewise). Walking down
    /// from each tree's root, every operand of an undecided `min` gets a threshold: the
    /// least of the high ends of its sibling and of the thresholds above; an operand whose
    /// low end is above its threshold is never the tree's value, and its `min` keeps the
    /// other operand.
    ///
    /// The bits are the full program's: over values that are not NaN a `min` tree returns
    /// the first leaf (operands in order) holding the least value (a tie keeps the first
    /// operand), and a dropped leaf is strictly above some other leaf everywhere in the box,
    /// so it never holds the least value and dropping it moves no leaf ahead of that one.
    /// A `min` with an operand that may be NaN passes no threshold down (NaN as the first
    /// operand wins, as the second loses), and a decided one is its kept operand.
    fn decide_trees(
        &self,
        vals: &[Interval<R>],
        imms: &[Interval<R>],
        choices: &mut [Choice],
        uses: &mut Vec<u8>,
        bound: &mut Vec<(Tree, R)>,
    ) {
        let open = self
            .ssa
            .iter()
            .zip(choices.iter())
            .filter(|(ins, c)| {
                **c == Choice::Both
                    && matches!(ins.op, Opcode::Binary(Binary::Min | Binary::Max, _))
            })
            .count();
        if open < 2 {
            return;
        }
        uses.clear();
        uses.resize(self.n_vals, 0);
        for ins in self.ssa {
            for v in reg_operands(ins) {
                if let Some(u) = uses.get_mut(v as usize) {
                    *u = u.saturating_add(1);
                }
            }
        }
        if let Output::Reg(v) = self.output {
            if let Some(u) = uses.get_mut(v as usize) {
                *u = u.saturating_add(1);
            }
        }
        bound.clear();
        bound.resize(self.n_vals, (Tree::None, R::ZERO));
        let whole = Interval::whole(true);
        for (k, ins) in self.ssa.iter().enumerate().rev() {
            let (tree, mode) = match ins.op {
                Opcode::Binary(Binary::Min, mode) => (Tree::Min, mode),
                Opcode::Binary(Binary::Max, mode) => (Tree::Max, mode),
                _ => continue,
            };
            let above = match bound.get(ins.out as usize) {
                Some(&(t, b)) if t == tree => Some(b),
                _ => None,
            };
            let val = |v: u32| vals.get(v as usize).copied().unwrap_or(whole);
            let imm = |v: u32| imms.get(v as usize).copied().unwrap_or(whole);
            // The operands' ranges, and their values where they are tree nodes.
            let (x, xr, y, yr) = match mode {
                Mode::RegReg => (val(ins.a), Some(ins.a), val(ins.b), Some(ins.b)),
                Mode::RegImm => (val(ins.a), Some(ins.a), imm(ins.b), None),
                Mode::ImmReg => (imm(ins.a), None, val(ins.b), Some(ins.b)),
            };
            let mut pass = |r: Option<u32>, b: Option<R>| {
                if let (Some(r), Some(b)) = (r, b) {
                    if uses.get(r as usize) == Some(&1) {
                        if let Some(slot) = bound.get_mut(r as usize) {
                            *slot = (tree, b);
                        }
                    }
                }
            };
            match choices[k] {
                // A decided one is its kept operand, bit for bit.
                Choice::First => pass(xr, above),
                Choice::Second => pass(yr, above),
                Choice::Both => {
                    if x.nan || y.nan {
                        continue;
                    }
                    let (bx, by) = match tree {
                        Tree::Min => (
                            above.map_or(y.hi, |b| min2(b, y.hi)),
                            above.map_or(x.hi, |b| min2(b, x.hi)),
                        ),
                        _ => (
                            above.map_or(y.lo, |b| max2(b, y.lo)),
                            above.map_or(x.lo, |b| max2(b, x.lo)),
                        ),
                    };
                    let never = |v: Interval<R>, b: R| match tree {
                        Tree::Min => v.lo > b,
                        _ => v.hi < b,
                    };
                    if never(x, bx) {
                        choices[k] = Choice::Second;
                    } else if never(y, by) {
                        choices[k] = Choice::First;
                    }
                    pass(xr, Some(bx));
                    pass(yr, Some(by));
                }
            }
        }
    }

    fn simplified(&self, region: &Region<R>) -> Simplified<R> {
        SCRATCH.with(|sc| {
            let mut sc = sc.borrow_mut();
            self.simplified_with(region, &mut sc)
        })
    }

    fn simplified_with(&self, region: &Region<R>, sc: &mut Scratch) -> Simplified<R> {
        let (mut out, n_vals, mut output) =
            simplify_fast(self.ssa, self.n_vals, self.output, &region.choices, sc);
        // Only the immediates the kept instructions read travel along (renumbered in the
        // order they are first read), so that evaluating and simplifying the small program
        // again costs what it keeps, not what the whole tape holds.
        let new_of = &mut sc.new_of;
        new_of.clear();
        new_of.resize(self.imms.len(), u32::MAX);
        let mut imms: Vec<R> = Vec::new();
        let mut take = |k: &mut u32| {
            if let Some(slot) = new_of.get_mut(*k as usize) {
                if *slot == u32::MAX {
                    *slot = imms.len() as u32;
                    imms.push(self.imms[*k as usize]);
                }
                *k = *slot;
            }
        };
        for ins in &mut out {
            match ins.op {
                Opcode::Binary(_, Mode::RegImm) => take(&mut ins.b),
                Opcode::Binary(_, Mode::ImmReg) | Opcode::Splat => take(&mut ins.a),
                _ => {}
            }
        }
        if let Output::Imm(k) = &mut output {
            take(k);
        }
        let new_of = &sc.new_of;
        let moved = |k: u32| new_of.get(k as usize).copied().filter(|&s| s != u32::MAX);
        let params = self
            .params
            .iter()
            .map(|slots| slots.map(|s| s.and_then(moved)))
            .collect();
        let param_imms = self.param_imms.iter().filter_map(|&k| moved(k)).collect();
        Simplified {
            ssa: out,
            n_vals,
            output,
            imms,
            params,
            param_imms,
        }
    }
}

/// The register holding immediate `k` in a simplified program: the one an earlier splat
/// wrote (`splats`: immediate and register), or a new one `next` with its splat added.
fn splat(k: u32, splats: &mut Vec<(u32, u32)>, out: &mut Vec<Instr>, next: &mut u32) -> u32 {
    if let Some(&(_, r)) = splats.iter().find(|(i, _)| *i == k) {
        return r;
    }
    let r = *next;
    *next += 1;
    out.push(Instr {
        op: Opcode::Splat,
        out: r,
        a: k,
        b: 0,
        c: 0,
    });
    splats.push((k, r));
    r
}

/// The SSA schedule `ssa` simplified by `choices` (one per instruction, from an evaluation
/// over a box): every decided `min`, `max` and select replaced by its operand, dead
/// instructions dropped, values renumbered densely. Returns the instructions, the number of
/// values they may name, where the result is, and for each value of the result the value
/// of `ssa` it is (`u32::MAX` for a splat it adds), and for each value of `ssa` the value
/// of the result that equals it on the box (`u32::MAX`: none, being dead or an immediate).
/// `carry` (per value of `ssa`, or empty)
/// is a bound that a decided instruction's output passes on to the value that replaces it
/// (the smaller of the two is kept).
pub(super) fn simplify_ssa_traced(
    ssa: &[Instr],
    n_vals: usize,
    ssa_output: Output,
    choices: &[Choice],
    carry: &mut [f64],
) -> (Vec<Instr>, usize, Output, Vec<u32>, Vec<u32>) {
    let n_in = 3usize;
    let mut src: Vec<Src> = (0..n_vals as u32).map(Src::Val).collect();
    let resolve = |src: &[Src], s: Src| match s {
        Src::Val(v) => src.get(v as usize).copied().unwrap_or(s),
        Src::Imm(_) => s,
    };
    let operand = |ins: &Instr, first: bool| -> Src {
        match ins.op {
            Opcode::Binary(_, Mode::RegImm) if !first => Src::Imm(ins.b),
            Opcode::Binary(_, Mode::ImmReg) if first => Src::Imm(ins.a),
            Opcode::Binary(..) => Src::Val(if first { ins.a } else { ins.b }),
            Opcode::Select => Src::Val(if first { ins.b } else { ins.c }),
            _ => Src::Val(ins.a),
        }
    };
    let mut kept = vec![false; ssa.len()];
    for (k, ins) in ssa.iter().enumerate() {
        let choice = choices.get(k).copied().unwrap_or(Choice::Both);
        let decides = matches!(
            ins.op,
            Opcode::Binary(Binary::Min | Binary::Max, _) | Opcode::Select
        );
        if decides && choice != Choice::Both {
            let s = resolve(&src, operand(ins, choice == Choice::First));
            if let Some(slot) = src.get_mut(ins.out as usize) {
                *slot = s;
            }
            // What is known of the decided value holds of the value it passes on, which
            // equals it on the box.
            if let (Src::Val(v), Some(&l)) = (s, carry.get(ins.out as usize)) {
                if let Some(c) = carry.get_mut(v as usize) {
                    *c = c.min(l);
                }
            }
        } else {
            kept[k] = true;
        }
    }
    // What the result needs, walking back from it.
    let root = resolve(
        &src,
        match ssa_output {
            Output::Reg(v) => Src::Val(v),
            Output::Imm(k) => Src::Imm(k),
        },
    );
    let mut live = vec![false; n_vals];
    if let Src::Val(v) = root {
        if let Some(l) = live.get_mut(v as usize) {
            *l = true;
        }
    }
    for (k, ins) in ssa.iter().enumerate().rev() {
        if !kept[k] || !live.get(ins.out as usize).copied().unwrap_or(false) {
            kept[k] = false;
            continue;
        }
        for s in reg_operands(ins) {
            if let Src::Val(v) = resolve(&src, Src::Val(s)) {
                if let Some(l) = live.get_mut(v as usize) {
                    *l = true;
                }
            }
        }
    }
    // Renumber the kept values densely; an operand that became an immediate where the
    // instruction reads a register is splatted into one first.
    let mut new_id = vec![u32::MAX; n_vals];
    for (i, id) in new_id.iter_mut().enumerate().take(n_in) {
        *id = i as u32;
    }
    let mut next = n_in as u32;
    let mut out: Vec<Instr> = Vec::with_capacity(kept.iter().filter(|k| **k).count());
    let mut splats: Vec<(u32, u32)> = Vec::new();
    let mut reg = |s: Src, new_id: &[u32], out: &mut Vec<Instr>, next: &mut u32| -> u32 {
        match resolve(&src, s) {
            Src::Val(v) => new_id.get(v as usize).copied().unwrap_or(0),
            Src::Imm(k) => splat(k, &mut splats, out, next),
        }
    };
    for (k, ins) in ssa.iter().enumerate() {
        if !kept[k] {
            continue;
        }
        let mut n = *ins;
        match ins.op {
            Opcode::Unary(_) => n.a = reg(Src::Val(ins.a), &new_id, &mut out, &mut next),
            Opcode::Binary(_, Mode::RegReg) => {
                n.a = reg(Src::Val(ins.a), &new_id, &mut out, &mut next);
                n.b = reg(Src::Val(ins.b), &new_id, &mut out, &mut next);
            }
            Opcode::Binary(_, Mode::RegImm) => {
                n.a = reg(Src::Val(ins.a), &new_id, &mut out, &mut next);
            }
            Opcode::Binary(_, Mode::ImmReg) => {
                n.b = reg(Src::Val(ins.b), &new_id, &mut out, &mut next);
            }
            Opcode::Splat => {}
            Opcode::Select => {
                n.a = reg(Src::Val(ins.a), &new_id, &mut out, &mut next);
                n.b = reg(Src::Val(ins.b), &new_id, &mut out, &mut next);
                n.c = reg(Src::Val(ins.c), &new_id, &mut out, &mut next);
            }
        }
        n.out = next;
        if let Some(id) = new_id.get_mut(ins.out as usize) {
            *id = next;
        }
        next += 1;
        out.push(n);
    }
    let output = match root {
        Src::Val(v) => Output::Reg(new_id.get(v as usize).copied().unwrap_or(0)),
        Src::Imm(k) => Output::Imm(k),
    };
    let mut origin = vec![u32::MAX; next as usize];
    for (old, &new) in new_id.iter().enumerate() {
        if let Some(o) = origin.get_mut(new as usize) {
            if *o == u32::MAX {
                *o = old as u32;
            }
        }
    }
    // Where each old value now is (`u32::MAX`: nowhere, or an immediate).
    let resolved = (0..n_vals as u32)
        .map(|v| match resolve(&src, Src::Val(v)) {
            Src::Val(w) => new_id.get(w as usize).copied().unwrap_or(u32::MAX),
            Src::Imm(_) => u32::MAX,
        })
        .collect();
    (out, next as usize, output, origin, resolved)
}

/// Reusable buffers of [`simplify_fast`] (one set per thread).
#[derive(Default)]
struct Scratch {
    live: Vec<bool>,
    new_id: Vec<u32>,
    splats: Vec<(u32, u32)>,
    new_of: Vec<u32>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Marks an operand as an immediate (else an SSA value) in [`simplify_fast`].
const IMM: u32 = 1 << 31;

/// The operand a decided `min`, `max` or select keeps (`first`: its first one), as an
/// SSA value or an immediate tagged [`IMM`].
fn chosen(ins: &Instr, first: bool) -> u32 {
    match ins.op {
        Opcode::Binary(_, Mode::RegImm) if !first => ins.b | IMM,
        Opcode::Binary(_, Mode::ImmReg) if first => ins.a | IMM,
        Opcode::Binary(..) => {
            if first {
                ins.a
            } else {
                ins.b
            }
        }
        _ => {
            if first {
                ins.b
            } else {
                ins.c
            }
        }
    }
}

/// The choice of instruction `k` where it decides one (a `min`, `max` or select one
/// operand won): `Some(first)`.
fn decided_at(ssa: &[Instr], choices: &[Choice], k: usize) -> Option<bool> {
    match choices.get(k).copied().unwrap_or(Choice::Both) {
        Choice::Both => None,
        c => matches!(
            ssa[k].op,
            Opcode::Binary(Binary::Min | Binary::Max, _) | Opcode::Select
        )
        .then_some(c == Choice::First),
    }
}

/// [`simplify_ssa_traced`] without the origins, in two passes with reused buffers: the
/// same instructions, values and result, for less. Liveness walks back from the result,
/// through a decided instruction to the operand it keeps only; the forward pass then
/// emits the live undecided instructions, each decided one naming its kept operand's
/// new register (or immediate, splatted where a register is read).
fn simplify_fast(
    ssa: &[Instr],
    n_vals: usize,
    ssa_output: Output,
    choices: &[Choice],
    sc: &mut Scratch,
) -> (Vec<Instr>, usize, Output) {
    let Scratch {
        live,
        new_id,
        splats,
        ..
    } = sc;
    live.clear();
    live.resize(n_vals, false);
    let mark = |live: &mut [bool], v: u32| {
        if v & IMM == 0 {
            if let Some(l) = live.get_mut(v as usize) {
                *l = true;
            }
        }
    };
    let root = match ssa_output {
        Output::Reg(v) => v,
        Output::Imm(k) => k | IMM,
    };
    mark(live, root);
    let mut count = 0;
    for (k, ins) in ssa.iter().enumerate().rev() {
        if !live.get(ins.out as usize).copied().unwrap_or(false) {
            continue;
        }
        match decided_at(ssa, choices, k) {
            Some(first) => mark(live, chosen(ins, first)),
            None => {
                count += 1;
                for s in reg_operands(ins) {
                    mark(live, s);
                }
            }
        }
    }
    new_id.clear();
    new_id.resize(n_vals, u32::MAX);
    for (i, id) in new_id.iter_mut().enumerate().take(3) {
        *id = i as u32;
    }
    splats.clear();
    let mut next = 3u32;
    let mut out: Vec<Instr> = Vec::with_capacity(count + 4);
    // What operand `v` is now: a new register, or an immediate tagged `IMM`.
    let now = |new_id: &[u32], v: u32| -> u32 {
        if v & IMM != 0 {
            v
        } else {
            new_id.get(v as usize).copied().unwrap_or(0)
        }
    };
    // The new register of operand `v`; an immediate is splatted into one first.
    let reg = |v: u32,
               new_id: &[u32],
               splats: &mut Vec<(u32, u32)>,
               out: &mut Vec<Instr>,
               next: &mut u32| {
        let r = now(new_id, v);
        if r & IMM == 0 {
            return r;
        }
        splat(r & !IMM, splats, out, next)
    };
    for (k, ins) in ssa.iter().enumerate() {
        if !live.get(ins.out as usize).copied().unwrap_or(false) {
            continue;
        }
        if let Some(first) = decided_at(ssa, choices, k) {
            let v = now(new_id, chosen(ins, first));
            if let Some(id) = new_id.get_mut(ins.out as usize) {
                *id = v;
            }
            continue;
        }
        let mut n = *ins;
        match ins.op {
            Opcode::Unary(_) | Opcode::Binary(_, Mode::RegImm) => {
                n.a = reg(ins.a, new_id, splats, &mut out, &mut next);
            }
            Opcode::Binary(_, Mode::RegReg) => {
                n.a = reg(ins.a, new_id, splats, &mut out, &mut next);
                n.b = reg(ins.b, new_id, splats, &mut out, &mut next);
            }
            Opcode::Binary(_, Mode::ImmReg) => {
                n.b = reg(ins.b, new_id, splats, &mut out, &mut next);
            }
            Opcode::Splat => {}
            Opcode::Select => {
                n.a = reg(ins.a, new_id, splats, &mut out, &mut next);
                n.b = reg(ins.b, new_id, splats, &mut out, &mut next);
                n.c = reg(ins.c, new_id, splats, &mut out, &mut next);
            }
        }
        n.out = next;
        if let Some(id) = new_id.get_mut(ins.out as usize) {
            *id = next;
        }
        next += 1;
        out.push(n);
    }
    let r = now(new_id, root);
    let output = if r & IMM == 0 {
        Output::Reg(r)
    } else {
        Output::Imm(r & !IMM)
    };
    (out, next as usize, output)
}

/// The SSA values an instruction reads from registers.
fn reg_operands(ins: &Instr) -> impl Iterator<Item = u32> {
    let (regs, n) = match ins.op {
        Opcode::Unary(_) => ([ins.a, 0, 0], 1),
        Opcode::Binary(_, Mode::RegReg) => ([ins.a, ins.b, 0], 2),
        Opcode::Binary(_, Mode::RegImm) => ([ins.a, 0, 0], 1),
        Opcode::Binary(_, Mode::ImmReg) => ([ins.b, 0, 0], 1),
        Opcode::Splat => ([0, 0, 0], 0),
        Opcode::Select => ([ins.a, ins.b, ins.c], 3),
    };
    regs.into_iter().take(n)
}
