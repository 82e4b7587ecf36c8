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

mod builtins;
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
// The standard library, parsed once.

struct Prelude {
    /// One declaration per library entry, in `stdlib::entries` order.
    decls: Vec<ast::FnDecl>,
    by_name: HashMap<&'static str, Vec<EntryId>>,
}

impl Prelude {
    /// The declaration of a library entry (every id names one: the table is checked
    /// against `stdlib::entries` when it is built).
    fn decl(&self, id: EntryId) -> &ast::FnDecl {
        &self.decls[id.index()]
    }
}

fn prelude() -> Result<&'static Prelude, &'static Vec<Diagnostic>> {
    static PRELUDE: OnceLock<Result<Prelude, Vec<Diagnostic>>> = OnceLock::new();
    PRELUDE
        .get_or_init(|| {
            let (tree, diags) = crate::syntax::parse(FileId::STDLIB, stdlib::prelude_source());
            if !diags.is_empty() {
                return Err(diags
                    .into_iter()
                    .map(|d| Diagnostic {
                        severity: crate::diagnostic::Severity::Bug,
                        ..d
                    })
                    .collect());
            }
            let entries: Vec<&stdlib::Entry> = stdlib::entries().collect();
            let mut decls = Vec::new();
            for item in tree.items {
                match item {
                    Item::Fn(f) => decls.push(f),
                    _ => {
                        return Err(vec![Diagnostic::bug(
                            "the standard library holds an item that is not a `fn`",
                        )])
                    }
                }
            }
            if decls.len() != entries.len()
                || decls
                    .iter()
                    .zip(&entries)
                    .any(|(d, e)| d.name.name != e.name)
            {
                return Err(vec![Diagnostic::bug(
                    "standard library entries and their sources do not match",
                )]);
            }
            let mut by_name: HashMap<&'static str, Vec<EntryId>> = HashMap::new();
            for (id, e) in stdlib::entry_ids() {
                by_name.entry(e.name).or_default().push(id);
            }
            Ok(Prelude { decls, by_name })
        })
        .as_ref()
}

/// Checks the whole standard library (every entry lowers without a diagnostic).
pub fn check_stdlib() -> Vec<Diagnostic> {
    let prelude = match prelude() {
        Ok(p) => p,
        Err(d) => return d.clone(),
    };
    let mut cx = Lower::new(FileId::STDLIB, prelude);
    for i in 0..prelude.decls.len() {
        cx.library_function(EntryId(i as u32), Span::new(FileId::STDLIB, 0, 0));
    }
    cx.diags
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

    // -- items --------------------------------------------------------------------------

    fn program(&mut self, tree: &'a ast::File) -> Option<Scene> {
        let Entries {
            scene: scene_decl,
            color: color_decl,
            bounds,
            camera,
        } = self.declare(tree);
        let scene_decl = match scene_decl {
            Some(s) => s,
            None => {
                let d = Diagnostic::error("E0202", "the program has no `scene`")
                    .at(
                        Span::new(self.file, 0, 0),
                        "expected `scene(p: vec3) -> f32 { ... }` somewhere in this file",
                    )
                    .note("every program needs an entry point, e.g. `scene(p: vec3) -> f32 { return sd_sphere(p, 1.0); }`");
                self.report(d);
                // Still check the functions.
                self.check_unused_fns(tree);
                return None;
            }
        };
        let dim = self.scene_signature(scene_decl);
        let field = dim.and_then(|dim| {
            let point = if dim == 2 { Ty::Vec2 } else { Ty::Vec3 };
            self.entry_body(scene_decl, &[point], Ty::F32)
        });
        let color = color_decl.and_then(|c| {
            if dim == Some(2) {
                let d = Diagnostic::error("E0204", "a 2D scene has no `color` function")
                    .at(c.name.span, "remove it, or make the scene 3D");
                self.report(d);
                return None;
            }
            self.entry_signature(
                c,
                &[Ty::Vec3, Ty::Vec3],
                Ty::Vec3,
                "color(p: vec3, n: vec3) -> vec3",
            )
            .then(|| self.entry_body(c, &[Ty::Vec3, Ty::Vec3], Ty::Vec3))
            .flatten()
        });
        self.check_unused_fns(tree);
        let dim = dim?;
        let bounds = bounds.and_then(|b| self.bounds(b, dim));
        let camera = camera.and_then(|c| self.camera(c, dim));
        let field = field?;
        if color_decl.is_some() && color.is_none() {
            return None;
        }
        Some(Scene {
            file: self.file,
            dim,
            field,
            color,
            functions: std::mem::take(&mut self.functions),
            params: std::mem::take(&mut self.params),
            bounds,
            camera,
        })
    }

    /// Registers the file's top-level names and lowers its params; returns the entries.
    fn declare(&mut self, tree: &'a ast::File) -> Entries<'a> {
        let mut scene_decl: Option<&'a ast::FnDecl> = None;
        let mut color_decl: Option<&'a ast::FnDecl> = None;
        let mut bounds: Option<&'a ast::BoundsDecl> = None;
        let mut camera: Option<&'a ast::CameraDecl> = None;
        let mut param_decls = Vec::new();
        for item in &tree.items {
            let (name, global) = match item {
                Item::Fn(f) => (&f.name, Global::Fn(f)),
                Item::Param(p) => {
                    param_decls.push(p);
                    (&p.name, Global::Param(param_decls.len() - 1, p))
                }
                Item::Const(c) => (&c.name, Global::Const(c)),
                Item::Entry(kind, f) => {
                    let slot = match kind {
                        ast::EntryKind::Scene => &mut scene_decl,
                        ast::EntryKind::Color => &mut color_decl,
                        ast::EntryKind::Unknown => continue,
                    };
                    if let Some(prev) = slot {
                        let d = Diagnostic::error(
                            "E0203",
                            format!("the program defines `{}` twice", f.name.name),
                        )
                        .at(f.name.span, "second definition")
                        .with(prev.name.span, "first defined here");
                        self.report(d);
                    } else {
                        *slot = Some(f);
                    }
                    continue;
                }
                Item::Bounds(b) => {
                    if let Some(prev) = bounds {
                        let d = Diagnostic::error("E0203", "the program has two `bounds`")
                            .at(b.span, "second `bounds`")
                            .with(prev.span, "first here");
                        self.report(d);
                    }
                    bounds = Some(b);
                    continue;
                }
                Item::Camera(c) => {
                    if let Some(prev) = camera {
                        let d = Diagnostic::error("E0203", "the program has two `camera`s")
                            .at(c.span, "second `camera`")
                            .with(prev.span, "first here");
                        self.report(d);
                    }
                    camera = Some(c);
                    continue;
                }
                Item::Error(_) => continue,
            };
            // Functions and values have separate names: only a function can clash with a
            // builtin or library function (`fn length`); a param or const may be called
            // `box`, `f32` or `length`.
            let is_fn = matches!(global, Global::Fn(_));
            if let Some(reason) = reserved(self.prelude, &name.name).filter(|_| is_fn) {
                let d = Diagnostic::error(
                    "E0201",
                    format!("`{}` is {reason} and cannot be redefined", name.name),
                )
                .at(name.span, "choose another name");
                self.report(d);
                continue;
            }
            if let Some(prev) = self.globals.get(name.name.as_str()) {
                let d = Diagnostic::error(
                    "E0200",
                    format!("`{}` is defined more than once", name.name),
                )
                .at(name.span, "redefined here")
                .with(prev.span(), "first defined here");
                self.report(d);
                continue;
            }
            self.globals.insert(name.name.as_str(), global);
        }

        for (i, p) in param_decls.iter().enumerate() {
            let info = self.param(p);
            debug_assert_eq!(i, self.params.len());
            self.params.push(info);
        }
        Entries {
            scene: scene_decl,
            color: color_decl,
            bounds,
            camera,
        }
    }

    /// Lowers one expression into a body of its own, with no arguments (for the REPL).
    fn expression_body(&mut self, e: &'a Expr) -> Option<Body> {
        let saved_graph = std::mem::take(&mut self.graph);
        let saved_memo = std::mem::take(&mut self.inline_memo);
        let result = self.expr(e);
        self.inline_memo = saved_memo;
        let graph = std::mem::replace(&mut self.graph, saved_graph);
        let result = result.ok()?;
        let ret = graph.node(result).ty;
        let (graph, result) = graph.compact(result);
        self.check_constants(&graph);
        Some(Body {
            graph,
            args: Vec::new(),
            ret,
            result,
        })
    }

    /// Reports every live operation on constants that folding left alone because its
    /// value is not finite in f32 (`1e30 * 1e30`, `sqrt(-1.0)`): no shader can hold it, and
    /// no fact may rely on it. Dead branches were dropped by compaction, so only values the
    /// program can reach are reported; each at the innermost operation.
    fn check_constants(&mut self, g: &ir::Graph) {
        for (id, node) in g.nodes() {
            if matches!(node.op, Op::Const(_) | Op::Bool(_) | Op::Compose(_)) {
                continue;
            }
            let Some(v) = ir::fold::evaluate(g, node) else {
                continue;
            };
            let w = node.ty.width();
            if v[..w].iter().all(|x| x.is_finite()) {
                continue;
            }
            let what = if v[..w].iter().any(|x| x.is_nan()) {
                "is not a number"
            } else {
                "is infinite"
            };
            let d = Diagnostic::error(
                "E0406",
                format!("this constant expression {what} in `f32`"),
            )
            .at(g.span(id), format!("evaluates to {}", fmt_lanes(&v[..w])))
            .note("numbers are f32: every value must stay within ±3.4028235e38 and inside each function's domain");
            self.report(d);
        }
    }

    fn check_unused_fns(&mut self, tree: &'a ast::File) {
        for item in &tree.items {
            if let Item::Fn(f) = item {
                let registered = matches!(
                    self.globals.get(f.name.name.as_str()),
                    Some(Global::Fn(g)) if std::ptr::eq(*g, f)
                );
                if registered && !self.used_fns.contains(&(f as *const _)) {
                    let arg_tys: Option<Vec<Ty>> =
                        f.params.iter().map(|(_, t)| t.ty.map(ty_of)).collect();
                    match arg_tys {
                        Some(tys) => {
                            let _ = self.standalone_body(f, &tys, None);
                        }
                        None => {
                            for (_, t) in &f.params {
                                self.type_ref(t);
                            }
                        }
                    }
                }
            }
        }
    }

    fn scene_signature(&mut self, f: &'a ast::FnDecl) -> Option<usize> {
        let ok_ret = f.ret.ty == Some(ast::TypeName::F32);
        let dim = match f.params.as_slice() {
            [(_, t)] if t.ty == Some(ast::TypeName::Vec3) => Some(3),
            [(_, t)] if t.ty == Some(ast::TypeName::Vec2) => Some(2),
            _ => None,
        };
        if dim.is_none() || !ok_ret {
            let d = Diagnostic::error("E0204", "`scene` has the wrong signature").at(
                f.span,
                "expected `scene(p: vec3) -> f32` or `scene(p: vec2) -> f32`",
            );
            self.report(d);
            return None;
        }
        dim
    }

    fn entry_signature(
        &mut self,
        f: &'a ast::FnDecl,
        args: &[Ty],
        ret: Ty,
        expected: &str,
    ) -> bool {
        let ok = f.params.len() == args.len()
            && f.params
                .iter()
                .zip(args)
                .all(|((_, t), a)| t.ty.map(ty_of) == Some(*a))
            && f.ret.ty.map(ty_of) == Some(ret);
        if !ok {
            let d = Diagnostic::error(
                "E0204",
                format!("`{}` has the wrong signature", f.name.name),
            )
            .at(f.span, format!("expected `{expected}`"));
            self.report(d);
        }
        ok
    }

    /// Lowers an entry point (`scene`, `color`) into a body of its own.
    fn entry_body(&mut self, f: &'a ast::FnDecl, args: &[Ty], ret: Ty) -> Option<Body> {
        self.standalone_body(f, args, Some(ret))
    }

    /// Lowers a function's body into a fresh graph whose arguments are `Arg` nodes.
    fn standalone_body(
        &mut self,
        f: &'a ast::FnDecl,
        args: &[Ty],
        ret: Option<Ty>,
    ) -> Option<Body> {
        let saved_graph = std::mem::take(&mut self.graph);
        let saved_memo = std::mem::take(&mut self.inline_memo);
        let saved_scopes = std::mem::take(&mut self.scopes);
        let mut scope = Scope::default();
        let mut arg_list = Vec::new();
        for (i, ((name, _), &ty)) in f.params.iter().zip(args).enumerate() {
            let id = self.graph.insert(node(Op::Arg(i as u32), ty), name.span);
            scope.bind(name.name.as_str(), Binding::Node(id));
            arg_list.push((name.name.clone(), ty));
        }
        self.scopes.push(scope);
        let declared = self.type_ref(&f.ret);
        let result = self.fn_block(&f.body, declared);
        self.scopes = saved_scopes;
        self.inline_memo = saved_memo;
        let graph = std::mem::replace(&mut self.graph, saved_graph);
        let result = result.ok()?;
        let ret = ret.or(declared)?;
        let (graph, result) = graph.compact(result);
        self.check_constants(&graph);
        Some(Body {
            graph,
            args: arg_list,
            ret,
            result,
        })
    }

    fn param(&mut self, p: &'a ast::ParamDecl) -> ir::ParamInfo {
        let mut info = ir::ParamInfo {
            name: p.name.name.clone(),
            ty: Ty::F32,
            default: [0.0; 4],
            range: None,
            span: p.span,
        };
        let Some(ty) = self.type_ref(&p.ty) else {
            return info;
        };
        info.ty = ty;
        if ty == Ty::Bool {
            let d = Diagnostic::error("E0102", "a `param` must be `f32` or a vector")
                .at(p.ty.span, "`bool` uniforms are not supported");
            self.report(d);
            return info;
        }
        if let Some((v, t)) = self.constant(&p.default, "a `param` default") {
            if t != ty {
                let d = mismatch(ty, t, p.default.span);
                self.report(d);
            } else {
                info.default = v;
            }
        }
        if let Some((lo, hi)) = &p.range {
            let lo_v = self.constant(lo, "a `param` range");
            let hi_v = self.constant(hi, "a `param` range");
            if let (Some((lo_v, lt)), Some((hi_v, ht))) = (lo_v, hi_v) {
                for (t, e) in [(lt, lo), (ht, hi)] {
                    if t != Ty::F32 {
                        let d = mismatch(Ty::F32, t, e.span)
                            .note("a range's bounds are `f32` and apply to every component");
                        self.report(d);
                        return info;
                    }
                }
                let (lo_v, hi_v) = (lo_v[0], hi_v[0]);
                if lo_v > hi_v {
                    let d = Diagnostic::error("E0402", "the range is empty").at(
                        lo.span.to(hi.span),
                        format!("{lo_v} is greater than {hi_v}"),
                    );
                    self.report(d);
                    return info;
                }
                info.range = Some((lo_v, hi_v));
                for &x in &info.default[..ty.width()] {
                    if x < lo_v || x > hi_v {
                        let d = Diagnostic::error("E0402", "the default lies outside the range")
                            .at(p.default.span, format!("{x} is not in [{lo_v}, {hi_v}]"))
                            .with(lo.span.to(hi.span), "the range");
                        self.report(d);
                        break;
                    }
                }
            }
        }
        info
    }

    fn bounds(&mut self, b: &'a ast::BoundsDecl, dim: usize) -> Option<ir::Aabb> {
        if b.shape.name != "box" {
            let d = Diagnostic::error("E0403", format!("unknown bounds shape `{}`", b.shape.name))
                .at(b.shape.span, "expected `box(min, max)`");
            self.report(d);
            return None;
        }
        let point = if dim == 2 { Ty::Vec2 } else { Ty::Vec3 };
        if b.args.len() != 2 {
            let d = Diagnostic::error(
                "E0103",
                format!("`box` takes 2 arguments, found {}", b.args.len()),
            )
            .at(
                b.span,
                format!("expected `box(min: {point}, max: {point})`"),
            );
            self.report(d);
            return None;
        }
        let lo = self.constant(&b.args[0], "`bounds`");
        let hi = self.constant(&b.args[1], "`bounds`");
        let ((lo, lt), (hi, ht)) = (lo?, hi?);
        for (t, e) in [(lt, &b.args[0]), (ht, &b.args[1])] {
            if t != point {
                let d = mismatch(point, t, e.span);
                self.report(d);
                return None;
            }
        }
        if (0..dim).any(|i| lo[i] >= hi[i]) {
            let d = Diagnostic::error("E0403", "the bounds box is empty").at(
                b.span,
                "every component of `min` must be less than that of `max`",
            );
            self.report(d);
            return None;
        }
        Some(ir::Aabb {
            min: [lo[0], lo[1], lo[2]],
            max: [hi[0], hi[1], hi[2]],
        })
    }

    fn camera(&mut self, c: &'a ast::CameraDecl, dim: usize) -> Option<ir::Camera> {
        if dim != 3 {
            let d = Diagnostic::error("E0404", "a 2D scene has no camera").at(c.span, "remove it");
            self.report(d);
            return None;
        }
        let mut cam = ir::Camera {
            eye: [0.0, 0.0, 5.0],
            target: [0.0; 3],
            fov: 45.0,
        };
        let mut ok = true;
        let mut seen: Vec<&ast::Ident> = Vec::new();
        for (name, value) in &c.fields {
            if let Some(prev) = seen.iter().find(|p| p.name == name.name) {
                let d =
                    Diagnostic::error("E0404", format!("the camera sets `{}` twice", name.name))
                        .at(name.span, "set again here")
                        .with(prev.span, "first set here");
                self.report(d);
                ok = false;
                continue;
            }
            seen.push(name);
            let want = match name.name.as_str() {
                "eye" | "target" => Ty::Vec3,
                "fov" => Ty::F32,
                other => {
                    let mut d =
                        Diagnostic::error("E0404", format!("unknown camera field `{other}`"))
                            .at(name.span, "expected `eye`, `target` or `fov`");
                    if let Some(s) = suggest::closest(other, ["eye", "target", "fov"]) {
                        d = d.note(format!("did you mean `{s}`?"));
                    }
                    self.report(d);
                    ok = false;
                    continue;
                }
            };
            let Some((v, t)) = self.constant(value, "a camera field") else {
                ok = false;
                continue;
            };
            if t != want {
                let d = mismatch(want, t, value.span);
                self.report(d);
                ok = false;
                continue;
            }
            match name.name.as_str() {
                "eye" => cam.eye = [v[0], v[1], v[2]],
                "target" => cam.target = [v[0], v[1], v[2]],
                _ => {
                    if !(1.0..=179.0).contains(&v[0]) {
                        let d = Diagnostic::error(
                            "E0404",
                            "the field of view must lie in [1, 179] degrees",
                        )
                        .at(value.span, format!("found {}", v[0]));
                        self.report(d);
                        ok = false;
                    }
                    cam.fov = v[0];
                }
            }
        }
        if ok && cam.eye == cam.target {
            let d = Diagnostic::error("E0404", "the camera's eye and target coincide")
                .at(c.span, "the view direction is undefined");
            self.report(d);
            ok = false;
        }
        ok.then_some(cam)
    }

    /// Lowers an expression that must be a compile-time constant, in a scratch graph.
    fn constant(&mut self, e: &'a Expr, what: &str) -> Option<([f64; 4], Ty)> {
        let saved_graph = std::mem::take(&mut self.graph);
        let saved_memo = std::mem::take(&mut self.inline_memo);
        let saved_scopes = std::mem::take(&mut self.scopes);
        let result = self.expr(e);
        let value = result.ok().and_then(|id| {
            let v = ir::const_value(&self.graph, id);
            if v.is_none() {
                let mut d = Diagnostic::error("E0400", format!("{what} must be a constant"))
                    .at(e.span, "this is not known at compile time");
                if let Some(why) = self.dependency_note(id) {
                    d = d.note(why);
                }
                self.report(d);
            }
            v
        });
        self.scopes = saved_scopes;
        self.inline_memo = saved_memo;
        self.graph = saved_graph;
        value
    }

    fn dependency_note(&self, id: NodeId) -> Option<String> {
        let live = self.graph.live(id);
        for (n, node) in self.graph.nodes() {
            if !live[n.index()] {
                continue;
            }
            match node.op {
                Op::Param(i) => {
                    let name = self
                        .params
                        .get(i as usize)
                        .map(|p| p.name.as_str())
                        .unwrap_or("?");
                    return Some(format!(
                        "it depends on the parameter `{name}`, which is a uniform"
                    ));
                }
                Op::Arg(_) => return Some("it depends on a function argument".into()),
                _ => {}
            }
        }
        None
    }

    // -- library functions --------------------------------------------------------------

    fn library_function(&mut self, entry: EntryId, call_span: Span) -> Option<FuncId> {
        if let Some(&id) = self.func_of_entry.get(&entry) {
            return Some(id);
        }
        if !self.entries_in_progress.insert(entry) {
            self.report(
                Diagnostic::bug("a standard library function calls itself").at(call_span, "here"),
            );
            return None;
        }
        let decl = self.prelude.decl(entry);
        let tys: Option<Vec<Ty>> = decl.params.iter().map(|(_, t)| t.ty.map(ty_of)).collect();
        let saved_stdlib = std::mem::replace(&mut self.in_stdlib, true);
        let saved_stack = std::mem::take(&mut self.inline_stack);
        let saved_large = self.too_large;
        let body = tys.and_then(|tys| self.standalone_body(decl, &tys, None));
        self.too_large = saved_large;
        self.inline_stack = saved_stack;
        self.in_stdlib = saved_stdlib;
        self.entries_in_progress.remove(&entry);
        let body = body?;
        let name = entry.entry().map(|e| e.name).unwrap_or("?");
        let id = FuncId(self.functions.len() as u32);
        self.functions.push(ir::Function { entry, name, body });
        self.func_of_entry.insert(entry, id);
        Some(id)
    }

    // -- blocks -------------------------------------------------------------------------

    /// A function body: its value is what it returns.
    fn fn_block(&mut self, block: &'a ast::Block, ret: Option<Ty>) -> Lowered {
        let value = self.block(block, BlockMode::Function, 0);
        let value = value?;
        let ty = self.ty(value);
        match ret {
            Some(r) if r != ty => {
                let d = mismatch(r, ty, self.graph.span(value))
                    .note(format!("the function is declared to return `{r}`"));
                self.report(d);
                Err(Poisoned)
            }
            Some(_) => Ok(value),
            None => Err(Poisoned),
        }
    }

    /// Lowers `block.stmts[from..]` and the tail, in a new scope.
    fn block(&mut self, block: &'a ast::Block, mode: BlockMode, from: usize) -> Lowered {
        self.scopes.push(Scope::default());
        let r = self.stmts(block, mode, from);
        self.scopes.pop();
        r
    }

    fn stmts(&mut self, block: &'a ast::Block, mode: BlockMode, from: usize) -> Lowered {
        let mut poisoned = false;
        for (i, stmt) in block.stmts.iter().enumerate().skip(from) {
            match stmt {
                Stmt::Let {
                    name,
                    ty,
                    value,
                    constant,
                    ..
                } => {
                    let declared = ty.as_ref().map(|t| self.type_ref(t));
                    let binding = match self.init(value, mode) {
                        Ok(id) => {
                            let found = self.ty(id);
                            match declared {
                                Some(Some(want)) if want != found => {
                                    let d = mismatch(want, found, value.span);
                                    self.report(d);
                                    Binding::Poisoned
                                }
                                Some(None) => Binding::Poisoned,
                                _ => {
                                    if *constant && ir::const_value(&self.graph, id).is_none() {
                                        let mut d = Diagnostic::error(
                                            "E0400",
                                            "a `const` must be a constant",
                                        )
                                        .at(value.span, "this is not known at compile time");
                                        if let Some(why) = self.dependency_note(id) {
                                            d = d
                                                .note(why)
                                                .note("use `let` for values computed at run time");
                                        }
                                        self.report(d);
                                        Binding::Poisoned
                                    } else {
                                        self.graph.set_name(id, &name.name);
                                        Binding::Node(id)
                                    }
                                }
                            }
                        }
                        Err(Poisoned) => Binding::Poisoned,
                    };
                    if let Some(scope) = self.scopes.last_mut() {
                        scope.bind(name.name.as_str(), binding);
                    }
                }
                Stmt::Return { value, span } => {
                    if mode == BlockMode::Value {
                        let d = Diagnostic::error("E0303", "`return` inside an `if` expression")
                            .at(
                                *span,
                                "end the branch with its value instead (no `return`, no `;`)",
                            );
                        self.report(d);
                        return Err(Poisoned);
                    }
                    self.unreachable(block, i + 1);
                    return self.init(value, mode);
                }
                Stmt::If(s) => {
                    if ends_in_else(s) {
                        self.unreachable(block, i + 1);
                        return self.if_chain(s, mode, None);
                    }
                    // An early return: the rest of this block is the final `else`.
                    return self.if_chain(s, mode, Some((block, i + 1)));
                }
                Stmt::Error(_) => {
                    // Names the broken statement may have bound are unknown from here on;
                    // do not report them again.
                    poisoned = true;
                    if let Some(scope) = self.scopes.last_mut() {
                        scope.bind("*", Binding::Poisoned);
                    }
                }
            }
        }
        match &block.tail {
            Some(e) => self.expr(e),
            None => {
                if !poisoned {
                    let end = Span::new(
                        block.span.file,
                        block.span.end.saturating_sub(1) as usize,
                        block.span.end as usize,
                    );
                    let d = Diagnostic::error("E0300", "missing value at the end of this block")
                        .at(
                            end,
                            "expected `return <value>;` or a final expression before `}`",
                        )
                        .with(block.span, "in this block");
                    self.report(d);
                }
                Err(Poisoned)
            }
        }
    }

    fn unreachable(&mut self, block: &'a ast::Block, from: usize) {
        let span = block
            .stmts
            .get(from)
            .map(stmt_span)
            .or(block.tail.as_ref().map(|t| t.span));
        if let Some(span) = span {
            let d = Diagnostic::error("E0301", "unreachable code")
                .at(span, "this comes after the block has returned its value")
                .note("remove it, or move it before the `return`");
            self.report(d);
        }
    }

    /// `if c { A } else if d { B } else { C }`; `rest` continues the enclosing block when the
    /// chain has no final `else`.
    fn if_chain(
        &mut self,
        s: &'a ast::IfStmt,
        mode: BlockMode,
        rest: Option<(&'a ast::Block, usize)>,
    ) -> Lowered {
        let cond = self.expr(&s.cond);
        let cond = cond.and_then(|c| {
            if self.ty(c) != Ty::Bool {
                let d = mismatch(Ty::Bool, self.ty(c), s.cond.span)
                    .note("an `if` condition is a `bool`");
                self.report(d);
                Err(Poisoned)
            } else {
                Ok(c)
            }
        });
        let then = self.block(&s.then, mode, 0);
        let els = match &s.els {
            Some(ast::Else::Block(b)) => self.block(b, mode, 0),
            Some(ast::Else::If(inner)) => self.if_chain(inner, mode, rest),
            None => match rest {
                Some((block, from)) => self.stmts(block, mode, from),
                None => {
                    let d = Diagnostic::error("E0302", "this `if` has no `else`")
                        .at(s.span, "an `if` used as a value needs an `else` branch");
                    self.report(d);
                    Err(Poisoned)
                }
            },
        };
        let (cond, then, els) = (cond?, then?, els?);
        let (tt, et) = (self.ty(then), self.ty(els));
        if tt != et {
            let d = Diagnostic::error(
                "E0102",
                format!("the branches have different types: `{tt}` and `{et}`"),
            )
            .at(self.graph.span(els), format!("this is `{et}`"))
            .with(self.graph.span(then), format!("this is `{tt}`"));
            self.report(d);
            return Err(Poisoned);
        }
        self.add(Op::Select(cond, then, els), tt, s.span)
    }

    fn init(&mut self, e: &'a Expr, _mode: BlockMode) -> Lowered {
        match &e.kind {
            ExprKind::If(s) => {
                if !ends_in_else(s) {
                    let d = Diagnostic::error("E0302", "this `if` has no `else`")
                        .at(s.span, "an `if` used as a value needs an `else` branch");
                    self.report(d);
                    return Err(Poisoned);
                }
                self.if_chain(s, BlockMode::Value, None)
            }
            _ => self.expr(e),
        }
    }

    fn type_ref(&mut self, t: &ast::TypeRef) -> Option<Ty> {
        match t.ty {
            Some(tn) => Some(ty_of(tn)),
            None => {
                let mut d = Diagnostic::error("E0109", format!("unknown type `{}`", t.name))
                    .at(t.span, "expected `f32`, `vec2`, `vec3`, `vec4` or `bool`");
                if let Some(s) = suggest::closest(&t.name, ["f32", "vec2", "vec3", "vec4", "bool"])
                {
                    d = d.note(format!("did you mean `{s}`?"));
                }
                self.report(d);
                None
            }
        }
    }

    // -- expressions --------------------------------------------------------------------

    fn expr(&mut self, e: &'a Expr) -> Lowered {
        match &e.kind {
            ExprKind::Error => Err(Poisoned),
            ExprKind::Paren(inner) => self.expr(inner),
            ExprKind::Number(text) => {
                // Numbers are f32: a literal is its nearest f32, and one that rounds to
                // infinity is too large (3.4028235e38, f32::MAX as printed, is not).
                let v = text.parse::<f64>().unwrap_or(f64::INFINITY) as f32;
                if !v.is_finite() {
                    let d = Diagnostic::error(
                        "E0401",
                        format!("number `{text}` is too large for `f32`"),
                    )
                    .at(e.span, format!("the largest `f32` is {:e}", f32::MAX));
                    self.report(d);
                    return Err(Poisoned);
                }
                self.add(Op::Const(F64(v as f64)), Ty::F32, e.span)
            }
            ExprKind::Bool(b) => self.add(Op::Bool(*b), Ty::Bool, e.span),
            ExprKind::Name(name) => self.name(name, e.span),
            ExprKind::Unary(op, inner) => {
                let a = self.expr(inner)?;
                let ty = self.ty(a);
                match op {
                    ast::UnOp::Neg if ty.is_numeric() => self.add(Op::Neg(a), ty, e.span),
                    ast::UnOp::Not if ty == Ty::Bool => self.add(Op::Not(a), ty, e.span),
                    _ => {
                        let (sym, want) = match op {
                            ast::UnOp::Neg => ("-", "`f32` or a vector"),
                            ast::UnOp::Not => ("!", "`bool`"),
                        };
                        let d =
                            Diagnostic::error("E0105", format!("cannot apply `{sym}` to `{ty}`"))
                                .at(inner.span, format!("this is `{ty}`; `{sym}` needs {want}"));
                        self.report(d);
                        Err(Poisoned)
                    }
                }
            }
            ExprKind::Binary(op, a, b) => {
                let (la, lb) = (self.expr(a), self.expr(b));
                let (la, lb) = (la?, lb?);
                let op = binary_op(*op);
                let (ta, tb) = (self.ty(la), self.ty(lb));
                match binary_result(op, ta, tb) {
                    Some(ty) => self.add(Op::Binary(op, la, lb), ty, e.span),
                    None => {
                        let d = Diagnostic::error(
                            "E0105",
                            format!("cannot apply `{}` to `{ta}` and `{tb}`", binary_symbol(op)),
                        )
                        .at(e.span, format!("`{ta}` {} `{tb}`", binary_symbol(op)))
                        .note(builtins::binary_requirement(op));
                        self.report(d);
                        Err(Poisoned)
                    }
                }
            }
            ExprKind::Field { base, field } => {
                let b = self.expr(base)?;
                let bt = self.ty(b);
                match builtins::swizzle(bt, &field.name) {
                    Ok((s, ty)) => self.add(Op::Swizzle(b, s), ty, e.span),
                    Err(err) => {
                        let msg = match err {
                            builtins::SwizzleError::NotAVector => {
                                format!(
                                    "`{bt}` has no components; `.{}` needs a vector",
                                    field.name
                                )
                            }
                            builtins::SwizzleError::Length(n) => {
                                format!(
                                    "a swizzle picks 1 to 4 components, `.{}` picks {n}",
                                    field.name
                                )
                            }
                            builtins::SwizzleError::BadLetter(c) => {
                                format!(
                                    "`{c}` is not a component name (use `x y z w` or `r g b a`)"
                                )
                            }
                            builtins::SwizzleError::MixedSets => {
                                "a swizzle cannot mix `xyzw` and `rgba` letters".to_string()
                            }
                            builtins::SwizzleError::OutOfRange(c) => {
                                format!("`{bt}` has no component `{c}`")
                            }
                        };
                        let d = Diagnostic::error(
                            "E0106",
                            format!("invalid swizzle `.{}`", field.name),
                        )
                        .at(field.span, msg)
                        .with(base.span, format!("this is `{bt}`"));
                        self.report(d);
                        Err(Poisoned)
                    }
                }
            }
            ExprKind::Call { callee, args } => self.call(callee, args, e.span),
            ExprKind::If(s) => {
                if !ends_in_else(s) {
                    let d = Diagnostic::error("E0302", "this `if` has no `else`")
                        .at(s.span, "an `if` used as a value needs an `else` branch");
                    self.report(d);
                    return Err(Poisoned);
                }
                self.if_chain(s, BlockMode::Value, None)
            }
        }
    }

    fn name(&mut self, name: &str, span: Span) -> Lowered {
        for scope in self.scopes.iter().rev() {
            if let Some(b) = scope.get(name) {
                return match b {
                    Binding::Node(id) => Ok(id),
                    Binding::Poisoned => Err(Poisoned),
                };
            }
        }
        if self.scopes.iter().any(|s| s.get("*").is_some()) && !self.globals.contains_key(name) {
            return Err(Poisoned);
        }
        if !self.in_stdlib {
            match self.globals.get(name).copied() {
                Some(Global::Param(i, _)) => {
                    let ty = self.params.get(i).map(|p| p.ty).unwrap_or(Ty::F32);
                    let id = self.add(Op::Param(i as u32), ty, span)?;
                    self.graph.set_name(id, name);
                    return Ok(id);
                }
                Some(Global::Const(c)) => return self.global_const(c, span),
                Some(Global::Fn(f)) => {
                    let d =
                        Diagnostic::error("E0107", format!("`{name}` is a function, not a value"))
                            .at(span, format!("call it: `{name}(...)`"))
                            .with(f.name.span, "defined here");
                    self.report(d);
                    return Err(Poisoned);
                }
                None => {}
            }
        }
        let mut d = Diagnostic::error("E0100", format!("unknown name `{name}`"))
            .at(span, "not found in this scope");
        let locals: Vec<&str> = self.scopes.iter().flat_map(Scope::names).collect();
        let globals: Vec<&str> = if self.in_stdlib {
            Vec::new()
        } else {
            self.globals
                .iter()
                .filter(|(_, g)| !matches!(g, Global::Fn(_)))
                .map(|(n, _)| *n)
                .collect()
        };
        if let Some(s) = suggest::closest(name, locals.into_iter().chain(globals)) {
            d = d.note(format!("did you mean `{s}`?"));
        } else if let Some(habit) = suggest::shader_name(name) {
            d = d.note(habit);
        } else if name == "p" {
            d = d.note(
                "the point is the entry point's parameter; pass it to functions that need it",
            );
        }
        self.report(d);
        Err(Poisoned)
    }

    fn global_const(&mut self, c: &'a ast::ConstDecl, span: Span) -> Lowered {
        let key = c as *const ast::ConstDecl;
        let value = match self.const_values.get(&key) {
            Some(v) => *v,
            None => {
                self.const_values.insert(key, None);
                let v = self.constant(&c.value, "a `const`");
                let v = v.and_then(|(v, t)| match &c.ty {
                    Some(tr) => match self.type_ref(tr) {
                        Some(want) if want != t => {
                            let d = mismatch(want, t, c.value.span);
                            self.report(d);
                            None
                        }
                        Some(_) => Some((v, t)),
                        None => None,
                    },
                    None => Some((v, t)),
                });
                self.const_values.insert(key, v);
                if v.is_none()
                    && !self.diags.iter().any(|d| {
                        d.span()
                            .is_some_and(|s| c.span.start <= s.start && s.end <= c.span.end)
                    })
                {
                    let d = Diagnostic::error(
                        "E0405",
                        format!("`{}` is defined in terms of itself", c.name.name),
                    )
                    .at(c.name.span, "this constant's value depends on itself");
                    self.report(d);
                }
                v
            }
        };
        match value {
            Some((v, ty)) => {
                let id = self.materialize(v, ty, span)?;
                Ok(id)
            }
            None => Err(Poisoned),
        }
    }

    fn materialize(&mut self, v: [f64; 4], ty: Ty, span: Span) -> Lowered {
        match ty {
            Ty::Bool => self.add(Op::Bool(v[0] != 0.0), ty, span),
            Ty::F32 => self.add(Op::Const(F64(v[0])), ty, span),
            _ => {
                let mut parts = Vec::new();
                for &x in &v[..ty.width()] {
                    parts.push(self.add(Op::Const(F64(x)), Ty::F32, span)?);
                }
                self.add(Op::Compose(parts.into()), ty, span)
            }
        }
    }

    fn call(&mut self, callee: &'a ast::Ident, args: &'a [Expr], span: Span) -> Lowered {
        let name = callee.name.as_str();
        // Lower the arguments first; stop if any is broken.
        let mut lowered = Vec::with_capacity(args.len());
        let mut broken = false;
        for a in args {
            match self.expr(a) {
                Ok(id) => lowered.push(id),
                Err(Poisoned) => broken = true,
            }
        }
        let is_known = matches!(name, "vec2" | "vec3" | "vec4" | "select")
            || MathFn::from_name(name).is_some()
            || self.prelude.by_name.contains_key(name)
            || (!self.in_stdlib && self.globals.contains_key(name));
        if broken && is_known {
            return Err(Poisoned);
        }
        let tys: Vec<Ty> = lowered.iter().map(|&id| self.ty(id)).collect();
        let found = || tys.iter().map(|t| t.name()).collect::<Vec<_>>().join(", ");

        if let Some(n) = match name {
            "vec2" => Some(2),
            "vec3" => Some(3),
            "vec4" => Some(4),
            _ => None,
        } {
            let total: usize = tys.iter().map(|t| t.width()).sum();
            let splat = tys.len() == 1 && tys[0] == Ty::F32;
            if tys.contains(&Ty::Bool) || !(splat || total == n) {
                let d = Diagnostic::error("E0108", format!("`{name}` cannot be built from ({})", found()))
                    .at(span, format!("the arguments give {total} components; `{name}` needs {n}, or one `f32` to repeat"));
                self.report(d);
                return Err(Poisoned);
            }
            let ty = Ty::float(n).unwrap_or(Ty::Vec4);
            return self.add(Op::Compose(lowered.into()), ty, span);
        }
        if name == "select" {
            if tys.len() != 3 {
                return self.arity_error(
                    name,
                    "select(cond: bool, if_true: T, if_false: T) -> T",
                    3,
                    args.len(),
                    span,
                );
            }
            if tys[0] != Ty::Bool {
                let d = mismatch(Ty::Bool, tys[0], args[0].span)
                    .note("`select(cond, if_true, if_false)`: the condition comes first");
                self.report(d);
                return Err(Poisoned);
            }
            if tys[1] != tys[2] {
                let d = Diagnostic::error(
                    "E0102",
                    format!(
                        "`select` branches have different types: `{}` and `{}`",
                        tys[1], tys[2]
                    ),
                )
                .at(args[2].span, format!("this is `{}`", tys[2]))
                .with(args[1].span, format!("this is `{}`", tys[1]));
                self.report(d);
                return Err(Poisoned);
            }
            return self.add(Op::Select(lowered[0], lowered[1], lowered[2]), tys[1], span);
        }
        if let Some(f) = MathFn::from_name(name) {
            if tys.len() != f.arity() {
                return self.arity_error(name, &math_signature(f), f.arity(), args.len(), span);
            }
            return match math_result(f, &tys) {
                Some(ty) => self.add(Op::Math(f, lowered.into()), ty, span),
                None => {
                    let d =
                        Diagnostic::error("E0104", format!("`{name}` does not take ({})", found()))
                            .at(span, format!("called with ({})", found()))
                            .note(format!(
                                "expected {}, where T is `f32` or a vector",
                                math_signature(f)
                            ));
                    self.report(d);
                    Err(Poisoned)
                }
            };
        }
        if !self.in_stdlib {
            if let Some(g) = self.globals.get(name).copied() {
                return match g {
                    Global::Fn(f) => {
                        if broken {
                            return Err(Poisoned);
                        }
                        self.inline(f, callee, lowered, args, span)
                    }
                    Global::Param(_, p) => self.not_a_function(name, p.name.span, span),
                    Global::Const(c) => self.not_a_function(name, c.name.span, span),
                };
            }
        }
        if let Some(entries) = self.prelude.by_name.get(name) {
            let matching = entries.iter().copied().find(|&i| {
                let d = self.prelude.decl(i);
                d.params.len() == tys.len()
                    && d.params
                        .iter()
                        .zip(&tys)
                        .all(|((_, t), a)| t.ty.map(ty_of) == Some(*a))
            });
            let Some(entry) = matching else {
                let sigs: Vec<String> = entries
                    .iter()
                    .map(|&i| signature(self.prelude.decl(i)))
                    .collect();
                let arity_ok = entries
                    .iter()
                    .any(|&i| self.prelude.decl(i).params.len() == tys.len());
                let (code, msg) = if arity_ok || entries.len() > 1 {
                    ("E0104", format!("no form of `{name}` takes ({})", found()))
                } else {
                    (
                        "E0103",
                        format!(
                            "`{name}` takes {}, found {}",
                            suggest::count(self.prelude.decl(entries[0]).params.len(), "argument"),
                            tys.len()
                        ),
                    )
                };
                let mut d =
                    Diagnostic::error(code, msg).at(span, format!("called with ({})", found()));
                for s in sigs {
                    d = d.note(format!("expected `{s}`"));
                }
                if let Some(e) = entries[0].entry() {
                    d = d.note(e.doc.to_string());
                }
                if let Some(habit) = suggest::shader_function(name, tys.len()) {
                    d = d.note(habit);
                }
                self.report(d);
                return Err(Poisoned);
            };
            let ret = self
                .prelude
                .decl(entry)
                .ret
                .ty
                .map(ty_of)
                .unwrap_or(Ty::F32);
            let Some(func) = self.library_function(entry, span) else {
                return Err(Poisoned);
            };
            return self.add(Op::Call(func, lowered.into()), ret, span);
        }
        // Unknown.
        let arg_count = args.len();
        let mut candidates: Vec<&str> = vec!["vec2", "vec3", "vec4", "select"];
        candidates.extend(MathFn::ALL.iter().map(|m| m.name()));
        candidates.extend(self.prelude.by_name.keys().copied());
        if !self.in_stdlib {
            candidates.extend(
                self.globals
                    .iter()
                    .filter(|(_, g)| matches!(g, Global::Fn(_)))
                    .map(|(n, _)| *n),
            );
        }
        let is_local = self.scopes.iter().any(|s| s.get(name).is_some());
        let mut d = if is_local {
            Diagnostic::error("E0107", format!("`{name}` is a value, not a function"))
                .at(callee.span, "cannot be called")
        } else {
            Diagnostic::error("E0101", format!("unknown function `{name}`"))
                .at(callee.span, "not a builtin, library or user function")
        };
        let snake = suggest::snake_case(name).filter(|s| candidates.contains(&s.as_str()));
        if let Some(habit) = suggest::shader_function(name, arg_count) {
            d = d.note(habit);
        } else if let Some(s) = snake {
            d = d.note(format!("sdfc names are snake case: `{s}`"));
        } else if let Some(s) = suggest::closest(name, candidates) {
            d = d.note(format!("did you mean `{s}`?"));
        }
        self.report(d);
        Err(Poisoned)
    }

    fn not_a_function(&mut self, name: &str, def: Span, span: Span) -> Lowered {
        let d = Diagnostic::error("E0107", format!("`{name}` is a value, not a function"))
            .at(span, "cannot be called")
            .with(def, "defined here");
        self.report(d);
        Err(Poisoned)
    }

    fn arity_error(
        &mut self,
        name: &str,
        sig: &str,
        want: usize,
        found: usize,
        span: Span,
    ) -> Lowered {
        let mut d = Diagnostic::error(
            "E0103",
            format!(
                "`{name}` takes {}, found {found}",
                suggest::count(want, "argument")
            ),
        )
        .at(span, suggest::count(found, "argument"))
        .note(format!("expected `{sig}`"));
        if let Some(habit) = suggest::shader_function(name, found) {
            d = d.note(habit);
        }
        self.report(d);
        Err(Poisoned)
    }

    /// Inlines a user function at a call site.
    fn inline(
        &mut self,
        f: &'a ast::FnDecl,
        callee: &'a ast::Ident,
        args: Vec<NodeId>,
        arg_exprs: &'a [Expr],
        span: Span,
    ) -> Lowered {
        let name = f.name.name.as_str();
        self.used_fns.insert(f as *const _);
        if f.params.len() != args.len() {
            let sig = signature(f);
            return self.arity_error(name, &sig, f.params.len(), args.len(), span);
        }
        let mut ok = true;
        for (i, ((pname, pty), &a)) in f.params.iter().zip(&args).enumerate() {
            let Some(want) = self.type_ref(pty) else {
                ok = false;
                continue;
            };
            let found = self.ty(a);
            if want != found {
                let d = mismatch(want, found, arg_exprs[i].span).with(
                    pname.span,
                    format!("parameter `{}` is declared `{want}` here", pname.name),
                );
                self.report(d);
                ok = false;
            }
        }
        if !ok {
            return Err(Poisoned);
        }
        if let Some(pos) = self.inline_stack.iter().position(|(n, _)| *n == name) {
            let chain: Vec<&str> = self.inline_stack[pos..]
                .iter()
                .map(|(n, _)| *n)
                .chain([name])
                .collect();
            let through: Vec<&str> = chain[1..chain.len() - 1].to_vec();
            let headline = if through.is_empty() {
                format!("`{name}` calls itself")
            } else {
                format!("`{name}` calls itself through `{}`", through.join("`, `"))
            };
            let mut d = Diagnostic::error("E0205", headline)
                .at(callee.span, "this call recurses")
                .with(f.name.span, format!("`{name}` is defined here"))
                .note(format!("call chain: {}", chain.join(" -> ")))
                .note(
                    "shaders cannot recurse; write the repetition out, or use `rep`/`rep_limited`",
                );
            if let Some((_, first)) = self.inline_stack.get(pos) {
                d = d.with(*first, "the cycle starts here");
            }
            self.report(d);
            return Err(Poisoned);
        }
        if self.inline_stack.len() >= MAX_INLINE_DEPTH {
            let d = Diagnostic::error("E0206", "function calls are nested too deeply").at(
                callee.span,
                format!("more than {MAX_INLINE_DEPTH} nested calls"),
            );
            self.report(d);
            return Err(Poisoned);
        }
        self.inline_calls += 1;
        if self.inline_calls > MAX_INLINE_CALLS || self.too_large {
            if !self.too_large {
                self.too_large = true;
                let d = Diagnostic::error("E0207", "the scene is too large after inlining")
                    .at(callee.span, "the limit was reached here")
                    .note(format!(
                        "a scene may make at most {MAX_INLINE_CALLS} user function calls once inlined; functions called with many different arguments multiply"
                    ));
                self.report(d);
            }
            return Err(Poisoned);
        }
        let key = (f as *const ast::FnDecl, args.clone());
        if let Some(&id) = self.inline_memo.get(&key) {
            return Ok(id);
        }
        let saved_scopes = std::mem::take(&mut self.scopes);
        let mut scope = Scope::default();
        for ((n, _), &a) in f.params.iter().zip(&args) {
            scope.bind(n.name.as_str(), Binding::Node(a));
        }
        self.scopes.push(scope);
        self.inline_stack.push((name, callee.span));
        let ret = self.type_ref(&f.ret);
        let result = self.fn_block(&f.body, ret);
        self.inline_stack.pop();
        self.scopes = saved_scopes;
        let id = result?;
        self.inline_memo.insert(key, id);
        Ok(id)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BlockMode {
    /// A function body or a branch of an `if` statement in one: `return` gives its value.
    Function,
    /// A branch of an `if` expression: the tail gives its value.
    Value,
}

fn ends_in_else(s: &ast::IfStmt) -> bool {
    match &s.els {
        None => false,
        Some(ast::Else::Block(_)) => true,
        Some(ast::Else::If(inner)) => ends_in_else(inner),
    }
}

fn stmt_span(s: &Stmt) -> Span {
    match s {
        Stmt::Let { span, .. } | Stmt::Return { span, .. } | Stmt::Error(span) => *span,
        Stmt::If(i) => i.span,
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

fn binary_symbol(op: BinaryOp) -> &'static str {
    match op {
        BinaryOp::Add => "+",
        BinaryOp::Sub => "-",
        BinaryOp::Mul => "*",
        BinaryOp::Div => "/",
        BinaryOp::Lt => "<",
        BinaryOp::Le => "<=",
        BinaryOp::Gt => ">",
        BinaryOp::Ge => ">=",
        BinaryOp::Eq => "==",
        BinaryOp::Ne => "!=",
        BinaryOp::And => "&&",
        BinaryOp::Or => "||",
    }
}

fn mismatch(want: Ty, found: Ty, span: Span) -> Diagnostic {
    let mut d = Diagnostic::error("E0102", format!("expected `{want}`, found `{found}`"))
        .at(span, format!("this is `{found}`"));
    if want.is_vector() && found == Ty::F32 {
        d = d.note(format!("to repeat a scalar, write `{want}(x)`"));
    } else if want == Ty::F32 && found.is_vector() {
        d = d.note("pick a component with a swizzle such as `.x`, or use `length`");
    } else if want.is_vector() && found.is_vector() {
        d = d.note(format!(
            "use a swizzle (`.xy`, `.xyz`) or a constructor (`{want}(...)`) to change the size"
        ));
    }
    d
}

fn signature(f: &ast::FnDecl) -> String {
    let params: Vec<String> = f
        .params
        .iter()
        .map(|(n, t)| format!("{}: {}", n.name, t.name))
        .collect();
    format!("{}({}) -> {}", f.name.name, params.join(", "), f.ret.name)
}

fn reserved(prelude: &Prelude, name: &str) -> Option<&'static str> {
    if matches!(
        name,
        "vec2" | "vec3" | "vec4" | "select" | "f32" | "bool" | "box"
    ) {
        Some("a built-in name")
    } else if MathFn::from_name(name).is_some() {
        Some("a built-in function")
    } else if prelude.by_name.contains_key(name) {
        Some("a library function")
    } else {
        None
    }
}

/// Lanes of a constant as the checker prints them: `inf`, `NaN`, `vec2(1, inf)`.
fn fmt_lanes(v: &[f64]) -> String {
    let one = |x: f64| {
        if x.is_nan() {
            "NaN".to_string()
        } else {
            format!("{}", x as f32)
        }
    };
    match v {
        [x] => one(*x),
        _ => format!(
            "vec{}({})",
            v.len(),
            v.iter().map(|&x| one(x)).collect::<Vec<_>>().join(", ")
        ),
    }
}
