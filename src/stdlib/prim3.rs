//! 3D primitives: `fn(p: vec3, ...) -> f32`, each centred at (or based on) the origin.
//!
//! Formulas follow the well-known closed forms (Inigo Quilez's distance-function catalogue).
//! `Exact` is claimed only where the closed form is a known exact signed distance.

use super::{Entry, EntryFacts, Exactness, Kind, Shape};

pub(super) const ENTRIES: &[Entry] = &[
    Entry {
        name: "sd_sphere",
        kind: Kind::Primitive3,
        doc: "A sphere of radius `r` centred at the origin.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Ball),
        source: "fn sd_sphere(p: vec3, r: f32) -> f32 { return length(p) - r; }",
    },
    Entry {
        name: "sd_box",
        kind: Kind::Primitive3,
        doc: "An axis-aligned box centred at the origin with half-extents `b`.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Box),
        source: r#"fn sd_box(p: vec3, b: vec3) -> f32 {
    let q = abs(p) - b;
    return length(max(q, 0.0)) + min(max(q.x, max(q.y, q.z)), 0.0);
}"#,
    },
    Entry {
        name: "sd_round_box",
        kind: Kind::Primitive3,
        doc: "An axis-aligned box with outer half-extents `b` (rounding included) whose edges and corners are rounded with radius `r` (0 <= r <= min(b)).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::RoundBox),
        source: r#"fn sd_round_box(p: vec3, b: vec3, r: f32) -> f32 {
    let q = abs(p) - b + r;
    return length(max(q, 0.0)) + min(max(q.x, max(q.y, q.z)), 0.0) - r;
}"#,
    },
    Entry {
        name: "sd_box_frame",
        kind: Kind::Primitive3,
        doc: "The 12 edges of the box with outer half-extents `b`, as square bars 2`e` thick lying inside the box (`e` is half the bar thickness).",
        // A union of bars: exact outside, only a bound inside where the bars meet.
        exactness: Exactness::ExactOutside,
        facts: EntryFacts::Primitive(Shape::BoxFrame),
        source: r#"fn sd_box_frame(p: vec3, b: vec3, e: f32) -> f32 {
    let q = abs(p) - b;
    let w = abs(q + e) - e;
    let dx = length(max(vec3(q.x, w.y, w.z), 0.0)) + min(max(q.x, max(w.y, w.z)), 0.0);
    let dy = length(max(vec3(w.x, q.y, w.z), 0.0)) + min(max(w.x, max(q.y, w.z)), 0.0);
    let dz = length(max(vec3(w.x, w.y, q.z), 0.0)) + min(max(w.x, max(w.y, q.z)), 0.0);
    return min(min(dx, dy), dz);
}"#,
    },
    Entry {
        name: "sd_torus",
        kind: Kind::Primitive3,
        doc: "A torus around the y axis in the xz plane; `t` = (major radius, tube radius).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Torus),
        source: r#"fn sd_torus(p: vec3, t: vec2) -> f32 {
    let q = vec2(length(p.xz) - t.x, p.y);
    return length(q) - t.y;
}"#,
    },
    Entry {
        name: "sd_capped_torus",
        kind: Kind::Primitive3,
        doc: "A piece of torus in the xy plane (around the z axis), major radius `ra`, tube radius `rb`, cut to the arc of half-aperture angle t around +y, `sc` = (sin t, cos t) (its direction is what counts: it is normalised); the tube ends are round. Continuous everywhere: the largest `dot(q.xy, a)` over the arc's unit directions a is written without a branch on the point (`r` inside the arc's wedge, the end's `dot` beyond it, joined through `v^2 / (r + u)`, which is `r - u` there). Exact while `rb` is within the arc's reach (rb <= ra, and rb <= ra * sc.x when t > 90 degrees); beyond it, exact outside only.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::CappedTorus),
        source: r#"fn sd_capped_torus(p: vec3, sc: vec2, ra: f32, rb: f32) -> f32 {
    let q = vec3(abs(p.x), p.y, p.z);
    let e = sc / max(length(sc), 1e-30);
    let r = length(q.xy);
    let u = dot(q.xy, e);
    let v = e.x * q.y - e.y * q.x;
    let w = max(r + u, 1e-30);
    let k = select(e.y >= 0.0, u + max(v, 0.0) * max(v, 0.0) / w, r - min(v, 0.0) * min(v, 0.0) / w);
    return sqrt(max(dot(q, q) + ra * ra - 2.0 * ra * k, 0.0)) - rb;
}"#,
    },
    Entry {
        name: "sd_link",
        kind: Kind::Primitive3,
        doc: "A chain link in the xy plane: two half tori of major radius `r1` joined by straight pieces of half-length `le` along y, tube radius `r2`. Exact while r2 <= r1; beyond it, exact outside only.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Link),
        source: r#"fn sd_link(p: vec3, le: f32, r1: f32, r2: f32) -> f32 {
    let q = vec3(p.x, max(abs(p.y) - le, 0.0), p.z);
    return length(vec2(length(q.xy) - r1, q.z)) - r2;
}"#,
    },
    Entry {
        name: "sd_infinite_cylinder",
        kind: Kind::Primitive3,
        doc: "An infinite cylinder parallel to the y axis through the point (c.x, _, c.y) of the xz plane, radius `r`.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::InfiniteCylinder),
        source: "fn sd_infinite_cylinder(p: vec3, c: vec2, r: f32) -> f32 { return length(p.xz - c) - r; }",
    },
    Entry {
        name: "sd_capped_cylinder",
        kind: Kind::Primitive3,
        doc: "A cylinder around the y axis with half-height `h` (|y| <= h) and radius `r`, flat caps.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::CappedCylinder),
        source: r#"fn sd_capped_cylinder(p: vec3, h: f32, r: f32) -> f32 {
    let d = abs(vec2(length(p.xz), p.y)) - vec2(r, h);
    return min(max(d.x, d.y), 0.0) + length(max(d, 0.0));
}"#,
    },
    Entry {
        name: "sd_cone",
        kind: Kind::Primitive3,
        doc: "A solid cone with its apex at the origin opening downwards along -y, height `h` (base disc at y = -h), half-angle t at the apex, `c` = (sin t, cos t).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Cone),
        source: r#"fn sd_cone(p: vec3, c: vec2, h: f32) -> f32 {
    let q = h * vec2(c.x / max(c.y, 1e-30), -1.0);
    let w = vec2(length(p.xz), p.y);
    let a = w - q * clamp(dot(w, q) / max(dot(q, q), 1e-30), 0.0, 1.0);
    let b = w - q * vec2(clamp(w.x / max(q.x, 1e-30), 0.0, 1.0), 1.0);
    let k = sign(q.y);
    let d = min(dot(a, a), dot(b, b));
    let s = max(k * (w.x * q.y - w.y * q.x), k * (w.y - q.y));
    return sqrt(d) * sign(s);
}"#,
    },
    Entry {
        name: "sd_round_cone",
        kind: Kind::Primitive3,
        doc: "The convex hull of a sphere of radius `r1` at the origin and a sphere of radius `r2` at (0, h, 0) (requires |r1 - r2| < h).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::RoundCone),
        source: r#"fn sd_round_cone(p: vec3, r1: f32, r2: f32, h: f32) -> f32 {
    let b = (r1 - r2) / max(h, 1e-30);
    let a = sqrt(max(1.0 - b * b, 0.0));
    let q = vec2(length(p.xz), p.y);
    let k = dot(q, vec2(-b, a));
    if k < 0.0 { return length(q) - r1; }
    if k > a * h { return length(q - vec2(0.0, h)) - r2; }
    return dot(q, vec2(a, b)) - r1;
}"#,
    },
    Entry {
        name: "sd_capsule",
        kind: Kind::Primitive3,
        doc: "A capsule: all points within `r` of the segment from `a` to `b`.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Capsule),
        source: r#"fn sd_capsule(p: vec3, a: vec3, b: vec3, r: f32) -> f32 {
    let pa = p - a;
    let ba = b - a;
    let h = clamp(dot(pa, ba) / max(dot(ba, ba), 1e-30), 0.0, 1.0);
    return length(pa - ba * h) - r;
}"#,
    },
    Entry {
        name: "sd_vertical_capsule",
        kind: Kind::Primitive3,
        doc: "A capsule around the segment from (0, 0, 0) to (0, h, 0), radius `r`.",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::VerticalCapsule),
        source: r#"fn sd_vertical_capsule(p: vec3, h: f32, r: f32) -> f32 {
    let q = vec3(p.x, p.y - clamp(p.y, 0.0, h), p.z);
    return length(q) - r;
}"#,
    },
    Entry {
        name: "sd_plane",
        kind: Kind::Primitive3,
        doc: "The half-space dot(p, n) + h <= 0, `n` a unit normal pointing out of the solid (the plane is dot(p, n) = -h).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::HalfSpace),
        source: "fn sd_plane(p: vec3, n: vec3, h: f32) -> f32 { return dot(p, n) + h; }",
    },
    Entry {
        name: "sd_hex_prism",
        kind: Kind::Primitive3,
        doc: "A hexagonal prism along z: a regular hexagon in the xy plane with apothem `h.x` (flat edges at y = +-h.x, corners on the x axis), extruded to |z| <= h.y.",
        // The exact 2D hexagon extruded exactly (not the cheap max-of-planes bound).
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::HexPrism),
        source: r#"fn sd_hex_prism(p: vec3, h: vec2) -> f32 {
    let k = vec3(-0.86602540378443865, 0.5, 0.57735026918962576);
    let a = abs(p);
    let f = a.xy - 2.0 * min(dot(k.xy, a.xy), 0.0) * k.xy;
    let g = f - vec2(clamp(f.x, -k.z * h.x, k.z * h.x), h.x);
    let d = vec2(length(g) * sign(g.y), a.z - h.y);
    return min(max(d.x, d.y), 0.0) + length(max(d, 0.0));
}"#,
    },
    Entry {
        name: "sd_tri_prism",
        kind: Kind::Primitive3,
        doc: "A triangular prism along z: an equilateral triangle in the xy plane centred at the origin with a corner at (0, h.x) (circumradius `h.x`, inradius h.x / 2), extruded to |z| <= h.y.",
        // The exact 2D equilateral triangle extruded exactly (not the cheap max-of-planes bound).
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::TriPrism),
        source: r#"fn sd_tri_prism(p: vec3, h: vec2) -> f32 {
    let k = 1.7320508075688772;
    let r = 0.86602540378443865 * h.x;
    let a = vec2(abs(p.x) - r, p.y + 0.5 * h.x);
    let b = select(a.x + k * a.y > 0.0, vec2(a.x - k * a.y, -k * a.x - a.y) * 0.5, a);
    let c = vec2(b.x - clamp(b.x, -2.0 * r, 0.0), b.y);
    let d = vec2(-length(c) * sign(c.y), abs(p.z) - h.y);
    return min(max(d.x, d.y), 0.0) + length(max(d, 0.0));
}"#,
    },
    Entry {
        name: "sd_octahedron",
        kind: Kind::Primitive3,
        doc: "A regular octahedron |x| + |y| + |z| <= s (corners at distance `s` on the axes).",
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Octahedron),
        source: r#"fn sd_octahedron(p: vec3, s: f32) -> f32 {
    let a = abs(p);
    let m = a.x + a.y + a.z - s;
    if 3.0 * a.x >= m && 3.0 * a.y >= m && 3.0 * a.z >= m { return m * 0.57735026918962576; }
    let q = select(3.0 * a.x < m, a, select(3.0 * a.y < m, a.yzx, a.zxy));
    let k = clamp(0.5 * (q.z - q.y + s), 0.0, s);
    return length(vec3(q.x, q.y - s + k, q.z - k));
}"#,
    },
    Entry {
        name: "sd_pyramid",
        kind: Kind::Primitive3,
        doc: "A square pyramid: base the unit square |x|, |z| <= 0.5 in the plane y = 0, apex at (0, h, 0).",
        // The catalogue formula for the slanted faces, plus the base (which it leaves out).
        exactness: Exactness::Exact,
        facts: EntryFacts::Primitive(Shape::Pyramid),
        source: r#"fn sd_pyramid(p: vec3, h: f32) -> f32 {
    let a = abs(p.xz);
    if p.y < 0.0 { return length(vec3(max(a.x - 0.5, 0.0), p.y, max(a.y - 0.5, 0.0))); }
    let m2 = h * h + 0.25;
    let b = select(a.y > a.x, a.yx, a);
    let c = b - 0.5;
    let q = vec3(c.y, h * p.y - 0.5 * c.x, h * c.x + 0.5 * p.y);
    let s = max(-q.x, 0.0);
    let t = clamp((q.y - 0.5 * c.y) / (m2 + 0.25), 0.0, 1.0);
    let da = m2 * ((q.x + s) * (q.x + s)) + q.y * q.y;
    let db = m2 * ((q.x + 0.5 * t) * (q.x + 0.5 * t)) + (q.y - m2 * t) * (q.y - m2 * t);
    let d2 = select(min(q.y, -q.x * m2 - q.y * 0.5) > 0.0, 0.0, min(da, db));
    let d = sqrt((d2 + q.z * q.z) / m2) * sign(max(q.z, -p.y));
    return max(d, -p.y);
}"#,
    },
    Entry {
        name: "sd_ellipsoid",
        kind: Kind::Primitive3,
        doc: "An axis-aligned ellipsoid centred at the origin with semi-axes `r`; an approximation with the correct sign and zero set, not a distance bound.",
        exactness: Exactness::NotABound,
        facts: EntryFacts::Primitive(Shape::Ellipsoid),
        source: r#"fn sd_ellipsoid(p: vec3, r: vec3) -> f32 {
    let k0 = length(p / r);
    let k1 = length(p / (r * r));
    return select(k1 > 0.0, k0 * (k0 - 1.0) / max(k1, 1e-30), -min(min(r.x, r.y), r.z));
}"#,
    },
];
