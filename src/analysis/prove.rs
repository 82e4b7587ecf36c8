//! Proofs over the scene's bounds by subdivision (rules D0-D11 and D13 of `docs/prover.md`; rule
//! D12, the prover on single nodes, is `super::analyze`'s).
//!
//! The symbolic rules decide what the scene's expression shows at a glance; the prover
//! decides what the field does on its bounded domain. It splits the domain into boxes and
//! evaluates the field over each with interval gradients ([`GradTape::eval_grad`]: exact
//! enclosures of the value and of every generalized gradient, and a flag for a possible
//! discontinuity), refining the box that limits the claim first, until the claim is decided
//! or the budget is spent.
//!
//! * **D1, Lipschitz.** Where no box may jump, `L <= max over the boxes of the bound on
//!   |grad f|`: f restricted to a segment of the (convex) domain is Lipschitz, and by the
//!   mean value theorem for generalized gradients `f(b) - f(a) = <xi, b - a>` for some
//!   generalized gradient xi at a point between them.
//! * **D2, precision near the surface.** On a box X with `M = max |f|` over X, let X' be X
//!   grown by `M / g`. If over X' some fixed unit direction u has `grad f . u >= g > 0` and
//!   nothing in X' may jump, then from any p in X, moving along `-sign(f(p)) u` lowers |f| at
//!   rate at least g and stays in X' for a length `|f(p)| / g`, so f vanishes within that
//!   length (continuity): `d(p) <= |f(p)| / g`, i.e. `|f(p)| >= g d(p)`. The zero found lies
//!   within `M / g` of X's centre: a certified surface point.
//! * **D3, precision away from it.** Where f's range on X excludes 0 with `|f| >= lo`, and z
//!   is within r of a certified surface point, `d(p) <= |p - z| + r`, so
//!   `|f(p)| >= lo / max_X (|p - z| + r) d(p)`.
//! * **D7.** Where a box's enclosure holds 0 and nothing may jump or be NaN, the value
//!   at its middle and the gradient box narrow it (the centred form, [`Dual::centred`]).
//! * **D8.** A field symmetric about the y axis is proven on a half-plane of
//!   `(distance from the axis, y)` points: every point of the bounds is a rotation of one.
//! * **D9.** Outside, where the decided choices on a grown box make f a `min` of nodes
//!   whose precision the rules prove, the least of those precisions holds.
//! * **D13.** A field even in a coordinate (`super::mirror`) on a domain symmetric in it is
//!   proven on the half where the coordinate is >= 0: the flip maps the zero set to itself.
//! * **Two halves.** At the default budget the precision phase works in two halves of the
//!   domain, on two threads where there are two cores; stage 2 measures from the surface
//!   points of both, and the claims are taken over the leaves of both.
//! * **D4.** The precision on a side is the minimum over the boxes holding points of that
//!   side. A budget ends the proof; a box it leaves undecided makes the claim unknown with
//!   that box as the reason, never a guess.
//!
//! Params with a declared range enter as that whole range, so a proof holds for every
//! allowed value; the others at their value, as in the symbolic rules.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::ops::Sub;
use std::time::Instant;

use crate::eval::tape::grad::{box_mignorm, Blend, BlendKind, Dual, GradRegion, GradTape, Iv};
use crate::eval::tape::Tape;
use crate::ir::hash::FastMap;
use crate::ir::{Aabb, Scene};

/// What one pass of an evaluation costs beyond its instructions, in instructions (setting
/// up its values, the box's bookkeeping): on a short tape it is most of the time.
const EVAL_OVERHEAD: u64 = 64;

/// The length past which a tape's values no longer stay in the cache: each instruction of
/// a tape of length n costs `1 + n / CACHED` (a tape of 5,700 instructions is 1.7 times
/// as slow per instruction as a short one).
const CACHED: u64 = 8192;

/// What one pass of an evaluation of a tape of length `n` costs, in instructions.
fn pass_cost(n: u64) -> u64 {
    n + n * n / CACHED + EVAL_OVERHEAD
}

/// How much work a proof may do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// Box evaluations in all (each phase may use what the earlier ones left).
    pub evals: usize,
    /// The most times a box may be halved.
    pub max_depth: u32,
    /// Instructions evaluated in all (each pass of a box evaluation counts the program's
    /// length, more per instruction for a tape too long for the cache, and a fixed overhead
    /// of 64: [`pass_cost`]): what keeps a large scene's proof as short as a small one's.
    pub work: u64,
}

impl Budget {
    /// The default for a scene of dimension `dim`.
    pub fn for_dim(dim: usize) -> Budget {
        Budget {
            evals: 250_000,
            max_depth: if dim == 2 { 34 } else { 36 },
            work: 36_000_000,
        }
    }
}

/// Why a claim could not be proven.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Why {
    /// The field may be discontinuous in the box (a step, a floor, an undecided select).
    MayJump,
    /// The field may be undefined (NaN) in the box.
    MayBeNan,
    /// The gradient may be unbounded in the box (`sqrt` or a division near 0).
    Unbounded,
    /// No direction of steady descent near the surface in the box (the gradient may vanish
    /// or point both ways, as at a tangent contact).
    Flat,
    /// No certified surface point to measure distances from.
    NoSurface,
    /// The budget was spent before the box was decided.
    Budget,
}

impl Why {
    pub fn describe(self) -> &'static str {
        match self {
            Why::MayJump => "the field may jump there (a step, floor, fract, mod, sign or an undecided select)",
            Why::MayBeNan => "the field may be undefined there",
            Why::Unbounded => "its gradient may be unbounded there",
            Why::Flat => "no direction of steady descent was found there (the gradient may vanish, or the surfaces may touch)",
            Why::NoSurface => "no surface point was certified to measure the distance from",
            Why::Budget => "the proof's budget was spent before that box was decided",
        }
    }
}

/// One claim of a proof.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Claim {
    /// Proven: the bound, over how many boxes (leaves) and how deep they went.
    Proven {
        value: f64,
        boxes: usize,
        depth: u32,
    },
    /// Not proven, with the reason and the box where the proof stopped.
    Unknown { why: Why, at: Aabb },
    /// Not attempted (already known from the rules).
    NotAsked,
}

impl Claim {
    pub fn value(&self) -> Option<f64> {
        match self {
            Claim::Proven { value, .. } => Some(*value),
            _ => None,
        }
    }
}

/// Two points where `|f(a) - f(b)| > |a - b|` in exact arithmetic: the field is not a
/// distance bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Witness {
    pub a: [f64; 3],
    pub b: [f64; 3],
    /// A certified lower bound on `|f(a) - f(b)| / |a - b|`.
    pub slope: f64,
}

/// What the prover showed over the domain.
#[derive(Clone, Debug, PartialEq)]
pub struct Proof {
    pub domain: Aabb,
    /// Rule D1.
    pub lipschitz: Claim,
    /// Rules D2-D4, where `f > 0` and where `f < 0`.
    pub outside: Claim,
    pub inside: Claim,
    pub witness: Option<Witness>,
    /// Box evaluations done, and the deepest box.
    pub evals: usize,
    pub depth: u32,
    pub seconds: f64,
    /// Rule D0 was used: steps inside boxes counted as flat, the field being continuous.
    pub continuous: bool,
    /// Rule D8 was used: the field is symmetric about the y axis, so its precision was
    /// proven on this half-plane of `(distance from the axis, y, 0)` points.
    pub slice: Option<Aabb>,
    /// Params the field symmetric about the y axis depends on only through turns about
    /// it (so not at all): the precision was proven with each at its default (rule D8).
    pub turned_by: Vec<String>,
    /// Rule D11 was used: the field repeats, so its precision was proven on this cell.
    pub cell: Option<Aabb>,
    /// Rule D13 was used: the field is even in these coordinates and the domain symmetric
    /// in them, so its precision was proven where each is >= 0.
    pub mirrored: Vec<usize>,
}

/// What to prove.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wanted {
    pub lipschitz: bool,
    pub precision: bool,
    /// The rules already prove precision 1 on that side (`f > 0`, `f < 0`): the proof
    /// leaves it out (its claim is "not asked"), and spends its budget on the other.
    pub exact_outside: bool,
    pub exact_inside: bool,
}

/// Scalar params with a range that the prover splits like coordinates (others stay whole).
const NP: usize = 4;
const NDIM: usize = 3 + NP;

/// A box of points (coordinates 0..3) and of split params' values (3..3 + NP).
#[derive(Clone, Copy, Debug)]
struct Cell {
    lo: [f64; NDIM],
    hi: [f64; NDIM],
    depth: u32,
    /// The tape valid on this cell, and the one its children use (simplified for it).
    node: u32,
    kids: u32,
    /// Its points where f > 0 already have a proven precision (rule D9 on the cell or one
    /// it was split from): only its inside is still refined.
    outside_done: bool,
    /// Its points where f < 0 need no proof (the rules give them precision 1).
    inside_done: bool,
    /// Rule D9 decided its outside (on it or a cell it was split from).
    contact: bool,
}

/// A tape simplified for a box (every sub-box may use it), and the one it came from.
#[derive(Clone)]
struct Node {
    tape: GradTape,
    lo: [f64; NDIM],
    hi: [f64; NDIM],
    parent: Option<u32>,
}

impl Cell {
    fn bx(&self) -> [[f64; 2]; 3] {
        [0, 1, 2].map(|k| [self.lo[k], self.hi[k]])
    }

    fn aabb(&self) -> Aabb {
        Aabb {
            min: [self.lo[0], self.lo[1], self.lo[2]],
            max: [self.hi[0], self.hi[1], self.hi[2]],
        }
    }

    fn centre(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| 0.5 * self.lo[k] + 0.5 * self.hi[k])
    }

    /// Whether this cell's param ranges hold `o`'s (so a zero certified for every param
    /// value of this cell is one for every value of `o`'s).
    fn params_hold(&self, o: &Cell, np: usize) -> bool {
        (3..3 + np).all(|k| self.lo[k] <= o.lo[k] && o.hi[k] <= self.hi[k])
    }

    /// The largest distance from a point of the cell to `z`, rounded up.
    fn max_dist(&self, z: &[f64; 3], dim: usize) -> f64 {
        let mut s = 0.0f64;
        for k in 0..dim {
            let d = (self.lo[k] - z[k]).abs().max((self.hi[k] - z[k]).abs());
            s = (s + (d * d).next_up()).next_up();
        }
        s.sqrt().next_up()
    }
}

/// A heap entry ordered by `key` (largest first).
struct Entry {
    key: f64,
    cell: Cell,
    dual: Dual,
}

impl PartialEq for Entry {
    fn eq(&self, o: &Self) -> bool {
        self.key.total_cmp(&o.key) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        self.key.total_cmp(&o.key)
    }
}

fn why_not(d: &Dual) -> Why {
    if d.nan {
        Why::MayBeNan
    } else if d.jump {
        Why::MayJump
    } else {
        Why::Unbounded
    }
}

/// A certified surface point: a zero of f lies within `r` of `c`.
#[derive(Clone, Copy, Debug)]
struct Zero {
    c: [f64; 3],
    r: f64,
    /// The cell it was certified on: it holds for every param value of that cell.
    cell: Cell,
}

/// The precision bound of one box and what it rests on.
#[derive(Clone, Copy, Debug)]
enum BoxQ {
    Near { q: f64, zero: Zero },
    Far,
    Fail(Why),
}

#[derive(Clone)]
struct Prover {
    nodes: Vec<Node>,
    dim: usize,
    /// The params split as coordinates 3.., and the root cell's widths.
    params: Vec<usize>,
    root_w: [f64; NDIM],
    ssa_len: u64,
    /// Instructions evaluated so far.
    work: u64,
    /// Rule D0 may be used (inside the domain), and the domain's cell.
    continuous: bool,
    root: Cell,
    region: GradRegion,
    /// Scratch for the value at a cell's middle (the centred form), so that `region` keeps
    /// the choices of the cell's own evaluation.
    at_middle: GradRegion,
    /// The value at the middle of the cell last evaluated with the centred form (its box
    /// and that value), which D2 and D5 measure their surface points from.
    mid: Option<([f64; NDIM], [f64; NDIM], Iv)>,
    evals: usize,
    deepest: u32,
    budget: Budget,
    /// Per value of the program's tape that holds a node with proven precision: that
    /// precision where the node is positive and where it is negative (rule D5).
    node_q: FastMap<u32, (f64, f64)>,
    /// The smooth blends of the program's tape by the value that holds each (rule D6).
    blends: FastMap<u32, Blend>,
}

impl Prover {
    /// The root cell with its points restricted to `to` (rule D8's half-plane, rule D11's
    /// cell), made the prover's root: what node facts and splits are measured against.
    fn restrict(&mut self, root: Cell, to: &Aabb) -> Cell {
        let mut r = root;
        r.lo[..3].copy_from_slice(&to.min);
        r.hi[..3].copy_from_slice(&to.max);
        self.root = r;
        for k in 0..3 {
            self.root_w[k] = r.hi[k] - r.lo[k];
        }
        r
    }

    fn set_params(&mut self, c: &Cell) {
        // D0 holds where the rules' Lipschitz bound does: on the domain.
        let inside =
            (0..self.dim).all(|k| self.root.lo[k] <= c.lo[k] && c.hi[k] <= self.root.hi[k]);
        for r in [&mut self.region, &mut self.at_middle] {
            r.continuous = self.continuous && inside;
            r.node_facts = inside;
            for (k, &i) in self.params.iter().enumerate() {
                r.set_param_range(i, c.lo[3 + k], c.hi[3 + k]);
            }
        }
    }

    /// The cell split in two across its widest dimension relative to the domain's (a
    /// param's only, with `params_first`, when there is one).
    fn split(&self, c: &Cell, params_first: bool) -> [Cell; 2] {
        let np = self.params.len();
        // A param held at one value (rule D8's turn) has width 0 and is never split.
        let open: Vec<usize> = (3..3 + np).filter(|&k| c.hi[k] > c.lo[k]).collect();
        let dims: Vec<usize> = if params_first && !open.is_empty() {
            open
        } else {
            (0..self.dim).chain(open).collect()
        };
        let rel = |k: usize| (c.hi[k] - c.lo[k]) / self.root_w[k].max(f64::MIN_POSITIVE);
        let mut axis = dims[0];
        for &k in &dims[1..] {
            if rel(k) > rel(axis) {
                axis = k;
            }
        }
        let mid = 0.5 * c.lo[axis] + 0.5 * c.hi[axis];
        let (mut a, mut b) = (*c, *c);
        a.hi[axis] = mid;
        b.lo[axis] = mid;
        a.depth += 1;
        b.depth += 1;
        a.node = c.kids;
        b.node = c.kids;
        [a, b]
    }

    /// The node whose tape is valid on `c`: its own, or the nearest one up whose box holds
    /// it (the root's holds everything).
    fn tape_for(&self, c: &Cell) -> usize {
        let mut i = c.node as usize;
        loop {
            let Some(n) = self.nodes.get(i) else { return 0 };
            let holds = (0..NDIM).all(|k| n.lo[k] <= c.lo[k] && c.hi[k] <= n.hi[k]);
            match n.parent {
                Some(p) if !holds => i = p as usize,
                _ => return i,
            }
        }
    }

    fn spent(&self) -> bool {
        self.evals + 2 > self.budget.evals || self.work > self.budget.work
    }

    /// The evaluations left before the budget (of either kind) is spent.
    fn left(&self) -> usize {
        let per = pass_cost(self.ssa_len);
        let by_work = (self.budget.work.saturating_sub(self.work) / per) as usize;
        self.budget.evals.saturating_sub(self.evals).min(by_work)
    }

    /// The cell's enclosure, narrowed where it holds 0 by the centred form
    /// ([`Dual::centred`], rule D7): what decides whether the surface may cross the cell,
    /// and how far D2 must grow it.
    fn eval(&mut self, c: &mut Cell) -> Dual {
        let mut d = self.eval_cell(c, true);
        if d.is_smooth() && d.value.has_zero() {
            let centre = c.centre();
            let tape = &self.nodes[c.node as usize].tape;
            let at = tape.eval_grad(
                &mut self.at_middle,
                [0, 1, 2].map(|k| [centre[k], centre[k]]),
            );
            self.evals += 1;
            self.work += pass_cost(tape.len() as u64) * self.at_middle.passes.max(1) as u64;
            if !at.nan {
                d.value = d.centred(c.bx(), centre, at.value, self.dim);
                self.mid = Some((c.lo, c.hi, at.value));
            }
        }
        d
    }

    /// Evaluates the cell; with `keep`, simplifies the tape for it when that pays, for its
    /// children.
    fn eval_cell(&mut self, c: &mut Cell, keep: bool) -> Dual {
        self.set_params(c);
        self.evals += 1;
        self.deepest = self.deepest.max(c.depth);
        let i = self.tape_for(c);
        let tape = &self.nodes[i].tape;
        let d = tape.eval_grad(&mut self.region, c.bx());
        self.work += pass_cost(tape.len() as u64) * self.region.passes.max(1) as u64;
        c.node = i as u32;
        c.kids = i as u32;
        if keep && tape.len() >= 48 && GradTape::decided(&self.region) > 0 {
            let simpler = tape.simplify(&self.region);
            if simpler.len() * 5 < tape.len() * 4 {
                self.work += tape.len() as u64;
                self.nodes.push(Node {
                    tape: simpler,
                    lo: c.lo,
                    hi: c.hi,
                    parent: Some(i as u32),
                });
                c.kids = (self.nodes.len() - 1) as u32;
            }
        }
        d
    }

    /// The smallest derivative along `u` over the cell, and whether it is defined there:
    /// the enclosure's, or rule D6's where the field is a blend.
    fn slope(&mut self, c: &Cell, u: [f64; 3]) -> Result<f64, Why> {
        self.set_params(c);
        self.evals += 1;
        let i = self.tape_for(c);
        let tape = &self.nodes[i].tape;
        let d = tape.eval_directional(&mut self.region, c.bx(), u);
        self.work += pass_cost(tape.len() as u64) * self.region.passes.max(1) as u64;
        let blend = self.blend_slope(i);
        match (d.is_smooth(), blend) {
            (true, Some(g)) => Ok(d.grad[0].lo.max(g)),
            (true, None) => Ok(d.grad[0].lo),
            (false, Some(g)) => Ok(g),
            (false, None) => Err(why_not(&d)),
        }
    }

    /// The operands' enclosures of the blend the last evaluation (with node `i`'s tape)
    /// decided the field to be, `±S(a, ±b)`, and the signs: `None` where it is not one, or
    /// an operand may jump or be undefined.
    fn blend_parts(&self, i: usize) -> Option<(Dual, Dual, bool)> {
        if self.blends.is_empty() {
            return None;
        }
        let tape = &self.nodes.get(i)?.tape;
        let dec = tape.decided_output(&self.region);
        let (v, negated) = dec?;
        let bl = self.blends.get(&v)?;
        let a = tape.dual_of(&self.region, bl.a)?;
        let mut b = tape.dual_of(&self.region, bl.b)?;
        if !a.is_smooth() || !b.is_smooth() {
            return None;
        }
        if bl.kind.negates_b() {
            b.grad = b.grad.map(|g| -g);
        }
        Some((a, b, negated))
    }

    /// Rule D6: where the field is `S(a, b)` with S's partials >= 0 summing to 1 (a smooth
    /// blend with a radius constant in the point), its derivative along u is a convex
    /// combination of a's and b's, so at least the smaller of their lower bounds (for `-S`,
    /// minus the larger upper bound). From a directional evaluation.
    fn blend_slope(&self, i: usize) -> Option<f64> {
        let (a, b, negated) = self.blend_parts(i)?;
        let g = if negated {
            -(a.grad[0].hi.max(b.grad[0].hi))
        } else {
            a.grad[0].lo.min(b.grad[0].lo)
        };
        (!g.is_nan()).then_some(g)
    }

    /// For a blend (rule D6), the direction between the middles of its operands'
    /// gradients, from a gradient evaluation.
    fn blend_direction(&self, i: usize) -> Option<[f64; 3]> {
        let (a, b, negated) = self.blend_parts(i)?;
        let unit = |d: &Dual| self.direction(d);
        let (ua, ub) = (unit(&a)?, unit(&b)?);
        let s = if negated { -1.0 } else { 1.0 };
        let m = [0, 1, 2].map(|k| s * (ua[k] + ub[k]));
        let len = m.iter().map(|v| v * v).sum::<f64>().sqrt();
        (len > 1e-9 && len.is_finite()).then(|| m.map(|v| v / len))
    }

    /// The unit vector along the middle of `d`'s gradient box.
    fn direction(&self, d: &Dual) -> Option<[f64; 3]> {
        let mid: [f64; 3] = [0, 1, 2].map(|k| if k < self.dim { d.grad[k].mid() } else { 0.0 });
        let len = mid.iter().map(|v| v * v).sum::<f64>().sqrt();
        (len > 0.0 && len.is_finite()).then(|| mid.map(|v| v / len))
    }

    /// Rule D5: where on the box grown by `max |f| / q` the field is, by the decided
    /// choices, `±h` for a node h whose precision q the rules prove, the box has that
    /// precision: the nearest zero of h from any p of the box lies within `|f(p)| / q`,
    /// inside the grown box, where it is a zero of f.
    fn delegate(&mut self, c: &Cell, d: &Dual) -> Option<BoxQ> {
        if self.node_q.is_empty() || !self.region_inside(c) {
            return None;
        }
        let m = d.value.mag();
        if !m.is_finite() {
            return None;
        }
        // The candidate from the choices of the last evaluation (that of `c` itself
        // wherever D2 is asked right after it): only a hint, since the grown box's own
        // evaluation below must decide the same node for the claim to stand.
        let tape = &self.nodes.get(c.node as usize)?.tape;
        let (v, negated) = tape.decided_output(&self.region)?;
        let (qp, qn) = *self.node_q.get(&v)?;
        // The node's side where f is positive, and where it is negative.
        let (q_out, q_in) = if negated { (qn, qp) } else { (qp, qn) };
        let (o, i) = sides(d);
        let q = match (o, i) {
            (true, true) => q_out.min(q_in),
            (true, false) => q_out,
            (false, true) => q_in,
            (false, false) => return None,
        };
        if q.is_nan() || q <= 0.0 {
            return None;
        }
        let reach = (m / q).next_up();
        let mut wide = *c;
        for k in 0..self.dim {
            wide.lo[k] = (wide.lo[k] - reach).next_down();
            wide.hi[k] = (wide.hi[k] + reach).next_up();
        }
        let mut fuel = D5_FUEL;
        if !self.decides(wide, (v, negated), &mut fuel) {
            return None;
        }
        Some(BoxQ::Near {
            q,
            zero: Zero {
                c: c.centre(),
                r: self.zero_radius(c, q, reach),
                cell: *c,
            },
        })
    }

    /// Rule D9, precision outside a union: where on the box X grown by `M / q` (M the
    /// largest value of f over X) the decided choices make the field the `min` of `±h_i`
    /// for nodes whose precision the rules prove, `q` the least of theirs on the side each
    /// enters, every p of X where f > 0 has precision q. `None` where that does not hold.
    /// (One leaf is D5's case, but the grown box may hold two where D5 needs one.)
    fn union_outside(&mut self, c: &Cell) -> Option<f64> {
        if self.node_q.is_empty() || !self.region_inside(c) {
            return None;
        }
        let mut own = *c;
        let d = self.eval_cell(&mut own, false);
        let m = d.value.hi;
        if d.nan || d.jump || m <= 0.0 || !m.is_finite() {
            return None;
        }
        let side_q = |nq: &FastMap<u32, (f64, f64)>, leaves: &[(u32, bool)]| -> Option<f64> {
            let mut q = f64::INFINITY;
            for &(v, negated) in leaves {
                let &(qp, qn) = nq.get(&v)?;
                // `-h > 0` where h < 0: h's precision inside.
                q = q.min(if negated { qn } else { qp });
            }
            (q > 0.0 && q.is_finite()).then_some(q)
        };
        let leaves = self.nodes[own.node as usize]
            .tape
            .decided_union(&self.region, 16)?;
        let q = side_q(&self.node_q, &leaves)?;
        let reach = (m / q).next_up();
        let mut wide = *c;
        for k in 0..self.dim {
            wide.lo[k] = (wide.lo[k] - reach).next_down();
            wide.hi[k] = (wide.hi[k] + reach).next_up();
        }
        // The claim rests on the grown box's own evaluation: its choices hold on all of it.
        let dw = self.eval_cell(&mut wide, false);
        if dw.nan || dw.jump {
            return None;
        }
        let over = self.nodes[wide.node as usize]
            .tape
            .decided_union(&self.region, 16)?;
        (side_q(&self.node_q, &over)? >= q).then_some(q)
    }

    /// Whether the choices decided over `c`, or over each box of a cover of it found by
    /// halving (at most `fuel` evaluations in all), make the field `±h` as `want` says.
    fn decides(&mut self, c: Cell, want: (u32, bool), fuel: &mut usize) -> bool {
        let mut stack = vec![c];
        while let Some(mut b) = stack.pop() {
            if *fuel == 0 || self.spent() {
                return false;
            }
            *fuel -= 1;
            self.eval_cell(&mut b, false);
            let tape = &self.nodes[b.node as usize].tape;
            if tape.decided_output(&self.region) == Some(want) {
                continue;
            }
            if b.depth >= self.budget.max_depth {
                return false;
            }
            stack.extend(self.split(&b, false));
        }
        true
    }

    fn region_inside(&self, c: &Cell) -> bool {
        (0..self.dim).all(|k| self.root.lo[k] <= c.lo[k] && c.hi[k] <= self.root.hi[k])
    }

    /// Rule D2 on a box whose range holds 0: find a direction u and a slope g that hold
    /// on the box grown along u by `max |f| / g` (each axis k by `|u_k| max |f| / g`: the
    /// paths of the proof run along ±u), shrinking g and turning u a few times.
    fn near(&mut self, c: &Cell, d: &Dual) -> BoxQ {
        if let Some(q) = self.delegate(c, d) {
            return q;
        }
        if !d.is_smooth() {
            return BoxQ::Fail(why_not(d));
        }
        let m = d.value.mag();
        let Some(mut u) = self.direction(d).filter(|_| m.is_finite()) else {
            return BoxQ::Fail(Why::Flat);
        };
        let mut target = match self.slope(c, u) {
            Ok(g) => 0.9 * g,
            Err(w) => return BoxQ::Fail(w),
        };
        // The first slope that holds, and whether a turn has been tried to better it.
        let mut held: Option<BoxQ> = None;
        for _ in 0..4 {
            if target.is_nan() || target <= 0.0 {
                break;
            }
            let reach = (m / target).next_up();
            let mut wide = grown_along(c, u, d.value, target, self.dim);
            let g = match self.slope(&wide, u) {
                Ok(g) => g,
                Err(w) => return held.unwrap_or(BoxQ::Fail(w)),
            };
            if g >= target {
                let better = match held {
                    Some(BoxQ::Near { q, .. }) => g > q,
                    _ => true,
                };
                if better {
                    held = Some(BoxQ::Near {
                        q: g,
                        zero: Zero {
                            c: c.centre(),
                            r: self.zero_radius(c, target, reach),
                            cell: *c,
                        },
                    });
                }
                if g >= Q_ENOUGH || !better {
                    break;
                }
                // A low slope held on the first direction (the middle of the box's own
                // gradients, which a kink near one face tilts): try once to better it along
                // the middle of the gradients over the grown box.
                let dw = self.eval_cell(&mut wide, false);
                let between = self.blend_direction(wide.node as usize);
                let Some(v) = between.or_else(|| self.direction(&dw)) else {
                    break;
                };
                u = v;
                target = match self.slope(c, u) {
                    Ok(s) if 0.9 * s > g => 0.9 * s,
                    _ => break,
                };
                continue;
            }
            if held.is_some() {
                break;
            }
            // Turn to the middle of the gradients over the grown box, and ask for less.
            let dw = self.eval_cell(&mut wide, false);
            let between = self.blend_direction(wide.node as usize);
            if !dw.is_smooth() && between.is_none() {
                return BoxQ::Fail(why_not(&dw));
            }
            let old = u;
            match between.or_else(|| self.direction(&dw)) {
                Some(v) => u = v,
                None => return BoxQ::Fail(Why::Flat),
            }
            // Turned well away: ask for what the box itself shows along the new direction
            // (a grown box on a low target reaches far, where it may show less); else for
            // less than before.
            let turned = old.iter().zip(&u).map(|(a, b)| a * b).sum::<f64>() < TURNED;
            let fresh = match turned.then(|| self.slope(c, u)) {
                Some(Ok(s)) if s > 0.0 => 0.9 * s,
                _ => 0.0,
            };
            target = if fresh > 0.0 {
                fresh
            } else if g > 0.0 {
                0.9 * g.min(target)
            } else {
                0.5 * target
            };
        }
        held.unwrap_or(BoxQ::Fail(Why::Flat))
    }

    /// How far from the middle of `c` a zero lies when f changes at rate at least `g` along
    /// the paths from it (D2's and D5's): `|f(middle)| / g` where the centred form gave the
    /// middle's value, else `reach` (the bound for every point of the box).
    fn zero_radius(&self, c: &Cell, g: f64, reach: f64) -> f64 {
        match self.mid {
            Some((lo, hi, v)) if lo == c.lo && hi == c.hi => (v.mag() / g).next_up().min(reach),
            _ => reach,
        }
    }

    fn classify(&mut self, c: &Cell, d: &Dual) -> BoxQ {
        if !d.is_smooth() {
            BoxQ::Fail(why_not(d))
        } else if d.value.has_zero() {
            self.near(c, d)
        } else {
            BoxQ::Far
        }
    }
}

/// Rule D2's grown box: `c` extended along `-u` by `max(f, 0) / g` (the paths from its
/// points where f > 0) and along `+u` by `max(-f, 0) / g` (where f < 0), each axis k by
/// `|u_k|` times that, with f's range `v` over `c`.
fn grown_along(c: &Cell, u: [f64; 3], v: Iv, g: f64, dim: usize) -> Cell {
    let down = (v.hi.max(0.0) / g).next_up();
    let up = ((-v.lo).max(0.0) / g).next_up();
    let mut wide = *c;
    for k in 0..dim {
        // Along +u, coordinate k moves by `t u_k`.
        let (back, ahead) = ((down * u[k]).abs().next_up(), (up * u[k]).abs().next_up());
        let (below, above) = if u[k] >= 0.0 {
            (back, ahead)
        } else {
            (ahead, back)
        };
        wide.lo[k] = (wide.lo[k] - below).next_down();
        wide.hi[k] = (wide.hi[k] + above).next_up();
    }
    wide
}

/// Nearest certified surface points, by a uniform grid of buckets.
struct Zeros {
    zs: Vec<Zero>,
    lo: [f64; 3],
    cell: [f64; 3],
    n: [usize; 3],
    buckets: Vec<Vec<u32>>,
}

impl Zeros {
    fn new(zs: Vec<Zero>, domain: &Aabb, dim: usize) -> Zeros {
        // A surface point whose radius exceeds its box's diagonal came from a shallow slope
        // (D2 on a box that was then split, whose halves certify nearer points): left out,
        // as it would end the search below at a poor bound, unless there is no other.
        let within = |z: &Zero| {
            let diag = (0..dim)
                .map(|k| (z.cell.hi[k] - z.cell.lo[k]).powi(2))
                .sum::<f64>();
            z.r * z.r <= diag
        };
        let zs = if zs.iter().any(within) {
            zs.into_iter().filter(within).collect()
        } else {
            zs
        };
        let per = if dim == 2 { 128 } else { 32 };
        let mut n = [1; 3];
        let mut cell = [1.0; 3];
        for k in 0..dim {
            n[k] = per;
            cell[k] = ((domain.max[k] - domain.min[k]) / per as f64).max(1e-300);
        }
        let mut z = Zeros {
            zs,
            lo: domain.min,
            cell,
            n,
            buckets: vec![Vec::new(); n[0] * n[1] * n[2]],
        };
        for (i, p) in z.zs.iter().enumerate() {
            let b = z.bucket_of(&p.c);
            z.buckets[b[0] + z.n[0] * (b[1] + z.n[1] * b[2])].push(i as u32);
        }
        z
    }

    fn bucket_of(&self, p: &[f64; 3]) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            let v = ((p[k] - self.lo[k]) / self.cell[k]).floor();
            (v.max(0.0) as usize).min(self.n[k] - 1)
        })
    }

    /// The best bound `max_X |p - z| + r` over the surface points near the cell's centre.
    fn best(&self, c: &Cell, dim: usize, np: usize) -> Option<f64> {
        if self.zs.is_empty() {
            return None;
        }
        let b = self.bucket_of(&c.centre());
        let mut best = f64::INFINITY;
        let mut found_at: Option<usize> = None;
        let rmax = self.n.iter().copied().max().unwrap_or(1).min(3);
        for ring in 0..=rmax {
            // One ring beyond the first hit can still hold a nearer point.
            if let Some(f) = found_at {
                if ring > f + 1 {
                    break;
                }
            }
            let mut any = false;
            let lo = |k: usize| b[k].saturating_sub(ring);
            let hi = |k: usize| (b[k] + ring).min(self.n[k] - 1);
            for z in lo(2)..=hi(2) {
                for y in lo(1)..=hi(1) {
                    for x in lo(0)..=hi(0) {
                        let on_ring = [x, y, z]
                            .iter()
                            .zip(b)
                            .any(|(&v, bv)| v.abs_diff(bv) == ring);
                        if !on_ring {
                            continue;
                        }
                        for &i in &self.buckets[x + self.n[0] * (y + self.n[1] * z)] {
                            let zr = self.zs[i as usize];
                            if !zr.cell.params_hold(c, np) {
                                continue;
                            }
                            let d = (c.max_dist(&zr.c, dim) + zr.r).next_up();
                            best = best.min(d);
                            any = true;
                        }
                    }
                }
            }
            if any && found_at.is_none() {
                found_at = Some(ring);
            }
        }
        if !best.is_finite() {
            // Nothing near: any surface point gives a bound; try a spread of them.
            let step = (self.zs.len() / 256).max(1);
            for zr in self.zs.iter().step_by(step) {
                if zr.cell.params_hold(c, np) {
                    best = best.min((c.max_dist(&zr.c, dim) + zr.r).next_up());
                }
            }
        }
        best.is_finite().then_some(best)
    }
}

/// Tries the steepest pair it can certify in `c` along the direction of `d`'s gradient.
fn witness(p: &mut Prover, c: &Cell, d: &Dual) -> Option<Witness> {
    let dim = p.dim;
    let mid: [f64; 3] = [0, 1, 2].map(|k| if k < dim { d.grad[k].mid() } else { 0.0 });
    let len = mid.iter().map(|v| v * v).sum::<f64>().sqrt();
    let centre = c.centre();
    let mut dirs: Vec<[f64; 3]> = Vec::new();
    if len > 0.0 && len.is_finite() {
        dirs.push(mid.map(|v| v / len));
    }
    for k in 0..dim {
        let mut e = [0.0; 3];
        e[k] = 1.0;
        dirs.push(e);
    }
    let size = (0..dim).map(|k| c.hi[k] - c.lo[k]).fold(0.0, f64::max);
    let mut best: Option<Witness> = None;
    p.set_params(c);
    // Every pair of the box's corners and centre: a jump at a point inside the box (the
    // centre of an ellipsoid) shows between points on different sides of it.
    let pts = corner_values(p, c);
    for (j, &(a, fa)) in pts.iter().enumerate() {
        for &(b, fb) in &pts[j + 1..] {
            keep_steeper(&mut best, pair_witness(a, fa, b, fb, dim));
        }
    }
    for u in dirs {
        for h in [size * 0.5, size * 0.05, size * 0.005] {
            let a = [0, 1, 2].map(|k| centre[k] - h * u[k]);
            let b = [0, 1, 2].map(|k| centre[k] + h * u[k]);
            if let (Some(fa), Some(fb)) = (point_value(p, c, a), point_value(p, c, b)) {
                keep_steeper(&mut best, pair_witness(a, fa, b, fb, dim));
            }
        }
    }
    best
}

/// How many boxes that may jump [`hunt_jump`] searches when the Lipschitz proof fails.
const HUNTS: usize = 16;

/// The field at the point `q` of the cell `c` (a point interval of the exact value), where
/// it is defined.
fn point_value(p: &mut Prover, c: &Cell, q: [f64; 3]) -> Option<Iv> {
    let i = p.tape_for(c);
    p.evals += 1;
    let d = p.nodes[i]
        .tape
        .eval_grad(&mut p.region, [0, 1, 2].map(|k| [q[k], q[k]]));
    (!d.nan).then_some(d.value)
}

/// The cell's corners and centre with the field's values there (where defined).
fn corner_values(p: &mut Prover, c: &Cell) -> Vec<([f64; 3], Iv)> {
    let dim = p.dim;
    let mut pts = Vec::new();
    for bits in 0..=(1usize << dim) {
        let q = if bits == 1 << dim {
            c.centre()
        } else {
            [0, 1, 2].map(|k| match k {
                k if k >= dim => 0.0,
                k if bits >> k & 1 == 1 => c.hi[k],
                k => c.lo[k],
            })
        };
        if let Some(v) = point_value(p, c, q) {
            pts.push((q, v));
        }
    }
    pts
}

/// `|a - b|` rounded up.
fn dist_up(a: &[f64; 3], b: &[f64; 3], dim: usize) -> f64 {
    let s: f64 = (0..dim).map(|k| (b[k] - a[k]) * (b[k] - a[k])).sum();
    s.next_up().sqrt().next_up()
}

/// The pair as a witness, where its certified difference exceeds its distance.
fn pair_witness(a: [f64; 3], fa: Iv, b: [f64; 3], fb: Iv, dim: usize) -> Option<Witness> {
    let dist = dist_up(&a, &b, dim);
    let diff = fb.sub(fa).mig();
    (dist > 0.0 && diff > dist).then(|| Witness {
        a,
        b,
        slope: (diff / dist).next_down(),
    })
}

fn keep_steeper(best: &mut Option<Witness>, w: Option<Witness>) {
    if let Some(w) = w {
        if best.is_none_or(|b| w.slope > b.slope) {
            *best = Some(w);
        }
    }
}

/// A witness that the field jumps inside the cell `c`, where it may jump: the pairs of the
/// cell's corners and centre whose values differ most are bisected, each step keeping the
/// half whose ends differ more, so that a jump of height h stays between them while they
/// close in. A pair is a witness once its certified difference exceeds its distance; the
/// steepest one the bisection reaches is kept.
fn hunt_jump(p: &mut Prover, c: &Cell) -> Option<Witness> {
    const PAIRS: usize = 3;
    const STEPS: usize = 64;
    let dim = p.dim;
    p.set_params(c);
    let pts = corner_values(p, c);
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            let d = dist_up(&pts[i].0, &pts[j].0, dim);
            if d > 0.0 {
                pairs.push(((pts[j].1.mid() - pts[i].1.mid()).abs() / d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut best: Option<Witness> = None;
    for &(_, i, j) in pairs.iter().take(PAIRS) {
        let ((mut a, mut fa), (mut b, mut fb)) = (pts[i], pts[j]);
        for _ in 0..STEPS {
            keep_steeper(&mut best, pair_witness(a, fa, b, fb, dim));
            let m = [0, 1, 2].map(|k| 0.5 * (a[k] + b[k]));
            if m == a || m == b {
                break;
            }
            let Some(fm) = point_value(p, c, m) else {
                break;
            };
            if (fm.mid() - fa.mid()).abs() >= (fb.mid() - fm.mid()).abs() {
                (b, fb) = (m, fm);
            } else {
                (a, fa) = (m, fm);
            }
        }
        if best.is_some() {
            break;
        }
    }
    best
}

fn lipschitz_phase(p: &mut Prover, root: Cell, share: usize) -> (Claim, Option<Witness>) {
    let stop_at = p.evals + share;
    let mut heap = BinaryHeap::new();
    let mut root = root;
    let d = p.eval_cell(&mut root, true);
    heap.push(Entry {
        key: d.lipschitz(),
        cell: root,
        dual: d,
    });
    let mut lower = 0.0f64;
    loop {
        let Some(e) = heap.pop() else {
            return (
                Claim::Unknown {
                    why: Why::Budget,
                    at: root.aabb(),
                },
                None,
            );
        };
        let done = e.key <= 1.0 + 1e-9 || (lower > 0.0 && e.key <= lower * (1.0 + 1e-3));
        let out = p.spent() || p.evals + 2 > stop_at || e.cell.depth >= p.budget.max_depth;
        if done || (out && e.key.is_finite()) {
            let boxes = heap.len() + 1;
            let depth = heap
                .iter()
                .map(|x| x.cell.depth)
                .chain([e.cell.depth])
                .max()
                .unwrap_or(0);
            let w = if e.key > 1.0 + 1e-9 {
                witness(p, &e.cell, &e.dual)
            } else {
                None
            };
            return (
                Claim::Proven {
                    value: e.key,
                    boxes,
                    depth,
                },
                w,
            );
        }
        if out {
            let mut w = witness(p, &e.cell, &e.dual);
            // Where the field may jump, look for the jump among the boxes left.
            if w.is_none() && !p.continuous {
                let mut jumps: Vec<Cell> = std::iter::once(&e)
                    .chain(heap.iter())
                    .filter(|x| x.dual.jump && !x.dual.nan)
                    .map(|x| x.cell)
                    .collect();
                jumps.sort_by_key(|c| std::cmp::Reverse(c.depth));
                for c in jumps.iter().take(HUNTS) {
                    w = hunt_jump(p, c);
                    if w.is_some() {
                        break;
                    }
                }
            }
            let why = if e.cell.depth >= p.budget.max_depth {
                why_not(&e.dual)
            } else {
                Why::Budget
            };
            return (
                Claim::Unknown {
                    why,
                    at: e.cell.aabb(),
                },
                w,
            );
        }
        for c in p.split(&e.cell, false) {
            let mut c = c;
            let d = p.eval_cell(&mut c, true);
            if d.is_smooth() {
                lower = lower.max(box_mignorm(&d.grad));
            }
            heap.push(Entry {
                key: d.lipschitz(),
                cell: c,
                dual: d,
            });
        }
    }
}

/// A leaf of the precision phase: its bound (0 when undecided) and the side(s) it covers.
struct Leaf {
    q: f64,
    why: Option<Why>,
    cell: Cell,
    outside: bool,
    inside: bool,
}

/// [`sides`] still to decide in the cell.
fn open_sides(c: &Cell, d: &Dual) -> (bool, bool) {
    let (o, i) = sides(d);
    (o && !c.outside_done, i && !c.inside_done)
}

fn sides(d: &Dual) -> (bool, bool) {
    (d.value.hi > 0.0 || d.nan, d.value.lo < 0.0 || d.nan)
}

/// The lowest-first queue entry of the precision phase.
fn qentry(q: f64, cell: Cell, dual: Dual) -> Entry {
    Entry {
        key: -q,
        cell,
        dual,
    }
}

const Q_ENOUGH: f64 = 0.98;

/// Rule D2 turns to a direction this far from the last (the cosine between them below
/// it) asks for the slope the box shows along the new one.
const TURNED: f64 = 0.99;

/// The most evaluations rule D5 spends on covering the grown box of one box.
const D5_FUEL: usize = 15;

/// What stage 1 of the precision phase leaves: the boxes the surface does not cross, the
/// leaves it decided (or left undecided), the surface points it certified, and whether the
/// budget cut it short.
struct Near {
    far: Vec<(Cell, Dual)>,
    leaves: Vec<Leaf>,
    zeros: Vec<Zero>,
    cut: bool,
}

fn precision_phase(p: &mut Prover, root: Cell, domain: &Aabb) -> (Claim, Claim) {
    let near = near_stage(p, root);
    let index = Zeros::new(near.zeros.clone(), domain, p.dim);
    let leaves = far_stage(p, near, &index);
    claims(&leaves)
}

/// Stage 1: the boxes the surface may cross, refined until D2 holds on them.
fn near_stage(p: &mut Prover, root: Cell) -> Near {
    let mut near = BinaryHeap::new();
    let mut far: Vec<(Cell, Dual)> = Vec::new();
    let mut leaves: Vec<Leaf> = Vec::new();
    let mut fails: Vec<(Cell, Dual, Why)> = Vec::new();
    let mut zeros: Vec<Zero> = Vec::new();
    // Stage 1's share; while a box the surface may cross is still undecided (the lowest
    // bound is 0), it goes on to a larger one: with such a box left the claim is unknown
    // whatever stage 2 does.
    let half = p.evals + p.left() * 2 / 3;
    let most = p.evals + p.left() * 9 / 10;
    let mut root = root;
    let d = p.eval(&mut root);
    match p.classify(&root, &d) {
        BoxQ::Far => far.push((root, d)),
        BoxQ::Near { q, zero } => {
            zeros.push(zero);
            near.push((qentry(q, root, d), Some(zero)));
        }
        BoxQ::Fail(_) => near.push((qentry(0.0, root, d), None)),
    }
    let mut near = heap_refine_near(
        p,
        near,
        &mut far,
        &mut fails,
        &mut leaves,
        &mut zeros,
        [half, most],
    );
    // Where stage 1 was cut short, a box with no surface point near enough to measure from
    // is one the budget left undecided: more of it might have certified one.
    let cut = fails.iter().any(|f| f.2 == Why::Budget);
    for (e, _) in near.drain() {
        let (o, i) = open_sides(&e.cell, &e.dual);
        leaves.push(Leaf {
            q: -e.key,
            why: None,
            cell: e.cell,
            outside: o,
            inside: i,
        });
    }
    for (c, d, why) in fails {
        let (o, i) = open_sides(&c, &d);
        leaves.push(Leaf {
            q: 0.0,
            why: Some(why),
            cell: c,
            outside: o,
            inside: i,
        });
    }
    Near {
        far,
        leaves,
        zeros,
        cut,
    }
}

/// Stage 2: the boxes the surface does not cross, by D3 from the surface points of `index`.
fn far_stage(p: &mut Prover, near: Near, index: &Zeros) -> Vec<Leaf> {
    let Near {
        far,
        mut leaves,
        cut,
        ..
    } = near;
    let mut heap = BinaryHeap::new();
    let empty = index.zs.is_empty();
    // D3, and D2 where D3 is weak (a box close to the surface that does not cross it).
    let far_q = |p: &mut Prover, c: &Cell, d: &Dual| -> (f64, Option<Why>) {
        let (q3, why) = match index.best(c, p.dim, p.params.len()) {
            Some(dist) if dist > 0.0 => ((d.value.mig() / dist).next_down().max(0.0), None),
            _ => (0.0, Some(Why::NoSurface)),
        };
        if q3 < 0.5 * Q_ENOUGH {
            if let BoxQ::Near { q, .. } = p.near(c, d) {
                if q > q3 {
                    return (q, None);
                }
            }
        }
        (q3, why)
    };
    for (c, d) in far {
        let (q, why) = far_q(p, &c, &d);
        heap.push((qentry(q, c, d), why));
    }
    let leaf = |q: f64, why: Option<Why>, e: &Entry| -> Leaf {
        let (o, i) = open_sides(&e.cell, &e.dual);
        Leaf {
            q,
            why: match why {
                _ if q > 0.0 => None,
                Some(Why::NoSurface) if cut => Some(Why::Budget),
                w => w.or(Some(Why::Budget)),
            },
            cell: e.cell,
            outside: o,
            inside: i,
        }
    };
    while let Some((e, why)) = heap.pop() {
        let q = -e.key;
        if q >= Q_ENOUGH {
            leaves.push(leaf(q, why, &e));
            continue;
        }
        let terminal = why == Some(Why::NoSurface) && (empty || p.params.is_empty());
        if p.spent() || e.cell.depth >= p.budget.max_depth || terminal {
            leaves.push(leaf(q, why, &e));
            for (e, why) in heap.drain() {
                leaves.push(leaf(-e.key, why, &e));
            }
            break;
        }
        for c in p.split(&e.cell, why == Some(Why::NoSurface)) {
            let mut c = c;
            let d = p.eval(&mut c);
            let (o, i) = open_sides(&c, &d);
            if !(o || i) {
                continue;
            }
            match p.classify(&c, &d) {
                BoxQ::Far => {
                    let (q, why) = far_q(p, &c, &d);
                    heap.push((qentry(q, c, d), why));
                }
                BoxQ::Near { q, .. } => heap.push((qentry(q, c, d), None)),
                BoxQ::Fail(why) => heap.push((qentry(0.0, c, d), Some(why))),
            }
        }
    }
    leaves
}

/// The claims on each side from the leaves of both stages (rule D4).
fn claims(leaves: &[Leaf]) -> (Claim, Claim) {
    let claim = |outside: bool| -> Claim {
        let mut worst: Option<&Leaf> = None;
        let mut boxes = 0;
        let mut depth = 0;
        for l in leaves
            .iter()
            .filter(|l| if outside { l.outside } else { l.inside })
        {
            boxes += 1;
            depth = depth.max(l.cell.depth);
            // The lowest bound; among boxes left at 0, one that failed at the depth limit
            // (what no budget would fix) before one the budget left, then the deepest.
            let rank = |l: &Leaf| (l.why == Some(Why::Budget), std::cmp::Reverse(l.cell.depth));
            if worst.is_none_or(|w| l.q < w.q || l.q == w.q && rank(l) < rank(w)) {
                worst = Some(l);
            }
        }
        match worst {
            None => Claim::NotAsked,
            Some(w) if w.q > 0.0 => Claim::Proven {
                value: w.q,
                boxes,
                depth,
            },
            Some(w) => Claim::Unknown {
                why: w.why.unwrap_or(Why::Budget),
                at: w.cell.aabb(),
            },
        }
    };
    (claim(true), claim(false))
}

/// The least budget of evaluations, or of instructions, that the precision phase splits in
/// two halves (a smaller one keeps one heap: at a fixed budget one heap spends it where the
/// claim is weakest, two halves each on its own half).
const SPLIT_AT: usize = 60_000;
const SPLIT_WORK: u64 = 12_000_000;

/// The precision phase on `root` (its points lying in `domain`), in two halves, on two
/// threads where the machine has two cores: each refines one half of the root cell (split as refinement
/// would split it) with half of the budget left, stage 2 measuring from the surface points
/// both halves certified, and the claims are taken over the leaves of both (every point of
/// the root lies in one half).
fn precision_both(p: &mut Prover, root: Cell, domain: &Aabb) -> (Claim, Claim) {
    if p.left() < SPLIT_AT && p.budget.work.saturating_sub(p.work) < SPLIT_WORK {
        return precision_phase(p, root, domain);
    }
    // The halves are the same on any machine (so is the proof); a second core runs one.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let halves = p.split(&root, false);
    let [mut a, mut b] = [p.clone(), p.clone()];
    for q in [&mut a, &mut b] {
        q.budget.evals = p.evals + p.budget.evals.saturating_sub(p.evals) / 2;
        q.budget.work = p.work + p.budget.work.saturating_sub(p.work) / 2;
    }
    // What a thread that panicked (a bug) leaves: its half undecided, never a guess.
    let lost = || Leaf {
        q: 0.0,
        why: Some(Why::Budget),
        cell: halves[1],
        outside: true,
        inside: true,
    };
    let two = cores >= 2;
    // Stage 1 on each half; stage 2 on each from the surface points of both.
    let [na, nb] = both(
        two,
        || near_stage(&mut a, halves[0]),
        || near_stage(&mut b, halves[1]),
        || Near {
            far: Vec::new(),
            leaves: vec![lost()],
            zeros: Vec::new(),
            cut: true,
        },
    );
    let zeros: Vec<Zero> = na.zeros.iter().chain(&nb.zeros).copied().collect();
    let index = Zeros::new(zeros, domain, p.dim);
    let [mut leaves, other] = both(
        two,
        || far_stage(&mut a, na, &index),
        || far_stage(&mut b, nb, &index),
        || vec![lost()],
    );
    leaves.extend(other);
    let (evals, work) = (p.evals, p.work);
    for q in [&a, &b] {
        p.evals += q.evals.saturating_sub(evals);
        p.work += q.work.saturating_sub(work);
        p.deepest = p.deepest.max(q.deepest);
    }
    claims(&leaves)
}

/// `first()` and `second()`, the second on a thread of its own with `two`; `lost()` stands
/// for a second that panicked.
fn both<T: Send>(
    two: bool,
    first: impl FnOnce() -> T,
    second: impl FnOnce() -> T + Send,
    lost: impl FnOnce() -> T,
) -> [T; 2] {
    if !two {
        return [first(), second()];
    }
    std::thread::scope(|s| {
        let t = s.spawn(second);
        let here = first();
        [here, t.join().unwrap_or_else(|_| lost())]
    })
}

/// How many halvings above the depth limit rule D9 is first tried on a box D2 fails on.
const D9_EARLY: u32 = 8;

/// Stage 1's refinement: split the near box with the lowest bound until all reach
/// [`Q_ENOUGH`], the depth limit or the stage's share of the budget.
fn heap_refine_near(
    p: &mut Prover,
    mut near: BinaryHeap<(Entry, Option<Zero>)>,
    far: &mut Vec<(Cell, Dual)>,
    fails: &mut Vec<(Cell, Dual, Why)>,
    halves: &mut Vec<Leaf>,
    zeros: &mut Vec<Zero>,
    [stop_at, most]: [usize; 2],
) -> BinaryHeap<(Entry, Option<Zero>)> {
    while let Some((e, z)) = near.pop() {
        let q = -e.key;
        let over = p.evals + 6 > if q > 0.0 { stop_at } else { most };
        if q >= Q_ENOUGH || over || e.cell.depth >= p.budget.max_depth {
            near.push((e, z));
            break;
        }
        for c in p.split(&e.cell, false) {
            let mut c = c;
            let d = p.eval(&mut c);
            let (o, i) = open_sides(&c, &d);
            if !(o || i) {
                continue;
            }
            match p.classify(&c, &d) {
                BoxQ::Far => far.push((c, d)),
                BoxQ::Near { q, zero } => {
                    zeros.push(zero);
                    near.push((qentry(q, c, d), Some(zero)));
                }
                BoxQ::Fail(why) => {
                    // Rule D9 for the outside of a box D2 leaves undecided near the depth
                    // limit (a contact of shapes the rules know); its inside is refined on.
                    let outside = sides(&d).0 && !c.outside_done;
                    let early = c.depth + D9_EARLY >= p.budget.max_depth;
                    if outside && early {
                        if let Some(q) = p.union_outside(&c) {
                            halves.push(Leaf {
                                q,
                                why: None,
                                cell: c,
                                outside: true,
                                inside: false,
                            });
                            c.outside_done = true;
                            c.contact = true;
                        }
                    }
                    let (_, inside) = open_sides(&c, &d);
                    // Where D9 decided the outside, D2 failing inside is what a contact
                    // does there too (the gradients of the shapes that touch point both
                    // ways): the inside is left undecided rather than halved on to the
                    // depth limit, which would spend the budget along the contact.
                    if c.depth >= p.budget.max_depth || c.contact {
                        if inside || !c.outside_done {
                            fails.push((c, d, why));
                        }
                    } else {
                        near.push((qentry(0.0, c, d), None));
                    }
                }
            }
        }
    }
    // A box that failed D2 and was never refined further is a failure.
    let mut kept = BinaryHeap::new();
    for (e, z) in near.drain() {
        if z.is_none() {
            // Above the depth limit, what stopped the box is the budget: halving it further
            // might have decided it.
            let why = match p.classify(&e.cell, &e.dual) {
                BoxQ::Fail(w) if e.cell.depth >= p.budget.max_depth => w,
                _ => Why::Budget,
            };
            fails.push((e.cell, e.dual, why));
        } else {
            kept.push((e, z));
        }
    }
    kept
}

impl PartialEq for Zero {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}
impl Eq for Zero {}
impl PartialOrd for Zero {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Zero {
    fn cmp(&self, _: &Self) -> Ordering {
        Ordering::Equal
    }
}

/// Proves what `wanted` asks over `domain` (a finite box) within `budget`.
///
/// `continuous`: the field is known to be continuous (a Lipschitz bound from the rules), so
/// rule D0 applies: a step that may change value inside a box contributes derivative 0.
/// What the symbolic rules proved of one node of the scene's field, for rules D0 (per
/// node) and D5.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeFact {
    /// A Lipschitz bound proven on the domain (so the node is continuous there).
    pub lipschitz: Option<f64>,
    /// Proven precision where the node is positive, and where it is negative.
    pub q_out: Option<f64>,
    pub q_in: Option<f64>,
    /// A smooth union, intersection or subtraction of the nodes at these indices, the
    /// second negated with the flag (rule D6).
    pub blend: Option<(usize, usize, BlendKind, [f64; 2])>,
}

pub fn prove(
    scene: &Scene,
    domain: &Aabb,
    wanted: Wanted,
    budget: Budget,
    continuous: bool,
    node_facts: &[NodeFact],
) -> Proof {
    let started = Instant::now();
    let tape = Tape::new(scene);
    let prog = tape.program64();
    let mut grad = prog.grad_tape();
    let mut node_q: FastMap<u32, (f64, f64)> = FastMap::default();
    let mut node_lip = Vec::new();
    let vals = prog.field_vals();
    let blend_list = tape_blends(node_facts, vals);
    let blends: FastMap<u32, Blend> = blend_list.iter().map(|b| (b.v, *b)).collect();
    for (fact, &v) in node_facts.iter().zip(vals) {
        if v == u32::MAX {
            continue;
        }
        if let Some(l) = fact.lipschitz {
            node_lip.push((v, l));
        }
        if let (Some(a), Some(b)) = (fact.q_out, fact.q_in) {
            let e = node_q.entry(v).or_insert((0.0, 0.0));
            *e = (e.0.max(a), e.1.max(b));
        }
    }
    grad.set_node_lipschitz(&node_lip);
    grad.set_blends(&blend_list);
    let mut region = GradRegion::new();
    for (i, param) in scene.params.iter().enumerate() {
        if let Some((lo, hi)) = param.range {
            region.set_param_range(i, lo, hi);
        }
    }
    let dim = scene.dim;
    let mut lo = [0.0; NDIM];
    let mut hi = [0.0; NDIM];
    lo[..dim].copy_from_slice(&domain.min[..dim]);
    hi[..dim].copy_from_slice(&domain.max[..dim]);
    // Scalar params with a range are split like coordinates; the rest stay whole.
    let mut params = Vec::new();
    for (i, param) in scene.params.iter().enumerate() {
        if let Some((a, b)) = param.range {
            if param.ty.width() == 1 && params.len() < NP && a < b {
                lo[3 + params.len()] = a;
                hi[3 + params.len()] = b;
                params.push(i);
            }
        }
    }
    let root = Cell {
        lo,
        hi,
        depth: 0,
        node: 0,
        kids: 0,
        outside_done: wanted.exact_outside,
        inside_done: wanted.exact_inside,
        contact: false,
    };
    let root_w: [f64; NDIM] = [0, 1, 2, 3, 4, 5, 6].map(|k| hi[k] - lo[k]);
    let mut p = Prover {
        nodes: vec![Node {
            tape: grad,
            lo: [f64::NEG_INFINITY; NDIM],
            hi: [f64::INFINITY; NDIM],
            parent: None,
        }],
        dim,
        params,
        root_w,
        ssa_len: prog.ssa_len().max(1) as u64,
        work: 0,
        continuous,
        root,
        at_middle: region.clone(),
        mid: None,
        region,
        evals: 0,
        deepest: 0,
        budget,
        node_q,
        blends,
    };
    let (lipschitz, witness) = if wanted.lipschitz {
        let share = if wanted.precision {
            p.left() / 3
        } else {
            p.left()
        };
        lipschitz_phase(&mut p, root, share)
    } else {
        (Claim::NotAsked, None)
    };
    let slice = (wanted.precision && dim == 3 && crate::analysis::axial::is_axisymmetric(scene))
        .then(|| axial_slice(domain));
    let mut turned_by = Vec::new();
    let periodic = if wanted.precision && slice.is_none() {
        crate::analysis::periodic::cell(scene, domain)
    } else {
        None
    };
    // Rule D13's axes: the field is even in them and the domain symmetric about 0.
    let mirrored: Vec<usize> = if wanted.precision && slice.is_none() && periodic.is_none() {
        let even = crate::analysis::mirror::even_axes(scene);
        (0..dim)
            .filter(|&k| {
                even & (1 << k) != 0 && domain.min[k] == -domain.max[k] && domain.max[k] > 0.0
            })
            .collect()
    } else {
        Vec::new()
    };
    let (outside, inside) = if wanted.precision {
        match slice {
            // Rule D8: the half-plane's proof holds at every rotation of its points.
            Some(half) => {
                let mut r = p.restrict(root, &half);
                // A param that only turns the field about the axis changes nothing: one
                // value stands for all (never split: its width is 0).
                let free = crate::analysis::axial::turn_only_params(scene);
                for (j, &i) in p.params.iter().enumerate() {
                    if free.contains(&i) {
                        let v = scene.params[i].default[0];
                        r.lo[3 + j] = v;
                        r.hi[3 + j] = v;
                        turned_by.push(scene.params[i].name.clone());
                    }
                }
                p.root = r;
                precision_both(&mut p, r, &half)
            }
            // Rule D11: a field that repeats has at every point the precision it has at
            // the point of one cell the point is a translate of.
            None => match periodic.as_ref() {
                Some(c) => {
                    let r = p.restrict(root, c);
                    precision_both(&mut p, r, c)
                }
                None if !mirrored.is_empty() => {
                    // Rule D13: a field even in coordinate k on a domain symmetric in it has
                    // at `-x_k` what it has at `x_k`; the half `x_k >= 0` is proven. The root
                    // stays the whole domain, where the node facts hold.
                    let mut half = *domain;
                    let mut r = root;
                    for &k in &mirrored {
                        half.min[k] = 0.0;
                        r.lo[k] = 0.0;
                    }
                    precision_both(&mut p, r, &half)
                }
                None => precision_both(&mut p, root, domain),
            },
        }
    } else {
        (Claim::NotAsked, Claim::NotAsked)
    };
    Proof {
        domain: *domain,
        lipschitz,
        outside,
        inside,
        witness,
        evals: p.evals,
        depth: p.deepest,
        seconds: started.elapsed().as_secs_f64(),
        continuous,
        slice,
        turned_by,
        cell: periodic,
        mirrored,
    }
}

/// The smooth blends among the scene's nodes (`node_facts`, in the order of `vals`, the
/// values of the program's gradient tape that hold them), for
/// [`GradTape::set_blends`] (rule D10).
pub fn tape_blends(node_facts: &[NodeFact], vals: &[u32]) -> Vec<Blend> {
    let at = |i: usize| vals.get(i).copied().filter(|&v| v != u32::MAX);
    node_facts
        .iter()
        .enumerate()
        .filter_map(|(i, fact)| {
            let (a, b, kind, k) = fact.blend?;
            Some(Blend {
                v: at(i)?,
                a: at(a)?,
                b: at(b)?,
                kind,
                k,
            })
        })
        .collect()
}

/// Rule D8's half-plane: the points `(r, y, 0)` with r the distances from the y axis of the
/// domain's points (an interval, the image of the connected xz rectangle: from its nearest
/// point to the axis to its farthest corner, rounded outward) and y the domain's.
fn axial_slice(domain: &Aabb) -> Aabb {
    let (x, z) = (
        [domain.min[0], domain.max[0]],
        [domain.min[2], domain.max[2]],
    );
    let near = |v: [f64; 2]| {
        if v[0] > 0.0 {
            v[0]
        } else if v[1] < 0.0 {
            -v[1]
        } else {
            0.0
        }
    };
    let far = |v: [f64; 2]| v[0].abs().max(v[1].abs());
    let (nx, nz) = (near(x), near(z));
    let (fx, fz) = (far(x), far(z));
    let r_min = (nx * nx + nz * nz)
        .next_down()
        .max(0.0)
        .sqrt()
        .next_down()
        .max(0.0);
    let r_max = (fx * fx + fz * fz).next_up().sqrt().next_up();
    Aabb {
        min: [r_min, domain.min[1], 0.0],
        max: [r_max, domain.max[1], 0.0],
    }
}

fn num(x: f64) -> String {
    let s = format!("{x:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn claim_text(c: &Claim, what: &str) -> String {
    match c {
        Claim::Proven {
            value,
            boxes,
            depth,
        } => format!("{what} {} ({boxes} boxes, depth {depth})", num(*value)),
        Claim::Unknown { why, at } => {
            let corner = |v: [f64; 3]| format!("({}, {}, {})", num(v[0]), num(v[1]), num(v[2]));
            format!(
                "{what} unknown: {} (box {} .. {})",
                why.describe(),
                corner(at.min),
                corner(at.max)
            )
        }
        Claim::NotAsked => String::new(),
    }
}

/// The proof in words, for `sdfc facts`.
pub fn describe(p: &Proof) -> String {
    let mut parts = Vec::new();
    for (c, what) in [
        (&p.lipschitz, "L <="),
        (&p.outside, "precision outside >="),
        (&p.inside, "precision inside >="),
    ] {
        let t = claim_text(c, what);
        if !t.is_empty() {
            parts.push(t);
        }
    }
    let mut out = format!(
        "    proof over the bounds (rules D1-D13): {} evaluations, {:.2} s",
        p.evals, p.seconds
    );
    if let Some(h) = &p.slice {
        out.push_str(&format!(
            "\n      the field is symmetric about the y axis: precision proven on the half-plane of (distance from the axis {} .. {}, y), z = 0 (rule D8)",
            num(h.min[0]),
            num(h.max[0])
        ));
        if !p.turned_by.is_empty() {
            out.push_str(&format!(
                "; {} only turn{} it about the axis, so {} taken at {} default",
                p.turned_by
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                if p.turned_by.len() == 1 { "s" } else { "" },
                if p.turned_by.len() == 1 {
                    "it is"
                } else {
                    "they are"
                },
                if p.turned_by.len() == 1 {
                    "its"
                } else {
                    "their"
                },
            ));
        }
    }
    if let Some(c) = &p.cell {
        out.push_str(&format!(
            "\n      the field repeats: its precision is taken on the cell ({}, {}) .. ({}, {}), whose translates cover the bounds (rule D11)",
            num(c.min[0]),
            num(c.min[1]),
            num(c.max[0]),
            num(c.max[1])
        ));
    }
    if !p.mirrored.is_empty() {
        let axes: Vec<&str> = p
            .mirrored
            .iter()
            .map(|&k| ["x", "y", "z"][k.min(2)])
            .collect();
        out.push_str(&format!(
            "\n      the field is even in {}: precision proven where {} >= 0, the bounds' mirror images covering the rest (rule D13)",
            axes.join(" and "),
            axes.join(", ")
        ));
    }
    for t in parts {
        out.push_str("\n      ");
        out.push_str(&t);
    }
    if let Some(w) = &p.witness {
        out.push_str("\n      not a distance bound: ");
        out.push_str(&w.text(3));
    }
    out
}

impl Witness {
    /// `|f(a) - f(b)| >= S |a - b| at a = (..), b = (..)`, the points to every digit (so that
    /// `sdfc eval --at` reproduces them: a jump's two sides may agree to many places).
    pub fn text(&self, dim: usize) -> String {
        let pt = |p: &[f64; 3]| {
            let parts: Vec<String> = p[..dim.min(3)].iter().map(|v| format!("{v}")).collect();
            format!("({})", parts.join(", "))
        };
        let slope = if self.slope < 1e6 {
            num(self.slope)
        } else {
            format!("{:.3e}", self.slope)
        };
        format!(
            "|f(a) - f(b)| >= {slope} |a - b| at a = {}, b = {}",
            pt(&self.a),
            pt(&self.b)
        )
    }
}
