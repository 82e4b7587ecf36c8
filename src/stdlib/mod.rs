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
    /// The definition: exactly one `fn` item in the sdf language, named `name`.
    pub source: &'static str,
}

/// Every entry of the library, in a fixed order (their index is their identity).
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
