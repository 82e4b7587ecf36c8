//! A small helper for building one `naga::Function` by hand: it keeps `Emit` ranges right.
//!
//! naga requires every expression that is not "pre-emitted" (literals, arguments, globals,
//! locals...) to be covered by a `Statement::Emit` before it is used, and pre-emitted ones
//! (and call results) to be outside every `Emit`. The builder keeps an emitter running at
//! all times and interrupts it around pre-emitted expressions, statements and blocks.

use naga::proc::Emitter;
use naga::{
    BinaryOperator, Block, Expression, Function, Handle, Literal, LocalVariable, MathFunction,
    Module, Scalar, Span, Statement, SwizzleComponent, Type, TypeInner, UnaryOperator, VectorSize,
};

pub(crate) type H = Handle<Expression>;

/// Handles of the types every part of the lowering uses.
#[derive(Clone, Copy)]
pub(crate) struct Types {
    pub f32: Handle<Type>,
    pub u32: Handle<Type>,
    pub bool: Handle<Type>,
    pub vec2: Handle<Type>,
    pub vec3: Handle<Type>,
    pub vec4: Handle<Type>,
    pub uvec3: Handle<Type>,
}

impl Types {
    pub fn new(module: &mut Module) -> Types {
        let mut add = |inner| {
            module
                .types
                .insert(Type { name: None, inner }, Span::UNDEFINED)
        };
        let vec = |size| TypeInner::Vector {
            size,
            scalar: Scalar::F32,
        };
        Types {
            f32: add(TypeInner::Scalar(Scalar::F32)),
            u32: add(TypeInner::Scalar(Scalar::U32)),
            bool: add(TypeInner::Scalar(Scalar::BOOL)),
            vec2: add(vec(VectorSize::Bi)),
            vec3: add(vec(VectorSize::Tri)),
            vec4: add(vec(VectorSize::Quad)),
            uvec3: add(TypeInner::Vector {
                size: VectorSize::Tri,
                scalar: Scalar::U32,
            }),
        }
    }

    pub fn of(&self, ty: crate::ir::Ty) -> Handle<Type> {
        use crate::ir::Ty;
        match ty {
            Ty::F32 => self.f32,
            Ty::Vec2 => self.vec2,
            Ty::Vec3 => self.vec3,
            Ty::Vec4 => self.vec4,
            Ty::Bool => self.bool,
        }
    }
}

/// The naga vector size of an IR type, `None` for scalars.
pub(crate) fn vector_size(ty: crate::ir::Ty) -> Option<VectorSize> {
    use crate::ir::Ty;
    match ty {
        Ty::Vec2 => Some(VectorSize::Bi),
        Ty::Vec3 => Some(VectorSize::Tri),
        Ty::Vec4 => Some(VectorSize::Quad),
        Ty::F32 | Ty::Bool => None,
    }
}

pub(crate) struct FnBuilder {
    pub func: Function,
    emitter: Emitter,
    current: Block,
    outer: Vec<Block>,
}

impl FnBuilder {
    pub fn new(name: &str) -> FnBuilder {
        let func = Function {
            name: Some(name.to_string()),
            ..Function::default()
        };
        let mut emitter = Emitter::default();
        emitter.start(&func.expressions);
        FnBuilder {
            func,
            emitter,
            current: Block::new(),
            outer: Vec::new(),
        }
    }

    /// Closes the running `Emit` range into the current block (the emitter is stopped).
    fn flush(&mut self) {
        if let Some((stmt, span)) = self.emitter.finish(&self.func.expressions) {
            self.current.push(stmt, span);
        }
    }

    fn restart(&mut self) {
        self.emitter.start(&self.func.expressions);
    }

    /// Appends an expression, inside an `Emit` range unless it is pre-emitted.
    pub fn expr(&mut self, e: Expression) -> H {
        if e.needs_pre_emit() {
            self.flush();
            let h = self.func.expressions.append(e, Span::UNDEFINED);
            self.restart();
            h
        } else {
            self.func.expressions.append(e, Span::UNDEFINED)
        }
    }

    pub fn stmt(&mut self, s: Statement) {
        self.flush();
        self.current.push(s, Span::UNDEFINED);
        self.restart();
    }

    /// Starts a nested block (an `if` arm, a loop body).
    pub fn open(&mut self) {
        self.flush();
        self.outer.push(std::mem::take(&mut self.current));
        self.restart();
    }

    /// Ends the innermost block opened with [`FnBuilder::open`] and returns it.
    pub fn close(&mut self) -> Block {
        self.flush();
        let outer = self.outer.pop().unwrap_or_default();
        let inner = std::mem::replace(&mut self.current, outer);
        self.restart();
        inner
    }

    pub fn finish(mut self) -> Function {
        self.flush();
        while !self.outer.is_empty() {
            let inner = self.close();
            self.flush();
            self.current.push(Statement::Block(inner), Span::UNDEFINED);
        }
        self.func.body = std::mem::take(&mut self.current);
        self.func
    }

    /// Calls `function`; its result expression is never emitted.
    pub fn call(&mut self, function: Handle<Function>, arguments: Vec<H>) -> H {
        self.flush();
        let result = self
            .func
            .expressions
            .append(Expression::CallResult(function), Span::UNDEFINED);
        self.current.push(
            Statement::Call {
                function,
                arguments,
                result: Some(result),
            },
            Span::UNDEFINED,
        );
        self.restart();
        result
    }

    pub fn name(&mut self, h: H, name: &str) {
        if !self.func.expressions[h].needs_pre_emit()
            && !matches!(self.func.expressions[h], Expression::CallResult(_))
            && !self.func.named_expressions.contains_key(&h)
        {
            self.func.named_expressions.insert(h, name.to_string());
        }
    }

    /// Whether the writers will bind `h` to a name of its own rather than inline it.
    pub fn is_bound(&self, h: H) -> bool {
        self.func.named_expressions.contains_key(&h)
            || matches!(self.func.expressions[h], Expression::CallResult(_))
            || self.func.expressions[h].needs_pre_emit()
    }

    // Conveniences for the hand-written entry points.

    /// An f32 literal. The writers print a literal as the shortest decimal that reads back
    /// as it, which for ±`f32::MAX` is `3.4028235e38`: larger than `f32::MAX` itself, so
    /// compilers that check a literal's exact value before rounding reject it. That one value
    /// is written as `(±f32::MAX / 2) * 2.0` instead, whose factors print within range and
    /// whose product is exact.
    pub fn f(&mut self, x: f32) -> H {
        if x.abs() == f32::MAX {
            let half = self.expr(Expression::Literal(Literal::F32(x / 2.0)));
            let two = self.expr(Expression::Literal(Literal::F32(2.0)));
            return self.bin(BinaryOperator::Multiply, half, two);
        }
        self.expr(Expression::Literal(Literal::F32(x)))
    }

    pub fn u(&mut self, x: u32) -> H {
        self.expr(Expression::Literal(Literal::U32(x)))
    }

    pub fn compose(&mut self, ty: Handle<Type>, components: Vec<H>) -> H {
        self.expr(Expression::Compose { ty, components })
    }

    pub fn vec3(&mut self, t: &Types, v: [f32; 3]) -> H {
        let parts = v.iter().map(|&x| self.f(x)).collect();
        self.compose(t.vec3, parts)
    }

    pub fn bin(&mut self, op: BinaryOperator, left: H, right: H) -> H {
        self.expr(Expression::Binary { op, left, right })
    }

    pub fn neg(&mut self, e: H) -> H {
        self.expr(Expression::Unary {
            op: UnaryOperator::Negate,
            expr: e,
        })
    }

    pub fn not(&mut self, e: H) -> H {
        self.expr(Expression::Unary {
            op: UnaryOperator::LogicalNot,
            expr: e,
        })
    }

    pub fn m1(&mut self, fun: MathFunction, arg: H) -> H {
        self.math(fun, arg, None, None)
    }

    pub fn m2(&mut self, fun: MathFunction, arg: H, arg1: H) -> H {
        self.math(fun, arg, Some(arg1), None)
    }

    pub fn m3(&mut self, fun: MathFunction, arg: H, arg1: H, arg2: H) -> H {
        self.math(fun, arg, Some(arg1), Some(arg2))
    }

    fn math(&mut self, fun: MathFunction, arg: H, arg1: Option<H>, arg2: Option<H>) -> H {
        self.expr(Expression::Math {
            fun,
            arg,
            arg1,
            arg2,
            arg3: None,
        })
    }

    pub fn splat(&mut self, size: VectorSize, value: H) -> H {
        self.expr(Expression::Splat { size, value })
    }

    pub fn swizzle(&mut self, vector: H, lanes: &[u8]) -> H {
        let size = match lanes.len() {
            2 => VectorSize::Bi,
            3 => VectorSize::Tri,
            _ => VectorSize::Quad,
        };
        let mut pattern = [SwizzleComponent::X; 4];
        for (slot, &l) in pattern.iter_mut().zip(lanes) {
            *slot = SwizzleComponent::XYZW[(l & 3) as usize];
        }
        self.expr(Expression::Swizzle {
            size,
            vector,
            pattern,
        })
    }

    pub fn index(&mut self, base: H, index: u32) -> H {
        self.expr(Expression::AccessIndex { base, index })
    }

    pub fn load(&mut self, pointer: H) -> H {
        self.expr(Expression::Load { pointer })
    }

    pub fn select(&mut self, condition: H, accept: H, reject: H) -> H {
        self.expr(Expression::Select {
            condition,
            accept,
            reject,
        })
    }

    /// A function-local variable; returns its pointer expression.
    pub fn local(&mut self, name: &str, ty: Handle<Type>, init: H) -> H {
        let var = self.func.local_variables.append(
            LocalVariable {
                name: Some(name.to_string()),
                ty,
                init: None,
            },
            Span::UNDEFINED,
        );
        let ptr = self.expr(Expression::LocalVariable(var));
        self.store(ptr, init);
        ptr
    }

    pub fn store(&mut self, pointer: H, value: H) {
        self.stmt(Statement::Store { pointer, value });
    }

    /// `if condition { break; }`.
    pub fn break_if(&mut self, condition: H) {
        self.open();
        self.stmt(Statement::Break);
        let accept = self.close();
        self.stmt(Statement::If {
            condition,
            accept,
            reject: Default::default(),
        });
    }

    /// Closes the open block as the body of a loop whose continuing block adds 1 to the
    /// `u32` counter behind `counter`, and emits the loop (its body breaks out itself).
    pub fn close_counted_loop(&mut self, counter: H) {
        let body = self.close();
        self.open();
        let i = self.load(counter);
        let one = self.u(1);
        let next = self.bin(BinaryOperator::Add, i, one);
        self.store(counter, next);
        let continuing = self.close();
        self.stmt(Statement::Loop {
            body,
            continuing,
            break_if: None,
        });
    }
}
