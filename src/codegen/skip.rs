//! The `skip_bounded` option: `scene_sdf` with bounding-box guards (rule K1).
//!
//! The field's top unions and intersections follow the interpreter's skip plan
//! ([`crate::analysis::skip::Plan`]): each operand becomes a function `scene_part_K`, and
//! `scene_sdf` folds them into a running `best` value, calling an operand that has a box only
//! when `if dist_to_box < best` says it can matter (for an intersection: when the point is
//! inside the operand's `outside` box or `best < -dist`). Unions of many operands are
//! regrouped by their boxes, so whole groups far from the point are passed over with one test.
//! The value is then still a distance bound, and equal to the plain field wherever the skipped
//! operands are exact outside (inside, for intersections).

use naga::{
    BinaryOperator as B, Expression, Function, FunctionArgument, FunctionResult, Handle,
    MathFunction as M, Statement,
};

use super::builder::{FnBuilder, Types, H};
use crate::analysis;
use crate::analysis::skip::{Child, Kind, Node, Plan};
use crate::ir::{Aabb, Scene};

/// The relative margin box distances are taken short by (64 f32 units of roundoff), so an
/// exact operand's rounded value cannot fall below `best` where it is skipped.
const MARGIN: f32 = 64.0 * f32::EPSILON;

/// The plan for the scene, or why the option leaves `scene_sdf` unguarded.
pub(crate) fn plan(scene: &Scene) -> Result<Plan, String> {
    if let Some(p) = scene.params.iter().find(|p| p.range.is_none()) {
        return Err(format!(
            "parameter `{}` has no declared range, so the boxes would hold only at its default",
            p.name
        ));
    }
    let facts = analysis::analyze(scene, &analysis::Options::default());
    Plan::new(scene, &facts).ok_or_else(|| {
        "the field's top is no union or intersection with a bounded operand".to_string()
    })
}

/// `scene_sdf(p)` over the operand functions `parts` (in [`Plan::leaves`] order).
pub(crate) fn guarded_sdf(
    t: &Types,
    name: &str,
    dim: usize,
    plan: &Plan,
    parts: &[Handle<Function>],
) -> Function {
    let mut fb = FnBuilder::new(name);
    let pty = if dim == 2 { t.vec2 } else { t.vec3 };
    fb.func.arguments.push(FunctionArgument {
        name: Some("p".into()),
        ty: pty,
        binding: None,
    });
    fb.func.result = Some(FunctionResult {
        ty: t.f32,
        binding: None,
    });
    let p = fb.expr(Expression::FunctionArgument(0));
    // 1 + |p|∞: the scale of the rounding error the margin covers.
    let ap = fb.m1(M::Abs, p);
    let mut s = fb.index(ap, 0);
    for k in 1..dim {
        let c = fb.index(ap, k as u32);
        s = fb.m2(M::Max, s, c);
    }
    let one = fb.f(1.0);
    let scale = fb.bin(B::Add, one, s);
    fb.name(scale, "scale");
    let g = Guards {
        t,
        dim,
        p,
        scale,
        parts,
    };
    let value = match &plan.root {
        Node::Leaf(_, k) => g.call(&mut fb, *k),
        Node::Group(kind, children) => {
            let best = g.start(&mut fb, *kind);
            g.group(&mut fb, *kind, children, best);
            fb.load(best)
        }
    };
    fb.stmt(Statement::Return { value: Some(value) });
    fb.finish()
}

struct Guards<'a> {
    t: &'a Types,
    dim: usize,
    p: H,
    scale: H,
    parts: &'a [Handle<Function>],
}

impl Guards<'_> {
    fn call(&self, fb: &mut FnBuilder, k: usize) -> H {
        match self.parts.get(k) {
            Some(f) => fb.call(*f, vec![self.p]),
            // The plan and the parts come from the same list; a missing part would be a
            // compiler bug, and a value that never skips is the safe answer.
            None => fb.f(0.0),
        }
    }

    /// A new `best` local: +huge for a union, -huge for an intersection.
    fn start(&self, fb: &mut FnBuilder, kind: Kind) -> H {
        let init = fb.f(match kind {
            Kind::Union => f32::MAX,
            Kind::Intersect => -f32::MAX,
        });
        fb.local("best", self.t.f32, init)
    }

    /// Folds every child of a group into `best`.
    fn group(&self, fb: &mut FnBuilder, kind: Kind, children: &[Child], best: H) {
        for child in children {
            match child.bx {
                None => self.child(fb, kind, &child.node, best),
                Some(b) => {
                    let cond = self.guard(fb, kind, &b, best);
                    fb.open();
                    self.child(fb, kind, &child.node, best);
                    let accept = fb.close();
                    fb.stmt(Statement::If {
                        condition: cond,
                        accept,
                        reject: Default::default(),
                    });
                }
            }
        }
    }

    fn child(&self, fb: &mut FnBuilder, kind: Kind, node: &Node, best: H) {
        let v = match node {
            Node::Leaf(_, k) => self.call(fb, *k),
            // A nested group of the same kind folds into the same `best`.
            Node::Group(k, children) if *k == kind => {
                self.group(fb, kind, children, best);
                return;
            }
            Node::Group(k, children) => {
                let inner = self.start(fb, *k);
                self.group(fb, *k, children, inner);
                fb.load(inner)
            }
        };
        let b = fb.load(best);
        let folded = match kind {
            Kind::Union => fb.m2(M::Min, b, v),
            Kind::Intersect => fb.m2(M::Max, b, v),
        };
        fb.store(best, folded);
    }

    /// Whether the operand with box `b` must be evaluated: `d <= 0 || d < best` for a
    /// union, `d <= 0 || best < -d` for an intersection, with `d` the distance from `p`
    /// to the box taken short by the margin.
    fn guard(&self, fb: &mut FnBuilder, kind: Kind, b: &Aabb, best: H) -> H {
        let (lo, hi) = (self.corner(fb, b.min, true), self.corner(fb, b.max, false));
        let below = fb.bin(B::Subtract, lo, self.p);
        let above = fb.bin(B::Subtract, self.p, hi);
        let out = fb.m2(M::Max, below, above);
        let zero = fb.f(0.0);
        let zeros = if self.dim == 2 {
            fb.compose(self.t.vec2, vec![zero, zero])
        } else {
            fb.compose(self.t.vec3, vec![zero, zero, zero])
        };
        let out = fb.m2(M::Max, out, zeros);
        let d = fb.m1(M::Length, out);
        let margin = fb.f(MARGIN);
        let reach = fb.bin(B::Add, self.scale, d);
        let slack = fb.bin(B::Multiply, margin, reach);
        let d = fb.bin(B::Subtract, d, slack);
        let inside = fb.bin(B::LessEqual, d, zero);
        let b = fb.load(best);
        let matters = match kind {
            Kind::Union => fb.bin(B::Less, d, b),
            Kind::Intersect => {
                let nd = fb.neg(d);
                fb.bin(B::Less, b, nd)
            }
        };
        fb.bin(B::LogicalOr, inside, matters)
    }

    /// A box corner as an f32 vector, rounded outward (`down` for the minimum corner).
    fn corner(&self, fb: &mut FnBuilder, c: [f64; 3], down: bool) -> H {
        let parts: Vec<H> = (0..self.dim).map(|k| fb.f(round_out(c[k], down))).collect();
        let ty = if self.dim == 2 {
            self.t.vec2
        } else {
            self.t.vec3
        };
        fb.compose(ty, parts)
    }
}

/// `x` rounded to f32 downward (`down`) or upward.
fn round_out(x: f64, down: bool) -> f32 {
    let f = x as f32;
    if !f.is_finite() || f as f64 == x {
        return f;
    }
    let needs = if down { f as f64 > x } else { (f as f64) < x };
    if !needs {
        return f;
    }
    // One f32 step in the wanted direction.
    let bits = f.to_bits();
    let toward_neg = down;
    if f == 0.0 {
        if toward_neg {
            f32::from_bits(0x8000_0001)
        } else {
            f32::from_bits(1)
        }
    } else if (f > 0.0) != toward_neg {
        f32::from_bits(bits + 1)
    } else {
        f32::from_bits(bits - 1)
    }
}
