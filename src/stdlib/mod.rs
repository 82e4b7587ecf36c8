//! The standard library: primitives, operators and point transforms.
//!
//! Every library function is one [`Entry`] in one table. An entry carries its signature and
//! semantics as a short `fn` written in the sdf language itself (`source`), so the parser,
//! the type checker, the interpreter and the shader lowering all read the same definition and
//! cannot drift apart. The remaining fields are metadata that later passes need and that the
//! source cannot express: what kind of function it is, and whether its formula is an exact
//! signed distance, a distance bound, or neither.
//!
//! Calls to library functions stay visible in the scene IR as their own nodes
//! (`ir::Op::Call`), so the analysis knows "this is a sphere" and the shader lowering emits
//! one helper function per library function the scene uses, and nothing else.

mod ops;
mod prim2;
mod prim3;
mod transforms;

/// What a library function is, for documentation and for the analysis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// A 3D primitive: `fn(p: vec3, ...) -> f32`.
    Primitive3,
    /// A 2D primitive: `fn(p: vec2, ...) -> f32`.
    Primitive2,
    /// An operator combining or modifying distances: `fn(a: f32, ...) -> f32`.
    Operator,
    /// A point transform (a warp of space): `fn(p: vecN, ...) -> vecM`.
    Transform,
    /// A small helper other entries use (`dot2`).
    Helper,
}

/// What the formula of a field-valued entry is known to be, for exact arguments.
///
/// `Exact` is claimed only where the closed form is a known exact signed distance function;
/// anything less certain says less. The analysis pass refines these with its rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Exactness {
    /// The exact signed distance to its zero set.
    Exact,
    /// Exact outside the solid (`f > 0`), a distance bound inside.
    ExactOutside,
    /// Exact inside the solid (`f < 0`), a distance bound outside.
    ExactInside,
    /// A distance bound (1-Lipschitz, sign changes only across the surface), not exact.
    Bound,
    /// Not known to be a distance bound.
    NotABound,
    /// The entry is not a distance field (a transform or a helper).
    NotAField,
}

/// One library function.
#[derive(Clone, Copy, Debug)]
pub struct Entry {
    /// The name a program calls it by. Several entries may share a name when their
    /// parameter types differ (`sd_box` for `vec2` and `vec3`); calls pick by argument types.
    pub name: &'static str,
    pub kind: Kind,
    /// One line for the docs and for "did you mean" notes.
    pub doc: &'static str,
    /// Exactness of the formula when its field arguments are exact.
    pub exactness: Exactness,
    /// What the analysis may assume about a call (`crate::analysis` applies it; the rules
    /// are those of the precision calculus and are cited where they are applied).
    pub facts: EntryFacts,
    /// The definition: exactly one `fn` item in the sdf language, named `name`.
    pub source: &'static str,
}

/// The facts a library entry declares for the analysis.
///
/// An entry that declares nothing is analysed through its body with the generic rules (its
/// Lipschitz bound, ranges and affine structure). A declaration claims more, so each one is
/// backed by a proof in the precision calculus and checked by the sampling tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EntryFacts {
    /// Nothing beyond what the body gives under the generic rules.
    Generic,
    /// A primitive the analysis knows: while its non-point arguments are constant in the
    /// point and in the range the shape allows, it claims what [`Shape::claim`] says (for
    /// most shapes rule P0: exact, 1-Lipschitz with precision 1 everywhere), and its boxes
    /// are functions of those arguments.
    Primitive(Shape),
    /// An operator on distances with its own rule.
    Operator(OpRule),
    /// A point transform with its own stretch rule.
    Transform(WarpRule),
}

/// Primitives whose claims, boxes and validity conditions the analysis knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shape {
    /// `length(p) - r`, r >= 0.
    Ball,
    /// Half-extents b >= 0.
    Box,
    /// Half-extents b, rounding 0 <= r <= min(b).
    RoundBox,
    /// `t = (R, r)` with 0 <= r <= R.
    Torus,
    /// Radius r >= 0, unbounded along y.
    InfiniteCylinder,
    /// Half-height h >= 0, radius r >= 0.
    CappedCylinder,
    /// Segment a-b, radius r >= 0.
    Capsule,
    /// Height h >= 0, radius r >= 0.
    VerticalCapsule,
    /// `dot(p, n) + h` with |n| = 1.
    HalfSpace,
    /// The unsigned distance to the segment a-b.
    Segment,
    /// Corners p0, p1, p2 with a non-zero signed area.
    Triangle,
    /// Side 2r, r >= 0.
    EquilateralTriangle,
    /// Apothem r >= 0.
    Hexagon,
    /// Outer radius r > 0, inner corners at rf * r with 0 < rf <= 1.
    Star5,
    /// `sc` a nonzero vector with sc.x >= 0 whose direction is (sin t, cos t)
    /// (half-aperture t in [0, π]; the primitive normalises it), 0 <= rb <= the
    /// reach of the arc (ra, or ra sin t when t > π/2), so the inside is exact too.
    Arc,
    /// Half-diagonals b > 0.
    Rhombus,
    /// Half-extents b >= 0, e >= 0: a union of bars, exact outside only.
    BoxFrame,
    /// As [`Shape::Arc`], in 3D.
    CappedTorus,
    /// le >= 0, 0 <= r2 <= r1 (the reach of the stadium curve is r1).
    Link,
    /// `c = (sin t, cos t)` with both lanes > 0 (only their ratio is used), h > 0.
    Cone,
    /// r1, r2 >= 0 with |r1 - r2| < h.
    RoundCone,
    /// s >= 0.
    Octahedron,
    /// h > 0 (the base is the unit square).
    Pyramid,
    /// Apothem h.x >= 0, half-length h.y >= 0.
    HexPrism,
    /// Circumradius h.x >= 0, half-length h.y >= 0.
    TriPrism,
    /// Semi-axes r > 0: the sign is right (`f <= 0` exactly on the solid), nothing more.
    Ellipsoid,
}

/// What a known primitive's formula is, for arguments in the range its shape allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShapeClaim {
    /// The exact signed distance (rule P0): 1-Lipschitz, precision 1 on both sides.
    Exact,
    /// 1-Lipschitz and exact outside (rule P0 on that side); a distance bound inside with no
    /// precision claimed.
    ExactOutside,
    /// The sign only: `f <= 0` exactly on the solid, so its boxes hold; no Lipschitz bound
    /// and no precision are claimed.
    SignOnly,
}

impl Shape {
    /// What the analysis may claim for this shape (checked by the sampling tests).
    pub fn claim(self) -> ShapeClaim {
        match self {
            Shape::BoxFrame => ShapeClaim::ExactOutside,
            Shape::Ellipsoid => ShapeClaim::SignOnly,
            _ => ShapeClaim::Exact,
        }
    }
}

/// Operators whose facts do not follow from their bodies under the generic rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OpRule {
    /// `min(a, b)`: rules U1, M1, M2, T1.
    Union,
    /// `max(a, b)`: rules U2, M1, T1.
    Intersect,
    /// `max(a, -b)`: rules U2, M1, T1.
    Subtract,
    /// Quadratic smooth min (rule L9, B1): Lipschitz max(La, Lb) for constant k > 0.
    SmoothUnion,
    /// Quadratic smooth max (rule L9, B1).
    SmoothIntersect,
    /// Quadratic smooth max of a and -b (rule L9, B1).
    SmoothSubtract,
    /// `min(min(a, b), (a + b - k) / 2)`: the body's rules, and rule D10's chamfer for
    /// constant k >= 0.
    ChamferUnion,
    /// `max(max(a, b), (a + b + k) / 2)` (the body's rules, D10).
    ChamferIntersect,
    /// `max(max(a, -b), (a - b + k) / 2)` (the body's rules, D10).
    ChamferSubtract,
    /// The exact extrusion of an exact 2D field of `p.xy` (rule M6, exact form).
    Extrude,
}

/// Transforms whose stretch facts do not follow from their bodies under the generic rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WarpRule {
    /// A rotation by an angle constant in the point: an isometry and a bijection (rule P1).
    Rotation,
    /// `p / s` with s > 0 constant in the point: stretch 1/s both ways, a bijection (P2, M3).
    UniformScale,
    /// `p - clamp(p, -h, h)`: stretch 1, not injective (rule M7).
    Elongate,
    /// Twist about y at rate k: stretch (kR + sqrt(k²R² + 4)) / 2 (rule M8).
    Twist,
    /// Bend about z at rate k: stretch 1 + kR (rule M8b).
    Bend,
    /// Repetition (rule L10): not proven; Lipschitz unknown.
    Repeat,
    /// `vec2(length(p.xz) - o, p.y)`: stretch 1; exactness passes to a shape that stays
    /// off the axis (rule M5).
    Revolve,
}

/// The identity of a library entry: its index in [`entries`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EntryId(pub u32);

impl EntryId {
    /// The position in [`entries`].
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// The entry itself (`None` for an id no entry has).
    pub fn entry(self) -> Option<&'static Entry> {
        entries().nth(self.index())
    }
}

/// The entry with this id (`None` for an id no entry has).
pub fn entry(id: EntryId) -> Option<&'static Entry> {
    id.entry()
}

/// Every entry with its id, in [`entries`] order.
pub fn entry_ids() -> impl Iterator<Item = (EntryId, &'static Entry)> {
    entries().enumerate().map(|(i, e)| (EntryId(i as u32), e))
}

/// Every entry of the library, in a fixed order (their index is their identity, an
/// [`EntryId`]).
pub fn entries() -> impl Iterator<Item = &'static Entry> {
    prim3::ENTRIES
        .iter()
        .chain(prim2::ENTRIES)
        .chain(ops::ENTRIES)
        .chain(transforms::ENTRIES)
}

/// The standard library's source text: every entry's `source`, one per line block, in
/// [`entries`] order. Spans of library code point into this text ([`crate::span::FileId::STDLIB`]).
pub fn prelude_source() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        let mut s = String::new();
        for e in entries() {
            s.push_str(e.source);
            s.push('\n');
        }
        s
    })
}
