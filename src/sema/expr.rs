//! Expressions: literals, names, operators, swizzles, constants and their folding.

use super::*;

impl<'a> Lower<'a> {
    pub(super) fn expr(&mut self, e: &'a Expr) -> Lowered {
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

    pub(super) fn name(&mut self, name: &str, span: Span) -> Lowered {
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

    pub(super) fn global_const(&mut self, c: &'a ast::ConstDecl, span: Span) -> Lowered {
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

    pub(super) fn materialize(&mut self, v: [f64; 4], ty: Ty, span: Span) -> Lowered {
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
}
