//! Cell maps: point-valued nodes that are, piece by piece, isometries of space (rules M10
//! and M11, `docs/analysis.md`).
//!
//! A repetition `rep(p, c)` folds every cell onto the one at the origin, a mirror `|x|`
//! folds the half x < 0 onto x > 0, and translations move the result. Per lane, along one
//! scene coordinate, the line is cut into intervals on each of which the lane is `±x + s`,
//! and the lane's *cell*, an open interval of its values, pulls back into each piece's own
//! interval. A primitive evaluated at such a point whose solid box keeps a margin m >= 0
//! inside the cell (m > 0 when a lane jumps) keeps its precision, and a repetition gets a
//! closer factor from the margin; no Lipschitz bound is claimed for a repetition, whose
//! field jumps across the cell faces.

use super::facts::{CellLane, Cells, Facts};
use super::rule::Rule;
use crate::ir::{Aabb, BinaryOp, MathFn, Op};
use crate::stdlib::{Shape, ShapeClaim};

const ALL: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

fn exact(x: super::Interval) -> Option<f64> {
    let m = 0.5 * (x.lo() + x.hi());
    (x.hi() - x.lo() <= 1e-12 * (1.0 + m.abs()) && m.is_finite()).then_some(m)
}

/// The lanes of `f` as a cell map: its own, or, for lanes exactly `±p_k + b`, lanes whose
/// cell is the whole line.
pub(crate) fn lanes_of(f: &Facts, dim: usize) -> Option<Cells> {
    if let Some(c) = f.cells {
        return Some(c);
    }
    let a = f.affine?;
    let n = f.ty.width();
    if n > 3 {
        return None;
    }
    let mut out = Cells {
        lanes: [CellLane {
            coord: 0,
            cell: ALL,
            value: ALL,
            jumps: false,
            face: (0.0, 0.0),
        }; 3],
        n,
    };
    for i in 0..n {
        let row = a.m[i];
        let nz: Vec<usize> = (0..3).filter(|&k| row[k] != 0.0).collect();
        let [k] = nz[..] else { return None };
        if k >= dim || row[k].abs() != 1.0 {
            return None;
        }
        exact(a.b[i])?;
        out.lanes[i] = CellLane {
            coord: k as u8,
            cell: ALL,
            value: (f.range[i].lo(), f.range[i].hi()),
            jumps: false,
            face: (0.0, 0.0),
        };
    }
    distinct(out)
}

fn distinct(c: Cells) -> Option<Cells> {
    let mut seen = 0u8;
    for l in &c.lanes[..c.n] {
        if seen & (1 << l.coord) != 0 {
            return None;
        }
        seen |= 1 << l.coord;
    }
    Some(c)
}

/// Kept only when some lane has a bounded side (else the node is affine, and the affine
/// rules know more).
fn keep(c: Cells) -> Option<Cells> {
    c.lanes[..c.n]
        .iter()
        .any(|l| l.cell != ALL || l.jumps)
        .then_some(c)
}

fn shift(mut c: Cells, t: &[f64]) -> Cells {
    for (l, &t) in c.lanes[..c.n].iter_mut().zip(t) {
        l.cell = (l.cell.0 + t, l.cell.1 + t);
        l.value = (l.value.0 + t, l.value.1 + t);
        l.face = (l.face.0 + t, l.face.1 + t);
    }
    c
}

fn negate(mut c: Cells) -> Cells {
    for l in &mut c.lanes[..c.n] {
        l.cell = (-l.cell.1, -l.cell.0);
        l.value = (-l.value.1, -l.value.0);
        l.face = (-l.face.0, -l.face.1);
    }
    c
}

/// `|u|` lane by lane (rule M11): the pieces split at u = 0, the negative one reflected.
fn abs(mut c: Cells) -> Option<Cells> {
    for l in &mut c.lanes[..c.n] {
        let (lo, hi) = l.cell;
        if l.value.0 >= 0.0 {
            continue; // |u| = u everywhere.
        }
        // The new cell (0, h) pulls back to (0, h) and (-h, 0) in the old one.
        let h = if lo < 0.0 && hi > 0.0 {
            hi.min(-lo)
        } else {
            return None;
        };
        l.cell = (0.0, h);
        l.value = (0.0, l.value.0.abs().max(l.value.1.abs()));
        // Both sides of a jump may fold onto one value: the lane is continuous there.
        l.face = (l.face.0.abs(), l.face.1.abs());
        if l.face.0 == l.face.1 {
            l.jumps = false;
        }
    }
    Some(c)
}

/// An exact constant's lanes, `n` of them (a scalar is splatted).
fn constant_lanes(f: &Facts, n: usize) -> Option<Vec<f64>> {
    if !f.is_constant() {
        return None;
    }
    let w = f.ty.width();
    if w != n && w != 1 {
        return None;
    }
    (0..n)
        .map(|i| exact(f.range[if w == 1 { 0 } else { i }]))
        .collect()
}

/// The cell map of a node that is not a call, from its arguments' facts.
pub(crate) fn of_node(op: &Op, fs: &[Facts], dim: usize) -> Option<Cells> {
    let at = |n: &crate::ir::NodeId| &fs[n.index()];
    let has = |n: &crate::ir::NodeId| at(n).cells.is_some();
    let c = match op {
        Op::Neg(a) if has(a) => negate(lanes_of(at(a), dim)?),
        Op::Math(MathFn::Abs, a) if a.len() == 1 => abs(lanes_of(at(&a[0]), dim)?)?,
        Op::Binary(op @ (BinaryOp::Add | BinaryOp::Sub), a, b) if has(a) || has(b) => {
            let (x, y) = (at(a), at(b));
            if has(a) {
                let c = lanes_of(x, dim)?;
                let t = constant_lanes(y, c.n)?;
                let t: Vec<f64> = if *op == BinaryOp::Sub {
                    t.iter().map(|v| -v).collect()
                } else {
                    t
                };
                shift(c, &t)
            } else {
                let c = lanes_of(y, dim)?;
                let t = constant_lanes(x, c.n)?;
                shift(if *op == BinaryOp::Sub { negate(c) } else { c }, &t)
            }
        }
        Op::Swizzle(a, s) if has(a) => {
            let c = lanes_of(at(a), dim)?;
            let picked = s.lanes();
            if picked.len() > 3 {
                return None;
            }
            let mut out = c;
            out.n = picked.len();
            for (k, &l) in picked.iter().enumerate() {
                let l = (l & 3) as usize;
                if l >= c.n {
                    return None;
                }
                out.lanes[k] = c.lanes[l];
            }
            distinct(out)?
        }
        Op::Compose(parts) if parts.iter().any(has) => {
            let mut out = lanes_of(at(&parts[0]), dim)?;
            out.n = 0;
            for p in parts.iter() {
                let c = lanes_of(at(p), dim)?;
                for l in &c.lanes[..c.n] {
                    if out.n == 3 {
                        return None;
                    }
                    out.lanes[out.n] = *l;
                    out.n += 1;
                }
            }
            distinct(out)?
        }
        _ => return None,
    };
    keep(c)
}

/// rule M10: `rep(p, c)` (`ops` = p, c) or `rep_limited(p, c, l)` (`ops` = p, c, l) of
/// a point whose lanes are exactly `±p_k + b`, with c > 0 and l whole numbers >= 0, all
/// constant: per lane, the cell (-c/2, c/2).
pub(crate) fn repeat(ops: &[Facts], dim: usize) -> Option<Cells> {
    let p = lanes_of(&ops[0], dim)?;
    if p.lanes[..p.n].iter().any(|l| l.cell != ALL || l.jumps) {
        return None;
    }
    let limited = ops.len() == 3;
    let c = constant_lanes(&ops[1], p.n)?;
    let counts = if limited {
        Some(constant_lanes(&ops[2], p.n)?)
    } else {
        None
    };
    let mut out = p;
    for i in 0..p.n {
        let ci = c[i];
        if !(ci > 0.0 && ci.is_finite()) {
            return None;
        }
        let half = 0.5 * ci;
        let (xlo, xhi) = p.lanes[i].value;
        let lane = &mut out.lanes[i];
        match &counts {
            None => {
                lane.cell = (-half, half);
                lane.value = (-half, half);
                lane.jumps = true;
                lane.face = (half, -half);
            }
            Some(l) => {
                let l = l[i];
                if !(l >= 0.0 && l.fract() == 0.0 && l < 1e9) {
                    return None;
                }
                if l == 0.0 {
                    // One cell along this lane: the lane is the point's own.
                    continue;
                }
                // Inner cells give values in [-c/2, c/2); the end cells reach further.
                lane.cell = (-half, half);
                lane.value = ((xlo + ci * l).min(-half), (xhi - ci * l).max(half));
                lane.jumps = true;
                lane.face = (half, -half);
            }
        }
    }
    keep(out)
}

/// rules M10 and M11: a primitive with solid box `local` (in its own coordinates)
/// evaluated at a cell map `c`. Returns whether the rule applied.
pub(crate) fn apply(
    f: &mut Facts,
    c: &Cells,
    local: Option<Aabb>,
    shape: Shape,
    diam_lo: f64,
    dim: usize,
) -> bool {
    let Some(b) = local else { return false };
    if c.n != dim {
        return false;
    }
    // The margin: how far the solid's box stays inside the cell, the least over the lanes.
    let mut m = f64::INFINITY;
    let mut jumps = false;
    for (i, l) in c.lanes[..c.n].iter().enumerate() {
        jumps |= l.jumps;
        m = m.min(b.min[i] - l.cell.0).min(l.cell.1 - b.max[i]);
    }
    let rounding = 1e-9
        * (1.0
            + b.min
                .iter()
                .chain(&b.max)
                .map(|x| x.abs())
                .fold(0.0, f64::max));
    if m.is_nan() || (jumps && m <= rounding) || m < 0.0 {
        return false;
    }
    let rule = if jumps { Rule::M10 } else { Rule::M11 };
    let claim = shape.claim();
    match claim {
        ShapeClaim::Exact => {
            f.q_out = Some((1.0, rule));
            f.q_in = Some((1.0, rule));
        }
        ShapeClaim::ExactOutside => f.q_out = Some((1.0, rule)),
        ShapeClaim::SignOnly => return false,
    }
    if shape == Shape::Segment {
        // An unsigned distance has no inside: the inside bound holds vacuously.
        f.q_in = Some((1.0, rule));
    }
    f.regional = None;
    f.diam_lo = diam_lo;
    // A jump the shape cannot see: the two sides' values are mirror images and the shape is
    // symmetric in that axis, so f agrees across every face and h is continuous, and it
    // is 1-Lipschitz in each region (rule L7 through an isometry).
    let sym = symmetric_axes(shape);
    let seamless = c.lanes[..c.n].iter().enumerate().all(|(i, l)| {
        !l.jumps
            || (sym & (1 << i) != 0
                && (l.face.0 + l.face.1).abs() <= 1e-12 * (1.0 + l.face.0.abs()))
    });
    if jumps && seamless {
        f.lipschitz = Some(1.0);
        f.lipschitz_rule = Some(Rule::M10);
        f.closer = None;
    } else if jumps {
        // No Lipschitz bound: the field jumps across the cell faces. |f| <= d(w, Z) <= the
        // largest distance from a lane value to the box, and a point's other copies are
        // at least m away, so Q = max(1, S / m).
        f.lipschitz = None;
        f.lipschitz_rule = Some(Rule::L10);
        let mut s2 = 0.0;
        for (i, l) in c.lanes[..c.n].iter().enumerate() {
            let e = (l.value.1 - b.min[i])
                .abs()
                .max((b.max[i] - l.value.0).abs());
            s2 += e * e;
        }
        let q = (s2.sqrt() / m).max(1.0) * (1.0 + 1e-9);
        f.closer = q.is_finite().then_some((q, rule));
    }
    true
}

/// The axes (bit i: lane i of the shape's point) in which a library primitive is
/// symmetric, `f(.., -x_i, ..) = f(.., x_i, ..)` for every valid argument: read from their
/// formulas (`abs` of the lane, or the lane only squared or in a length), and checked by
/// `tests/it/analysis.rs` on sampled points.
pub fn symmetric_axes(shape: Shape) -> u8 {
    match shape {
        Shape::Ball
        | Shape::Box
        | Shape::RoundBox
        | Shape::BoxFrame
        | Shape::Torus
        | Shape::CappedCylinder
        | Shape::Link
        | Shape::HexPrism
        | Shape::Octahedron
        | Shape::Rhombus
        | Shape::Hexagon => 0b111,
        Shape::VerticalCapsule | Shape::Cone | Shape::RoundCone | Shape::CappedTorus => 0b101,
        Shape::EquilateralTriangle | Shape::Star5 | Shape::Arc => 0b001,
        _ => 0,
    }
}
