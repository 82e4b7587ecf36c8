//! Name resolution, type checking and lowering to the scene IR, in one walk.
//!
//! [`lower_file`] takes a parsed file and returns a [`Scene`] or the diagnostics that stop
//! one. Checking and lowering share a walk so they cannot disagree: every expression is
//! typed as its IR node is built, and the node's type is the expression's type. User
//! functions are inlined at each call (memoised per distinct argument nodes, so repeated
//! calls cost nothing); a function no scene path reaches is still checked once, against
//! arguments of its declared types. Diagnostics are deduplicated, so an error inside a
//! function called ten times is reported once.
//!
//! Library functions are parsed from [`crate::stdlib::prelude_source`] once per process and
//! lowered into [`ir::Function`]s on first use, so they appear in the IR as calls.
//!
//! Limits: [`MAX_INLINE_DEPTH`] nested user calls, [`ir::MAX_NODES`] nodes per graph.
//!
//! The walk is one type, `Lower`, whose methods live by job: this file holds the entry
//! points and the walk's state; `library.rs` the standard library parsed once; `items.rs`
//! the top-level items; `block.rs` blocks and statements; `expr.rs` expressions; `call.rs`
//! calls (built-in, library, user functions inlined); `messages.rs` the wording several
//! diagnostics share; `builtins.rs` the typing rules of operators and builtins;
//! `suggest.rs` "did you mean" and shader-language habits.

mod block;
mod builtins;
mod call;
mod expr;
mod items;
mod library;
mod messages;
mod suggest;

use std::collections::HashMap;
use std::sync::OnceLock;

use crate::diagnostic::Diagnostic;
use crate::ir::hash::{FastMap, FastSet};
use crate::ir::{self, BinaryOp, Body, FuncId, Graph, MathFn, Node, NodeId, Op, Scene, Ty, F64};
use crate::span::{FileId, Span};
use crate::stdlib::{self, EntryId};
use crate::syntax::ast::{self, Expr, ExprKind, Item, Stmt};

pub use builtins::{binary_result, math_result, math_signature};
pub use library::check_stdlib;

use block::{ends_in_else, BlockMode};
use library::{prelude, Prelude};
use messages::{binary_symbol, fmt_lanes, mismatch, reserved, signature};

/// The deepest chain of user function calls inside one another.
pub const MAX_INLINE_DEPTH: usize = 64;

/// The most user function calls one program may expand to.
pub const MAX_INLINE_CALLS: usize = 200_000;

/// Checks and lowers one parsed file.
pub fn lower_file(file: FileId, tree: &ast::File) -> Result<Scene, Vec<Diagnostic>> {
    let prelude = match prelude() {
        Ok(p) => p,
        Err(diags) => return Err(diags.clone()),
    };
    let mut cx = Lower::new(file, prelude);
    let scene = cx.program(tree);
    let mut diags = cx.diags;
    diags.sort_by_key(|d| d.span().map(|s| (s.file != file, s.start, s.end)));
    match scene {
        Some(scene) if !diags.iter().any(Diagnostic::is_error) => {
            // What every back end assumes, checked once where the IR is made (debug builds
            // and tests; the check is linear, but a release build trusts the lowering).
            if cfg!(debug_assertions) {
                if let Err(e) = ir::verify::verify(&scene) {
                    return Err(vec![Diagnostic::bug(e.to_string())]);
                }
            }
            Ok(scene)
        }
        _ => Err(diags),
    }
}

/// One expression lowered on its own, by [`lower_expression`].
#[derive(Clone, Debug)]
pub struct Expression {
    /// A body without arguments; its `ret` is the expression's type.
    pub body: Body,
    /// The library functions the body calls, as in [`Scene::functions`].
    pub functions: Vec<ir::Function>,
    /// Every param of the file, as in [`Scene::params`].
    pub params: Vec<ir::ParamInfo>,
}

/// Checks and lowers one expression in the scope of a file's top-level items (for the REPL).
///
/// The expression sees the file's functions, constants and params but no point. The file's
/// params are checked; its entry points, functions, `bounds` and `camera` are not (lower the
/// file with [`lower_file`] for that).
pub fn lower_expression(
    file: FileId,
    tree: &ast::File,
    expr: &Expr,
) -> Result<Expression, Vec<Diagnostic>> {
    let prelude = match prelude() {
        Ok(p) => p,
        Err(diags) => return Err(diags.clone()),
    };
    let mut cx = Lower::new(file, prelude);
    cx.declare(tree);
    let body = cx.expression_body(expr);
    let mut diags = cx.diags;
    diags.sort_by_key(|d| d.span().map(|s| (s.file != file, s.start, s.end)));
    match body {
        Some(body) if !diags.iter().any(Diagnostic::is_error) => Ok(Expression {
            body,
            functions: cx.functions,
            params: cx.params,
        }),
        _ => Err(diags),
    }
}

// ---------------------------------------------------------------------------------------
// The walk.

/// Marks an expression whose error has been reported; callers stop without cascading.
#[derive(Clone, Copy, Debug)]
struct Poisoned;

type Lowered = Result<NodeId, Poisoned>;

#[derive(Clone, Copy, Debug)]
enum Binding {
    Node(NodeId),
    Poisoned,
}

/// One local scope: its bindings in order, and the latest binding of each name, so a
/// lookup costs the same in a block of ten `let`s as in one of a hundred thousand.
#[derive(Debug, Default)]
struct Scope<'a> {
    /// Every binding in order (a name bound twice appears twice), for suggestions.
    order: Vec<&'a str>,
    latest: FastMap<&'a str, Binding>,
}

impl<'a> Scope<'a> {
    fn bind(&mut self, name: &'a str, binding: Binding) {
        self.order.push(name);
        self.latest.insert(name, binding);
    }

    fn get(&self, name: &str) -> Option<Binding> {
        self.latest.get(name).copied()
    }

    fn names(&self) -> impl Iterator<Item = &'a str> + '_ {
        self.order.iter().copied()
    }
}

/// The entry points and singleton items of a file, found by `Lower::declare`.
struct Entries<'a> {
    scene: Option<&'a ast::FnDecl>,
    color: Option<&'a ast::FnDecl>,
    bounds: Option<&'a ast::BoundsDecl>,
    camera: Option<&'a ast::CameraDecl>,
}

#[derive(Clone, Copy)]
enum Global<'a> {
    Fn(&'a ast::FnDecl),
    Param(usize, &'a ast::ParamDecl),
    Const(&'a ast::ConstDecl),
}

impl Global<'_> {
    fn span(&self) -> Span {
        match self {
            Global::Fn(f) => f.name.span,
            Global::Param(_, p) => p.name.span,
            Global::Const(c) => c.name.span,
        }
    }
}

struct Lower<'a> {
    file: FileId,
    prelude: &'static Prelude,
    globals: FastMap<&'a str, Global<'a>>,
    graph: Graph,
    /// Local scopes of the function being lowered, innermost last.
    scopes: Vec<Scope<'a>>,
    /// Whether the code being lowered is library code (sees no user globals).
    in_stdlib: bool,
    /// User functions being inlined, outermost first, with their call spans.
    inline_stack: Vec<(&'a str, Span)>,
    inline_memo: FastMap<(*const ast::FnDecl, Vec<NodeId>), NodeId>,
    used_fns: FastSet<*const ast::FnDecl>,
    functions: Vec<ir::Function>,
    func_of_entry: FastMap<EntryId, FuncId>,
    entries_in_progress: FastSet<EntryId>,
    const_values: FastMap<*const ast::ConstDecl, Option<([f64; 4], Ty)>>,
    params: Vec<ir::ParamInfo>,
    too_large: bool,
    /// User function calls lowered so far (memoised ones included), to bound the work.
    inline_calls: usize,
    diags: Vec<Diagnostic>,
    seen: FastSet<(Option<Span>, &'static str, String)>,
}

fn node(op: Op, ty: Ty) -> Node {
    Node { op, ty }
}

impl<'a> Lower<'a> {
    fn new(file: FileId, prelude: &'static Prelude) -> Lower<'a> {
        Lower {
            file,
            prelude,
            globals: FastMap::default(),
            graph: Graph::new(),
            scopes: Vec::new(),
            in_stdlib: false,
            inline_stack: Vec::new(),
            inline_memo: FastMap::default(),
            used_fns: FastSet::default(),
            functions: Vec::new(),
            func_of_entry: FastMap::default(),
            entries_in_progress: FastSet::default(),
            const_values: FastMap::default(),
            params: Vec::new(),
            too_large: false,
            inline_calls: 0,
            diags: Vec::new(),
            seen: FastSet::default(),
        }
    }

    fn report(&mut self, d: Diagnostic) {
        let d = if self.in_stdlib && d.severity == crate::diagnostic::Severity::Error {
            Diagnostic {
                severity: crate::diagnostic::Severity::Bug,
                ..d
            }
        } else {
            d
        };
        if self.seen.insert((d.span(), d.code, d.message.clone())) {
            self.diags.push(d);
        }
    }

    fn add(&mut self, op: Op, ty: Ty, span: Span) -> Lowered {
        if self.graph.len() >= ir::MAX_NODES {
            if !self.too_large {
                self.too_large = true;
                self.report(
                    Diagnostic::error("E0207", "the scene is too large after inlining")
                        .at(span, "the limit was reached here")
                        .note(format!(
                            "a scene may have at most {} IR nodes; functions called with many different arguments multiply",
                            ir::MAX_NODES
                        )),
                );
            }
            return Err(Poisoned);
        }
        Ok(self.graph.add(node(op, ty), span))
    }

    fn ty(&self, id: NodeId) -> Ty {
        self.graph.node(id).ty
    }
}

fn ty_of(t: ast::TypeName) -> Ty {
    match t {
        ast::TypeName::F32 => Ty::F32,
        ast::TypeName::Vec2 => Ty::Vec2,
        ast::TypeName::Vec3 => Ty::Vec3,
        ast::TypeName::Vec4 => Ty::Vec4,
        ast::TypeName::Bool => Ty::Bool,
    }
}

fn binary_op(op: ast::BinOp) -> BinaryOp {
    match op {
        ast::BinOp::Add => BinaryOp::Add,
        ast::BinOp::Sub => BinaryOp::Sub,
        ast::BinOp::Mul => BinaryOp::Mul,
        ast::BinOp::Div => BinaryOp::Div,
        ast::BinOp::Lt => BinaryOp::Lt,
        ast::BinOp::Le => BinaryOp::Le,
        ast::BinOp::Gt => BinaryOp::Gt,
        ast::BinOp::Ge => BinaryOp::Ge,
        ast::BinOp::Eq => BinaryOp::Eq,
        ast::BinOp::Ne => BinaryOp::Ne,
        ast::BinOp::And => BinaryOp::And,
        ast::BinOp::Or => BinaryOp::Or,
    }
}
