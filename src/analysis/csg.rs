//! Union and intersection of fields: rules U1, U2, M1, M2, M12 and the boundedness table.

use super::boxes;
use super::facts::{BoxFact, Facts};
use super::rule::Rule;

/// Sets the precision and box facts of `min(a, b)` (`is_min`) or `max(a, b)` into `f`.
pub(crate) fn min_max(f: &mut Facts, a: &Facts, b: &Facts, is_min: bool) {
    let bound = |x: &Facts| x.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9);
    let both_bounds = bound(a) && bound(b);
    if is_min {
        // rule M1 (U1 for exact operands): where min(a, b) > 0 both are positive and the
        // distance to the union is the smaller distance, so min(q_a, q_b) holds outside.
        if let (Some((qa, _)), Some((qb, _))) = (a.q_out, b.q_out) {
            let q = qa.min(qb);
            f.q_out = Some((q, if q >= 1.0 - 1e-9 { Rule::U1 } else { Rule::M1 }));
        }
        f.inside = boxes::hull_facts(a.inside, b.inside, Rule::BoxMin);
        f.outside = boxes::meet_facts(a.outside, b.outside, Rule::BoxMin);
        // rule M2: with disjoint solids, inside either one the other is positive and the
        // nearest zero is the own surface's, so each keeps its inside precision.
        if let (Some(ia), Some(ib), Some((qa, _)), Some((qb, _))) =
            (a.inside.aabb, b.inside.aabb, a.q_in, b.q_in)
        {
            if both_bounds && boxes::gap(&ia, &ib) > 0.0 {
                f.q_in = Some((qa.min(qb), Rule::M2));
            }
        }
    } else {
        // rule M1 dually (U2 for exact operands): max(a, b) < 0 inside both.
        if let (Some((qa, _)), Some((qb, _))) = (a.q_in, b.q_in) {
            let q = qa.min(qb);
            f.q_in = Some((q, if q >= 1.0 - 1e-9 { Rule::U2 } else { Rule::M1 }));
        }
        f.inside = boxes::meet_facts(a.inside, b.inside, Rule::BoxMax);
        f.outside = boxes::hull_facts(a.outside, b.outside, Rule::BoxMax);
    }
    // rule M12: operands of disjoint coordinates (a cylinder cut by a slab across its axis)
    // meet in the product of their solids, whose distance is the root of the sum of the
    // two squared: max(a, b) outside, and -min(a, b) inside, keep min(q_a, q_b) / sqrt 2.
    let (da, db) = (a.deps[0], b.deps[0]);
    if da != 0 && db != 0 && da & db == 0 {
        let (qa, qb) = if is_min {
            (a.q_in, b.q_in)
        } else {
            (a.q_out, b.q_out)
        };
        if let (Some((qa, _)), Some((qb, _))) = (qa, qb) {
            let q = qa.min(qb) * std::f64::consts::FRAC_1_SQRT_2 * (1.0 - 1e-12);
            let side = if is_min { &mut f.q_in } else { &mut f.q_out };
            if q > 0.0 && side.is_none_or(|(o, _)| q > o) {
                *side = Some((q, Rule::M12));
            }
        }
    }
    // rule C3: where no Lipschitz bound is known, the larger closer factor (the operands
    // change sign only through zeros, so Z_h separates the sides as Z_a and Z_b do).
    if f.lipschitz.is_none() {
        if let (Some((qa, _)), Some((qb, _))) = (a.closer_factor(), b.closer_factor()) {
            f.closer = Some((qa.max(qb), Rule::C3));
        }
    }
    // Z_h lies in Z_a ∪ Z_b and in both of h's boxes.
    let zs = boxes::hull_facts(a.surface, b.surface, Rule::Boxes);
    f.surface = boxes::surface_from(f.inside, f.outside, zs);
    if f.surface.aabb.is_none() {
        f.surface = BoxFact::UNBOUNDED;
    }
}
