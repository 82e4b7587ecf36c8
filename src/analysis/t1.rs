//! Theorem 1 of the paper in shared/paper, read literally (rule T1), with σ(δ) certified
//! from the operands' closed forms (rule S3, proven), from disjoint surface boxes (rule S1,
//! proven) or from samples near the contact (rule S2, estimated, erring low). δ is the
//! tracer's tolerance (1e-3 unless set), and the diameter is the zero set's own where its
//! closed form is known.

use std::cell::RefCell;

use super::boxes;
use super::facts::{Contact, Facts, Precision, Region, Status};
use super::reference::ZeroSet;
use super::rule::Rule;
use super::{sigma, Ctx};
use crate::eval::nodes::Cone;
use crate::ir::NodeId;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Union,
    Intersect,
    Subtract,
}

/// Tries Theorem 1 for `h = min(a, b)` or `max(a, b)` (b already negated for a difference)
/// and stores a regional precision in `h` when its hypotheses hold.
pub(crate) fn apply(cx: &Ctx, h: &mut Facts, kind: Kind, a: (NodeId, &Facts), b: (NodeId, &Facts)) {
    if h.global_precision().is_some() {
        return;
    }

    let Some(domain) = cx.domain else { return };
    // Hypotheses: both operands have global precision and L <= 1. A regional (T1 or U1)
    // precision cannot feed another T1: that is not proven.
    let hyp =
        |x: &Facts| x.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9) && x.global_precision().is_some();
    if !hyp(a.1) || !hyp(b.1) {
        return;
    }
    // The bounded operand plays f: {f >= 0} bounded for a union, {f <= 0} otherwise. Its
    // zero set's diameter comes from its closed form where one is known (a disc's diameter,
    // not its box's diagonal), else from its surface box (an upper bound) and the lower
    // bound its primitives give. Pick the one with the smaller diameter.
    let bounded = |x: &Facts| match kind {
        Kind::Union => x.outside.aabb.is_some(),
        _ => x.inside.aabb.is_some(),
    };
    let mut best: Option<(f64, f64)> = None;
    let mut point_set = false;
    for x in [a.1, b.1] {
        if !bounded(x) {
            continue;
        }
        let (hi, lo) = match x.form.and_then(sigma::diameter) {
            Some(d) => (d, d),
            None => match x.surface.aabb {
                Some(sb) => (boxes::diagonal(&sb), x.diam_lo),
                None => continue,
            },
        };
        if lo <= 0.0 {
            point_set |= x.form.and_then(sigma::diameter) == Some(0.0);
            continue;
        }
        if best.is_none_or(|(d, _)| hi < d) {
            best = Some((hi, lo));
        }
    }
    let Some((diam_hi, diam_lo)) = best else {
        h.t1_unmet = Some(match kind {
            _ if point_set => {
                "the bounded operand's zero set is a single point, and Theorem 1 needs 0 < δ <= its diameter"
            }
            Kind::Union => {
                "neither operand has a bounded outside {f >= 0} with a known surface size"
            }
            _ => "neither operand has a bounded solid {f <= 0} with a known surface size",
        });
        return;
    };
    // Z_h must be non-empty: sampled witnesses of both signs (with a margin for rounding).
    if !cx.witnesses(h_id(cx, a.0, b.0, kind)) {
        return;
    }

    let delta = cx.delta.min(diam_lo);
    if delta <= 0.0 || diam_hi <= 0.0 || !diam_hi.is_finite() {
        return;
    }
    let (Some(qa), Some(qb)) = (a.1.global_precision(), b.1.global_precision()) else {
        return;
    };
    let qmin = qa.min(qb);
    // rule S1: disjoint surface boxes with gap γ give σ(δ) >= min(δ, γ).
    let gap = match (a.1.surface.aabb, b.1.surface.aabb) {
        (Some(x), Some(y)) => boxes::gap(&x, &y),
        _ => 0.0,
    };
    // rule S3: both zero sets in closed form give a certified lower bound on σ(δ).
    let certified = match (a.1.form, b.1.form) {
        (Some(x), Some(y)) => sigma::sigma_lower(x, y, delta),
        _ => None,
    };
    let s1 = (gap > 0.0).then(|| delta.min(gap));
    let (sigma, status, rule, delta) = match certified.filter(|s| s1.is_none_or(|g| *s >= g)) {
        Some(s) => {
            h.contact = Some(Contact {
                delta,
                sigma: s,
                // The angle of two lines with this σ: σ = δ sin(θ / 2).
                angle: 2.0 * (s / delta).clamp(0.0, 1.0).asin(),
                samples: 0,
                resolution: 0.0,
                certified: true,
            });
            (s, Status::Proven, Rule::T1S3, delta)
        }
        None if s1.is_some() => (delta.min(gap), Status::Proven, Rule::T1S1, delta),
        None => match estimate_sigma(cx, &domain, a.0, b.0, delta, diam_lo) {
            Some(c) => {
                h.contact = Some(c);
                (
                    c.sigma,
                    Status::Estimated { samples: c.samples },
                    Rule::T1S2,
                    c.delta,
                )
            }
            None => return,
        },
    };
    let q = 0.25 * sigma / diam_hi * qmin;
    if q > 0.0 && q.is_finite() {
        h.regional = Some(Precision {
            value: q,
            region: Region::AwayFrom { delta },
            rule,
            status,
        });
    }
}

/// The node whose sign the witnesses test: the operands' combination, evaluated from them.
fn h_id(_cx: &Ctx, a: NodeId, b: NodeId, kind: Kind) -> (NodeId, NodeId, Kind) {
    (a, b, kind)
}

/// rule S2: σ(δ) estimated from the sampled zero sets F̃ of a and G̃ of b, whose points lie
/// on the zero sets and come within the reference resolution h of each of their points.
/// Points of F̃ within h of G̃ stand for F ∩ G. Sampling cannot resolve σ below a few h,
/// so the estimate is made at δ' = max(δ, 8h) (at most the diameter) and the precision is
/// stated at least δ' from the surface, where Theorem 1 holds as well. To err low, less is
/// cut around the contact than σ's δ'/2 (δ'/2 - 4h), and the distance between what is left
/// is taken 2h short: σ̃ = min(δ', d - 2h). It stays an estimate: a near miss within 2h of
/// touching looks like a contact at this resolution.
fn estimate_sigma(
    cx: &Ctx,
    domain: &crate::ir::Aabb,
    a: NodeId,
    b: NodeId,
    delta: f64,
    diam_lo: f64,
) -> Option<Contact> {
    let n = if cx.dim == 2 {
        cx.opts.grid_2d
    } else {
        cx.opts.grid_3d
    };
    // Each operand alone on its own tape: only the nodes it depends on, so a site costs its
    // operands' size.
    let sample = |id: NodeId| {
        let tape = cx.node_tape(id);
        let f = |xs: &[f64], ys: &[f64], zs: &[f64], out: &mut [f64]| {
            // The slices come in one length, so the tape cannot refuse them.
            if tape.eval_many(xs, ys, zs, out).is_err() {
                out.fill(f64::NAN);
            }
        };
        ZeroSet::sample_batch(&f, domain, cx.dim, n)
    };
    let za = sample(a);
    let zb = sample(b);
    // Single points (the gradients at contacts) on the operands' cones.
    let eval = &cx.eval;
    let (cone_a, cone_b) = (eval.cone(&[a]), eval.cone(&[b]));
    let buf = RefCell::new(Vec::new());
    let value = |cone: &Cone, id: NodeId, p: &[f64]| {
        let mut buf = buf.borrow_mut();
        eval.eval_cone(cone, p, &mut buf);
        buf[id.index()].x
    };
    let fa = |p: &[f64]| value(&cone_a, a, p);
    let fb = |p: &[f64]| value(&cone_b, b, p);
    if za.is_empty() || zb.is_empty() {
        return None;
    }
    let h = za.resolution().max(zb.resolution());
    let delta = delta.max(8.0 * h);
    if delta > diam_lo {
        return None;
    }
    let pa = za.points();
    let pb = zb.points();
    let mut inter: Vec<[f64; 3]> = pa
        .iter()
        .filter(|p| zb.distance_upto(&p[..], h) <= h)
        .copied()
        .collect();
    inter.extend(
        pb.iter()
            .filter(|p| za.distance_upto(&p[..], h) <= h)
            .copied(),
    );
    let cut = delta / 2.0 - 4.0 * h;
    let far = |p: &[f64; 3]| inter.iter().all(|q| dist(p, q) >= cut);
    let fa2: Vec<[f64; 3]> = pa.iter().filter(|p| far(p)).copied().collect();
    let fb2: Vec<[f64; 3]> = pb.iter().filter(|p| far(p)).copied().collect();
    // The contact angle: the acute angle between the zero sets at the sampled contact
    // points, from central differences of the operands.
    let mut angle = std::f64::consts::FRAC_PI_2;
    let stride = (inter.len() / 200).max(1);
    for p in inter.iter().step_by(stride) {
        let grad = |f: &dyn Fn(&[f64]) -> f64| -> [f64; 3] {
            let mut g = [0.0; 3];
            let e = 1e-6 * (1.0 + p.iter().map(|x| x.abs()).fold(0.0, f64::max));
            for (k, gk) in g.iter_mut().enumerate().take(cx.dim) {
                let (mut x0, mut x1) = (*p, *p);
                x0[k] -= e;
                x1[k] += e;
                *gk = (f(&x1[..cx.dim]) - f(&x0[..cx.dim])) / (2.0 * e);
            }
            g
        };
        let (ga, gb) = (grad(&fa), grad(&fb));
        let (na, nb) = (dist(&ga, &[0.0; 3]), dist(&gb, &[0.0; 3]));
        if na > 1e-12 && nb > 1e-12 {
            let c = ((ga[0] * gb[0] + ga[1] * gb[1] + ga[2] * gb[2]) / (na * nb)).clamp(-1.0, 1.0);
            let alpha = c.acos();
            angle = angle.min(alpha.min(std::f64::consts::PI - alpha));
        }
    }
    let mut d = f64::INFINITY;
    for p in &fa2 {
        for q in &fb2 {
            d = d.min(dist(p, q));
        }
    }
    let sigma = delta.min(d - 2.0 * h);
    (sigma > 0.0).then_some(Contact {
        delta,
        sigma,
        angle,
        samples: pa.len() + pb.len(),
        resolution: h,
        certified: false,
    })
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
