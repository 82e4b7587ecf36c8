//! 2D primitives: `fn(p: vec2, ...) -> f32`, each centred at (or based on) the origin.
//!
//! Formulas follow the well-known closed forms (Inigo Quilez's 2D distance-function
//! catalogue). All of them are exact signed distances.

use super::{Entry, EntryFacts, Exactness, Kind, Shape};

pub(super) const ENTRIES: &[Entry] = &[
    Entry {
        name: "sd_circle",
        kind: Kind::Primitive2,
        doc: "A disc of radius `r` centred at the origin.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Ball),
        source: "fn sd_circle(p: vec2, r: f32) -> f32 { return length(p) - r; }",
    },
    Entry {
        name: "sd_box",
        kind: Kind::Primitive2,
        doc: "An axis-aligned rectangle centred at the origin with half-extents `b`.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Box),
        source: r#"fn sd_box(p: vec2, b: vec2) -> f32 {
    let d = abs(p) - b;
    return length(max(d, 0.0)) + min(max(d.x, d.y), 0.0);
}"#,
    },
    Entry {
        name: "sd_round_box",
        kind: Kind::Primitive2,
        doc: "An axis-aligned rectangle with outer half-extents `b` (rounding included) whose corners are rounded with radius `r` (0 <= r <= min(b)).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::RoundBox),
        source: r#"fn sd_round_box(p: vec2, b: vec2, r: f32) -> f32 {
    let q = abs(p) - b + r;
    return length(max(q, 0.0)) + min(max(q.x, q.y), 0.0) - r;
}"#,
    },
    Entry {
        name: "sd_segment",
        kind: Kind::Primitive2,
        doc: "The (unsigned) distance to the segment from `a` to `b`; use op_round to give it thickness.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Segment),
        source: r#"fn sd_segment(p: vec2, a: vec2, b: vec2) -> f32 {
    let pa = p - a;
    let ba = b - a;
    let h = clamp(dot(pa, ba) / max(dot(ba, ba), 1e-30), 0.0, 1.0);
    return length(pa - ba * h);
}"#,
    },
    Entry {
        name: "sd_triangle",
        kind: Kind::Primitive2,
        doc: "A triangle with corners `p0`, `p1`, `p2` (either winding).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Triangle),
        source: r#"fn sd_triangle(p: vec2, p0: vec2, p1: vec2, p2: vec2) -> f32 {
    let e0 = p1 - p0;
    let e1 = p2 - p1;
    let e2 = p0 - p2;
    let v0 = p - p0;
    let v1 = p - p1;
    let v2 = p - p2;
    let pq0 = v0 - e0 * clamp(dot(v0, e0) / max(dot(e0, e0), 1e-30), 0.0, 1.0);
    let pq1 = v1 - e1 * clamp(dot(v1, e1) / max(dot(e1, e1), 1e-30), 0.0, 1.0);
    let pq2 = v2 - e2 * clamp(dot(v2, e2) / max(dot(e2, e2), 1e-30), 0.0, 1.0);
    let s = sign(e0.x * e2.y - e0.y * e2.x);
    let d0 = vec2(dot(pq0, pq0), s * (v0.x * e0.y - v0.y * e0.x));
    let d1 = vec2(dot(pq1, pq1), s * (v1.x * e1.y - v1.y * e1.x));
    let d2 = vec2(dot(pq2, pq2), s * (v2.x * e2.y - v2.y * e2.x));
    let d = min(min(d0, d1), d2);
    return -sqrt(d.x) * sign(d.y);
}"#,
    },
    Entry {
        name: "sd_equilateral_triangle",
        kind: Kind::Primitive2,
        doc: "An equilateral triangle of side 2`r` centred (centroid) at the origin, pointing up: corners (+-r, -r/sqrt(3)) and (0, 2r/sqrt(3)).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::EquilateralTriangle),
        source: r#"fn sd_equilateral_triangle(p: vec2, r: f32) -> f32 {
    let k = 1.7320508075688772;
    let a = vec2(abs(p.x) - r, p.y + r / k);
    let b = select(a.x + k * a.y > 0.0, vec2(a.x - k * a.y, -k * a.x - a.y) * 0.5, a);
    let c = vec2(b.x - clamp(b.x, -2.0 * r, 0.0), b.y);
    return -length(c) * sign(c.y);
}"#,
    },
    Entry {
        name: "sd_hexagon",
        kind: Kind::Primitive2,
        doc: "A regular hexagon centred at the origin with apothem (inradius) `r`: flat edges at y = +-r, corners on the x axis at +-2r/sqrt(3).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Hexagon),
        source: r#"fn sd_hexagon(p: vec2, r: f32) -> f32 {
    let k = vec3(-0.86602540378443865, 0.5, 0.57735026918962576);
    let a = abs(p);
    let b = a - 2.0 * min(dot(k.xy, a), 0.0) * k.xy;
    let c = b - vec2(clamp(b.x, -k.z * r, k.z * r), r);
    return length(c) * sign(c.y);
}"#,
    },
    Entry {
        name: "sd_star5",
        kind: Kind::Primitive2,
        doc: "A five-pointed star centred at the origin with a point at (0, r): outer radius `r`, inner (concave) corners at radius rf * r.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Star5),
        source: r#"fn sd_star5(p: vec2, r: f32, rf: f32) -> f32 {
    let k1 = vec2(0.80901699437494742, -0.58778525229247313);
    let k2 = vec2(-k1.x, k1.y);
    let a = vec2(abs(p.x), p.y);
    let b = a - 2.0 * max(dot(k1, a), 0.0) * k1;
    let c = b - 2.0 * max(dot(k2, b), 0.0) * k2;
    let d = vec2(abs(c.x), c.y - r);
    let ba = rf * vec2(-k1.y, k1.x) - vec2(0.0, 1.0);
    let h = clamp(dot(d, ba) / dot(ba, ba), 0.0, r);
    return length(d - ba * h) * sign(d.y * ba.x - d.x * ba.y);
}"#,
    },
    Entry {
        name: "sd_arc",
        kind: Kind::Primitive2,
        doc: "A circular arc of radius `ra` symmetric about +y with half-aperture angle t, `sc` = (sin t, cos t) (its direction is what counts: it is normalised), thickened by `rb` (round ends); continuous everywhere (the nearest arc point is found without a branch on the point, as in sd_capped_torus). Exact while `rb` is within the arc's reach (rb <= ra, and rb <= ra * sc.x when t > 90 degrees); beyond it, exact outside only.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Arc),
        source: r#"fn sd_arc(p: vec2, sc: vec2, ra: f32, rb: f32) -> f32 {
    let q = vec2(abs(p.x), p.y);
    let e = sc / max(length(sc), 1e-30);
    let r = length(q);
    let u = dot(q, e);
    let v = e.x * q.y - e.y * q.x;
    let w = max(r + u, 1e-30);
    let k = select(e.y >= 0.0, u + max(v, 0.0) * max(v, 0.0) / w, r - min(v, 0.0) * min(v, 0.0) / w);
    return sqrt(max(dot(q, q) + ra * ra - 2.0 * ra * k, 0.0)) - rb;
}"#,
    },
    Entry {
        name: "sd_rhombus",
        kind: Kind::Primitive2,
        doc: "A rhombus centred at the origin with corners (+-b.x, 0) and (0, +-b.y).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Rhombus),
        // In the quadrant of abs(p), the distance to the edge from (b.x, 0) to (0, b.y) in
        // that edge's frame: t along it, s across it (outward), so that where the nearest
        // point is inside the edge the value is exactly s (`t - clamp(t)` is 0 there).
        source: r#"fn sd_rhombus(p: vec2, b: vec2) -> f32 {
    let len = max(length(b), 1e-30);
    let q = abs(p) - vec2(b.x, 0.0);
    let t = dot(q, vec2(-b.x, b.y)) / len;
    let s = dot(q, vec2(b.y, b.x)) / len;
    return length(vec2(t - clamp(t, 0.0, len), s)) * sign(s);
}"#,
    },
    Entry {
        name: "sd_plane",
        kind: Kind::Primitive2,
        doc: "The half-plane dot(p, n) + h <= 0, `n` a unit normal pointing out of the solid (the line is dot(p, n) = -h).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::HalfSpace),
        source: "fn sd_plane(p: vec2, n: vec2, h: f32) -> f32 { return dot(p, n) + h; }",
    },
];
