//! Operators on distances (union, intersection, subtraction and their smooth and chamfered
//! forms, rounding, onion, extrusion) and the small helpers other entries use.

use super::{Entry, EntryFacts, Exactness, Kind, OpRule};

pub(super) const ENTRIES: &[Entry] = &[
    Entry {
        name: "dot2",
        kind: Kind::Helper,
        doc: "dot(v, v), the squared length of `v`.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn dot2(v: vec2) -> f32 { return dot(v, v); }",
    },
    Entry {
        name: "dot2",
        kind: Kind::Helper,
        doc: "dot(v, v), the squared length of `v`.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn dot2(v: vec3) -> f32 { return dot(v, v); }",
    },
    Entry {
        name: "ndot",
        kind: Kind::Helper,
        doc: "a.x * b.x - a.y * b.y.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn ndot(a: vec2, b: vec2) -> f32 { return a.x * b.x - a.y * b.y; }",
    },
    Entry {
        name: "op_union",
        kind: Kind::Operator,
        doc: "The union of two shapes: min(a, b).",
        exactness: Exactness::ExactOutside,
        facts: EntryFacts::Operator(OpRule::Union),
        source: "fn op_union(a: f32, b: f32) -> f32 { return min(a, b); }",
    },
    Entry {
        name: "op_intersect",
        kind: Kind::Operator,
        doc: "The intersection of two shapes: max(a, b).",
        exactness: Exactness::ExactInside,
        facts: EntryFacts::Operator(OpRule::Intersect),
        source: "fn op_intersect(a: f32, b: f32) -> f32 { return max(a, b); }",
    },
    Entry {
        name: "op_subtract",
        kind: Kind::Operator,
        doc: "Shape `a` with shape `b` removed: max(a, -b).",
        exactness: Exactness::ExactInside,
        facts: EntryFacts::Operator(OpRule::Subtract),
        source: "fn op_subtract(a: f32, b: f32) -> f32 { return max(a, -b); }",
    },
    Entry {
        name: "op_smooth_union",
        kind: Kind::Operator,
        doc: "Smooth union (quadratic polynomial smooth min): differs from min(a, b) only where |a - b| < k, by at most k/4; k = 0 is min(a, b).",
        exactness: Exactness::Bound,
        facts: EntryFacts::Operator(OpRule::SmoothUnion),
        source: r#"fn op_smooth_union(a: f32, b: f32, k: f32) -> f32 {
    let h = max(k - abs(a - b), 0.0) / max(k, 1e-30);
    return min(a, b) - h * h * k * 0.25;
}"#,
    },
    Entry {
        name: "op_smooth_intersect",
        kind: Kind::Operator,
        doc: "Smooth intersection (quadratic polynomial smooth max): differs from max(a, b) only where |a - b| < k, by at most k/4; k = 0 is max(a, b).",
        exactness: Exactness::Bound,
        facts: EntryFacts::Operator(OpRule::SmoothIntersect),
        source: r#"fn op_smooth_intersect(a: f32, b: f32, k: f32) -> f32 {
    let h = max(k - abs(a - b), 0.0) / max(k, 1e-30);
    return max(a, b) + h * h * k * 0.25;
}"#,
    },
    Entry {
        name: "op_smooth_subtract",
        kind: Kind::Operator,
        doc: "Smooth subtraction of `b` from `a` (smooth max of a and -b, blend width k); k = 0 is max(a, -b).",
        exactness: Exactness::Bound,
        facts: EntryFacts::Operator(OpRule::SmoothSubtract),
        source: r#"fn op_smooth_subtract(a: f32, b: f32, k: f32) -> f32 {
    let h = max(k - abs(a + b), 0.0) / max(k, 1e-30);
    return max(a, -b) + h * h * k * 0.25;
}"#,
    },
    Entry {
        name: "op_chamfer_union",
        kind: Kind::Operator,
        doc: "Union with a 45-degree chamfer where a + b < k: min(min(a, b), (a + b - k) / 2); k = 0 is min(a, b).",
        exactness: Exactness::Bound,
        facts: EntryFacts::Operator(OpRule::ChamferUnion),
        source: "fn op_chamfer_union(a: f32, b: f32, k: f32) -> f32 { return min(min(a, b), (a + b - k) * 0.5); }",
    },
    Entry {
        name: "op_chamfer_intersect",
        kind: Kind::Operator,
        doc: "Intersection with a 45-degree chamfer: max(max(a, b), (a + b + k) / 2); k = 0 is max(a, b).",
        exactness: Exactness::Bound,
        facts: EntryFacts::Operator(OpRule::ChamferIntersect),
        source: "fn op_chamfer_intersect(a: f32, b: f32, k: f32) -> f32 { return max(max(a, b), (a + b + k) * 0.5); }",
    },
    Entry {
        name: "op_chamfer_subtract",
        kind: Kind::Operator,
        doc: "Subtraction of `b` from `a` with a 45-degree chamfer: max(max(a, -b), (a - b + k) / 2); k = 0 is max(a, -b).",
        exactness: Exactness::Bound,
        facts: EntryFacts::Operator(OpRule::ChamferSubtract),
        source: "fn op_chamfer_subtract(a: f32, b: f32, k: f32) -> f32 { return max(max(a, -b), (a - b + k) * 0.5); }",
    },
    Entry {
        name: "op_round",
        kind: Kind::Operator,
        doc: "Grows a shape by `r` (rounds its edges): d - r.",
        exactness: Exactness::ExactOutside,
        facts: EntryFacts::Generic,
        source: "fn op_round(d: f32, r: f32) -> f32 { return d - r; }",
    },
    Entry {
        name: "op_onion",
        kind: Kind::Operator,
        doc: "A shell of thickness 2`t` around the surface of a shape: abs(d) - t.",
        exactness: Exactness::Bound,
        facts: EntryFacts::Generic,
        source: "fn op_onion(d: f32, t: f32) -> f32 { return abs(d) - t; }",
    },
    Entry {
        name: "op_extrude",
        kind: Kind::Operator,
        doc: "Extrudes a 2D shape along z: `d` is its distance evaluated at p.xy; the solid spans |z| <= h.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Operator(OpRule::Extrude),
        source: r#"fn op_extrude(p: vec3, d: f32, h: f32) -> f32 {
    let w = vec2(d, abs(p.z) - h);
    return min(max(w.x, w.y), 0.0) + length(max(w, 0.0));
}"#,
    },
];
