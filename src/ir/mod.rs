//! The scene IR: the single meaning of a program.
//!
//! A [`Scene`] holds the field as a [`Body`]: a [`Graph`] of typed, hash-consed nodes in an
//! arena, where every node's arguments come before it (so evaluating in index order is a
//! valid schedule) and every node keeps the source span it came from. User functions are
//! inlined by the time a graph is built; library functions stay visible as
//! [`Op::Call`] nodes into [`Scene::functions`], whose bodies are graphs of their own.
//!
//! The interpreter, the analysis and the shader lowering all read this IR and nothing
//! else. Facts about nodes live in side tables indexed by [`NodeId`], never in the nodes.

pub(crate) mod fold;
mod graph;
pub mod hash;
mod params;
pub mod value;
pub mod verify;
mod width;

pub use fold::const_value;
pub use graph::{Graph, MAX_NODES};
pub use params::ParamValues;
pub use width::FloatWidth;

use crate::span::{FileId, Span};

/// The type of a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Ty {
    F32,
    Vec2,
    Vec3,
    Vec4,
    Bool,
}

impl Ty {
    /// Number of components (1 for scalars and `bool`).
    pub fn width(self) -> usize {
        match self {
            Ty::F32 | Ty::Bool => 1,
            Ty::Vec2 => 2,
            Ty::Vec3 => 3,
            Ty::Vec4 => 4,
        }
    }

    pub fn is_vector(self) -> bool {
        matches!(self, Ty::Vec2 | Ty::Vec3 | Ty::Vec4)
    }

    /// `f32` or a vector.
    pub fn is_numeric(self) -> bool {
        self != Ty::Bool
    }

    /// The float type with `n` components (1 is `f32`).
    pub fn float(n: usize) -> Option<Ty> {
        Some(match n {
            1 => Ty::F32,
            2 => Ty::Vec2,
            3 => Ty::Vec3,
            4 => Ty::Vec4,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Ty::F32 => "f32",
            Ty::Vec2 => "vec2",
            Ty::Vec3 => "vec3",
            Ty::Vec4 => "vec4",
            Ty::Bool => "bool",
        }
    }
}

impl std::fmt::Display for Ty {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A node's index in its [`Graph`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

impl NodeId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A library function's index in [`Scene::functions`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FuncId(pub u32);

/// An `f64` compared and hashed by its bits, so constants can be hash-consed.
#[derive(Clone, Copy, Debug)]
pub struct F64(pub f64);

impl PartialEq for F64 {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_bits() == other.0.to_bits()
    }
}
impl Eq for F64 {}
impl std::hash::Hash for F64 {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.0.to_bits().hash(state)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

/// Built-in math functions, with GLSL semantics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MathFn {
    Abs,
    Sign,
    Floor,
    Ceil,
    Round,
    Trunc,
    Fract,
    Sqrt,
    InverseSqrt,
    Exp,
    Exp2,
    Log,
    Log2,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Radians,
    Degrees,
    Normalize,
    Length,
    Distance,
    Dot,
    Cross,
    Min,
    Max,
    Mod,
    Pow,
    Step,
    Atan2,
    Clamp,
    Mix,
    Smoothstep,
}

impl MathFn {
    /// Whether an output lane may depend on other input lanes than its own (`normalize`,
    /// `cross`, and the reductions to a scalar). Every other builtin works lane by lane,
    /// a scalar argument broadcast to every lane.
    pub fn mixes_lanes(self) -> bool {
        matches!(
            self,
            MathFn::Normalize | MathFn::Length | MathFn::Distance | MathFn::Dot | MathFn::Cross
        )
    }

    pub const ALL: &'static [MathFn] = &[
        MathFn::Abs,
        MathFn::Sign,
        MathFn::Floor,
        MathFn::Ceil,
        MathFn::Round,
        MathFn::Trunc,
        MathFn::Fract,
        MathFn::Sqrt,
        MathFn::InverseSqrt,
        MathFn::Exp,
        MathFn::Exp2,
        MathFn::Log,
        MathFn::Log2,
        MathFn::Sin,
        MathFn::Cos,
        MathFn::Tan,
        MathFn::Asin,
        MathFn::Acos,
        MathFn::Atan,
        MathFn::Radians,
        MathFn::Degrees,
        MathFn::Normalize,
        MathFn::Length,
        MathFn::Distance,
        MathFn::Dot,
        MathFn::Cross,
        MathFn::Min,
        MathFn::Max,
        MathFn::Mod,
        MathFn::Pow,
        MathFn::Step,
        MathFn::Atan2,
        MathFn::Clamp,
        MathFn::Mix,
        MathFn::Smoothstep,
    ];

    /// The name programs call it by.
    pub fn name(self) -> &'static str {
        match self {
            MathFn::Abs => "abs",
            MathFn::Sign => "sign",
            MathFn::Floor => "floor",
            MathFn::Ceil => "ceil",
            MathFn::Round => "round",
            MathFn::Trunc => "trunc",
            MathFn::Fract => "fract",
            MathFn::Sqrt => "sqrt",
            MathFn::InverseSqrt => "inversesqrt",
            MathFn::Exp => "exp",
            MathFn::Exp2 => "exp2",
            MathFn::Log => "log",
            MathFn::Log2 => "log2",
            MathFn::Sin => "sin",
            MathFn::Cos => "cos",
            MathFn::Tan => "tan",
            MathFn::Asin => "asin",
            MathFn::Acos => "acos",
            MathFn::Atan => "atan",
            MathFn::Radians => "radians",
            MathFn::Degrees => "degrees",
            MathFn::Normalize => "normalize",
            MathFn::Length => "length",
            MathFn::Distance => "distance",
            MathFn::Dot => "dot",
            MathFn::Cross => "cross",
            MathFn::Min => "min",
            MathFn::Max => "max",
            MathFn::Mod => "mod",
            MathFn::Pow => "pow",
            MathFn::Step => "step",
            MathFn::Atan2 => "atan2",
            MathFn::Clamp => "clamp",
            MathFn::Mix => "mix",
            MathFn::Smoothstep => "smoothstep",
        }
    }

    pub fn from_name(name: &str) -> Option<MathFn> {
        MathFn::ALL.iter().copied().find(|m| m.name() == name)
    }

    pub fn arity(self) -> usize {
        match self {
            MathFn::Distance
            | MathFn::Dot
            | MathFn::Cross
            | MathFn::Min
            | MathFn::Max
            | MathFn::Mod
            | MathFn::Pow
            | MathFn::Step
            | MathFn::Atan2 => 2,
            MathFn::Clamp | MathFn::Mix | MathFn::Smoothstep => 3,
            _ => 1,
        }
    }
}

/// Which components a swizzle picks, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Swizzle {
    pub len: u8,
    pub lanes: [u8; 4],
}

impl Swizzle {
    pub fn lanes(&self) -> &[u8] {
        &self.lanes[..self.len as usize]
    }
}

/// An operation. Its arguments are earlier nodes of the same graph.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Op {
    /// An `f32` constant (kept in f64; consumers round it once to their precision).
    Const(F64),
    Bool(bool),
    /// The body's `i`-th argument (the scene's point is argument 0).
    Arg(u32),
    /// A uniform: index into [`Scene::params`].
    Param(u32),
    Neg(NodeId),
    Not(NodeId),
    Binary(BinaryOp, NodeId, NodeId),
    Math(MathFn, Box<[NodeId]>),
    /// A vector built from scalars and vectors whose widths add up to the result's.
    Compose(Box<[NodeId]>),
    Swizzle(NodeId, Swizzle),
    /// `select(cond, if_true, if_false)`.
    Select(NodeId, NodeId, NodeId),
    /// A library function call.
    Call(FuncId, Box<[NodeId]>),
}

impl Op {
    /// The nodes this operation reads.
    pub fn args(&self) -> Vec<NodeId> {
        match self {
            Op::Const(_) | Op::Bool(_) | Op::Arg(_) | Op::Param(_) => Vec::new(),
            Op::Neg(a) | Op::Not(a) | Op::Swizzle(a, _) => vec![*a],
            Op::Binary(_, a, b) => vec![*a, *b],
            Op::Select(c, a, b) => vec![*c, *a, *b],
            Op::Math(_, args) | Op::Compose(args) | Op::Call(_, args) => args.to_vec(),
        }
    }

    /// Calls `f` on each node this operation reads, in [`Op::args`] order, without
    /// collecting them.
    pub fn each_arg(&self, mut f: impl FnMut(NodeId)) {
        match self {
            Op::Const(_) | Op::Bool(_) | Op::Arg(_) | Op::Param(_) => {}
            Op::Neg(a) | Op::Not(a) | Op::Swizzle(a, _) => f(*a),
            Op::Binary(_, a, b) => {
                f(*a);
                f(*b);
            }
            Op::Select(c, a, b) => {
                f(*c);
                f(*a);
                f(*b);
            }
            Op::Math(_, args) | Op::Compose(args) | Op::Call(_, args) => {
                args.iter().copied().for_each(f)
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Node {
    pub op: Op,
    pub ty: Ty,
}

/// A graph with its arguments and result: the scene field, the color function, or a
/// library function.
#[derive(Clone, Debug)]
pub struct Body {
    pub graph: Graph,
    pub args: Vec<(String, Ty)>,
    pub ret: Ty,
    pub result: NodeId,
}

/// A library function used by the scene.
#[derive(Clone, Debug)]
pub struct Function {
    /// The library entry it is.
    pub entry: crate::stdlib::EntryId,
    pub name: &'static str,
    pub body: Body,
}

/// A `param`: a uniform with its default and optional range.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    pub name: String,
    pub ty: Ty,
    /// Components of the default (unused ones are 0).
    pub default: [f64; 4],
    /// `in [lo, hi]`, applying to every component.
    pub range: Option<(f64, f64)>,
    pub span: Span,
}

/// An axis-aligned box; 2D scenes leave `z` at 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    /// Vertical field of view in degrees.
    pub fov: f64,
}

/// A checked, lowered program.
#[derive(Clone, Debug)]
pub struct Scene {
    pub file: FileId,
    /// 2 or 3.
    pub dim: usize,
    /// `scene(p) -> f32`.
    pub field: Body,
    /// `color(p, n) -> vec3`, if the program has one.
    pub color: Option<Body>,
    /// Library functions, each after every function it calls.
    pub functions: Vec<Function>,
    pub params: Vec<ParamInfo>,
    pub bounds: Option<Aabb>,
    pub camera: Option<Camera>,
}

impl Scene {
    pub fn function(&self, id: FuncId) -> &Function {
        &self.functions[id.0 as usize]
    }

    /// The point type of the scene (`vec2` or `vec3`).
    pub fn point_ty(&self) -> Ty {
        if self.dim == 2 {
            Ty::Vec2
        } else {
            Ty::Vec3
        }
    }

    /// Default values of every parameter, in order.
    pub fn default_params(&self) -> Vec<[f64; 4]> {
        self.params.iter().map(|p| p.default).collect()
    }
}
