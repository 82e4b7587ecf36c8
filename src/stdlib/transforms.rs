//! Point transforms (warps of space): each returns the point at which to evaluate a shape.
//!
//! A transform moves the point, so the shape appears moved the opposite way: `translate(p, t)`
//! shows the shape moved by +t, `rotate_y(p, a)` shows it rotated by -a.

use super::{Entry, EntryFacts, Exactness, Kind, WarpRule};

pub(super) const ENTRIES: &[Entry] = &[
    Entry {
        name: "translate",
        kind: Kind::Transform,
        doc: "p - t: a shape evaluated at the result appears moved by +t.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn translate(p: vec2, t: vec2) -> vec2 { return p - t; }",
    },
    Entry {
        name: "translate",
        kind: Kind::Transform,
        doc: "p - t: a shape evaluated at the result appears moved by +t.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn translate(p: vec3, t: vec3) -> vec3 { return p - t; }",
    },
    Entry {
        name: "rotate_x",
        kind: Kind::Transform,
        doc: "Rotates the point by angle `a` (radians, right-handed) about the +x axis, so the shape appears rotated by -a.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Rotation),
        source: r#"fn rotate_x(p: vec3, a: f32) -> vec3 {
    let c = cos(a);
    let s = sin(a);
    return vec3(p.x, c * p.y - s * p.z, s * p.y + c * p.z);
}"#,
    },
    Entry {
        name: "rotate_y",
        kind: Kind::Transform,
        doc: "Rotates the point by angle `a` (radians, right-handed) about the +y axis, so the shape appears rotated by -a.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Rotation),
        source: r#"fn rotate_y(p: vec3, a: f32) -> vec3 {
    let c = cos(a);
    let s = sin(a);
    return vec3(c * p.x + s * p.z, p.y, c * p.z - s * p.x);
}"#,
    },
    Entry {
        name: "rotate_z",
        kind: Kind::Transform,
        doc: "Rotates the point by angle `a` (radians, right-handed) about the +z axis, so the shape appears rotated by -a.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Rotation),
        source: r#"fn rotate_z(p: vec3, a: f32) -> vec3 {
    let c = cos(a);
    let s = sin(a);
    return vec3(c * p.x - s * p.y, s * p.x + c * p.y, p.z);
}"#,
    },
    Entry {
        name: "rotate",
        kind: Kind::Transform,
        doc: "Rotates the 2D point counter-clockwise by angle `a` (radians), so the shape appears rotated clockwise by a.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Rotation),
        source: r#"fn rotate(p: vec2, a: f32) -> vec2 {
    let c = cos(a);
    let s = sin(a);
    return vec2(c * p.x - s * p.y, s * p.x + c * p.y);
}"#,
    },
    Entry {
        name: "rotate_axis",
        kind: Kind::Transform,
        doc: "Rotates the point by angle `a` (radians, right-handed) about the unit vector `axis` through the origin (Rodrigues), so the shape appears rotated by -a.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: r#"fn rotate_axis(p: vec3, axis: vec3, a: f32) -> vec3 {
    let c = cos(a);
    let s = sin(a);
    return p * c + cross(axis, p) * s + axis * (dot(axis, p) * (1.0 - c));
}"#,
    },
    Entry {
        name: "scale",
        kind: Kind::Transform,
        doc: "p / s: a shape evaluated at the result appears scaled by `s` (s > 0); multiply its distance by s afterwards.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::UniformScale),
        source: "fn scale(p: vec2, s: f32) -> vec2 { return p / s; }",
    },
    Entry {
        name: "scale",
        kind: Kind::Transform,
        doc: "p / s: a shape evaluated at the result appears scaled by `s` (s > 0); multiply its distance by s afterwards.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::UniformScale),
        source: "fn scale(p: vec3, s: f32) -> vec3 { return p / s; }",
    },
    Entry {
        name: "mirror_x",
        kind: Kind::Transform,
        doc: "Replaces x by |x|: the half x >= 0 of the shape, mirrored onto x < 0.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn mirror_x(p: vec2) -> vec2 { return vec2(abs(p.x), p.y); }",
    },
    Entry {
        name: "mirror_x",
        kind: Kind::Transform,
        doc: "Replaces x by |x|: the half x >= 0 of the shape, mirrored onto x < 0.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn mirror_x(p: vec3) -> vec3 { return vec3(abs(p.x), p.y, p.z); }",
    },
    Entry {
        name: "mirror_y",
        kind: Kind::Transform,
        doc: "Replaces y by |y|: the half y >= 0 of the shape, mirrored onto y < 0.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn mirror_y(p: vec2) -> vec2 { return vec2(p.x, abs(p.y)); }",
    },
    Entry {
        name: "mirror_y",
        kind: Kind::Transform,
        doc: "Replaces y by |y|: the half y >= 0 of the shape, mirrored onto y < 0.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn mirror_y(p: vec3) -> vec3 { return vec3(p.x, abs(p.y), p.z); }",
    },
    Entry {
        name: "mirror_z",
        kind: Kind::Transform,
        doc: "Replaces z by |z|: the half z >= 0 of the shape, mirrored onto z < 0.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Generic,
        source: "fn mirror_z(p: vec3) -> vec3 { return vec3(p.x, p.y, abs(p.z)); }",
    },
    Entry {
        name: "rep",
        kind: Kind::Transform,
        doc: "Infinite repetition with cell size `c`: maps p into the cell centred at the origin (cells centred at multiples of c); a component c = 0 leaves that axis unrepeated.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Repeat),
        source: "fn rep(p: vec2, c: vec2) -> vec2 { return p - c * floor((p + 0.5 * c) / max(c, 1e-30)); }",
    },
    Entry {
        name: "rep",
        kind: Kind::Transform,
        doc: "Infinite repetition with cell size `c`: maps p into the cell centred at the origin (cells centred at multiples of c); a component c = 0 leaves that axis unrepeated.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Repeat),
        source: "fn rep(p: vec3, c: vec3) -> vec3 { return p - c * floor((p + 0.5 * c) / max(c, 1e-30)); }",
    },
    Entry {
        name: "rep_limited",
        kind: Kind::Transform,
        doc: "Finite repetition: copies centred at c * i for integer cell indices i with -l <= i <= l per axis (l whole numbers), cell size `c`.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Repeat),
        source: "fn rep_limited(p: vec2, c: f32, l: vec2) -> vec2 { return p - c * clamp(floor(p / max(c, 1e-30) + 0.5), -l, l); }",
    },
    Entry {
        name: "rep_limited",
        kind: Kind::Transform,
        doc: "Finite repetition: copies centred at c * i for integer cell indices i with -l <= i <= l per axis (l whole numbers), cell size `c`.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Repeat),
        source: "fn rep_limited(p: vec3, c: f32, l: vec3) -> vec3 { return p - c * clamp(floor(p / max(c, 1e-30) + 0.5), -l, l); }",
    },
    Entry {
        name: "elongate",
        kind: Kind::Transform,
        doc: "Stretches a shape by cutting it at the origin planes and inserting 2h: p - clamp(p, -h, h).",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Elongate),
        source: "fn elongate(p: vec2, h: vec2) -> vec2 { return p - clamp(p, -h, h); }",
    },
    Entry {
        name: "elongate",
        kind: Kind::Transform,
        doc: "Stretches a shape by cutting it at the origin planes and inserting 2h: p - clamp(p, -h, h).",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Elongate),
        source: "fn elongate(p: vec3, h: vec3) -> vec3 { return p - clamp(p, -h, h); }",
    },
    Entry {
        name: "revolve",
        kind: Kind::Transform,
        doc: "The 2D point (length(p.xz) - o, p.y): a 2D shape evaluated at it is revolved around the y axis at distance `o`.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Revolve),
        source: "fn revolve(p: vec3, o: f32) -> vec2 { return vec2(length(p.xz) - o, p.y); }",
    },
    Entry {
        name: "twist",
        kind: Kind::Transform,
        doc: "Twist about the y axis: rotate_y(p, k * p.y), i.e. the point is rotated by k radians per unit of height.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Twist),
        source: r#"fn twist(p: vec3, k: f32) -> vec3 {
    let c = cos(k * p.y);
    let s = sin(k * p.y);
    return vec3(c * p.x + s * p.z, p.y, c * p.z - s * p.x);
}"#,
    },
    Entry {
        name: "bend",
        kind: Kind::Transform,
        doc: "Bend in the xy plane: rotate_z(p, k * p.x), i.e. the point is rotated about z by k radians per unit of x.",
        exactness: Exactness::NotAField,
        facts: EntryFacts::Transform(WarpRule::Bend),
        source: r#"fn bend(p: vec3, k: f32) -> vec3 {
    let c = cos(k * p.x);
    let s = sin(k * p.x);
    return vec3(c * p.x - s * p.y, s * p.x + c * p.y, p.z);
}"#,
    },
];
