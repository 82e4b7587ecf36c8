//! Constant folding and simple identities, applied as nodes are added to a [`Graph`].
//!
//! The language computes in f32, so folding evaluates with the interpreter's own f32
//! semantics ([`crate::ir::value::lanes32`]): a folded constant is what the f32
//! interpreter (and so, within the GPU's rounding, a shader) would have computed, and the
//! f64 reference reads the same constant (`(1e8 + 1.0) - 1e8` folds to 0 for both). A
//! result that is not finite in f32 is left unfolded: shader languages have no literal for
//! it, and the checker reports it (`E0406`).

use super::{BinaryOp, Graph, Node, NodeId, Op, Ty, F64};
use crate::ir::value::{lanes32 as l, lanes64};
use crate::span::Span;

pub(crate) enum Folded {
    Existing(NodeId),
    Node(Node),
}

/// The value of a constant node: a literal, or a vector composed of literals.
pub fn const_value(g: &Graph, id: NodeId) -> Option<([f64; 4], Ty)> {
    let node = g.node(id);
    match &node.op {
        Op::Const(x) => Some(([x.0; 4], Ty::F32)),
        Op::Bool(b) => Some(([if *b { 1.0 } else { 0.0 }; 4], Ty::Bool)),
        Op::Compose(parts) => {
            let mut vals = Vec::with_capacity(parts.len());
            for &p in parts.iter() {
                let (v, t) = const_value(g, p)?;
                vals.push((glam::DVec4::from_array(v), t));
            }
            Some((lanes64::compose(&vals, node.ty).to_array(), node.ty))
        }
        _ => None,
    }
}

fn scalar_const(g: &Graph, id: NodeId) -> Option<f64> {
    match g.node(id).op {
        Op::Const(x) => Some(x.0),
        _ => None,
    }
}

/// Adds the constant `v` of type `ty` as literal nodes, if every component is finite.
fn materialize(g: &mut Graph, v: [f64; 4], ty: Ty, span: Span) -> Option<NodeId> {
    match ty {
        Ty::Bool => Some(g.insert(
            Node {
                op: Op::Bool(v[0] != 0.0),
                ty,
            },
            span,
        )),
        Ty::F32 => v[0].is_finite().then(|| {
            g.insert(
                Node {
                    op: Op::Const(F64(v[0])),
                    ty,
                },
                span,
            )
        }),
        _ => {
            let n = ty.width();
            if v[..n].iter().any(|x| !x.is_finite()) {
                return None;
            }
            let parts: Vec<NodeId> = v[..n]
                .iter()
                .map(|&x| {
                    g.insert(
                        Node {
                            op: Op::Const(F64(x)),
                            ty: Ty::F32,
                        },
                        span,
                    )
                })
                .collect();
            Some(g.insert(
                Node {
                    op: Op::Compose(parts.into()),
                    ty,
                },
                span,
            ))
        }
    }
}

/// The node's value in f32 when all its arguments are constants (as f64 lanes).
pub(crate) fn evaluate(g: &Graph, node: &Node) -> Option<[f64; 4]> {
    if matches!(node.op, Op::Compose(_)) {
        return None;
    }
    // The arguments' values on the stack (no operation that folds reads more than four):
    // this runs for every node the lowering adds.
    let mut vals = [(glam::Vec4::ZERO, Ty::F32); 4];
    let (mut n, mut all) = (0, true);
    node.op
        .each_arg(|id| match (const_value(g, id), vals.get_mut(n)) {
            (Some((v, t)), Some(slot)) => {
                *slot = (glam::DVec4::from_array(v).as_vec4(), t);
                n += 1;
            }
            _ => all = false,
        });
    if !all {
        return None;
    }
    let v = l::apply(&node.op, &vals[..n], node.ty)?;
    Some(v.as_dvec4().to_array())
}

pub(crate) fn fold(g: &mut Graph, node: Node, span: Span) -> Folded {
    if let Some(v) = evaluate(g, &node) {
        if let Some(id) = materialize(g, v, node.ty, span) {
            return Folded::Existing(id);
        }
    }
    let same_ty = |g: &Graph, id: NodeId| g.node(id).ty == node.ty;
    match &node.op {
        // x + 0, 0 + x, x - 0, x * 1, 1 * x, x / 1 (same type only, so no broadcast is lost)
        Op::Binary(op, a, b) => {
            let (ca, cb) = (scalar_const(g, *a), scalar_const(g, *b));
            match op {
                BinaryOp::Add if cb == Some(0.0) && same_ty(g, *a) => return Folded::Existing(*a),
                BinaryOp::Add if ca == Some(0.0) && same_ty(g, *b) => return Folded::Existing(*b),
                BinaryOp::Sub if cb == Some(0.0) && same_ty(g, *a) => return Folded::Existing(*a),
                BinaryOp::Mul | BinaryOp::Div if cb == Some(1.0) && same_ty(g, *a) => {
                    return Folded::Existing(*a)
                }
                BinaryOp::Mul if ca == Some(1.0) && same_ty(g, *b) => return Folded::Existing(*b),
                _ => {}
            }
        }
        // --x
        Op::Neg(a) => {
            if let Op::Neg(inner) = g.node(*a).op {
                return Folded::Existing(inner);
            }
        }
        Op::Not(a) => {
            if let Op::Not(inner) = g.node(*a).op {
                return Folded::Existing(inner);
            }
        }
        Op::Swizzle(a, s) => {
            let base = g.node(*a);
            // v.xyz on a vec3 is v
            let identity = s.lanes().iter().enumerate().all(|(i, &l)| i == l as usize);
            if identity && base.ty == node.ty {
                return Folded::Existing(*a);
            }
            // vec3(a, b, c).y is b when every part is a scalar
            if let (Op::Compose(parts), 1) = (&base.op, s.len) {
                if parts.iter().all(|&p| g.node(p).ty == Ty::F32) {
                    if let Some(&p) = parts.get(s.lanes[0] as usize) {
                        return Folded::Existing(p);
                    }
                }
            }
        }
        Op::Select(c, a, b) => {
            if a == b {
                return Folded::Existing(*a);
            }
            if let Op::Bool(v) = g.node(*c).op {
                return Folded::Existing(if v { *a } else { *b });
            }
        }
        _ => {}
    }
    Folded::Node(node)
}
