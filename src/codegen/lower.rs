//! IR bodies to naga functions, one node to one expression, with the interpreter's
//! semantics (`crate::ir::value`).

use naga::{
    BinaryOperator as B, Expression, Function, FunctionArgument, FunctionResult, Handle, Literal,
    MathFunction as M, UnaryOperator,
};

use super::builder::{vector_size, FnBuilder, Types, H};
use super::CodegenError;
use crate::ir::{BinaryOp, Body, MathFn, NodeId, Op, Scene, Ty};

/// What a body may refer to outside itself.
pub(crate) struct Env<'a> {
    pub scene: &'a Scene,
    pub types: Types,
    /// The naga function of each entry of `scene.functions` (filled in order).
    pub functions: &'a [Handle<Function>],
    /// The `Params` uniform and, per scene parameter, its member index (if live).
    pub params: Option<(Handle<naga::GlobalVariable>, &'a [Option<u32>])>,
}

/// A node the lowering cannot read (unreachable for a verified scene: `ir::verify` runs
/// first), reported as the verifier would.
fn malformed(body: &str, node: usize, what: String) -> CodegenError {
    CodegenError::Malformed(crate::ir::verify::VerifyError {
        body: body.to_string(),
        node,
        what,
    })
}

/// Splats an `f32` to the vector type `to`; anything else is returned as is.
fn fit(fb: &mut FnBuilder, h: H, from: Ty, to: Ty) -> H {
    match (from, vector_size(to)) {
        (Ty::F32, Some(size)) => fb.splat(size, h),
        _ => h,
    }
}

const MAX_INLINE_DEPTH: u32 = 32;

/// Lowers `body` to a function called `name`.
pub(crate) fn lower_body(env: &Env, name: &str, body: &Body) -> Result<Function, CodegenError> {
    let mut fb = FnBuilder::new(name);
    for (arg, ty) in &body.args {
        fb.func.arguments.push(FunctionArgument {
            name: Some(arg.clone()),
            ty: env.types.of(*ty),
            binding: None,
        });
    }
    fb.func.result = Some(FunctionResult {
        ty: env.types.of(body.ret),
        binding: None,
    });
    let result = lower_into(env, &mut fb, name, body)?;
    fb.stmt(naga::Statement::Return {
        value: Some(result),
    });
    Ok(fb.finish())
}

/// Lowers `body` into the function `fb` is building, whose arguments are `body`'s, and
/// returns its value (of type `body.ret`); `name` names the body in errors.
pub(crate) fn lower_into(
    env: &Env,
    fb: &mut FnBuilder,
    name: &str,
    body: &Body,
) -> Result<H, CodegenError> {
    let g = &body.graph;
    if body.result.index() >= g.len() {
        return Err(malformed(
            name,
            body.result.index(),
            "the result is not a node of the graph".into(),
        ));
    }
    let live = g.live(body.result);
    let mut vals: Vec<Option<H>> = vec![None; g.len()];
    // How deeply each node's expression nests once the writer inlines it; past
    // `MAX_INLINE_DEPTH` the node is bound to a `let` so the writers (which recurse) and
    // the shader compilers downstream never see very deep expressions.
    let mut depth: Vec<u32> = vec![0; g.len()];
    for (id, node) in g.nodes() {
        if !live[id.index()] {
            continue;
        }
        let get = |a: NodeId| -> Result<(H, Ty), CodegenError> {
            let h = vals.get(a.index()).copied().flatten().ok_or_else(|| {
                malformed(
                    name,
                    id.index(),
                    format!("reads node {}, which is not before it", a.0),
                )
            })?;
            Ok((h, g.node(a).ty))
        };
        let ty = node.ty;
        let h = match &node.op {
            Op::Const(x) => fb.f(x.0 as f32),
            Op::Bool(b) => fb.expr(Expression::Literal(Literal::Bool(*b))),
            Op::Arg(i) => {
                if *i as usize >= body.args.len() {
                    return Err(malformed(
                        name,
                        id.index(),
                        format!("argument {i} of {}", body.args.len()),
                    ));
                }
                fb.expr(Expression::FunctionArgument(*i))
            }
            Op::Param(i) => {
                let member = env.params.and_then(|(global, members)| {
                    Some((global, members.get(*i as usize).copied().flatten()?))
                });
                let Some((global, member)) = member else {
                    return Err(malformed(
                        name,
                        id.index(),
                        format!("param {i} has no uniform slot"),
                    ));
                };
                let base = fb.expr(Expression::GlobalVariable(global));
                let ptr = fb.index(base, member);
                fb.load(ptr)
            }
            Op::Neg(a) => {
                let (a, _) = get(*a)?;
                fb.neg(a)
            }
            Op::Not(a) => {
                let (a, _) = get(*a)?;
                fb.expr(Expression::Unary {
                    op: UnaryOperator::LogicalNot,
                    expr: a,
                })
            }
            Op::Binary(op, a, b) => {
                let (a, at) = get(*a)?;
                let (b, bt) = get(*b)?;
                let op = match op {
                    BinaryOp::Add => B::Add,
                    BinaryOp::Sub => B::Subtract,
                    BinaryOp::Mul => B::Multiply,
                    BinaryOp::Div => B::Divide,
                    BinaryOp::Lt => B::Less,
                    BinaryOp::Le => B::LessEqual,
                    BinaryOp::Gt => B::Greater,
                    BinaryOp::Ge => B::GreaterEqual,
                    BinaryOp::Eq => B::Equal,
                    BinaryOp::Ne => B::NotEqual,
                    BinaryOp::And => B::LogicalAnd,
                    BinaryOp::Or => B::LogicalOr,
                };
                // naga (like WGSL's `*`) multiplies a vector by a scalar directly; the
                // other arithmetic operators need both sides of the same type.
                let (a, b) = if matches!(op, B::Add | B::Subtract | B::Divide) {
                    (fit(fb, a, at, ty), fit(fb, b, bt, ty))
                } else {
                    (a, b)
                };
                fb.bin(op, a, b)
            }
            Op::Math(f, args) => {
                let mut xs = Vec::with_capacity(args.len());
                for a in args.iter() {
                    xs.push(get(*a)?);
                }
                if xs.len() != f.arity() {
                    return Err(malformed(
                        name,
                        id.index(),
                        format!("`{}` with {} arguments", f.name(), xs.len()),
                    ));
                }
                math(fb, *f, &xs, ty)
            }
            Op::Compose(parts) => {
                let mut xs = Vec::with_capacity(parts.len());
                for a in parts.iter() {
                    xs.push(get(*a)?);
                }
                match xs.as_slice() {
                    [(h, Ty::F32)] => fit(fb, *h, Ty::F32, ty),
                    [(h, t)] if *t == ty => *h,
                    _ => {
                        let width: usize = xs.iter().map(|x| x.1.width()).sum();
                        if width != ty.width() || !ty.is_vector() {
                            return Err(malformed(
                                name,
                                id.index(),
                                format!("a {ty} composed of {width} lanes"),
                            ));
                        }
                        fb.compose(env.types.of(ty), xs.iter().map(|x| x.0).collect())
                    }
                }
            }
            Op::Swizzle(a, s) => {
                let (a, at) = get(*a)?;
                let lanes = s.lanes();
                if lanes.iter().any(|&l| l as usize >= at.width()) || lanes.is_empty() {
                    return Err(malformed(
                        name,
                        id.index(),
                        format!("a swizzle reads past the lanes of a {at}"),
                    ));
                }
                match (at.is_vector(), lanes) {
                    (false, _) => fit(fb, a, at, ty),
                    (true, [lane]) => fb.index(a, u32::from(*lane)),
                    (true, lanes) => fb.swizzle(a, lanes),
                }
            }
            Op::Select(c, a, b) => {
                let (c, _) = get(*c)?;
                let (a, at) = get(*a)?;
                let (b, bt) = get(*b)?;
                let a = fit(fb, a, at, ty);
                let b = fit(fb, b, bt, ty);
                fb.select(c, a, b)
            }
            Op::Call(f, args) => {
                let callee = env.functions.get(f.0 as usize).copied().ok_or_else(|| {
                    malformed(
                        name,
                        id.index(),
                        format!("a call of function {}, which does not come before", f.0),
                    )
                })?;
                let params = &env.scene.function(*f).body.args;
                if params.len() != args.len() {
                    return Err(malformed(
                        name,
                        id.index(),
                        "a call with the wrong number of arguments".into(),
                    ));
                }
                let mut xs = Vec::with_capacity(args.len());
                for (a, (_, pt)) in args.iter().zip(params) {
                    let (h, at) = get(*a)?;
                    xs.push(fit(fb, h, at, *pt));
                }
                fb.call(callee, xs)
            }
        };
        if let Some(n) = g.name(id) {
            fb.name(h, n);
        }
        let mut deepest = 0;
        node.op
            .each_arg(|a| deepest = deepest.max(depth[a.index()]));
        let d = 1 + deepest;
        if d > MAX_INLINE_DEPTH {
            fb.name(h, "v");
        }
        depth[id.index()] = if fb.is_bound(h) { 0 } else { d };
        vals[id.index()] = Some(h);
    }
    let result = vals
        .get(body.result.index())
        .copied()
        .flatten()
        .ok_or_else(|| malformed(name, body.result.index(), "no result".into()))?;
    Ok(fit(fb, result, g.node(body.result).ty, body.ret))
}

/// A built-in function; `xs` are the arguments with their types, `ty` the result type.
fn math(fb: &mut FnBuilder, f: MathFn, xs: &[(H, Ty)], ty: Ty) -> H {
    let a = xs[0].0;
    // Element-wise functions take every `f32` argument splatted to the result's type.
    let arg = |fb: &mut FnBuilder, i: usize| fit(fb, xs[i].0, xs[i].1, ty);
    let unary = |fb: &mut FnBuilder, fun| fb.m1(fun, a);
    match f {
        MathFn::Abs => unary(fb, M::Abs),
        MathFn::Sign => unary(fb, M::Sign),
        MathFn::Floor => unary(fb, M::Floor),
        MathFn::Ceil => unary(fb, M::Ceil),
        MathFn::Round => unary(fb, M::Round),
        MathFn::Trunc => unary(fb, M::Trunc),
        MathFn::Fract => unary(fb, M::Fract),
        MathFn::Sqrt => unary(fb, M::Sqrt),
        MathFn::InverseSqrt => unary(fb, M::InverseSqrt),
        MathFn::Exp => unary(fb, M::Exp),
        MathFn::Exp2 => unary(fb, M::Exp2),
        MathFn::Log => unary(fb, M::Log),
        MathFn::Log2 => unary(fb, M::Log2),
        MathFn::Sin => unary(fb, M::Sin),
        MathFn::Cos => unary(fb, M::Cos),
        MathFn::Tan => unary(fb, M::Tan),
        MathFn::Asin => unary(fb, M::Asin),
        MathFn::Acos => unary(fb, M::Acos),
        MathFn::Atan => unary(fb, M::Atan),
        MathFn::Radians => unary(fb, M::Radians),
        MathFn::Degrees => unary(fb, M::Degrees),
        MathFn::Normalize => unary(fb, M::Normalize),
        MathFn::Length => unary(fb, M::Length),
        MathFn::Distance => fb.m2(M::Distance, a, xs[1].0),
        MathFn::Dot => fb.m2(M::Dot, a, xs[1].0),
        MathFn::Cross => fb.m2(M::Cross, a, xs[1].0),
        MathFn::Min | MathFn::Max | MathFn::Pow | MathFn::Step | MathFn::Atan2 => {
            let fun = match f {
                MathFn::Min => M::Min,
                MathFn::Max => M::Max,
                MathFn::Pow => M::Pow,
                MathFn::Step => M::Step,
                _ => M::Atan2,
            };
            let (x, y) = (arg(fb, 0), arg(fb, 1));
            fb.m2(fun, x, y)
        }
        MathFn::Mod => {
            // GLSL's floored `mod`, not WGSL's truncated `%`.
            let (x, y) = (arg(fb, 0), arg(fb, 1));
            let q = fb.bin(B::Divide, x, y);
            let fl = fb.m1(M::Floor, q);
            let m = fb.bin(B::Multiply, y, fl);
            fb.bin(B::Subtract, x, m)
        }
        MathFn::Clamp | MathFn::Mix | MathFn::Smoothstep => {
            let fun = match f {
                MathFn::Clamp => M::Clamp,
                MathFn::Mix => M::Mix,
                _ => M::SmoothStep,
            };
            let (x, y, z) = (arg(fb, 0), arg(fb, 1), arg(fb, 2));
            fb.m3(fun, x, y, z)
        }
    }
}
