//! The top-level items: the program's declarations (functions, constants, params, bounds,
//! camera, scene and color entries), their signatures and bodies, and the checks over the
//! whole file (constants that fail in f32, functions nothing reaches).

use super::*;

impl<'a> Lower<'a> {
    pub(super) fn program(&mut self, tree: &'a ast::File) -> Option<Scene> {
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
    pub(super) fn declare(&mut self, tree: &'a ast::File) -> Entries<'a> {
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
    pub(super) fn expression_body(&mut self, e: &'a Expr) -> Option<Body> {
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
    pub(super) fn check_constants(&mut self, g: &ir::Graph) {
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

    pub(super) fn check_unused_fns(&mut self, tree: &'a ast::File) {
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

    pub(super) fn scene_signature(&mut self, f: &'a ast::FnDecl) -> Option<usize> {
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

    pub(super) fn entry_signature(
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
    pub(super) fn entry_body(&mut self, f: &'a ast::FnDecl, args: &[Ty], ret: Ty) -> Option<Body> {
        self.standalone_body(f, args, Some(ret))
    }

    /// Lowers a function's body into a fresh graph whose arguments are `Arg` nodes.
    pub(super) fn standalone_body(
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

    pub(super) fn param(&mut self, p: &'a ast::ParamDecl) -> ir::ParamInfo {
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

    pub(super) fn bounds(&mut self, b: &'a ast::BoundsDecl, dim: usize) -> Option<ir::Aabb> {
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

    pub(super) fn camera(&mut self, c: &'a ast::CameraDecl, dim: usize) -> Option<ir::Camera> {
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
    pub(super) fn constant(&mut self, e: &'a Expr, what: &str) -> Option<([f64; 4], Ty)> {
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

    pub(super) fn dependency_note(&self, id: NodeId) -> Option<String> {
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
}
