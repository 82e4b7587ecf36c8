//! Calls: built-in math functions and constructors, library functions (lowered into
//! `Scene::functions` on first use), and user functions, inlined at each call and memoised
//! per distinct argument nodes.

use super::*;

impl<'a> Lower<'a> {
    pub(super) fn library_function(&mut self, entry: EntryId, call_span: Span) -> Option<FuncId> {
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

    pub(super) fn call(&mut self, callee: &'a ast::Ident, args: &'a [Expr], span: Span) -> Lowered {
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

    pub(super) fn not_a_function(&mut self, name: &str, def: Span, span: Span) -> Lowered {
        let d = Diagnostic::error("E0107", format!("`{name}` is a value, not a function"))
            .at(span, "cannot be called")
            .with(def, "defined here");
        self.report(d);
        Err(Poisoned)
    }

    pub(super) fn arity_error(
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
    pub(super) fn inline(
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
