//! The primitives the library declares (rule P0 for the exact ones, P0 outside only for the
//! exact-outside ones, boxes only for those whose sign alone is right), composed with their
//! point argument (rules L7, P1, M3), and the exact extrusion (rule M6).

use super::boxes;
use super::facts::{BoxFact, Facts, Twist};
use super::interval::Interval;
use super::rule::Rule;
use super::Ctx;
use crate::ir::{Aabb, Ty};
use crate::stdlib::{Shape, ShapeClaim};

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

/// `[min, max]` per axis, widened by a relative hair for the rounding of the formulas'
/// constants (2D shapes leave z at 0).
fn padded(min: [f64; 3], max: [f64; 3]) -> Aabb {
    let pad = |x: f64| x.abs() * 1e-9 + 1e-12;
    Aabb {
        min: min.map(|x| x - pad(x)),
        max: max.map(|x| x + pad(x)),
    }
}

/// How far from 1 the squared length of a unit vector written as f32 constants may be: each
/// lane is rounded to f32 (relative 2^-24), so `vec2(0.8660254, 0.5)` is unit only to about
/// 3e-8. Claims made for such a vector hold within that relative rounding of its constants.
const F32_UNIT: f64 = 4.0 * f32::EPSILON as f64;

/// Whether the lanes of `v` form a unit vector (within the f32 rounding of its lanes).
fn unit(v: &Facts, dim: usize) -> bool {
    let mut s = Interval::point(0.0);
    for r in &v.range[..dim] {
        s = s.add(r.sqr());
    }
    s.lo() >= 1.0 - F32_UNIT && s.hi() <= 1.0 + F32_UNIT
}

/// The squared length of `b - a` is at least this (per-lane magnitudes of the difference).
fn len2_lo(a: &Facts, b: &Facts, dim: usize) -> f64 {
    (0..dim)
        .map(|k| b.range[k].sub(a.range[k]).mig().powi(2))
        .sum()
}

/// An arc of radius `ra` around +y with half-aperture t (`sc` = (sin t, cos t)) offset by
/// `rb`: valid when the offset is within the arc's reach (ra for t <= π/2, ra sin t beyond),
/// where `d - rb` is exact inside too. Returns the box half-width in x and the y range.
fn arc_facts(sc: &Facts, ra: Interval, rb: Interval) -> Option<(f64, f64, f64)> {
    // The primitives use sc's direction (normalised, guarded by max(length, 1e-30), which
    // must not bite).
    let (sx0, sy0) = (iv(sc, 0), iv(sc, 1));
    let len = sx0.sqr().add(sy0.sqr()).sqrt();
    if len.lo() <= 1e-15 || len.lo().is_nan() || !len.is_bounded() {
        return None;
    }
    let (sx, sy) = (sx0.div(len), sy0.div(len));
    if sx.lo() < 0.0 || ra.lo() < 0.0 || rb.lo() < 0.0 || rb.hi() > ra.lo() {
        return None;
    }
    if sy.lo() < 0.0 && rb.hi() > ra.mul(sx).lo() {
        return None;
    }
    // The arc's points are ra (sin φ, cos φ) for |φ| <= t.
    let half_x = if sy.lo() >= 0.0 {
        ra.mul(sx).hi()
    } else {
        ra.hi()
    };
    Some((
        half_x + rb.hi(),
        ra.mul(sy).lo() - rb.hi(),
        ra.hi() + rb.hi(),
    ))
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
            if !unit(&args[0], dim) {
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
        Shape::Triangle => {
            let (a, b, c) = (&args[0], &args[1], &args[2]);
            // The formula's orientation: cross(p1 - p0, p0 - p2) must keep one sign.
            let (e0, e2) = (
                [b.range[0].sub(a.range[0]), b.range[1].sub(a.range[1])],
                [a.range[0].sub(c.range[0]), a.range[1].sub(c.range[1])],
            );
            let cross = e0[0].mul(e2[1]).sub(e0[1].mul(e2[0]));
            let edges = [len2_lo(a, b, 2), len2_lo(b, c, 2), len2_lo(c, a, 2)];
            if cross.contains_zero() || edges.iter().any(|&l| l < 1e-30) {
                return None;
            }
            let mut lo = [0.0; 3];
            let mut hi = [0.0; 3];
            for k in 0..2 {
                lo[k] = a.range[k].lo().min(b.range[k].lo()).min(c.range[k].lo());
                hi[k] = a.range[k].hi().max(b.range[k].hi()).max(c.range[k].hi());
            }
            let longest = edges.iter().copied().fold(0.0, f64::max).sqrt();
            (Some(padded(lo, hi)), longest)
        }
        Shape::EquilateralTriangle => {
            let r = iv(&args[0], 0);
            if r.lo() < 0.0 {
                return None;
            }
            let k = 3f64.sqrt();
            let bx = padded([-r.hi(), -r.hi() / k, 0.0], [r.hi(), 2.0 * r.hi() / k, 0.0]);
            (Some(bx), 2.0 * r.lo())
        }
        Shape::Hexagon => {
            let r = iv(&args[0], 0);
            if r.lo() < 0.0 {
                return None;
            }
            let c = 2.0 * r.hi() / 3f64.sqrt();
            (
                Some(padded([-c, -r.hi(), 0.0], [c, r.hi(), 0.0])),
                4.0 * r.lo() / 3f64.sqrt() * (1.0 - 1e-12),
            )
        }
        Shape::Star5 => {
            let (r, rf) = (iv(&args[0], 0), iv(&args[1], 0));
            if r.lo() <= 0.0 || rf.lo() <= 0.0 || rf.hi() > 1.0 {
                return None;
            }
            // Tips at radius r (one on +y, the lowest at -54°, the widest at ±18°); inner
            // corners at rf r, the lowest on -y.
            let x = 0.951_056_516_295_153_6 * r.hi();
            let y = rf.hi().max(0.809_016_994_374_947_5) * r.hi();
            // Two tips 144° apart: 2 r sin 72°.
            (Some(padded([-x, -y, 0.0], [x, r.hi(), 0.0])), 1.9 * r.lo())
        }
        Shape::Arc => {
            let (ra, rb) = (iv(&args[1], 0), iv(&args[2], 0));
            let (x, ylo, yhi) = arc_facts(&args[0], ra, rb)?;
            (Some(padded([-x, ylo, 0.0], [x, yhi, 0.0])), 2.0 * rb.lo())
        }
        Shape::Rhombus => {
            let b = &args[0];
            let (bx, by) = (iv(b, 0), iv(b, 1));
            if bx.lo() <= 0.0 || by.lo() <= 0.0 || bx.lo().powi(2) + by.lo().powi(2) < 1e-30 {
                return None;
            }
            (
                Some(padded([-bx.hi(), -by.hi(), 0.0], [bx.hi(), by.hi(), 0.0])),
                2.0 * bx.lo().max(by.lo()),
            )
        }
        Shape::BoxFrame => {
            let (b, e) = (&args[0], iv(&args[1], 0));
            // Per axis the folded coordinate is the exact 1D distance outside the bars'
            // extent (also when 2e > b and they merge), so each bar term is exact outside,
            // and so is their union (rule U1); inside they are bounds. The box is b
            // whatever e is.
            if !all_nonneg(b) || e.lo() < 0.0 {
                return None;
            }
            let ext = [b.range[0].hi(), b.range[1].hi(), b.range[2].hi()];
            let lo = b.range[..3].iter().map(|x| x.lo()).fold(0.0, f64::max);
            (Some(padded(ext.map(|x| -x), ext)), 2.0 * lo)
        }
        Shape::CappedTorus => {
            let (ra, rb) = (iv(&args[1], 0), iv(&args[2], 0));
            let (x, ylo, yhi) = arc_facts(&args[0], ra, rb)?;
            let z = rb.hi();
            (Some(padded([-x, ylo, -z], [x, yhi, z])), 2.0 * rb.lo())
        }
        Shape::Link => {
            let (le, r1, r2) = (iv(&args[0], 0), iv(&args[1], 0), iv(&args[2], 0));
            if le.lo() < 0.0 || r1.lo() < 0.0 || r2.lo() < 0.0 || r2.hi() > r1.lo() {
                return None;
            }
            let x = r1.add(r2).hi();
            let y = le.add(r1).add(r2).hi();
            let z = r2.hi();
            (
                Some(padded([-x, -y, -z], [x, y, z])),
                2.0 * le.add(r1).add(r2).lo(),
            )
        }
        Shape::Cone => {
            let (c, h) = (&args[0], iv(&args[1], 0));
            let (cx, cy) = (iv(c, 0), iv(c, 1));
            // The formula's guards (max(_, 1e-30)) must not bite.
            if cx.lo() <= 0.0 || cy.lo() < 1e-30 || h.lo() < 1e-15 {
                return None;
            }
            let radius = h.mul(cx.div(cy));
            if radius.lo() < 1e-30 {
                return None;
            }
            let r = radius.hi();
            (
                Some(padded([-r, -h.hi(), -r], [r, 0.0, r])),
                (2.0 * radius.lo()).max(h.lo()),
            )
        }
        Shape::RoundCone => {
            let (r1, r2, h) = (iv(&args[0], 0), iv(&args[1], 0), iv(&args[2], 0));
            if r1.lo() < 0.0 || r2.lo() < 0.0 || h.lo() < 1e-30 || r1.sub(r2).mag() >= h.lo() {
                return None;
            }
            let r = r1.hi().max(r2.hi());
            (
                Some(padded([-r, -r1.hi(), -r], [r, h.add(r2).hi(), r])),
                h.add(r1).add(r2).lo(),
            )
        }
        Shape::Octahedron => {
            let s = iv(&args[0], 0);
            if s.lo() < 0.0 {
                return None;
            }
            (Some(padded([-s.hi(); 3], [s.hi(); 3])), 2.0 * s.lo())
        }
        Shape::Pyramid => {
            let h = iv(&args[0], 0);
            if h.lo() <= 0.0 {
                return None;
            }
            // The base's diagonal is sqrt(2).
            (Some(padded([-0.5, 0.0, -0.5], [0.5, h.hi(), 0.5])), 1.414)
        }
        Shape::HexPrism => {
            let (a, l) = (iv(&args[0], 0), iv(&args[0], 1));
            if a.lo() < 0.0 || l.lo() < 0.0 {
                return None;
            }
            let c = 2.0 * a.hi() / 3f64.sqrt();
            (
                Some(padded([-c, -a.hi(), -l.hi()], [c, a.hi(), l.hi()])),
                (4.0 * a.lo() / 3f64.sqrt() * (1.0 - 1e-12)).max(2.0 * l.lo()),
            )
        }
        Shape::TriPrism => {
            let (a, l) = (iv(&args[0], 0), iv(&args[0], 1));
            if a.lo() < 0.0 || l.lo() < 0.0 {
                return None;
            }
            let x = 0.866_025_403_784_438_6 * a.hi();
            (
                Some(padded([-x, -0.5 * a.hi(), -l.hi()], [x, a.hi(), l.hi()])),
                (1.732 * a.lo()).max(2.0 * l.lo()),
            )
        }
        Shape::Ellipsoid => {
            let r = &args[0];
            if r.range[..3].iter().any(|x| x.lo() < 1e-15) {
                return None;
            }
            let ext = [r.range[0].hi(), r.range[1].hi(), r.range[2].hi()];
            let lo = r.range[..3].iter().map(|x| x.lo()).fold(0.0, f64::max);
            (Some(padded(ext.map(|x| -x), ext)), 2.0 * lo)
        }
    })
}

/// rule P0 with L7 / P1 / M3: a known primitive evaluated at `w(p)`, claiming what its
/// [`Shape::claim`] allows.
/// Returns whether the shape's conditions hold (and so its closed form applies).
pub(crate) fn apply(cx: &Ctx, f: &mut Facts, shape: Shape, ops: &[Facts]) -> bool {
    let (w, rest) = match ops.split_first() {
        Some(x) => x,
        None => return false,
    };
    // Claim less where an argument varies with the point: the primitive's formula is exact
    // only for fixed sizes. An argument that may be NaN claims nothing either.
    if rest.iter().any(|a| !a.is_constant()) || ops.iter().any(|a| a.may_nan) {
        return false;
    }
    let Some((local_box, diam_lo)) = shape_facts(shape, rest, w.ty.width()) else {
        return false;
    };
    apply_shape(cx, f, shape, w, local_box, diam_lo);
    if shape == Shape::Ellipsoid {
        ellipsoid_outside(f, w, &rest[0], local_box);
    }
    if shape == Shape::Box && w.ty.width() == cx.dim {
        // rule F0's box: the zero set in closed form, for Theorem 1's σ (rule S3).
        f.form = super::sigma::box_form(w, &rest[0], cx.dim);
    }
    true
}

/// Rule P6: outside, the ellipsoid's field `k0 (k0 - 1) / k1` (`k0 = |p / r|`,
/// `k1 = |p / r^2|`) has precision at least `2 ρ / (1 + ρ^2)`, `ρ = min r / max r`. The
/// radial projection `p / k0` lies on the surface, so `d(p) <= |p| (k0 - 1) / k0`, and
/// `f / d >= k0^2 / (k1 |p|) = E / sqrt(E2)` with `E = Σ w_i a_i`, `E2 = Σ w_i a_i^2`,
/// `a_i = 1 / r_i^2` in `[m, M]` and weights `w_i = (p_i / |p|)^2` summing to 1. From
/// `(a - m) (M - a) >= 0`, that is `a^2 <= (m + M) a - m M`, so `E2 <= (m + M) E - m M`,
/// and `E^2 / E2 >= 4 m M / (m + M)^2` (the least over E at `E = 2 m M / (m + M)`): the
/// square root is `2 ρ / (1 + ρ^2)`. Outside (`k0 > 1`, so `|p| > min r`)
/// `k1 > min r / max r^2`, which the rule requires to exceed the formula's floor on `k1`
/// (1e-30) with room. Through a bijective warp of lower stretch c, times c (rule M3).
/// Inside, the floor makes the precision vanish in a tiny ball about the centre, so nothing
/// is claimed there.
fn ellipsoid_outside(f: &mut Facts, w: &Facts, r: &Facts, local_box: Option<Aabb>) {
    let lanes = &r.range[..3];
    let lo = lanes.iter().map(|x| x.lo()).fold(f64::INFINITY, f64::min);
    let hi = lanes.iter().map(|x| x.hi()).fold(0.0, f64::max);
    if !(lo > 0.0 && hi.is_finite() && lo / (hi * hi) > 1e-20) || r.may_nan {
        return;
    }
    // Through a bijective warp, times its lower stretch (rule M3); through a twist, times
    // rule M13's factor (its proof holds for any precision of the shape).
    let (factor, rule) = match (w.warp, w.twist, local_box) {
        (Some(x), _, _) if x.bijective || x.projection => (x.lower, Rule::P6),
        (None, Some(t), Some(b)) => match twist_share(t, &b) {
            Some(s) => (s, Rule::M13),
            None => return,
        },
        _ => return,
    };
    // Rounded down: less a relative 1e-12.
    let rho = lo / hi;
    let q = 2.0 * rho / (1.0 + rho * rho) * (1.0 - 1e-12) * factor;
    if q > 0.0 && f.q_out.is_none_or(|(o, _)| q > o) {
        f.q_out = Some((q, rule));
    }
}

/// Whether the shape's solid is convex (rule M14's hypothesis, with its symmetry).
fn convex(shape: Shape) -> bool {
    matches!(
        shape,
        Shape::Ball
            | Shape::Box
            | Shape::RoundBox
            | Shape::CappedCylinder
            | Shape::VerticalCapsule
            | Shape::HexPrism
            | Shape::Octahedron
            | Shape::Rhombus
            | Shape::Hexagon
            | Shape::EquilateralTriangle
            | Shape::Cone
            | Shape::RoundCone
    )
}

/// Rule M13: a shape through a twist `T` of a bijective warp `w` of lower stretch c keeps
/// `c / C` of its precision, `C` the twist's stretch at radius `R = max(R_w, R_Z)`: `R_w`
/// bounds `|(w.x, w.z)|` over the domain and `R_Z` the radius of the shape's box `b` (which
/// holds its zero set Z). *Proof.* For p in the domain let s be the point of Z nearest to
/// `T w p`. The segment from `T w p` to s stays within radius R of the axis (the radius is
/// convex, the twist keeps it, and both ends are within R), so `T^-1`, the twist by -k, maps
/// it to a curve from `w p` to a point of `T^-1 Z` of length at most `C |T w p - s|`, and
/// `w^-1` at most `1 / c` times that to a zero of the field. So `d(p) <= C d(T w p, Z) / c`,
/// and `|g(T w p)| >= q d(T w p, Z) >= q c d(p) / C`.
fn twisted_shape(f: &mut Facts, shape: Shape, claim: ShapeClaim, t: Twist, b: &Aabb) {
    let Some(q) = twist_share(t, b) else {
        return;
    };
    match claim {
        ShapeClaim::Exact => {
            f.q_out = Some((q, Rule::M13));
            f.q_in = Some((q, Rule::M13));
            f.regional = None;
        }
        ShapeClaim::ExactOutside => f.q_out = Some((q, Rule::M13)),
        ShapeClaim::SignOnly => {}
    }
    if shape == Shape::Segment {
        f.q_in = Some((1.0, Rule::M13));
    }
}

/// Rule M13's factor `c / C(k R)` for a shape whose box is `b`, rounded down; `None` where
/// it is not a positive number.
fn twist_share(t: Twist, b: &Aabb) -> Option<f64> {
    // The zero set measured from the twist's offset o (its points in the twist's own
    // coordinates are `z - o`, or `o - z`, of the same radius): `z_k - o_k` ranges over
    // `[min - o.hi, max - o.lo]`.
    let e = |k: usize, o: [f64; 2]| (b.min[k] - o[1]).abs().max((b.max[k] - o[0]).abs());
    let (ex, ez) = (e(0, t.offset[0]), e(2, t.offset[1]));
    let rz = (ex * ex + ez * ez).sqrt() * (1.0 + 1e-12);
    let c = Twist::stretch(t.k, t.radius.max(rz));
    let q = t.lower / c * (1.0 - 1e-12);
    (q > 0.0 && q.is_finite()).then_some(q)
}

fn apply_shape(
    cx: &Ctx,
    f: &mut Facts,
    shape: Shape,
    w: &Facts,
    local_box: Option<Aabb>,
    diam_lo: f64,
) {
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
    let claim = shape.claim();
    // rule L7: the primitive is 1-Lipschitz; at w(p) its bound is the stretch of w.
    if let (Some(lw), true) = (w.lipschitz, claim != ShapeClaim::SignOnly) {
        if f.lipschitz.is_none_or(|l| lw < l) {
            f.lipschitz = Some(lw);
            f.lipschitz_rule = Some(if lw == 1.0 { Rule::P0 } else { Rule::L7 });
        }
    }
    // rules M10, M11: a repetition or a mirror, the shape kept inside its cell.
    if let (Some(c), None) = (w.cells, w.warp) {
        super::cells::apply(f, &c, local_box, shape, diam_lo, cx.dim);
        return;
    }
    // rule M5: a revolution keeps an exact shape exact when the shape lies where
    // `length(p.xz) - o` reaches (u >= -o), or when o = 0 and the shape is symmetric in u.
    if let (Some(o), Some(b)) = (w.revolve, local_box) {
        let off_axis = b.min[0] >= -o;
        let mirrored = o == 0.0 && super::cells::symmetric_axes(shape) & 1 == 1;
        if claim == ShapeClaim::Exact && (off_axis || mirrored) {
            f.q_out = Some((1.0, Rule::M5));
            f.q_in = Some((1.0, Rule::M5));
            f.regional = None;
        }
        return;
    }
    if let Some((mask, lower)) = w.elongated {
        // rule M14
        let symmetric = super::cells::symmetric_axes(shape) & mask == mask;
        if symmetric && convex(shape) && claim != ShapeClaim::SignOnly {
            f.q_out = Some((lower * (1.0 - 1e-12), Rule::M14));
        }
        return;
    }
    if let (Some(t), Some(b)) = (w.twist, local_box) {
        twisted_shape(f, shape, claim, t, &b);
        return;
    }
    // Precision passes only through a bijection (rules P1, M3); a fold loses it.
    let Some(warp) = w.warp.filter(|x| x.bijective || x.projection) else {
        return;
    };
    let rule = if warp.lower >= 1.0 - 1e-9 && w.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9) {
        Rule::P1
    } else {
        Rule::M3
    };
    let rule = if rule == Rule::P1 && warp.rule == Rule::P1 && w.lipschitz == Some(1.0) {
        Rule::P0
    } else {
        rule
    };
    match claim {
        ShapeClaim::Exact => {
            f.q_out = Some((warp.lower, rule));
            f.q_in = Some((warp.lower, rule));
            f.regional = None;
        }
        // Inside, the body's own facts stand (a union of exact bars is only a bound there).
        ShapeClaim::ExactOutside => f.q_out = Some((warp.lower, rule)),
        // No distance claim: only the boxes below, which need nothing but the sign.
        ShapeClaim::SignOnly => {}
    }
    if shape == Shape::Segment {
        // An unsigned distance has no inside: the inside bound holds vacuously.
        f.q_in = Some((1.0, rule));
    }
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
    let rule = if rule == Rule::P0 { Rule::P0 } else { Rule::P1 };
    f.inside = BoxFact {
        aabb: bx,
        rule: Some(rule),
    };
    f.surface = f.inside;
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
    f.lipschitz_rule = Some(Rule::M6);
    f.q_out = Some((1.0, Rule::M6));
    f.q_in = Some((1.0, Rule::M6));
    let hz = h.range[0].hi();
    f.inside = BoxFact {
        aabb: d.inside.aabb.map(|b| Aabb {
            min: [b.min[0], b.min[1], -hz],
            max: [b.max[0], b.max[1], hz],
        }),
        rule: Some(Rule::M6),
    };
    f.surface = f.inside;
    f.outside = BoxFact::UNBOUNDED;
    f.diam_lo = (2.0 * h.range[0].lo()).max(d.diam_lo);
}
