//! Rule D11's hypothesis: a field that repeats, read off the expression. Where the scene
//! point enters the field only through `rep(p, c)` with the same constant cell size c (each
//! lane an exact constant, read like [`super::axial`]'s), the field is periodic: `f(p + c k)
//! = f(p)` for every integer vector k on the lanes where `c > 0`, since `rep` itself is
//! (`p - c floor((p + c / 2) / c)`). Its zero set is then periodic too, so the distance
//! from `p + c k` to it is the distance from p, and the field's precision at every point is
//! its precision at the point of one cell that the point is a translate of.

use super::axial::lanes_of;
use crate::ir::{Aabb, Op, Scene};

/// The cell `[-c/2, c/2]` (outward-rounded; a lane with `c = 0`, or whose bounds are
/// narrower than a cell, keeps the bounds' extent) on which the precision of the field
/// over `domain` may be proven, when the field repeats (`None`: it is not known to, or no
/// lane shrinks).
pub fn cell(scene: &Scene, domain: &Aabb) -> Option<Aabb> {
    let g = &scene.field.graph;
    let dim = scene.dim;
    let point: Vec<bool> = g.nodes().map(|(_, n)| matches!(n.op, Op::Arg(_))).collect();
    let is_point = |id: crate::ir::NodeId| point.get(id.index()).copied().unwrap_or(false);
    let mut size: Option<Vec<f64>> = None;
    let mut any = false;
    for (_, node) in g.nodes() {
        let args = node.op.args();
        if !args.iter().any(|&a| is_point(a)) {
            continue;
        }
        // Every use of the point is `rep(point, c)`, with the same exact c.
        let Op::Call(f, xs) = &node.op else {
            return None;
        };
        if scene.function(*f).name != "rep" || xs.len() != 2 || !is_point(xs[0]) || is_point(xs[1])
        {
            return None;
        }
        let lanes: Option<Vec<f64>> = lanes_of(scene, xs[1]).into_iter().collect();
        let lanes =
            lanes.filter(|l| l.len() == dim && l.iter().all(|&c| c >= 0.0 && c.is_finite()))?;
        match &size {
            Some(s) if *s != lanes => return None,
            _ => size = Some(lanes),
        }
        any = true;
    }
    let size = size.filter(|_| any)?;
    let mut out = *domain;
    let mut shrinks = false;
    for (k, &c) in size.iter().enumerate() {
        if c > 0.0 && domain.max[k] - domain.min[k] > c {
            let h = 0.5 * c;
            out.min[k] = (-h).next_down();
            out.max[k] = h.next_up();
            shrinks = true;
        }
    }
    shrinks.then_some(out)
}
