//! Rule D8's hypothesis: whether a 3D field is symmetric about the y axis, that is, a
//! function of `(|p.xz|, p.y)` alone, read off the expression.
//!
//! Each node of the field gets a class, bottom up:
//! * **point**: the scene point up to a rotation about y by an angle constant in the point,
//!   a shift along y, a scale, and a sign: `(s R p.xz, s p.y + t)`. The point itself,
//!   `rotate_y` of one, one plus or minus a constant whose x and z are exactly 0, its
//!   negation, and one times or divided by a scalar constant in the point;
//! * **plane**: `point.xz`, and it minus an exact `vec2(0)`: a vector in the xz plane that
//!   turns with the point;
//! * **axial**: a value that depends on the point only through `(|p.xz|, p.y)`: `point.y`,
//!   the length of a point or a plane vector, `dot(point, c)` with c's x and z exactly 0,
//!   the library's shapes around the y axis evaluated at a point (`sd_sphere`,
//!   `sd_capped_cylinder`, `sd_cone`, `sd_round_cone`, `sd_torus`, `sd_infinite_cylinder`
//!   with an exact centre 0, `sd_plane` with a normal along y) and `revolve` of a point;
//!   and any operation or call whose operands are all axial or constant in the point;
//! * **constant** in the point, and **other**: everything else (a shape off the axis, a
//!   mirror, a twist).
//!
//! *Why it holds.* A rotation about y maps `(|p.xz|, p.y)` to itself, so a function of them
//! is unchanged by it; `R p.xz` has the length of `p.xz`, and a shift, scale or sign of y
//! moves `p.y` by a map of `p.y` alone. The listed shapes compute only `length(q.xz)`, `q.y`
//! and `length(q)` of their point q (their library bodies), and a function of axial values
//! is axial. Anything not matched is "other", so a miss only forgoes the rule.

use crate::ir::{BinaryOp, MathFn, NodeId, Op, Scene, Ty};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Class {
    Constant,
    Point,
    Plane,
    Axial,
    Other,
}

/// Whether the scene's field is a function of `(|p.xz|, p.y)` (rule D8's hypothesis).
pub fn is_axisymmetric(scene: &Scene) -> bool {
    classes(scene).is_some()
}

/// Each node's class, where the field is symmetric about the y axis (`None`: it is not
/// known to be).
fn classes(scene: &Scene) -> Option<Vec<Class>> {
    if scene.dim != 3 {
        return None;
    }
    let g = &scene.field.graph;
    let mut class: Vec<Class> = Vec::new();
    for (id, node) in g.nodes() {
        let i = id.index();
        if class.len() <= i {
            class.resize(i + 1, Class::Other);
        }
        class[i] = classify(scene, &class, &node.op, node.ty);
    }
    matches!(
        class.get(scene.field.result.index()),
        Some(Class::Axial | Class::Constant)
    )
    .then_some(class)
}

/// The params (indices into `scene.params`) that a field symmetric about the y axis does
/// not depend on (rule D8): each one used, and entering only through values constant in the point
/// that are used as nothing but the angle of a `rotate_y` of a point. Such a turn leaves
/// every axial value as it is (`|R p.xz| = |p.xz|`), so the field is the same at every
/// value of the param, and a proof at one value holds for all. Empty where the field is
/// not known to be symmetric.
pub fn turn_only_params(scene: &Scene) -> Vec<usize> {
    let Some(class) = classes(scene) else {
        return Vec::new();
    };
    let g = &scene.field.graph;
    let n = class.len();
    let c = |id: NodeId| class.get(id.index()).copied().unwrap_or(Class::Other);
    let mut free = Vec::new();
    for k in 0..scene.params.len() {
        // Which nodes the param reaches other than through a turn's angle.
        let mut dep = vec![false; n];
        let mut ok = true;
        let mut used = false;
        for (id, node) in g.nodes() {
            let args = node.op.args();
            let from: Vec<usize> = (0..args.len())
                .filter(|&j| match &node.op {
                    Op::Param(i) => *i as usize == k,
                    _ => dep.get(args[j].index()).copied().unwrap_or(false),
                })
                .collect();
            let this = matches!(&node.op, Op::Param(i) if *i as usize == k);
            used |= this;
            let reached = this || !from.is_empty();
            if !reached {
                continue;
            }
            let turn_angle = match &node.op {
                Op::Call(f, xs) => {
                    scene.function(*f).name == "rotate_y"
                        && xs.len() == 2
                        && c(xs[0]) == Class::Point
                        && from == [1]
                }
                _ => false,
            };
            if turn_angle {
                continue;
            }
            // A value the param reaches must stay constant in the point, its own uses
            // checked in turn.
            if c(id) != Class::Constant {
                ok = false;
                break;
            }
            if let Some(d) = dep.get_mut(id.index()) {
                *d = true;
            }
        }
        if used
            && ok
            && !dep
                .get(scene.field.result.index())
                .copied()
                .unwrap_or(false)
        {
            free.push(k);
        }
    }
    free
}

/// The lanes of a node constant in the point: each its exact value where the node is built
/// from constants that show it (`None`: a param's, or computed).
pub(crate) fn lanes_of(scene: &Scene, id: NodeId) -> Vec<Option<f64>> {
    let g = &scene.field.graph;
    let node = g.node(id);
    let w = node.ty.width();
    let unknown = vec![None; w];
    match &node.op {
        Op::Const(x) => vec![Some(x.0)],
        Op::Neg(a) => lanes_of(scene, *a).iter().map(|v| v.map(|x| -x)).collect(),
        Op::Compose(parts) => {
            let mut out = Vec::new();
            for &p in parts.iter() {
                out.extend(lanes_of(scene, p));
            }
            // A single scalar makes a splat.
            if out.len() == 1 && w > 1 {
                out = vec![out[0]; w];
            }
            if out.len() == w {
                out
            } else {
                unknown
            }
        }
        Op::Swizzle(a, sw) => {
            let lanes = lanes_of(scene, *a);
            sw.lanes()
                .iter()
                .map(|&k| lanes.get(k as usize).copied().flatten())
                .collect()
        }
        _ => unknown,
    }
}

/// A `vec3` constant in the point whose x and z lanes are exactly 0 (a shift along y).
fn on_axis(scene: &Scene, id: NodeId) -> bool {
    let l = lanes_of(scene, id);
    l.len() == 3 && l[0] == Some(0.0) && l[2] == Some(0.0)
}

/// A constant of exact zeros.
fn zero(scene: &Scene, id: NodeId) -> bool {
    lanes_of(scene, id).iter().all(|&v| v == Some(0.0))
}

fn classify(scene: &Scene, class: &[Class], op: &Op, ty: Ty) -> Class {
    use Class::*;
    let c = |id: &NodeId| class.get(id.index()).copied().unwrap_or(Other);
    let args = op.args();
    let all_axial = || args.iter().all(|a| matches!(c(a), Axial | Constant));
    let all_constant = args.iter().all(|a| c(a) == Constant);
    match op {
        Op::Const(_) | Op::Bool(_) | Op::Param(_) => return Constant,
        Op::Arg(0) if ty == Ty::Vec3 => return Point,
        Op::Arg(_) => return Other,
        _ if all_constant => return Constant,
        _ => {}
    }
    match op {
        Op::Swizzle(a, sw) if c(a) == Point => match sw.lanes() {
            [1] => Axial,
            [0, 2] => Plane,
            _ => Other,
        },
        Op::Neg(a) if matches!(c(a), Point | Plane) => c(a),
        Op::Binary(BinaryOp::Add | BinaryOp::Sub, a, b) => match (c(a), c(b)) {
            (Point, Constant) if on_axis(scene, *b) => Point,
            (Constant, Point) if on_axis(scene, *a) => Point,
            (Plane, Constant) if zero(scene, *b) => Plane,
            _ if all_axial() => Axial,
            _ => Other,
        },
        Op::Binary(BinaryOp::Mul, a, b) => match (c(a), c(b)) {
            (Point, Constant) if scene.field.graph.node(*b).ty == Ty::F32 => Point,
            (Constant, Point) if scene.field.graph.node(*a).ty == Ty::F32 => Point,
            _ if all_axial() => Axial,
            _ => Other,
        },
        Op::Binary(BinaryOp::Div, a, b)
            if c(a) == Point && c(b) == Constant && scene.field.graph.node(*b).ty == Ty::F32 =>
        {
            Point
        }
        Op::Math(MathFn::Length, xs) if xs.len() == 1 && matches!(c(&xs[0]), Point | Plane) => {
            Axial
        }
        Op::Math(MathFn::Dot, xs) if xs.len() == 2 => match (c(&xs[0]), c(&xs[1])) {
            (Point, Constant) if on_axis(scene, xs[1]) => Axial,
            (Constant, Point) if on_axis(scene, xs[0]) => Axial,
            _ if all_axial() => Axial,
            _ => Other,
        },
        Op::Call(f, xs) if xs.first().is_some_and(|x| c(x) == Point) => {
            let rest_constant = xs[1..].iter().all(|x| c(x) == Constant);
            match scene.function(*f).name {
                "rotate_y" if rest_constant => Point,
                "revolve" | "sd_sphere" | "sd_capped_cylinder" | "sd_cone" | "sd_round_cone"
                | "sd_torus"
                    if rest_constant =>
                {
                    Axial
                }
                "sd_infinite_cylinder" if rest_constant && zero(scene, xs[1]) => Axial,
                "sd_plane" if rest_constant && on_axis(scene, xs[1]) => Axial,
                _ => Other,
            }
        }
        _ if all_axial() => Axial,
        _ => Other,
    }
}
