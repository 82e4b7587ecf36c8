//! Box arithmetic for the boundedness rules (the `inside`, `outside`, `surface` facts).

use super::facts::{Affine, BoxFact};
use super::interval::Interval;
use super::rule::Rule;
use crate::ir::Aabb;

/// `b` grown by `r` on every side (outward-rounded).
pub fn inflate(b: &Aabb, r: f64) -> Aabb {
    let r = r.max(0.0);
    let mut out = *b;
    for k in 0..3 {
        out.min[k] = Interval::point(b.min[k]).sub(Interval::point(r)).lo();
        out.max[k] = Interval::point(b.max[k]).add(Interval::point(r)).hi();
    }
    out
}

pub fn hull(a: &Aabb, b: &Aabb) -> Aabb {
    let mut out = *a;
    for k in 0..3 {
        out.min[k] = a.min[k].min(b.min[k]);
        out.max[k] = a.max[k].max(b.max[k]);
    }
    out
}

/// The intersection, or `None` when it is empty.
pub fn meet(a: &Aabb, b: &Aabb) -> Option<Aabb> {
    let mut out = *a;
    for k in 0..3 {
        out.min[k] = a.min[k].max(b.min[k]);
        out.max[k] = a.max[k].min(b.max[k]);
        if out.min[k] > out.max[k] {
            return None;
        }
    }
    Some(out)
}

/// A box containing the intersection of two sets with these box facts: bounded when either
/// is. An empty intersection of boxes means the set is empty; either box then contains it.
pub fn meet_facts(a: BoxFact, b: BoxFact, rule: Rule) -> BoxFact {
    let aabb = match (a.aabb, b.aabb) {
        (Some(x), Some(y)) => Some(meet(&x, &y).unwrap_or(x)),
        (Some(x), None) | (None, Some(x)) => Some(x),
        (None, None) => None,
    };
    BoxFact {
        aabb,
        rule: Some(rule),
    }
}

/// A box containing the union: bounded only when both are.
pub fn hull_facts(a: BoxFact, b: BoxFact, rule: Rule) -> BoxFact {
    let aabb = match (a.aabb, b.aabb) {
        (Some(x), Some(y)) => Some(hull(&x, &y)),
        _ => None,
    };
    BoxFact {
        aabb,
        rule: Some(rule),
    }
}

/// The zero set lies in `{f <= 0}` and in `{f >= 0}`, and in any other box known for it.
pub fn surface_from(inside: BoxFact, outside: BoxFact, other: BoxFact) -> BoxFact {
    let both = meet_facts(inside, outside, Rule::Boxes);
    let r = meet_facts(both, other, Rule::Boxes);
    if r.aabb.is_some() {
        r
    } else {
        BoxFact::UNBOUNDED
    }
}

/// The Euclidean gap between two boxes (0 when they touch or overlap).
pub fn gap(a: &Aabb, b: &Aabb) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        let d = (a.min[k] - b.max[k]).max(b.min[k] - a.max[k]).max(0.0);
        s += d * d;
    }
    // Round the gap down a little: it is used as a lower bound.
    s.sqrt() * (1.0 - 1e-12)
}

/// The length of the diagonal (an upper bound on the diameter of anything inside).
pub fn diagonal(a: &Aabb) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        s += (a.max[k] - a.min[k]).powi(2);
    }
    s.sqrt() * (1.0 + 1e-12)
}

/// A box containing `{p : w(p) in b}` for the similarity `w(p) = M p + c`, `M = s R`
/// (`dim` lanes): `p = M^T (v - c) / s²`, with interval arithmetic over the box and `c`.
pub fn preimage(b: &Aabb, w: &Affine, s: f64, dim: usize) -> Option<Aabb> {
    let s2 = s * s;
    let mut v = [Interval::point(0.0); 3];
    for (i, slot) in v.iter_mut().enumerate().take(dim) {
        *slot = Interval::new(b.min[i], b.max[i])?.sub(w.b[i]);
    }
    let mut out = Aabb {
        min: [0.0; 3],
        max: [0.0; 3],
    };
    for j in 0..dim {
        let mut acc = Interval::point(0.0);
        for i in 0..dim {
            acc = acc.add(v[i].mul(Interval::point(w.m[i][j] / s2)));
        }
        // The matrix was computed in floating point: widen by a relative hair.
        let pad = acc.mag() * 1e-9;
        out.min[j] = acc.lo() - pad;
        out.max[j] = acc.hi() + pad;
        if !acc.is_bounded() {
            return None;
        }
    }
    Some(out)
}
