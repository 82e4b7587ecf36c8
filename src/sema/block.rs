//! Blocks and statements: `let`, `return`, `if` statements and expressions, the value a
//! block gives, and code after a `return`.

use super::*;

impl<'a> Lower<'a> {
    /// A function body: its value is what it returns.
    pub(super) fn fn_block(&mut self, block: &'a ast::Block, ret: Option<Ty>) -> Lowered {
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
    pub(super) fn block(&mut self, block: &'a ast::Block, mode: BlockMode, from: usize) -> Lowered {
        self.scopes.push(Scope::default());
        let r = self.stmts(block, mode, from);
        self.scopes.pop();
        r
    }

    pub(super) fn stmts(&mut self, block: &'a ast::Block, mode: BlockMode, from: usize) -> Lowered {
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

    pub(super) fn unreachable(&mut self, block: &'a ast::Block, from: usize) {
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
    pub(super) fn if_chain(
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

    pub(super) fn init(&mut self, e: &'a Expr, _mode: BlockMode) -> Lowered {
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

    pub(super) fn type_ref(&mut self, t: &ast::TypeRef) -> Option<Ty> {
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
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum BlockMode {
    /// A function body or a branch of an `if` statement in one: `return` gives its value.
    Function,
    /// A branch of an `if` expression: the tail gives its value.
    Value,
}

pub(super) fn ends_in_else(s: &ast::IfStmt) -> bool {
    match &s.els {
        None => false,
        Some(ast::Else::Block(_)) => true,
        Some(ast::Else::If(inner)) => ends_in_else(inner),
    }
}

pub(super) fn stmt_span(s: &Stmt) -> Span {
    match s {
        Stmt::Let { span, .. } | Stmt::Return { span, .. } | Stmt::Error(span) => *span,
        Stmt::If(i) => i.span,
    }
}
