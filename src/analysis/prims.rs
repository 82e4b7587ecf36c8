//! The exact primitives the library declares (rule P0), composed with their point argument
//! (rules L7, P1, M3), and the exact extrusion (rule M6).

use super::boxes;
use super::facts::{BoxFact, Facts};
use super::interval::Interval;
use super::Ctx;
use crate::ir::{Aabb, Ty};
use crate::stdlib::Shape;

fn iv(f: &Facts, lane: usize) -> Interval {
    f.range[lane]
}

fn all_nonneg(f: &Facts) -> bool {
    f.range[..f.ty.width()].iter().all(|r| r.lo() >= 0.0)
}

fn sym(ext: [f64; 3]) -> Aabb {
    Aabb {
        min: [-ext[0], -ext[1], -ext[2]],
        max: ext,
    }
}

/// The primitive's validity, box in its own coordinates (`None`: unbounded) and a lower
/// bound on the diameter of its zero set; `None` when its arguments may be invalid.
fn shape_facts(shape: Shape, args: &[Facts], dim: usize) -> Option<(Option<Aabb>, f64)> {
    let z = |x: f64| if dim == 3 { x } else { 0.0 };
    Some(match shape {
        Shape::Ball => {
            let r = iv(&args[0], 0);
            if r.lo() < 0.0 {
                return None;
            }
            (Some(sym([r.hi(), r.hi(), z(r.hi())])), 2.0 * r.lo())
        }
        Shape::Box => {
            let b = &args[0];
            if !all_nonneg(b) {
                return None;
            }
            let e = [b.range[0].hi(), b.range[1].hi(), z(b.range[2].hi())];
            let lo = b.range[..dim].iter().map(|r| r.lo()).fold(0.0, f64::max);
            (Some(sym(e)), 2.0 * lo)
        }
        Shape::RoundBox => {
            let (b, r) = (&args[0], iv(&args[1], 0));
            let bmin = b.range[..dim]
                .iter()
                .map(|x| x.lo())
                .fold(f64::INFINITY, f64::min);
            if !all_nonneg(b) || r.lo() < 0.0 || r.hi() > bmin {
                return None;
            }
            let e = [b.range[0].hi(), b.range[1].hi(), z(b.range[2].hi())];
            let lo = b.range[..dim].iter().map(|x| x.lo()).fold(0.0, f64::max);
            (Some(sym(e)), 2.0 * lo)
        }
        Shape::Torus => {
            let (big, small) = (iv(&args[0], 0), iv(&args[0], 1));
            if small.lo() < 0.0 || small.hi() > big.lo() {
                return None;
            }
            let e = big.hi() + small.hi();
            (Some(sym([e, small.hi(), e])), 2.0 * (big.lo() + small.lo()))
        }
        Shape::InfiniteCylinder => {
            let r = iv(&args[1], 0);
            if r.lo() < 0.0 {
                return None;
            }
            (None, 2.0 * r.lo())
        }
        Shape::CappedCylinder => {
            let (h, r) = (iv(&args[0], 0), iv(&args[1], 0));
            if h.lo() < 0.0 || r.lo() < 0.0 {
                return None;
            }
            (
                Some(sym([r.hi(), h.hi(), r.hi()])),
                2.0 * r.lo().max(h.lo()),
            )
        }
        Shape::Capsule => {
            let (a, b, r) = (&args[0], &args[1], iv(&args[2], 0));
            if r.lo() < 0.0 {
                return None;
            }
            let mut bx = Aabb {
                min: [0.0; 3],
                max: [0.0; 3],
            };
            for k in 0..dim {
                bx.min[k] = a.range[k].lo().min(b.range[k].lo()) - r.hi();
                bx.max[k] = a.range[k].hi().max(b.range[k].hi()) + r.hi();
            }
            (Some(boxes::inflate(&bx, 0.0)), 2.0 * r.lo())
        }
        Shape::VerticalCapsule => {
            let (h, r) = (iv(&args[0], 0), iv(&args[1], 0));
            if h.lo() < 0.0 || r.lo() < 0.0 {
                return None;
            }
            let bx = Aabb {
                min: [-r.hi(), -r.hi(), -r.hi()],
                max: [r.hi(), h.hi() + r.hi(), r.hi()],
            };
            (Some(bx), 2.0 * r.lo() + h.lo())
        }
        Shape::HalfSpace => {
            let n = &args[0];
            let mut s = Interval::point(0.0);
            for r in &n.range[..dim] {
                s = s.add(r.sqr());
            }
            if s.lo() < 1.0 - 1e-9 || s.hi() > 1.0 + 1e-9 {
                return None;
            }
            (None, f64::MAX)
        }
        Shape::Segment => {
            let (a, b) = (&args[0], &args[1]);
            let mut bx = Aabb {
                min: [0.0; 3],
                max: [0.0; 3],
            };
            let mut len2 = 0.0;
            for k in 0..dim {
                bx.min[k] = a.range[k].lo().min(b.range[k].lo());
                bx.max[k] = a.range[k].hi().max(b.range[k].hi());
                len2 += b.range[k].sub(a.range[k]).mig().powi(2);
            }
            (Some(bx), len2.sqrt())
        }
    })
}

/// rule P0 with L7 / P1 / M3: an exact primitive evaluated at `w(p)`.
pub(crate) fn apply(cx: &Ctx, f: &mut Facts, shape: Shape, ops: &[Facts]) {
    let (w, rest) = match ops.split_first() {
        Some(x) => x,
        None => return,
    };
    // Claim less where an argument varies with the point: the primitive's formula is exact
    // only for fixed sizes.
    if rest.iter().any(|a| !a.is_constant()) {
        return;
    }
    let Some((local_box, diam_lo)) = shape_facts(shape, rest, w.ty.width()) else {
        return;
    };
    // rule L10's hypothesis: the shape must lie inside its repetition cell.
    if let (Some(cell), Some(b)) = (w.repeat, local_box) {
        for k in 0..w.ty.width() {
            let c = cell[k].lo();
            let e = b.min[k].abs().max(b.max[k].abs());
            if c > 0.0 && e > 0.5 * c {
                f.crosses_cell = Some((e, 0.5 * c));
            }
        }
    }
    // rule L7: the primitive is 1-Lipschitz; at w(p) its bound is the stretch of w.
    if let Some(lw) = w.lipschitz {
        if f.lipschitz.map_or(true, |l| lw < l) {
            f.lipschitz = Some(lw);
            f.lipschitz_rule = if lw == 1.0 { "P0" } else { "L7" };
        }
    }
    // Precision passes only through a bijection (rules P1, M3); a fold loses it.
    let Some(warp) = w.warp.filter(|x| x.bijective || x.projection) else {
        return;
    };
    let rule = if warp.lower >= 1.0 - 1e-9 && w.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9) {
        "P1"
    } else {
        "M3"
    };
    let rule = if rule == "P1" && warp.rule == "P1" && w.lipschitz == Some(1.0) {
        "P0"
    } else {
        rule
    };
    f.q_out = Some((warp.lower, rule));
    f.q_in = Some((warp.lower, rule));
    if shape == Shape::Segment {
        // An unsigned distance has no inside: the inside bound holds vacuously.
        f.q_in = Some((1.0, rule));
    }
    f.regional = None;
    let lw = w.lipschitz.unwrap_or(f64::INFINITY);
    f.diam_lo = if lw > 0.0 { diam_lo / lw } else { 0.0 };
    // Boxes: the preimage of the primitive's box under an affine similarity.
    let bx = match (local_box, &w.affine) {
        (Some(b), Some(a)) if warp.bijective => {
            let s = w.lipschitz.unwrap_or(1.0) / (1.0 + 1e-12);
            // Only for exact similarities (lower == upper stretch up to rounding).
            if (warp.lower - s).abs() <= 1e-9 * s.max(1.0) {
                boxes::preimage(&b, a, s, cx.dim)
            } else {
                None
            }
        }
        _ => None,
    };
    let rule = if rule == "P0" { "P0" } else { "P1" };
    f.inside = BoxFact { aabb: bx, rule };
    f.surface = BoxFact { aabb: bx, rule };
    f.outside = BoxFact::UNBOUNDED;
}

/// rule M6 (exact form): `op_extrude(p, d, h)` with p the scene point itself, d an exact
/// field of the point that does not depend on z, and h >= 0 constant, is exact.
pub(crate) fn extrude(cx: &Ctx, f: &mut Facts, ops: &[Facts]) {
    let [p, d, h] = ops else { return };
    if cx.dim != 3 || p.ty != Ty::Vec3 || !h.is_constant() || h.range[0].lo() < 0.0 {
        return;
    }
    let identity = p.affine.is_some_and(|a| {
        (0..3).all(|i| (0..3).all(|j| a.m[i][j] == if i == j { 1.0 } else { 0.0 }))
            && (0..3).all(|i| a.b[i] == Interval::point(0.0))
    });
    let no_z = d.deps[0] & 0b100 == 0;
    let exact = d.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9)
        && d.global_precision().is_some_and(|q| q >= 1.0 - 1e-9);
    if !(identity && no_z && exact) {
        return;
    }
    f.lipschitz = Some(1.0);
    f.lipschitz_rule = "M6";
    f.q_out = Some((1.0, "M6"));
    f.q_in = Some((1.0, "M6"));
    let hz = h.range[0].hi();
    f.inside = BoxFact {
        aabb: d.inside.aabb.map(|b| Aabb {
            min: [b.min[0], b.min[1], -hz],
            max: [b.max[0], b.max[1], hz],
        }),
        rule: "M6",
    };
    f.surface = f.inside;
    f.outside = BoxFact::UNBOUNDED;
    f.diam_lo = (2.0 * h.range[0].lo()).max(d.diam_lo);
}
