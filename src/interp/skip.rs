//! Bounding-box skipping (rule K1 of the precision calculus) for batched evaluation.
//!
//! The top of a scene's field is often a union `min(a, b, ...)` of separate objects. Where a
//! point is farther from an operand's box than the best value found so far, that operand
//! need not be evaluated: K1 says the best value is still a distance bound there, and it is
//! the union's value itself whenever the operand is exact outside (its value is then at least
//! the distance to its box). Dually, in an intersection `max(a, b, ...)`, an operand whose
//! `outside` box (a box holding `{g >= 0}`) the point lies outside is negative there, so it
//! cannot raise a best value that is already at least minus the distance to that box.
//!
//! [`SkipField`] holds the tree of unions and intersections at the top of the field (nested
//! `min`/`max` calls and `op_union`/`op_intersect` flattened), each operand with the box the
//! analysis proves for it, and each leaf compiled to its own [`Tape`]. Evaluating a batch,
//! a union first evaluates each point's nearest operand (by box distance), then only the
//! operands whose box is nearer than the best value so far.
//!
//! Soundness: the boxes are the analysis' `surface`, `inside` and `outside` facts, which hold
//! over the analysis domain (the scene's bounds, which the tracer clips rays to) with the
//! params in their declared ranges; [`SkipField::new`] declines params outside them. A union
//! operand is skipped only outside the hull of its `surface` and `inside` boxes, so the
//! operand is not negative there and skipping cannot lose an inside. Box distances are taken
//! a little short (a relative margin of 64 units of roundoff), so an exact operand's rounded
//! value cannot fall below the best value at a skipped point.

use crate::analysis::{self, Analysis};
use crate::interp::tape::{self, Tape, Workspace};
use crate::interp::trace;
use crate::ir::{Aabb, Body, MathFn, NodeId, Op, Scene, Ty};
use crate::stdlib::Exactness;

/// A float type the skip field evaluates in.
pub trait SkipReal: trace::Real + tape::Real {}

impl<T: trace::Real + tape::Real> SkipReal for T {}

/// Whether a group is a union (`min`) or an intersection (`max`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Union,
    Intersect,
}

/// A node of the skip plan.
#[derive(Clone, Debug)]
pub enum Node {
    /// An operand: the field node, and its index among the plan's leaves.
    Leaf(NodeId, usize),
    Group(Kind, Vec<Child>),
}

/// An operand of a group.
#[derive(Clone, Debug)]
pub struct Child {
    pub node: Node,
    /// For a union operand: a box outside which it is not negative and at least the
    /// distance to the box where it is exact outside; for an intersection operand: a box
    /// outside which it is negative. `None`: never skipped.
    pub bx: Option<Aabb>,
}

/// Which operands of a field's top unions and intersections can be skipped where, from
/// the analysis' boxes: what the CPU [`SkipField`] and the shader option both follow.
#[derive(Clone, Debug)]
pub struct Plan {
    pub root: Node,
    /// The leaves, in [`Node::Leaf`] index order.
    pub leaves: Vec<NodeId>,
    /// Operands that have a box (regrouped unions not counted).
    pub skippable: usize,
    /// Whether every skippable union operand is proven exact outside and every skippable
    /// intersection operand exact inside: skipping then changes no value (up to rounding
    /// ties and the sign of zero).
    pub exact: bool,
}

impl Plan {
    /// The plan of `scene`'s field. `None` when its top is no union or intersection with
    /// an operand that has a box.
    pub fn new(scene: &Scene, analysis: &Analysis) -> Option<Plan> {
        let mut leaves = Vec::new();
        let mut skippable = 0;
        let mut exact = true;
        let root = scene.field.result;
        let kind = group_kind(scene, root)?;
        let node = build(
            scene,
            analysis,
            root,
            kind,
            &mut leaves,
            &mut skippable,
            &mut exact,
        );
        (skippable > 0).then_some(Plan {
            root: node,
            leaves,
            skippable,
            exact,
        })
    }
}

/// The subtree at `id` of the scene's field as a body of its own (same argument).
pub fn sub_body(scene: &Scene, id: NodeId) -> Body {
    let (graph, result) = scene.field.graph.compact(id);
    Body {
        graph,
        args: scene.field.args.clone(),
        ret: Ty::F32,
        result,
    }
}

/// The top unions and intersections of a field, with boxes, for K1 skipping.
#[derive(Clone, Debug)]
pub struct SkipField {
    root: Node,
    tapes: Vec<Tape>,
    /// Where the facts hold (the analysis domain); points outside it skip nothing.
    domain: Option<Aabb>,
    skippable: usize,
    exact: bool,
}

impl SkipField {
    /// The skip field of `scene` from its analysis, with params at `params` (index, value;
    /// the rest at their defaults). `None` when there is no [`Plan`], or when a param lies
    /// outside the range the facts were proven for.
    pub fn new(
        scene: &Scene,
        analysis: &Analysis,
        params: &[(usize, [f64; 4])],
    ) -> Option<SkipField> {
        if !params_in_range(scene, params) {
            return None;
        }
        let plan = Plan::new(scene, analysis)?;
        let tapes = plan
            .leaves
            .iter()
            .map(|&id| leaf_tape(scene, id, params))
            .collect();
        Some(SkipField {
            root: plan.root,
            tapes,
            domain: analysis.domain,
            skippable: plan.skippable,
            exact: plan.exact,
        })
    }

    /// Builds the analysis with default options and then the skip field.
    pub fn analyse(scene: &Scene, params: &[(usize, [f64; 4])]) -> Option<SkipField> {
        let a = analysis::analyze(scene, &analysis::Options::default());
        SkipField::new(scene, &a, params)
    }

    /// How many operands have a box and can be skipped.
    pub fn skippable(&self) -> usize {
        self.skippable
    }

    /// How many tapes the leaves were compiled to.
    pub fn leaves(&self) -> usize {
        self.tapes.len()
    }

    /// Whether skipping provably leaves every value as it is (every skippable operand exact
    /// on the side it is skipped on), up to rounding ties.
    pub fn is_exact(&self) -> bool {
        self.exact
    }

    /// The K1 field at the points `pts` (x, y, z slices of `out.len()`; z unused in 2D).
    pub fn eval<R: SkipReal>(
        &self,
        ws: &mut Workspace<R>,
        dim: usize,
        pts: [&[R]; 3],
        out: &mut [R],
    ) {
        let n = out.len();
        let idx: Vec<u32> = (0..n as u32).collect();
        let mut vals = vec![<R as tape::Real>::ZERO; n];
        self.eval_node(&self.root, None, ws, dim, pts, &idx, &mut vals);
        out.copy_from_slice(&vals);
    }

    fn in_domain(&self, p: &[f64; 3], dim: usize) -> bool {
        self.domain
            .is_none_or(|d| (0..dim.min(3)).all(|k| p[k] >= d.min[k] && p[k] <= d.max[k]))
    }

    /// `node` at the points `idx` (indices into `pts`), into `out` (one per index). A group
    /// of the same kind as its parent starts from the parent's best values (`init`, one per
    /// index), so it can skip more; folding its result into the parent changes nothing else.
    #[allow(clippy::too_many_arguments)]
    fn eval_node<R: SkipReal>(
        &self,
        node: &Node,
        init: Option<(Kind, &[R])>,
        ws: &mut Workspace<R>,
        dim: usize,
        pts: [&[R]; 3],
        idx: &[u32],
        out: &mut [R],
    ) {
        match node {
            Node::Leaf(_, i) => {
                let (xs, ys, zs) = gather(pts, idx);
                if self.tapes[*i].eval(ws, &xs, &ys, &zs, out).is_err() {
                    out.fill(<R as tape::Real>::from_f64(f64::NAN));
                }
            }
            Node::Group(kind, children) => {
                let inf = <R as tape::Real>::from_f64(f64::INFINITY);
                match init {
                    Some((k, best)) if k == *kind => out.copy_from_slice(best),
                    _ if *kind == Kind::Union => out.fill(inf),
                    _ => out.fill(-inf),
                }
                self.eval_group(*kind, children, ws, dim, pts, idx, out)
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn eval_group<R: SkipReal>(
        &self,
        kind: Kind,
        children: &[Child],
        ws: &mut Workspace<R>,
        dim: usize,
        pts: [&[R]; 3],
        idx: &[u32],
        out: &mut [R],
    ) {
        let n = idx.len();
        let tol = 64.0 * <R as trace::Real>::EPS;
        // Each point once in f64, with its rounding scale; `None` outside the domain, where
        // the facts say nothing and nothing is skipped.
        let ps: Vec<Option<([f64; 3], f64)>> = idx
            .iter()
            .map(|&k| {
                let p = point_of(pts, k as usize, dim);
                self.in_domain(&p, dim)
                    .then(|| (p, p.iter().fold(1.0f64, |m, x| m.max(x.abs()))))
            })
            .collect();
        // Box distances (taken short by the margin) of every point to every boxed child.
        let dist: Vec<Option<Vec<f64>>> = children
            .iter()
            .map(|c| {
                c.bx.map(|b| {
                    ps.iter()
                        .map(|q| match q {
                            Some((p, scale)) => {
                                let d = box_distance(&b, p, dim);
                                d - tol * (scale + d)
                            }
                            None => f64::NEG_INFINITY,
                        })
                        .collect()
                })
            })
            .collect();
        let mut done = vec![false; children.len() * n];
        if kind == Kind::Union {
            // Each point's nearest boxed child first: it usually holds the best value.
            let mut nearest: Vec<Option<usize>> = vec![None; n];
            for (j, p) in nearest.iter_mut().enumerate() {
                let mut near = f64::INFINITY;
                for (c, d) in dist.iter().enumerate() {
                    if let Some(d) = d {
                        if d[j] < near {
                            near = d[j];
                            *p = Some(c);
                        }
                    }
                }
                // Already nearer than the nearest box (a parent's best): every boxed child
                // is skipped below.
                if near > 0.0 && trace::Real::to_f64(out[j]) <= near {
                    *p = None;
                }
            }
            for c in 0..children.len() {
                let sel: Vec<usize> = (0..n).filter(|&j| nearest[j] == Some(c)).collect();
                self.eval_child(kind, &children[c], &sel, ws, dim, pts, idx, out);
                for j in sel {
                    done[c * n + j] = true;
                }
            }
        }
        for (c, child) in children.iter().enumerate() {
            let sel: Vec<usize> = (0..n)
                .filter(|&j| {
                    if done[c * n + j] {
                        return false;
                    }
                    let Some(d) = &dist[c] else { return true };
                    let best = trace::Real::to_f64(out[j]);
                    let skip = match kind {
                        // K1: the child is at least the box distance there.
                        Kind::Union => d[j] > 0.0 && best <= d[j],
                        // The dual: outside the outside box the child is negative.
                        Kind::Intersect => d[j] > 0.0 && best >= -d[j],
                    };
                    !skip
                })
                .collect();
            self.eval_child(kind, child, &sel, ws, dim, pts, idx, out);
        }
    }

    /// Evaluates `child` at the points `sel` (positions in `idx`) and folds it into `out`.
    #[allow(clippy::too_many_arguments)]
    fn eval_child<R: SkipReal>(
        &self,
        kind: Kind,
        child: &Child,
        sel: &[usize],
        ws: &mut Workspace<R>,
        dim: usize,
        pts: [&[R]; 3],
        idx: &[u32],
        out: &mut [R],
    ) {
        if sel.is_empty() {
            return;
        }
        let sub: Vec<u32> = sel.iter().map(|&j| idx[j]).collect();
        let best: Vec<R> = sel.iter().map(|&j| out[j]).collect();
        let mut vals = vec![<R as tape::Real>::ZERO; sub.len()];
        self.eval_node(
            &child.node,
            Some((kind, &best)),
            ws,
            dim,
            pts,
            &sub,
            &mut vals,
        );
        for (&j, &v) in sel.iter().zip(&vals) {
            // As the tape's `min` and `max`: the new operand wins only when strictly better.
            let b = out[j];
            out[j] = match kind {
                Kind::Union => tape::binary(tape::Binary::Min, b, v),
                Kind::Intersect => tape::binary(tape::Binary::Max, b, v),
            };
        }
    }
}

fn gather<R: SkipReal>(pts: [&[R]; 3], idx: &[u32]) -> (Vec<R>, Vec<R>, Vec<R>) {
    let pick = |s: &[R]| idx.iter().map(|&k| s[k as usize]).collect::<Vec<R>>();
    (pick(pts[0]), pick(pts[1]), pick(pts[2]))
}

fn point_of<R: SkipReal>(pts: [&[R]; 3], k: usize, dim: usize) -> [f64; 3] {
    std::array::from_fn(|i| {
        if i < dim {
            trace::Real::to_f64(pts[i][k])
        } else {
            0.0
        }
    })
}

/// The Euclidean distance from `p` to the box (0 inside), over the first `dim` axes.
pub fn box_distance(b: &Aabb, p: &[f64; 3], dim: usize) -> f64 {
    let s: f64 = (0..dim.min(3))
        .map(|k| {
            let d = (b.min[k] - p[k]).max(p[k] - b.max[k]).max(0.0);
            d * d
        })
        .sum();
    s.sqrt()
}

/// Whether every param set is where the facts hold: in its declared range, or at its
/// default when it has none (the analysis takes a param without a range at its default).
fn params_in_range(scene: &Scene, params: &[(usize, [f64; 4])]) -> bool {
    params.iter().all(|(i, v)| {
        let Some(p) = scene.params.get(*i) else {
            return true;
        };
        (0..p.ty.width()).all(|k| match p.range {
            Some((lo, hi)) => v[k] >= lo && v[k] <= hi,
            None => v[k] == p.default[k],
        })
    })
}

/// Whether `id` is a union or intersection of two scalars, and its operands.
pub(crate) fn group_of(scene: &Scene, id: NodeId) -> Option<(Kind, [NodeId; 2])> {
    let node = scene.field.graph.node(id);
    if node.ty != Ty::F32 {
        return None;
    }
    let (kind, args) = match &node.op {
        Op::Math(MathFn::Min, a) => (Kind::Union, a),
        Op::Math(MathFn::Max, a) => (Kind::Intersect, a),
        Op::Call(f, a) => match scene.function(*f).name {
            "op_union" => (Kind::Union, a),
            "op_intersect" => (Kind::Intersect, a),
            _ => return None,
        },
        _ => return None,
    };
    match args.as_ref() {
        [a, b]
            if scene.field.graph.node(*a).ty == Ty::F32
                && scene.field.graph.node(*b).ty == Ty::F32 =>
        {
            Some((kind, [*a, *b]))
        }
        _ => None,
    }
}

fn group_kind(scene: &Scene, id: NodeId) -> Option<Kind> {
    group_of(scene, id).map(|(k, _)| k)
}

/// Below this many IR nodes (library bodies counted), a nested group of the same kind is
/// kept as one operand: evaluating it whole is cheaper than testing boxes for its parts.
const SMALL: usize = 96;

/// The IR nodes `id` depends on, counting each library call with its body's nodes.
fn cost(scene: &Scene, id: NodeId) -> usize {
    let g = &scene.field.graph;
    let live = g.live(id);
    g.nodes()
        .filter(|(n, _)| live[n.index()])
        .map(|(_, node)| match &node.op {
            Op::Call(f, _) => 1 + scene.function(*f).body.graph.len(),
            _ => 1,
        })
        .sum()
}

/// The operands of the flattened group of `kind` rooted at `id`, in order.
fn operands(scene: &Scene, id: NodeId, kind: Kind, root: bool, out: &mut Vec<NodeId>) {
    match group_of(scene, id) {
        Some((k, [a, b])) if k == kind && (root || cost(scene, id) >= SMALL) => {
            operands(scene, a, kind, false, out);
            operands(scene, b, kind, false, out);
        }
        _ => out.push(id),
    }
}

fn build(
    scene: &Scene,
    analysis: &Analysis,
    id: NodeId,
    kind: Kind,
    leaves: &mut Vec<NodeId>,
    skippable: &mut usize,
    exact: &mut bool,
) -> Node {
    let mut ops = Vec::new();
    operands(scene, id, kind, true, &mut ops);
    let children = ops
        .into_iter()
        .map(|op| {
            let facts = analysis.node(op);
            let bx = match kind {
                Kind::Union => match (facts.surface.aabb, facts.inside.aabb) {
                    (Some(s), Some(i)) => Some(hull(&s, &i)),
                    _ => None,
                },
                Kind::Intersect => facts.outside.aabb,
            };
            if bx.is_some() {
                *skippable += 1;
                let e = facts.exactness();
                let ok = match kind {
                    Kind::Union => matches!(e, Exactness::Exact | Exactness::ExactOutside),
                    Kind::Intersect => matches!(e, Exactness::Exact | Exactness::ExactInside),
                };
                *exact &= ok;
            }
            let node = match group_kind(scene, op) {
                Some(k) if k != kind => build(scene, analysis, op, k, leaves, skippable, exact),
                _ => {
                    leaves.push(op);
                    Node::Leaf(op, leaves.len() - 1)
                }
            };
            Child { node, bx }
        })
        .collect();
    if kind == Kind::Union {
        Node::Group(kind, regroup(children))
    } else {
        Node::Group(kind, children)
    }
}

/// Operands per union node of the regrouped tree.
const FANOUT: usize = 4;

/// Regroups a union's operands with boxes into a tree of unions by their boxes (split at the
/// median along the longest axis of their centres), each new union with the hull of its
/// operands' boxes. `min` is associative and commutative, so the value is the same (up to
/// the sign of zero and NaN), and whole groups far from a point are skipped at once.
fn regroup(children: Vec<Child>) -> Vec<Child> {
    let (boxed, mut out): (Vec<Child>, Vec<Child>) =
        children.into_iter().partition(|c| c.bx.is_some());
    if boxed.len() <= FANOUT {
        out.extend(boxed);
        return out;
    }
    out.extend(split(boxed));
    out
}

fn split(mut items: Vec<Child>) -> Vec<Child> {
    if items.len() <= FANOUT {
        return items;
    }
    let centre = |c: &Child, k: usize| c.bx.map_or(0.0, |b| 0.5 * (b.min[k] + b.max[k]));
    let axis = (0..3)
        .max_by(|&a, &b| {
            let spread = |k| {
                let (lo, hi) = items
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), c| {
                        (l.min(centre(c, k)), h.max(centre(c, k)))
                    });
                hi - lo
            };
            spread(a).total_cmp(&spread(b))
        })
        .unwrap_or(0);
    items.sort_by(|a, b| centre(a, axis).total_cmp(&centre(b, axis)));
    let right = items.split_off(items.len() / 2);
    [items, right]
        .into_iter()
        .map(|half| {
            let bx = half.iter().filter_map(|c| c.bx).reduce(|a, b| hull(&a, &b));
            Child {
                node: Node::Group(Kind::Union, split(half)),
                bx,
            }
        })
        .collect()
}

fn hull(a: &Aabb, b: &Aabb) -> Aabb {
    let mut out = *a;
    for k in 0..3 {
        out.min[k] = a.min[k].min(b.min[k]);
        out.max[k] = a.max[k].max(b.max[k]);
    }
    out
}

/// The subtree at `id` as a field of its own, compiled to a tape with the params set.
fn leaf_tape(scene: &Scene, id: NodeId, params: &[(usize, [f64; 4])]) -> Tape {
    let sub = Scene {
        field: sub_body(scene, id),
        ..scene.clone()
    };
    let mut tape = Tape::new(&sub);
    for (i, v) in params {
        tape.set_param(*i, *v);
    }
    tape
}
