//! Evaluation over boxes with interval gradients, in exact real arithmetic: what the prover
//! ([`crate::analysis::prove`]) runs.
//!
//! [`GradTape::eval_grad`] walks the SSA instructions once in forward mode. Each value carries
//! * an interval holding the exact real value at every point of the box (the region
//!   evaluator's interval, widened by one unit in the last place per operation, so that it
//!   holds the real result and not only the rounded one);
//! * an interval gradient: per coordinate, an interval holding that component of every
//!   element of the value's generalized gradient at every point of the box (at a kink of
//!   `min`, `max` or `abs` the hull of both sides; unbounded where `sqrt` or a division
//!   nears 0);
//! * a scalar bound on the length of every such gradient, which the box cannot give for a
//!   rotated or curved field (`|p|` near its centre has gradients filling the unit disc,
//!   whose box reaches length √2): for `sqrt` of a sum of squares `|w|` it is the largest
//!   singular value of `w`'s Jacobian, bounded by Gershgorin's theorem on its Gram matrix;
//! * a *may-jump* flag, set where the box straddles a discontinuity (`floor`, `fract`,
//!   `mod`, `step`, `sign`, a comparison, a select whose condition is not decided, the branch
//!   cut of `atan2`), carried to every value computed from it.
//!
//! What the enclosure means: where no value may jump or be NaN, the program is a composition
//! of locally Lipschitz functions on the box, and its generalized (Clarke) gradient at each
//! point lies in the value's gradient box and within the length bound (the chain rule for
//! generalized gradients gives an inclusion, and the rules below are enclosures of each
//! operation's derivative over the box).

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::isa::{Binary, Mode, Opcode, Output, Unary};
use super::region::{self, Choice, Interval};
use super::Program;

/// An interval of reals `[lo, hi]`; NaN is never stored (it widens to the whole line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iv {
    pub lo: f64,
    pub hi: f64,
}

impl Iv {
    pub const ZERO: Iv = Iv { lo: 0.0, hi: 0.0 };
    pub const WHOLE: Iv = Iv {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };
    /// `[-1, 1]`.
    pub const UNIT: Iv = Iv { lo: -1.0, hi: 1.0 };

    pub fn point(x: f64) -> Iv {
        Iv::new(x, x)
    }

    /// `[lo, hi]`, a NaN end widened to the whole line on its side.
    pub fn new(lo: f64, hi: f64) -> Iv {
        Iv {
            lo: if lo.is_nan() { f64::NEG_INFINITY } else { lo },
            hi: if hi.is_nan() { f64::INFINITY } else { hi },
        }
    }

    /// `[lo, hi]` rounded outward by one unit in the last place: holds the exact value of an
    /// operation whose ends were computed with round-to-nearest.
    fn out(lo: f64, hi: f64) -> Iv {
        Iv::new(lo.next_down(), hi.next_up())
    }

    fn from_interval(x: Interval<f64>) -> Iv {
        Iv::new(x.lo, x.hi)
    }

    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    pub fn has_zero(&self) -> bool {
        self.contains(0.0)
    }

    /// The largest magnitude, `max |x|`.
    pub fn mag(&self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// The smallest magnitude, `min |x|` (0 when the interval holds 0).
    pub fn mig(&self) -> f64 {
        if self.has_zero() {
            0.0
        } else {
            self.lo.abs().min(self.hi.abs())
        }
    }

    pub fn mid(&self) -> f64 {
        if self.lo.is_finite() && self.hi.is_finite() {
            0.5 * self.lo + 0.5 * self.hi
        } else {
            0.0
        }
    }

    pub fn scale(self, k: f64) -> Iv {
        self.mul(Iv::point(k))
    }

    pub fn hull(self, o: Iv) -> Iv {
        Iv {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// The part of `self` inside `o` (`o` itself when they do not meet).
    pub fn meet(self, o: Iv) -> Iv {
        let lo = self.lo.max(o.lo);
        let hi = self.hi.min(o.hi);
        if lo <= hi {
            Iv { lo, hi }
        } else {
            o
        }
    }

    /// `x * x` for every x in the interval.
    pub fn square(self) -> Iv {
        let m = self.mig();
        let n = self.mag();
        Iv::out(m * m, n * n).meet(Iv::new(0.0, f64::INFINITY))
    }

    /// `sqrt` of the non-negative part.
    pub fn sqrt(self) -> Iv {
        let lo = self.lo.max(0.0).sqrt().next_down().max(0.0);
        Iv::new(lo, self.hi.max(0.0).sqrt().next_up())
    }
}

impl Neg for Iv {
    type Output = Iv;
    fn neg(self) -> Iv {
        Iv {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

impl Add for Iv {
    type Output = Iv;
    fn add(self, o: Iv) -> Iv {
        Iv::out(self.lo + o.lo, self.hi + o.hi)
    }
}

impl Sub for Iv {
    type Output = Iv;
    fn sub(self, o: Iv) -> Iv {
        self.add(o.neg())
    }
}

impl Mul for Iv {
    type Output = Iv;
    fn mul(self, o: Iv) -> Iv {
        let c = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        if c.iter().any(|v| v.is_nan()) {
            // 0 times an infinite end.
            return Iv::WHOLE;
        }
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Iv::out(lo, hi)
    }
}

impl Div for Iv {
    type Output = Iv;
    /// `self / o`; the whole line when `o` holds 0.
    fn div(self, o: Iv) -> Iv {
        if o.has_zero() {
            return Iv::WHOLE;
        }
        let c = [
            self.lo / o.lo,
            self.lo / o.hi,
            self.hi / o.lo,
            self.hi / o.hi,
        ];
        if c.iter().any(|v| v.is_nan()) {
            return Iv::WHOLE;
        }
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Iv::out(lo, hi)
    }
}

/// Rounds `x` up by one unit in the last place (for bounds computed from rounded values).
fn up(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x.next_up()
    }
}

/// A gradient enclosure: per coordinate, an interval.
pub type Grad = [Iv; 3];

const ZERO_GRAD: Grad = [Iv::ZERO; 3];
const WHOLE_GRAD: Grad = [Iv::WHOLE; 3];

fn g_map(g: Grad, f: impl Fn(Iv) -> Iv) -> Grad {
    g.map(f)
}

fn g_add(a: Grad, b: Grad) -> Grad {
    [a[0].add(b[0]), a[1].add(b[1]), a[2].add(b[2])]
}

fn g_hull(a: Grad, b: Grad) -> Grad {
    [a[0].hull(b[0]), a[1].hull(b[1]), a[2].hull(b[2])]
}

/// The largest length of a vector in the box `g`, rounded up.
pub fn box_norm(g: &Grad) -> f64 {
    let s = g.iter().map(|c| c.mag() * c.mag()).sum::<f64>();
    up(up(s).sqrt())
}

/// The smallest length of a vector in the box `g`, rounded down.
pub fn box_mignorm(g: &Grad) -> f64 {
    let s = g.iter().map(|c| c.mig() * c.mig()).sum::<f64>();
    s.next_down().max(0.0).sqrt().next_down().max(0.0)
}

/// One value over a box: its exact range, gradient enclosure, gradient length bound, and
/// whether it may jump or be NaN somewhere in the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual {
    pub value: Iv,
    pub grad: Grad,
    /// Every gradient in the box has at most this length (`inf`: unknown).
    pub norm: f64,
    pub jump: bool,
    pub nan: bool,
}

impl Dual {
    fn constant(v: Interval<f64>) -> Dual {
        Dual {
            value: Iv::from_interval(v),
            grad: ZERO_GRAD,
            norm: 0.0,
            jump: false,
            nan: v.nan,
        }
    }

    /// The best bound on the gradient's length: the box's or the tracked one.
    pub fn lipschitz(&self) -> f64 {
        if self.jump || self.nan {
            f64::INFINITY
        } else {
            box_norm(&self.grad).min(self.norm)
        }
    }

    /// Whether the value is continuous and defined on the box, so its gradient facts hold.
    pub fn is_smooth(&self) -> bool {
        !self.jump && !self.nan
    }

    /// The value's range over the box `bx` narrowed by the centred form, given `at`, an
    /// enclosure of the value at the point `m` of the box. Where nothing may jump or be NaN
    /// (else the range is returned as it is), Lebourg's mean value theorem gives, for x in
    /// the box, `f(x) - f(m) = <xi, x - m>` for a generalized gradient xi at a point of the
    /// segment, which lies in the gradient box and within the length bound: so f(x) lies in
    /// `f(m) + sum_k G_k (x_k - m_k)` and in `f(m) +- norm |x - m|`. For a small box this is
    /// far narrower than the enclosure itself, whose width grows with every use of a
    /// value, where this one's grows only with the box.
    pub fn centred(&self, bx: [[f64; 2]; 3], m: [f64; 3], at: Iv, dim: usize) -> Iv {
        if !self.is_smooth() {
            return self.value;
        }
        let mut sum = at;
        let mut r2 = 0.0f64;
        for k in 0..dim.min(3) {
            let dx = Iv::new(
                (bx[k][0] - m[k]).next_down().min(0.0),
                (bx[k][1] - m[k]).next_up().max(0.0),
            );
            sum = sum + self.grad[k] * dx;
            r2 = (r2 + up(dx.mag() * dx.mag())).next_up();
        }
        let reach = up(self.norm * up(r2.sqrt()));
        if reach.is_finite() {
            sum = sum.meet(Iv::out(at.lo - reach, at.hi + reach));
        }
        sum.meet(self.value)
    }
}

/// Scratch space for [`GradTape::eval_grad`].
#[derive(Clone, Debug, Default)]
pub struct GradRegion {
    vals: Vec<Dual>,
    imms: Vec<Interval<f64>>,
    /// For an SSA value that is a sum of squares `Σ w_i²`, the values `w_i` (at most 4).
    sumsq: Vec<([u32; 4], u8)>,
    /// Per SSA value, the value it equals exactly on the box (itself, or what a decided
    /// choice or `sqrt(w * w)` with `w >= 0` passed on), and the kink it is, if any.
    alias: Vec<(u32, Tag)>,
    /// Per SSA value, a value it is a constant multiple of on the box and whether the
    /// constant is >= 0 (itself and true by default): `x * (k x)` is never negative for
    /// k >= 0, which the product of the two intervals loses.
    scaled: Vec<(u32, bool)>,
    choices: Vec<Choice>,
    ranges: Vec<(usize, f64, f64)>,
    /// The steps of the last pass that take two values, `n - 1` and `n`: `(instruction, n)`.
    straddles: Vec<(u32, f64)>,
    /// A pass with steps fixed found one whose range is not within its two values.
    split_failed: bool,
    /// The field is known to be continuous (Lipschitz, from the symbolic rules): a step
    /// function that may change value in the box then contributes derivative 0 and an
    /// undecided select the hull of its branches, without the may-jump flag (rule D0).
    pub continuous: bool,
    /// The box lies where the per-node facts of [`GradTape::set_continuous`] hold (the
    /// analysis domain): they are used only then.
    pub node_facts: bool,
    /// Passes over the tape the last evaluation made (one, and one per combination of the
    /// steps it split on): what its cost is in instructions, per instruction of the tape.
    pub passes: u32,
}

impl GradRegion {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes param `index` as every value in `[lo, hi]` (each component).
    pub fn set_param_range(&mut self, index: usize, lo: f64, hi: f64) {
        self.ranges.retain(|r| r.0 != index);
        self.ranges.push((index, lo, hi));
    }
}

/// The most steps [`GradTape::eval_grad`] splits a box's evaluation at (2^this passes).
const MAX_SPLIT: usize = 3;

fn hull_dual(a: Dual, b: Dual) -> Dual {
    Dual {
        value: a.value.hull(b.value),
        grad: g_hull(a.grad, b.grad),
        norm: a.norm.max(b.norm),
        jump: a.jump || b.jump,
        nan: a.nan || b.nan,
    }
}

/// Rule D10: `out` is the blend `S(a, b')` of `bl` (b' = b, or -b for a subtraction),
/// whose partials are `w` in a and `1 - w` in b' with `w = clamp(1/2 -+ (a - b') / (2k), 0,
/// 1)` (- for a union, + for an intersection; where `|a - b'| < k`, S is the polynomial
/// `(a + b') / 2 -+ (a - b')^2 / (4k) -+ k / 4`, elsewhere `min` or `max`, and the two meet
/// with equal derivatives). By the chain rule for generalized gradients (S is C1 in its
/// operands for k > 0), each of out's is `w ga + (1 - w) gb'` for gradients ga of a and
/// gb' of b' at the same point and w in the range above over the box. With k's range
/// `[0, k1]`, where `a - b' >= x0 > 0` on the box, `(a - b') / 2k` lies in
/// `[x0 / 2k1, inf)` for every k > 0, and at k = 0 S is `min` or `max`, whose gradient
/// there is the end of w's range that t's infinity gives (likewise for `a - b' < 0`);
/// where `a - b'` may be 0, w is only known to lie in [0, 1] (the hull). Out's enclosure
/// is met with the hull of those combinations, its norm bound with the larger of a's and
/// b's, and its value with `[min(a, b') - k1 / 4, min(a, b')]` (`max` and above for an
/// intersection): h is in [0, 1], so the dent is at most k / 4. Unlike
/// the enclosure's own, this keeps the weights' dependence: where `a = b'` on the box, a
/// kink of `|a - b'|` and of `min` is not one of S. Nothing changes where an operand may
/// jump or be undefined.
pub fn blend_gradient(out: &mut Dual, a: Dual, b: Dual, bl: &Blend) -> Option<Piece> {
    if out.nan || out.jump || a.nan || a.jump || b.nan || b.jump {
        return None;
    }
    let (bv, gb) = if bl.kind.negates_b() {
        (-b.value, g_map(b.grad, Iv::neg))
    } else {
        (b.value, b.grad)
    };
    let [k_lo, k_hi] = bl.k;
    let valid = k_lo >= 0.0 && k_hi.is_finite() && k_lo <= k_hi;
    if bl.kind.is_chamfer() {
        if !valid {
            return None;
        }
        return chamfer_gradient(out, a, bv, gb, b.norm, bl);
    }
    if valid {
        // The value: the formula's own enclosure loses the dent's bound where k's range is
        // wide (`max(k - |a - b'|, 0) / max(k, eps)` over it).
        let dent = (0.25 * k_hi).next_up();
        let v = if bl.kind.is_union() {
            Iv::new(
                (a.value.lo.min(bv.lo) - dent).next_down(),
                a.value.hi.min(bv.hi),
            )
        } else {
            Iv::new(
                a.value.lo.max(bv.lo),
                (a.value.hi.max(bv.hi) + dent).next_up(),
            )
        };
        if !(v.lo.is_nan() || v.hi.is_nan()) {
            out.value = out.value.meet(v);
        }
    }
    let x = a.value - bv;
    // (a - b') / (2k) over the box and k's range, outward-rounded; where k reaches 0, only
    // where a - b' keeps one sign (t runs off to that side's infinity as k goes to 0; at
    // k = 0, S is min or max, whose gradient there is the end w reaches).
    let t = if !valid {
        None
    } else if k_lo > 0.0 {
        Some(x / Iv::new(2.0 * k_lo, 2.0 * k_hi))
    } else {
        let by = 2.0 * k_hi;
        if x.lo > 0.0 {
            Some(Iv::new((x.lo / by).next_down().max(0.0), f64::INFINITY))
        } else if x.hi < 0.0 {
            Some(Iv::new(f64::NEG_INFINITY, (x.hi / by).next_up().min(0.0)))
        } else {
            None
        }
    };
    let w = if let Some(t) = t {
        // 1/2 -+ t, clamped to [0, 1].
        let half = Iv::point(0.5);
        let w = if bl.kind.is_union() {
            half - t
        } else {
            half + t
        };
        Iv::new(w.lo.clamp(0.0, 1.0), w.hi.clamp(0.0, 1.0))
    } else {
        Iv::new(0.0, 1.0)
    };
    if w.lo.is_nan() || w.hi.is_nan() {
        return None;
    }
    combine(out, a.grad, gb, w, a.norm.max(b.norm));
    None
}

/// Meets `out`'s gradient enclosure with the combinations `w ga + (1 - w) gb` for w in
/// `w`'s range (in [0, 1]) and the gradients in the boxes, and its norm bound with `norm`.
fn combine(out: &mut Dual, ga: Grad, gb: Grad, w: Iv, norm: f64) {
    // For fixed operand gradients the combination is linear in w, and for fixed w linear
    // in them: its extremes lie at w's ends and the gradients' box corners.
    let comb = |ga: Iv, gb: Iv| {
        let at = |w: f64, x: f64, y: f64| {
            Iv::point(w) * Iv::point(x) + (Iv::point(1.0) - Iv::point(w)) * Iv::point(y)
        };
        let ends = [
            at(w.lo, ga.lo, gb.lo),
            at(w.hi, ga.lo, gb.lo),
            at(w.lo, ga.hi, gb.hi),
            at(w.hi, ga.hi, gb.hi),
        ];
        ends.iter().skip(1).fold(ends[0], |acc, e| acc.hull(*e))
    };
    for ((g, ga), gb) in out.grad.iter_mut().zip(ga).zip(gb) {
        *g = g.meet(comb(ga, gb));
    }
    out.norm = out.norm.min(norm);
}

/// Rule D10 for a chamfer (`bl.kind` one of the chamfers, k's range `[k0, k1]` with
/// `k0 >= 0`): with `x = a - b'`, a chamfered union is `a` where `x <= -k`, `(a + b' - k) /
/// 2` where `|x| <= k` and `b'` where `x >= k` (an intersection: `a` where `x >= k`, `b'`
/// where `x <= -k`), so it is `min(a, b') - max(k - |x|, 0) / 2` (an intersection `max(a,
/// b') + max(k - |x|, 0) / 2`), and each generalized gradient is `w ga + (1 - w) gb'` with w
/// in the hull of the pieces' weights (1, 1/2, 0) that x's range over the box reaches for
/// some k of its range (the chain rule for generalized gradients: the chamfer is piecewise
/// linear in its operands, with partials >= 0 summing to 1 on every piece). What this
/// keeps that the formula's own enclosure loses is that the middle piece and the operands
/// share x: where `|a - b'| > k` on the box, the middle piece is not in play at all.
fn chamfer_gradient(
    out: &mut Dual,
    a: Dual,
    bv: Iv,
    gb: Grad,
    b_norm: f64,
    bl: &Blend,
) -> Option<Piece> {
    let [k0, k1] = bl.k;
    let x = a.value - bv;
    if x.lo.is_nan() || x.hi.is_nan() {
        return None;
    }
    // |x| over the box, and the dent max(k - |x|, 0) over it and k's range.
    let ax = Iv::new(x.mig(), x.mag());
    let dent = Iv::new(k0, k1) - ax;
    let dent = Iv::new(dent.lo.max(0.0), dent.hi.max(0.0)).scale(0.5);
    let v = if bl.kind.is_union() {
        Iv::new(a.value.lo.min(bv.lo), a.value.hi.min(bv.hi)) - dent
    } else {
        Iv::new(a.value.lo.max(bv.lo), a.value.hi.max(bv.hi)) + dent
    };
    if !(v.lo.is_nan() || v.hi.is_nan()) {
        out.value = out.value.meet(v);
    }
    // Which pieces x reaches: below -k, within k, above k (for some k of the range).
    let below = x.lo <= -k0;
    let middle = x.lo <= k1 && x.hi >= -k1;
    let above = x.hi >= k0;
    // The weight on a of each piece.
    let (w_below, w_above) = if bl.kind.is_union() {
        (1.0, 0.0)
    } else {
        (0.0, 1.0)
    };
    let mut w: Option<Iv> = None;
    for (reached, wt) in [(below, w_below), (middle, 0.5), (above, w_above)] {
        if reached {
            let p = Iv::point(wt);
            w = Some(w.map_or(p, |w| w.hull(p)));
        }
    }
    let w = w?;
    combine(out, a.grad, gb, w, a.norm.max(b_norm));
    // One piece in play on the whole box: the chamfer is that piece there.
    match (below, middle, above) {
        (true, false, false) => Some(if bl.kind.is_union() {
            Piece::A
        } else {
            Piece::B
        }),
        (false, true, false) => Some(Piece::Middle),
        (false, false, true) => Some(if bl.kind.is_union() {
            Piece::B
        } else {
            Piece::A
        }),
        _ => None,
    }
}

/// The piece of a chamfer in play on a whole box: its operand a, b' (b, or -b for a
/// subtraction), or the mean between them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Piece {
    A,
    B,
    Middle,
}

/// A value that is `max(x, c)` or `min(x, c)` of the value `x` and the constant `c` on the
/// box, with the choice undecided: `max(x, c) + min(x, c)` is `x + c` exactly, whose
/// gradient is `x`'s, where the hulls of the two kinks added would lose that the one is
/// flat wherever the other is not (the faces of a box: `length(max(d, 0)) +
/// min(max(d.x, d.y), 0)` with one component of `d` crossing 0).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Tag {
    None,
    Kink(Kink),
    /// `|x|`, or `-|x|` with `neg`.
    Abs {
        x: u32,
        neg: bool,
    },
    /// `sign(x)`.
    Sign {
        x: u32,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Kink {
    x: u32,
    c: f64,
    max: bool,
}

fn widen(x: Interval<f64>) -> Interval<f64> {
    Interval {
        lo: x.lo.next_down(),
        hi: x.hi.next_up(),
        nan: x.nan,
    }
}

const LN2: f64 = std::f64::consts::LN_2;

/// The seeds of a gradient: one unit vector per coordinate.
const AXES: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The seeds of a derivative along `u`, carried in the gradient's first component.
fn along(u: [f64; 3]) -> [[f64; 3]; 3] {
    [[u[0], 0.0, 0.0], [u[1], 0.0, 0.0], [u[2], 0.0, 0.0]]
}

impl Program<f64> {
    /// The program as a [`GradTape`]: what the prover simplifies per box.
    pub fn grad_tape(&self) -> GradTape {
        GradTape {
            ssa: self.ssa.clone(),
            n_vals: self.n_vals,
            output: self.ssa_output,
            imms: self.imms.clone(),
            params: self.params.clone(),
            origin: (0..self.n_vals as u32).collect(),
            node_lip: Vec::new(),
            blends: Vec::new(),
        }
    }

    /// Per node of the scene's field of type `f32`, the SSA value of [`Self::grad_tape`]
    /// that holds it (`u32::MAX`: none). Empty for a simplified program.
    pub fn field_vals(&self) -> &[u32] {
        &self.field_vals
    }
}

/// A program's SSA schedule on its own, for evaluation over boxes with gradients and for
/// simplification per box ([`GradTape::simplify`]); it is never fused or allocated.
#[derive(Clone, Debug)]
pub struct GradTape {
    ssa: Vec<super::isa::Instr>,
    n_vals: usize,
    output: Output,
    imms: Vec<f64>,
    params: Vec<[Option<u32>; 4]>,
    /// Per value, the value of the program's own tape it is (`u32::MAX`: a splat that
    /// simplification added).
    origin: Vec<u32>,
    /// Per value (empty: none): a Lipschitz bound the symbolic rules prove of it on the
    /// domain (infinite: none). Such a value is continuous, so a step inside it that may
    /// change value does not make it jump, and its generalized gradients are no longer
    /// than the bound (rule D0 per node).
    node_lip: Vec<f64>,
    /// Smooth blends the symbolic rules know (rule D10), sorted by value.
    blends: Vec<Blend>,
}

/// Which of the library's blends (quadratic, or chamfered) a value is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlendKind {
    /// `op_smooth_union(a, b, k)`: `min(a, b) - h^2 k / 4`, `h = max(k - |a - b|, 0) / k`.
    Union,
    /// `op_smooth_intersect(a, b, k)`: `max(a, b) + h^2 k / 4`.
    Intersect,
    /// `op_smooth_subtract(a, b, k)`: the smooth intersection of a and -b.
    Subtract,
    /// `op_chamfer_union(a, b, k)`: `min(min(a, b), (a + b - k) / 2)`, which is
    /// `min(a, b) - max(k - |a - b|, 0) / 2`.
    ChamferUnion,
    /// `op_chamfer_intersect(a, b, k)`: `max(max(a, b), (a + b + k) / 2)`, which is
    /// `max(a, b) + max(k - |a - b|, 0) / 2`.
    ChamferIntersect,
    /// `op_chamfer_subtract(a, b, k)`: the chamfered intersection of a and -b.
    ChamferSubtract,
}

impl BlendKind {
    /// The blend is of a and -b (a subtraction).
    pub fn negates_b(self) -> bool {
        matches!(self, BlendKind::Subtract | BlendKind::ChamferSubtract)
    }

    /// The blend lies below `min(a, b')` (a union), not above `max(a, b')`.
    pub fn is_union(self) -> bool {
        matches!(self, BlendKind::Union | BlendKind::ChamferUnion)
    }

    /// A chamfer: piecewise linear in its operands, not a polynomial blend.
    pub fn is_chamfer(self) -> bool {
        matches!(
            self,
            BlendKind::ChamferUnion | BlendKind::ChamferIntersect | BlendKind::ChamferSubtract
        )
    }
}

/// A value `v` that is the blend `kind` of the values `a` and `b` with a radius constant in
/// the point, within `k`: see [`GradTape::set_blends`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blend {
    pub v: u32,
    pub a: u32,
    pub b: u32,
    pub kind: BlendKind,
    pub k: [f64; 2],
}

impl GradTape {
    fn view(&self) -> SsaRef<'_> {
        SsaRef {
            ssa: &self.ssa,
            n_vals: self.n_vals,
            output: self.output,
            imms: &self.imms,
            params: &self.params,
            node_lip: &self.node_lip,
            blends: &self.blends,
        }
    }

    /// Gives the values of the program's own tape that are smooth blends of two others
    /// (rule D10, per node: the symbolic rules know each one, rule L9). Where the region
    /// uses node facts, a blend's gradient enclosure is met with the one of
    /// [`blend_gradient`].
    pub fn set_blends(&mut self, blends: &[Blend]) {
        let mut b: Vec<Blend> = blends
            .iter()
            .copied()
            .filter(|b| b.v.max(b.a).max(b.b) < self.n_vals as u32 && b.a < b.v && b.b < b.v)
            .collect();
        b.sort_by_key(|b| b.v);
        b.dedup_by_key(|b| b.v);
        self.blends = b;
    }

    /// Gives the values of the program's own tape in `vals` their Lipschitz bounds (rule
    /// D0 per node: the symbolic rules prove each on the domain, for every allowed param).
    pub fn set_node_lipschitz(&mut self, vals: &[(u32, f64)]) {
        self.node_lip = vec![f64::INFINITY; self.n_vals];
        for &(v, l) in vals {
            if let Some(c) = self.node_lip.get_mut(v as usize) {
                *c = c.min(l);
            }
        }
    }

    /// What the output is, with the `min`, `max` and selects decided by the last
    /// evaluation with `region` followed: a value of the program's own tape and whether it
    /// is negated (`None`: an immediate or an added splat).
    pub fn decided_output(&self, region: &GradRegion) -> Option<(u32, bool)> {
        let Output::Reg(v) = self.output else {
            return None;
        };
        let (v, negated) = self.follow(region, v, false)?;
        let o = self.origin.get(v as usize).copied()?;
        (o != u32::MAX).then_some((o, negated))
    }

    /// The leaves of the union the output is, with the choices decided by the last
    /// evaluation with `region` followed: the output is the `min` of `±h` over them, each
    /// a value of the program's own tape and whether it is negated (a `min` left undecided
    /// has both operands among them, a negated `max` both negated). `None` where a leaf is
    /// an immediate or no value of the program's, or there are more than `most`.
    pub fn decided_union(&self, region: &GradRegion, most: usize) -> Option<Vec<(u32, bool)>> {
        let Output::Reg(v) = self.output else {
            return None;
        };
        let mut stack = vec![(v, false)];
        let mut leaves = Vec::new();
        let mut fuel = 4 * most + 4;
        while let Some((v, negated)) = stack.pop() {
            fuel = fuel.checked_sub(1)?;
            let (v, negated) = self.follow(region, v, negated)?;
            if let Some((k, ins)) = self.view().instr_of(v) {
                let choice = region.choices.get(k).copied().unwrap_or(Choice::Both);
                let union = match ins.op {
                    Opcode::Binary(Binary::Min, mode) if !negated => Some(mode),
                    Opcode::Binary(Binary::Max, mode) if negated => Some(mode),
                    _ => None,
                };
                if let (Some(mode), Choice::Both) = (union, choice) {
                    let (a, b) = operands(ins, mode);
                    for a in [a, b] {
                        match a {
                            Arg::Reg(x) => stack.push((x, negated)),
                            Arg::Imm(_) => return None,
                        }
                    }
                    continue;
                }
            }
            let o = self.origin.get(v as usize).copied()?;
            if o == u32::MAX || leaves.len() == most {
                return None;
            }
            leaves.push((o, negated));
        }
        Some(leaves)
    }

    /// Follows `v` through the choices decided by the last evaluation with `region` (a
    /// decided `min`, `max` or select, `x + 0`, `x - 0`, `0 - x`, a negation) to the value
    /// it equals on the box and whether that is negated.
    fn follow(&self, region: &GradRegion, mut v: u32, mut negated: bool) -> Option<(u32, bool)> {
        let n_in = self.n_vals.saturating_sub(self.ssa.len()) as u32;
        for _ in 0..self.ssa.len() + 1 {
            if v < n_in {
                break;
            }
            let (k, ins) = self.view().instr_of(v)?;
            let choice = region.choices.get(k).copied().unwrap_or(Choice::Both);
            let zero = |s: Arg| self.is_zero(region, s, 12);
            match ins.op {
                Opcode::Unary(Unary::Neg) => {
                    negated = !negated;
                    v = ins.a;
                }
                // `x + 0`, `0 + x`, `x - 0` and `0 - x` in exact arithmetic: what a
                // smooth blend decided on the box leaves (its correction term is 0).
                Opcode::Binary(op @ (Binary::Add | Binary::Sub), mode) => {
                    let (a, b) = operands(ins, mode);
                    if let (Arg::Reg(x), true) = (a, zero(b)) {
                        v = x;
                    } else if let (true, Arg::Reg(y)) = (zero(a), b) {
                        if op == Binary::Sub {
                            negated = !negated;
                        }
                        v = y;
                    } else {
                        break;
                    }
                }
                Opcode::Binary(Binary::Min | Binary::Max, mode) if choice != Choice::Both => {
                    let (a, b) = operands(ins, mode);
                    match if choice == Choice::First { a } else { b } {
                        Arg::Reg(x) => v = x,
                        Arg::Imm(_) => return None,
                    }
                }
                Opcode::Select if choice != Choice::Both => {
                    v = if choice == Choice::First {
                        ins.b
                    } else {
                        ins.c
                    };
                }
                _ => break,
            }
        }
        Some((v, negated))
    }

    /// The operand is exactly 0 on the box of the last evaluation with `region`, in exact
    /// arithmetic (a product with an exact 0 and a finite factor, a decided choice of 0...).
    fn is_zero(&self, region: &GradRegion, a: Arg, fuel: u32) -> bool {
        let imm_zero = |k: u32| {
            region
                .imms
                .get(k as usize)
                .is_some_and(|i| i.lo == 0.0 && i.hi == 0.0 && !i.nan)
        };
        let finite = |a: Arg| match a {
            Arg::Imm(k) => region
                .imms
                .get(k as usize)
                .is_some_and(|i| i.lo.is_finite() && i.hi.is_finite() && !i.nan),
            Arg::Reg(v) => region
                .vals
                .get(v as usize)
                .is_some_and(|d| d.value.lo.is_finite() && d.value.hi.is_finite() && !d.nan),
        };
        let v = match a {
            Arg::Imm(k) => return imm_zero(k),
            Arg::Reg(v) => v,
        };
        let Some((k, ins)) = self.view().instr_of(v) else {
            return false;
        };
        if fuel == 0 {
            return false;
        }
        let choice = region.choices.get(k).copied().unwrap_or(Choice::Both);
        let zero = |a: Arg| self.is_zero(region, a, fuel - 1);
        match ins.op {
            Opcode::Splat => imm_zero(ins.a),
            Opcode::Unary(Unary::Neg | Unary::Square | Unary::Abs | Unary::Sqrt) => {
                zero(Arg::Reg(ins.a))
            }
            Opcode::Binary(op, mode) => {
                let (x, y) = operands(ins, mode);
                match op {
                    Binary::Mul => (zero(x) && finite(y)) || (zero(y) && finite(x)),
                    Binary::Div => {
                        let denominator = match y {
                            Arg::Imm(k) => region.imms.get(k as usize).map(|i| (i.lo, i.hi, i.nan)),
                            Arg::Reg(w) => region
                                .vals
                                .get(w as usize)
                                .map(|d| (d.value.lo, d.value.hi, d.nan)),
                        };
                        let away =
                            denominator.is_some_and(|(lo, hi, nan)| !nan && (lo > 0.0 || hi < 0.0));
                        away && zero(x)
                    }
                    Binary::Add | Binary::Sub => zero(x) && zero(y),
                    Binary::Min | Binary::Max => match choice {
                        Choice::First => zero(x),
                        Choice::Second => zero(y),
                        Choice::Both => false,
                    },
                    _ => false,
                }
            }
            Opcode::Select => match choice {
                Choice::First => zero(Arg::Reg(ins.b)),
                Choice::Second => zero(Arg::Reg(ins.c)),
                Choice::Both => false,
            },
            Opcode::Unary(_) => false,
        }
    }

    /// The enclosure the last evaluation with `region` found for the value `orig` of the
    /// program's own tape, if this tape still computes it.
    pub fn dual_of(&self, region: &GradRegion, orig: u32) -> Option<Dual> {
        let i = self.origin.iter().position(|&o| o == orig)?;
        region.vals.get(i).copied()
    }

    /// The number of SSA instructions.
    pub fn len(&self) -> usize {
        self.ssa.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ssa.is_empty()
    }

    /// The field over the box `bx` (a 2D program ignores z) with its gradient enclosure.
    pub fn eval_grad(&self, region: &mut GradRegion, bx: [[f64; 2]; 3]) -> Dual {
        self.view().eval(region, bx, AXES)
    }

    /// The field over the box with its derivative along the unit vector `u` (in
    /// `grad[0]`; the other components are 0): the hull of `grad f . u` over the box, exact
    /// where [`Self::eval_grad`]'s box of gradients is not (the hull of two gradients at a
    /// kink is their segment, not the box around it).
    pub fn eval_directional(
        &self,
        region: &mut GradRegion,
        bx: [[f64; 2]; 3],
        u: [f64; 3],
    ) -> Dual {
        self.view().eval(region, bx, along(u))
    }

    /// How many `min`, `max` and selects the last evaluation with `region` decided.
    pub fn decided(region: &GradRegion) -> usize {
        region
            .choices
            .iter()
            .filter(|c| **c != Choice::Both)
            .count()
    }

    /// This tape simplified for the box `region` was last evaluated over with it: every
    /// `min`, `max` and select decided there replaced by its operand, dead instructions
    /// dropped. On every sub-box it encloses what `self` does, in exact arithmetic (the
    /// decisions were made on exact enclosures).
    pub fn simplify(&self, region: &GradRegion) -> GradTape {
        // A node known continuous that a decided choice passes on stays so on the box:
        // the value that replaces it equals it there (rule D0 per node).
        let mut carried = self.node_lip.clone();
        let (ssa, n_vals, output, map, resolved) = super::region::simplify_ssa_traced(
            &self.ssa,
            self.n_vals,
            self.output,
            &region.choices,
            &mut carried,
        );
        let origin: Vec<u32> = map
            .iter()
            .map(|&o| self.origin.get(o as usize).copied().unwrap_or(u32::MAX))
            .collect();
        let node_lip = if self.node_lip.is_empty() {
            Vec::new()
        } else {
            map.iter()
                .map(|&o| carried.get(o as usize).copied().unwrap_or(f64::INFINITY))
                .collect()
        };
        // A blend kept keeps its rule, with its operands where they now are (a value a
        // decided choice passed on equals the operand on the box).
        let new = |v: u32| resolved.get(v as usize).copied().filter(|&n| n != u32::MAX);
        let blends = self
            .blends
            .iter()
            .filter_map(|b| {
                let v = map.iter().position(|&o| o == b.v)? as u32;
                Some(Blend {
                    v,
                    a: new(b.a)?,
                    b: new(b.b)?,
                    ..*b
                })
            })
            .filter(|b| b.a < b.v && b.b < b.v)
            .collect();
        GradTape {
            ssa,
            n_vals,
            output,
            imms: self.imms.clone(),
            params: self.params.clone(),
            origin,
            node_lip,
            blends,
        }
    }
}

/// An operand of an SSA instruction: a value or an immediate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Arg {
    Reg(u32),
    Imm(u32),
}

fn operands(ins: &super::isa::Instr, mode: Mode) -> (Arg, Arg) {
    match mode {
        Mode::RegReg => (Arg::Reg(ins.a), Arg::Reg(ins.b)),
        Mode::RegImm => (Arg::Reg(ins.a), Arg::Imm(ins.b)),
        Mode::ImmReg => (Arg::Imm(ins.a), Arg::Reg(ins.b)),
    }
}

struct SsaRef<'a> {
    ssa: &'a [super::isa::Instr],
    n_vals: usize,
    output: Output,
    imms: &'a [f64],
    params: &'a [[Option<u32>; 4]],
    node_lip: &'a [f64],
    blends: &'a [Blend],
}

impl<'a> SsaRef<'a> {
    /// The instruction that computes `v`, and its index.
    fn instr_of(&self, v: u32) -> Option<(usize, &'a super::isa::Instr)> {
        let n_in = self.n_vals.saturating_sub(self.ssa.len()) as u32;
        let k = v.checked_sub(n_in)? as usize;
        self.ssa
            .get(k)
            .filter(|ins| ins.out == v)
            .map(|ins| (k, ins))
    }
}

impl SsaRef<'_> {
    /// Where a chamfer (`ins`, the outer `min` or `max` of `bl`) is one piece on the whole
    /// box: the choices that say so, of the outer instruction and (for a or b') of the
    /// inner `min(a, b')` or `max(a, b')` with its index. `None` where the instructions do
    /// not have the library's shape.
    fn chamfer_choices(
        &self,
        ins: &super::isa::Instr,
        bl: &Blend,
        piece: Piece,
    ) -> Option<(Choice, Option<(usize, Choice)>)> {
        let op = if bl.kind.is_union() {
            Binary::Min
        } else {
            Binary::Max
        };
        if ins.op != Opcode::Binary(op, Mode::RegReg) {
            return None;
        }
        // b' is b, or for a subtraction the negation of b.
        let is_b = |v: u32| {
            if bl.kind.negates_b() {
                self.instr_of(v)
                    .is_some_and(|(_, i)| i.op == Opcode::Unary(Unary::Neg) && i.a == bl.b)
            } else {
                v == bl.b
            }
        };
        // The inner instruction of a and b', and which operand of it a is.
        let inner = |v: u32| -> Option<(usize, bool)> {
            let (k, i) = self.instr_of(v)?;
            if i.op != Opcode::Binary(op, Mode::RegReg) {
                return None;
            }
            if i.a == bl.a && is_b(i.b) {
                Some((k, true))
            } else if i.b == bl.a && is_b(i.a) {
                Some((k, false))
            } else {
                None
            }
        };
        let side = |first: bool| if first { Choice::First } else { Choice::Second };
        let ((k, a_first), inner_first) = match (inner(ins.a), inner(ins.b)) {
            (Some(i), _) => (i, true),
            (None, Some(i)) => (i, false),
            (None, None) => return None,
        };
        Some(match piece {
            Piece::Middle => (side(!inner_first), None),
            Piece::A => (side(inner_first), Some((k, side(a_first)))),
            Piece::B => (side(inner_first), Some((k, side(!a_first)))),
        })
    }

    /// One pass, then, where the field is known continuous and a step (`floor`, `ceil`,
    /// `round`, `trunc`) takes two values n - 1 and n on the box, one pass per choice of
    /// the value of each such step (at most [`MAX_SPLIT`] of them), hulled: at every
    /// point of the box the field is one of those passes' functions, and where they meet
    /// they agree (continuity), so the hull holds its values and generalized gradients. A
    /// repetition's seam then costs its cell coordinate a sliver on each side, not the
    /// whole cell.
    fn eval(&self, region: &mut GradRegion, bx: [[f64; 2]; 3], seeds: [[f64; 3]; 3]) -> Dual {
        region.passes = 0;
        let first = self.pass(region, bx, seeds, &[]);
        if !region.continuous || region.straddles.is_empty() {
            return first;
        }
        let steps: Vec<(u32, f64)> = region.straddles.iter().copied().take(MAX_SPLIT).collect();
        let mut acc: Option<(Vec<Dual>, Vec<Choice>, Dual)> = None;
        let mut fixed = Vec::with_capacity(steps.len());
        for combo in 0..1u32 << steps.len() {
            fixed.clear();
            fixed.extend(
                steps
                    .iter()
                    .enumerate()
                    .map(|(i, &(k, n))| (k, n, if combo >> i & 1 == 1 { n } else { n - 1.0 })),
            );
            let out = self.pass(region, bx, seeds, &fixed);
            if region.split_failed {
                // A step's range in this case is not what the first pass saw.
                return self.pass(region, bx, seeds, &[]);
            }
            match &mut acc {
                None => acc = Some((region.vals.clone(), region.choices.clone(), out)),
                Some((vals, choices, o)) => {
                    for (a, b) in vals.iter_mut().zip(&region.vals) {
                        *a = hull_dual(*a, *b);
                    }
                    for (a, b) in choices.iter_mut().zip(&region.choices) {
                        if a != b {
                            *a = Choice::Both;
                        }
                    }
                    *o = hull_dual(*o, out);
                }
            }
        }
        match acc {
            Some((vals, choices, out)) => {
                region.vals = vals;
                region.choices = choices;
                out
            }
            None => first,
        }
    }

    fn pass(
        &self,
        region: &mut GradRegion,
        bx: [[f64; 2]; 3],
        seeds: [[f64; 3]; 3],
        fixed: &[(u32, f64, f64)],
    ) -> Dual {
        region.passes += 1;
        let continuous = region.continuous;
        let node_facts = region.node_facts;
        let GradRegion {
            vals,
            imms,
            sumsq,
            alias,
            scaled,
            choices,
            ranges,
            straddles,
            split_failed,
            ..
        } = region;
        straddles.clear();
        *split_failed = false;
        imms.clear();
        imms.extend(self.imms.iter().map(|&v| Interval::point(v)));
        for &(index, lo, hi) in ranges.iter() {
            for slot in self.params.get(index).into_iter().flatten().flatten() {
                if let Some(iv) = imms.get_mut(*slot as usize) {
                    *iv = Interval::new(lo, hi);
                }
            }
        }
        let unknown = Dual {
            value: Iv::WHOLE,
            grad: WHOLE_GRAD,
            norm: f64::INFINITY,
            jump: true,
            nan: true,
        };
        vals.clear();
        vals.resize(self.n_vals, unknown);
        sumsq.clear();
        sumsq.resize(self.n_vals, ([0; 4], 0));
        alias.clear();
        alias.extend((0..self.n_vals as u32).map(|v| (v, Tag::None)));
        scaled.clear();
        scaled.extend((0..self.n_vals as u32).map(|v| (v, true)));
        for (k, (v, [lo, hi])) in vals.iter_mut().zip(bx).enumerate() {
            let grad = seeds[k].map(Iv::point);
            *v = Dual {
                value: Iv::new(lo, hi),
                grad,
                norm: 1.0,
                jump: false,
                nan: false,
            };
        }
        choices.clear();
        // The length of each seed direction (the derivative carried in gradient component
        // j is along (seeds[0][j], seeds[1][j], seeds[2][j])) and a bound on the seeds'
        // operator norm (1 for the axes, the Frobenius norm otherwise), rounded up.
        let up = 1.0 + 1e-12;
        let seed_len: [f64; 3] = std::array::from_fn(|j| {
            (seeds[0][j] * seeds[0][j] + seeds[1][j] * seeds[1][j] + seeds[2][j] * seeds[2][j])
                .sqrt()
                * up
        });
        let seed_norm = if seeds == AXES {
            1.0
        } else {
            seed_len.iter().map(|l| l * l).sum::<f64>().sqrt() * up
        };
        let mut next_blend = 0;
        for (k, ins) in self.ssa.iter().enumerate() {
            let val = |k: u32| vals.get(k as usize).copied().unwrap_or(unknown);
            let imm = |k: u32| {
                Dual::constant(
                    imms.get(k as usize)
                        .copied()
                        .unwrap_or(Interval::whole(true)),
                )
            };
            let interval = |d: &Dual| Interval {
                lo: d.value.lo,
                hi: d.value.hi,
                nan: d.nan,
            };
            let mut sq: ([u32; 4], u8) = ([0; 4], 0);
            let (out, mut choice) = match ins.op {
                Opcode::Unary(u) => {
                    let x = val(ins.a);
                    if u == Unary::Square {
                        sq = ([ins.a, 0, 0, 0], 1);
                    }
                    let sx = sumsq.get(ins.a as usize).copied().unwrap_or(([0; 4], 0));
                    (unary(u, x, interval(&x), sx, vals, alias), Choice::Both)
                }
                Opcode::Binary(b, mode) => {
                    let (x, y) = match mode {
                        Mode::RegReg => (val(ins.a), val(ins.b)),
                        Mode::RegImm => (val(ins.a), imm(ins.b)),
                        Mode::ImmReg => (imm(ins.a), val(ins.b)),
                    };
                    if b == Binary::Add && mode == Mode::RegReg {
                        let (sa, sb) = (
                            sumsq.get(ins.a as usize).copied().unwrap_or(([0; 4], 0)),
                            sumsq.get(ins.b as usize).copied().unwrap_or(([0; 4], 0)),
                        );
                        let n = (sa.1 + sb.1) as usize;
                        if sa.1 > 0 && sb.1 > 0 && n <= 4 {
                            let mut terms = [0; 4];
                            terms[..sa.1 as usize].copy_from_slice(&sa.0[..sa.1 as usize]);
                            terms[sa.1 as usize..n].copy_from_slice(&sb.0[..sb.1 as usize]);
                            sq = (terms, n as u8);
                        }
                    }
                    binary(b, x, y, interval(&x), interval(&y))
                }
                Opcode::Splat => (imm(ins.a), Choice::Both),
                Opcode::Select => {
                    let (c, t, e) = (val(ins.a), val(ins.b), val(ins.c));
                    let ci = interval(&c);
                    let truthy = c.value.lo > 0.0 || c.value.hi < 0.0;
                    let falsy = !c.nan && c.value.lo == 0.0 && c.value.hi == 0.0;
                    if truthy {
                        (
                            Dual {
                                nan: t.nan || ci.nan,
                                ..t
                            },
                            Choice::First,
                        )
                    } else if falsy {
                        (e, Choice::Second)
                    } else {
                        (
                            Dual {
                                value: t.value.hull(e.value),
                                grad: g_hull(t.grad, e.grad),
                                norm: t.norm.max(e.norm),
                                jump: t.jump || e.jump || c.jump || !continuous,
                                nan: t.nan || e.nan || c.nan,
                            },
                            Choice::Both,
                        )
                    }
                }
            };
            let mut out = out;
            if let Opcode::Unary(Unary::Floor | Unary::Ceil | Unary::Round | Unary::Trunc) = ins.op
            {
                let (lo, hi) = (out.value.lo, out.value.hi);
                if let Some(&(_, n, v)) = fixed.iter().find(|f| f.0 == k as u32) {
                    if out.nan || lo < n - 1.0 || hi > n {
                        *split_failed = true;
                    }
                    out = Dual {
                        nan: out.nan,
                        ..Dual::constant(Interval::point(v))
                    };
                } else if fixed.is_empty() && !out.nan && lo.is_finite() && hi == lo + 1.0 {
                    straddles.push((k as u32, hi));
                }
            }
            let (same, kink) = pair_kinks(ins, choice, &mut out, vals, imms, sumsq, alias);
            if let Some(a) = alias.get_mut(ins.out as usize) {
                *a = (same.unwrap_or(ins.out), kink);
            }
            let node_lip = if node_facts {
                self.node_lip
                    .get(ins.out as usize)
                    .copied()
                    .unwrap_or(f64::INFINITY)
            } else {
                f64::INFINITY
            };
            if (continuous || node_lip.is_finite()) && out.jump {
                out.jump = false;
            }
            if node_lip.is_finite() && !out.nan {
                // Every generalized gradient of an L-Lipschitz function is at most L long,
                // so its derivative along seed direction j at most L |v_j|.
                for (g, len) in out.grad.iter_mut().zip(seed_len) {
                    let c = node_lip * len;
                    *g = g.meet(Iv::new(-c, c));
                }
                out.norm = out.norm.min(node_lip * seed_norm);
            }
            if node_facts && !self.blends.is_empty() {
                while self.blends.get(next_blend).is_some_and(|b| b.v < ins.out) {
                    next_blend += 1;
                }
                if let Some(b) = self.blends.get(next_blend).filter(|b| b.v == ins.out) {
                    if let Some(piece) = blend_gradient(&mut out, val(b.a), val(b.b), b) {
                        if let Some((outer, inner)) = self.chamfer_choices(ins, b, piece) {
                            choice = outer;
                            if let Some((ki, c)) = inner {
                                if let Some(slot) = choices.get_mut(ki) {
                                    *slot = c;
                                }
                            }
                        }
                    }
                }
            }
            // Operands never negative in exact arithmetic (their intervals were met with
            // [0, inf) when they were computed, so outward rounding does not hide it).
            let nonneg_arg = |a: Arg| match a {
                Arg::Reg(v) => vals.get(v as usize).is_some_and(|d| d.value.lo >= 0.0),
                Arg::Imm(v) => imms.get(v as usize).is_some_and(|i| i.lo >= 0.0),
            };
            // The sign of a constant operand, where it has one.
            let imm_sign = |k: u32| {
                imms.get(k as usize).and_then(|i| {
                    if i.nan {
                        None
                    } else if i.lo >= 0.0 {
                        Some(true)
                    } else if i.hi <= 0.0 {
                        Some(false)
                    } else {
                        None
                    }
                })
            };
            let base = |v: u32| scaled.get(v as usize).copied().unwrap_or((v, true));
            let scale = match ins.op {
                Opcode::Unary(Unary::Neg) => Some((base(ins.a).0, !base(ins.a).1)),
                Opcode::Binary(Binary::Mul | Binary::Div, Mode::RegImm) => {
                    imm_sign(ins.b).map(|k| (base(ins.a).0, base(ins.a).1 == k))
                }
                Opcode::Binary(Binary::Mul, Mode::ImmReg) => {
                    imm_sign(ins.a).map(|k| (base(ins.b).0, base(ins.b).1 == k))
                }
                _ => None,
            };
            // `(k1 x) * (k2 x) = k1 k2 x^2`, of the sign of k1 k2.
            let square_sign = match ins.op {
                Opcode::Binary(Binary::Mul, Mode::RegReg) => {
                    let (a, b) = (base(ins.a), base(ins.b));
                    (a.0 == b.0).then_some(a.1 == b.1)
                }
                _ => None,
            };
            if square_sign == Some(false) {
                out.value = out.value.meet(Iv::new(f64::NEG_INFINITY, 0.0));
            }
            let nonneg = sq.1 > 0
                || square_sign == Some(true)
                || matches!(
                    ins.op,
                    Opcode::Unary(Unary::Abs | Unary::Sqrt | Unary::Exp | Unary::Exp2)
                )
                || match ins.op {
                    Opcode::Binary(b, mode) => {
                        let (x, y) = operands(ins, mode);
                        match b {
                            Binary::Add | Binary::Mul | Binary::Min | Binary::Div => {
                                nonneg_arg(x) && nonneg_arg(y)
                            }
                            Binary::Max => nonneg_arg(x) || nonneg_arg(y),
                            _ => false,
                        }
                    }
                    Opcode::Select => nonneg_arg(Arg::Reg(ins.b)) && nonneg_arg(Arg::Reg(ins.c)),
                    _ => false,
                };
            if nonneg {
                // Values that are never negative in exact arithmetic.
                out.value = out.value.meet(Iv::new(0.0, f64::INFINITY));
            }
            if let Some(v) = vals.get_mut(ins.out as usize) {
                *v = out;
            }
            if let (Some(sc), Some(slot)) = (scale, scaled.get_mut(ins.out as usize)) {
                *slot = sc;
            }
            if let Some(s) = sumsq.get_mut(ins.out as usize) {
                *s = sq;
            }
            choices.push(choice);
        }
        match self.output {
            Output::Reg(v) => vals.get(v as usize).copied().unwrap_or(unknown),
            Output::Imm(k) => imms.get(k as usize).map_or(unknown, |&i| Dual::constant(i)),
        }
    }
}

/// What value `ins` equals exactly on the box (`None`: itself) and what [`Tag`] it has;
/// where an identity below holds, `out` takes the exact value's gradient (and its value and
/// flags, for `|x| sign(x)`):
/// * `max(x, c) + min(x, c) = x + c`;
/// * `x - x = 0` for a finite x (what `p - clamp(p, lo, hi)` is where the clamp passes p);
/// * `sqrt(w * w + 0 ...) = |w|`, and `= w` where `w >= 0`;
/// * `|x| * sign(x) = x`, and `-|x| * sign(x) = -x` (a primitive's signed length along the
///   edge it is nearest to: `length(q) * sign(q.y)` with `q.x` exactly 0), which is
///   continuous although `sign(x)` may jump.
fn pair_kinks(
    ins: &super::isa::Instr,
    choice: Choice,
    out: &mut Dual,
    vals: &[Dual],
    imms: &[Interval<f64>],
    sumsq: &[([u32; 4], u8)],
    alias: &[(u32, Tag)],
) -> (Option<u32>, Tag) {
    let of = |v: u32| alias.get(v as usize).copied().unwrap_or((v, Tag::None));
    let exact = |v: u32| {
        vals.get(v as usize)
            .filter(|d| !d.nan && d.value.lo == d.value.hi && d.grad == ZERO_GRAD)
            .map(|d| d.value.lo)
    };
    let imm = |k: u32| {
        imms.get(k as usize)
            .filter(|i| !i.nan && i.lo == i.hi)
            .map(|i| i.lo)
    };
    let finite = |v: u32| {
        vals.get(v as usize)
            .is_some_and(|d| !d.nan && d.value.lo.is_finite() && d.value.hi.is_finite())
    };
    match ins.op {
        Opcode::Binary(op @ (Binary::Min | Binary::Max), mode) => {
            let (a, b) = operands(ins, mode);
            if choice != Choice::Both {
                return match if choice == Choice::First { a } else { b } {
                    Arg::Reg(r) => {
                        let (v, k) = of(r);
                        (Some(v), k)
                    }
                    Arg::Imm(_) => (None, Tag::None),
                };
            }
            let (x, c) = match (a, b) {
                (Arg::Reg(x), Arg::Imm(k)) | (Arg::Imm(k), Arg::Reg(x)) => (x, imm(k)),
                (Arg::Reg(x), Arg::Reg(y)) => match (exact(x), exact(y)) {
                    (None, Some(c)) => (x, Some(c)),
                    (Some(c), None) => (y, Some(c)),
                    _ => return (None, Tag::None),
                },
                _ => return (None, Tag::None),
            };
            let tag = match c.filter(|c| c.is_finite()) {
                Some(c) => Tag::Kink(Kink {
                    x: of(x).0,
                    c,
                    max: op == Binary::Max,
                }),
                None => Tag::None,
            };
            (None, tag)
        }
        Opcode::Select if choice != Choice::Both => {
            let (v, k) = of(if choice == Choice::First {
                ins.b
            } else {
                ins.c
            });
            (Some(v), k)
        }
        Opcode::Binary(Binary::Add, Mode::RegReg) => {
            let (Tag::Kink(ka), Tag::Kink(kb)) = (of(ins.a).1, of(ins.b).1) else {
                return (None, Tag::None);
            };
            if ka.x != kb.x || ka.c != kb.c || ka.max == kb.max {
                return (None, Tag::None);
            }
            if let Some(x) = vals.get(ka.x as usize) {
                // max(x, c) + min(x, c) = x + c.
                out.grad = x.grad;
                out.norm = x.norm;
            }
            (None, Tag::None)
        }
        Opcode::Binary(Binary::Sub, Mode::RegReg) => {
            let x = of(ins.a).0;
            if x == of(ins.b).0 && finite(x) {
                // x - x = 0.
                *out = Dual::constant(Interval::point(0.0));
            }
            (None, Tag::None)
        }
        Opcode::Binary(Binary::Mul, Mode::RegReg) => {
            let (ta, tb) = (of(ins.a).1, of(ins.b).1);
            let ((Tag::Abs { x, neg }, Tag::Sign { x: y })
            | (Tag::Sign { x: y }, Tag::Abs { x, neg })) = (ta, tb)
            else {
                return (None, Tag::None);
            };
            match vals.get(x as usize) {
                Some(d) if x == y => {
                    // |x| sign(x) = x.
                    let nan = out.nan || d.nan;
                    *out = if neg {
                        Dual {
                            value: -d.value,
                            grad: g_map(d.grad, Iv::neg),
                            nan,
                            ..*d
                        }
                    } else {
                        Dual { nan, ..*d }
                    };
                    (if neg { None } else { Some(x) }, Tag::None)
                }
                _ => (None, Tag::None),
            }
        }
        Opcode::Unary(Unary::Neg) => match of(ins.a).1 {
            Tag::Abs { x, neg } => (None, Tag::Abs { x, neg: !neg }),
            _ => (None, Tag::None),
        },
        Opcode::Unary(Unary::Abs) => (
            None,
            Tag::Abs {
                x: of(ins.a).0,
                neg: false,
            },
        ),
        Opcode::Unary(Unary::Sign) => (None, Tag::Sign { x: of(ins.a).0 }),
        Opcode::Unary(Unary::Sqrt) => {
            let (terms, n) = sumsq.get(ins.a as usize).copied().unwrap_or(([0; 4], 0));
            let zero = |w: u32| {
                vals.get(w as usize)
                    .is_some_and(|d| !d.nan && d.value.lo == 0.0 && d.value.hi == 0.0)
            };
            let mut rest = terms[..n as usize].iter().copied().filter(|&w| !zero(w));
            let (Some(w), None) = (rest.next(), rest.next()) else {
                return (None, Tag::None);
            };
            let (same, tag) = of(w);
            let nonneg = vals.get(w as usize).is_some_and(|d| d.value.lo >= 0.0)
                || matches!(tag, Tag::Kink(k) if k.max && k.c >= 0.0);
            match (nonneg, vals.get(w as usize)) {
                (true, Some(d)) => {
                    // sqrt(w * w) = w where w >= 0, the other terms being 0 on the box.
                    out.grad = d.grad;
                    out.norm = d.norm;
                    out.jump |= d.jump;
                    (Some(same), tag)
                }
                _ => (
                    None,
                    Tag::Abs {
                        x: same,
                        neg: false,
                    },
                ),
            }
        }
        _ => (None, Tag::None),
    }
}

/// A value that is constant wherever it is defined on the box unless its range is wider
/// than one value: a step function's result.
fn stepped(v: Interval<f64>, x: &Dual) -> Dual {
    let constant = v.lo == v.hi;
    Dual {
        value: Iv::from_interval(v),
        grad: ZERO_GRAD,
        norm: 0.0,
        jump: !constant,
        nan: v.nan || x.nan,
    }
}

fn unary(
    op: Unary,
    x: Dual,
    xi: Interval<f64>,
    sx: ([u32; 4], u8),
    vals: &[Dual],
    alias: &[(u32, Tag)],
) -> Dual {
    let v = region::unary(op, xi);
    let value = Iv::from_interval(widen(v));
    let nan = v.nan || x.nan;
    let jump = x.jump;
    let xv = x.value;
    let chain = |d: Iv| -> Dual {
        Dual {
            value,
            grad: g_map(x.grad, |g| g.mul(d)),
            norm: up(x.norm * d.mag()),
            jump,
            nan,
        }
    };
    match op {
        Unary::Neg => Dual {
            value,
            grad: g_map(x.grad, Iv::neg),
            norm: x.norm,
            jump,
            nan,
        },
        Unary::Abs => {
            let grad = if xv.lo >= 0.0 {
                x.grad
            } else if xv.hi <= 0.0 {
                g_map(x.grad, Iv::neg)
            } else {
                g_map(x.grad, |g| g.hull(g.neg()))
            };
            Dual {
                value,
                grad,
                norm: x.norm,
                jump,
                nan,
            }
        }
        Unary::Square => {
            let d = xv.scale(2.0);
            Dual {
                value: xv.square(),
                ..chain(d)
            }
        }
        Unary::Sqrt => {
            if sx.1 > 0 {
                return sqrt_sumsq(value, &sx.0[..sx.1 as usize], xv, vals, alias, jump, nan);
            }
            if xv.lo <= 0.0 {
                return Dual {
                    value,
                    grad: WHOLE_GRAD,
                    norm: f64::INFINITY,
                    jump,
                    nan,
                };
            }
            let s = xv.sqrt().scale(2.0);
            chain(Iv::point(1.0).div(s))
        }
        Unary::Exp => chain(value),
        Unary::Exp2 => chain(value.scale(LN2)),
        Unary::Ln | Unary::Log2 => {
            let k = if op == Unary::Ln { 1.0 } else { LN2 };
            chain(Iv::point(1.0).div(xv.scale(k)))
        }
        Unary::Sin => chain(Iv::from_interval(widen(region::unary(Unary::Cos, xi)))),
        Unary::Cos => chain(Iv::from_interval(widen(region::unary(Unary::Sin, xi))).neg()),
        Unary::Tan => chain(Iv::point(1.0).add(value.square())),
        Unary::Asin | Unary::Acos => {
            if xv.mag() >= 1.0 {
                return Dual {
                    value,
                    grad: WHOLE_GRAD,
                    norm: f64::INFINITY,
                    jump,
                    nan,
                };
            }
            let d = Iv::point(1.0).div(Iv::point(1.0).sub(xv.square()).sqrt());
            chain(if op == Unary::Asin { d } else { d.neg() })
        }
        Unary::Atan => chain(Iv::point(1.0).div(Iv::point(1.0).add(xv.square()))),
        Unary::Sign | Unary::Floor | Unary::Ceil | Unary::Round | Unary::Trunc | Unary::Not => {
            stepped(v, &x)
        }
    }
}

/// `sqrt(Σ w_i²) = |w|`: its gradient is `Σ u_i ∇w_i` with `u = w / |w|` a unit vector
/// (any vector of length at most 1 where w may be 0), so its length is at most the largest
/// singular value of the Jacobian with rows `∇w_i`, whose square is at most the largest
/// absolute row sum of the Gram matrix `G_ij = ∇w_i · ∇w_j` (Gershgorin).
fn sqrt_sumsq(
    value: Iv,
    terms: &[u32],
    s: Iv,
    vals: &[Dual],
    alias: &[(u32, Tag)],
    jump: bool,
    nan: bool,
) -> Dual {
    let unknown = Dual {
        value,
        grad: WHOLE_GRAD,
        norm: f64::INFINITY,
        jump: true,
        nan: true,
    };
    let mut rows: [Dual; 4] = [unknown; 4];
    for (r, &t) in rows.iter_mut().zip(terms) {
        *r = vals.get(t as usize).copied().unwrap_or(unknown);
    }
    let rows = &rows[..terms.len()];
    let root = s.sqrt();
    let mut grad = ZERO_GRAD;
    let mut jump = jump;
    let mut nan = nan;
    // Σ w_i ∇w_i / |w|, divided once (tighter than dividing each w_i when the terms
    // have mixed signs), met with Σ u_i ∇w_i, u_i = w_i / |w| in [-1, 1].
    let mut num = ZERO_GRAD;
    // Where the lanes' ranges are narrow against |w| (a small box away from w = 0: most
    // boxes), the quotients are already tight and the finer bound below gains nothing.
    let spread: f64 = rows.iter().map(|w| w.value.hi - w.value.lo).sum();
    let loose = root.lo > 0.0 && (spread > 0.02 * root.lo || spread.is_nan());
    for w in rows {
        let u = if root.lo > 0.0 {
            w.value.div(root).meet(Iv::UNIT)
        } else {
            Iv::UNIT
        };
        grad = g_add(grad, g_map(w.grad, |g| g.mul(u)));
        num = g_add(num, g_map(w.grad, |g| g.mul(w.value)));
        jump |= w.jump;
        nan |= w.nan;
    }
    if root.lo > 0.0 {
        for k in 0..3 {
            grad[k] = num[k].div(root).meet(grad[k]);
            if let Some(b) = loose
                .then(|| same_sign_slope(terms, vals, alias, k))
                .flatten()
            {
                grad[k] = grad[k].meet(b);
            }
        }
    }
    let mut lam = 0.0f64;
    for wi in rows {
        let mut row = 0.0;
        for wj in rows {
            let mut gij = Iv::ZERO;
            for k in 0..3 {
                gij = gij.add(wi.grad[k].mul(wj.grad[k]));
            }
            row = up(row + gij.mag());
        }
        lam = lam.max(row);
    }
    Dual {
        value,
        grad,
        norm: up(up(lam).sqrt()),
        jump,
        nan,
    }
}

/// Where `|w|` does not vanish on the box, a bound on its derivative (gradient component k)
/// from the lanes' own: it is `Σ u_i s_i` with `u = w / |w|` and `s_i` lane i's derivative.
/// Where each lane keeps one sign, `u_i s_i = |u_i| t_i` with `t_i = ±s_i`, and a lane
/// `max(x, 0)` (`min(x, 0)`) is `x` (`-x`) where it is not 0 and has `u_i = 0` where it is;
/// so if every `t_i >= m > 0` the derivative is at least `m Σ |u_i| >= m` (the `|u_i|` are at
/// most 1 with squares summing to 1), and at most `M < 0` if every `t_i <= M`. The box of the
/// lanes' gradients loses this: at a box's rounded edge, `u_y` and `u_z` each reach 0 where
/// the other is 1, and their hulls multiplied admit a derivative of 0.
fn same_sign_slope(terms: &[u32], vals: &[Dual], alias: &[(u32, Tag)], k: usize) -> Option<Iv> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &t in terms {
        let w = vals.get(t as usize)?;
        if !w.nan && w.value.lo == 0.0 && w.value.hi == 0.0 {
            // 0 on the whole box: u_i = 0.
            continue;
        }
        let (x, neg) = match alias.get(t as usize).map(|a| a.1) {
            Some(Tag::Kink(Kink { x, c: 0.0, max })) => (vals.get(x as usize)?, !max),
            _ if w.value.lo >= 0.0 => (w, false),
            _ if w.value.hi <= 0.0 => (w, true),
            _ => return None,
        };
        if x.nan || w.nan {
            return None;
        }
        let g = if neg { x.grad[k].neg() } else { x.grad[k] };
        lo = lo.min(g.lo);
        hi = hi.max(g.hi);
    }
    if lo > 0.0 {
        Some(Iv::new(lo, f64::INFINITY))
    } else if hi < 0.0 {
        Some(Iv::new(f64::NEG_INFINITY, hi))
    } else {
        None
    }
}

fn binary(op: Binary, x: Dual, y: Dual, xi: Interval<f64>, yi: Interval<f64>) -> (Dual, Choice) {
    let (v, choice) = region::binary(op, xi, yi);
    let value = Iv::from_interval(widen(v));
    let nan = v.nan || x.nan || y.nan;
    let jump = x.jump || y.jump;
    let (xv, yv) = (x.value, y.value);
    let whole = Dual {
        value,
        grad: WHOLE_GRAD,
        norm: f64::INFINITY,
        jump,
        nan,
    };
    let d = match op {
        Binary::Add | Binary::Sub => {
            let gy = if op == Binary::Sub {
                g_map(y.grad, Iv::neg)
            } else {
                y.grad
            };
            let value = if op == Binary::Add {
                xv.add(yv)
            } else {
                xv.sub(yv)
            };
            Dual {
                value,
                grad: g_add(x.grad, gy),
                norm: up(x.norm + y.norm),
                jump,
                nan,
            }
        }
        Binary::Mul => Dual {
            value: xv.mul(yv),
            grad: g_add(g_map(x.grad, |g| g.mul(yv)), g_map(y.grad, |g| g.mul(xv))),
            norm: up(up(x.norm * yv.mag()) + up(y.norm * xv.mag())),
            jump,
            nan,
        },
        Binary::Div => {
            if yv.has_zero() {
                whole
            } else {
                let q = xv.div(yv);
                let grad = [0, 1, 2].map(|k| x.grad[k].sub(q.mul(y.grad[k])).div(yv));
                Dual {
                    value: q,
                    grad,
                    norm: up(up(x.norm + up(q.mag() * y.norm)) / yv.mig().next_down()),
                    jump,
                    nan,
                }
            }
        }
        Binary::Min | Binary::Max => {
            // The same decision the region evaluator makes, on the exact ranges.
            let pick_x = match op {
                Binary::Min => xv.hi <= yv.lo,
                _ => xv.lo >= yv.hi,
            };
            let pick_y = match op {
                Binary::Min => yv.hi < xv.lo,
                _ => yv.lo > xv.hi,
            };
            let (d, c) = if pick_x {
                (x, Choice::First)
            } else if pick_y {
                (y, Choice::Second)
            } else {
                (
                    Dual {
                        value,
                        grad: g_hull(x.grad, y.grad),
                        norm: x.norm.max(y.norm),
                        jump,
                        nan,
                    },
                    Choice::Both,
                )
            };
            let _ = choice;
            return (
                Dual {
                    value: if c == Choice::Both { value } else { d.value },
                    nan,
                    ..d
                },
                c,
            );
        }
        Binary::Pow => {
            if xv.lo > 0.0 && xv.hi.is_finite() && yv.lo.is_finite() && yv.hi.is_finite() {
                let ln = Iv::from_interval(widen(region::unary(Unary::Ln, xi)));
                // d(x^y) = x^y (y dx / x + ln x dy)
                let a = yv.div(xv);
                let grad = [0, 1, 2].map(|k| value.mul(x.grad[k].mul(a).add(y.grad[k].mul(ln))));
                Dual {
                    value,
                    grad,
                    norm: up(value.mag() * up(up(x.norm * a.mag()) + up(y.norm * ln.mag()))),
                    jump,
                    nan,
                }
            } else {
                whole
            }
        }
        Binary::Atan2 => {
            // atan2(y = first, x = second); its branch cut is y = 0, x < 0.
            let (yy, xx) = (xv, yv);
            let r2 = xx.square().add(yy.square());
            if r2.lo <= 0.0 {
                whole
            } else {
                let grad = [0, 1, 2].map(|k| xx.mul(x.grad[k]).sub(yy.mul(y.grad[k])).div(r2));
                Dual {
                    value,
                    grad,
                    norm: up(up(up(xx.mag() * x.norm) + up(yy.mag() * y.norm)) / r2.lo.next_down()),
                    jump: jump || (yy.has_zero() && xx.lo < 0.0),
                    nan,
                }
            }
        }
        Binary::Step
        | Binary::Lt
        | Binary::Le
        | Binary::Gt
        | Binary::Ge
        | Binary::Eq
        | Binary::Ne
        | Binary::And
        | Binary::Or => {
            // Exactly 0 or 1 (or their hull): not widened, so a decided false
            // condition reads as false and its select is decided.
            let constant = v.lo == v.hi;
            Dual {
                value: Iv::from_interval(v),
                grad: ZERO_GRAD,
                norm: 0.0,
                jump: !constant,
                nan,
            }
        }
    };
    (d, Choice::Both)
}
