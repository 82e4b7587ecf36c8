//! The skip plan of rule K1: which operands of a field's top unions and intersections may be
//! left unevaluated where, from the analysis' boxes.
//!
//! Both consumers read it: the CPU's batched skip field (`render::skip::SkipField`) and the
//! shader option (`codegen::skip`). Unions and intersections are recognised by what they
//! are (`min`/`max`, and library operators declared [`OpRule::Union`] or
//! [`OpRule::Intersect`]), never by name.

use super::Analysis;
use crate::ir::{Aabb, Body, MathFn, NodeId, Op, Scene, Ty};
use crate::stdlib::{self, EntryFacts, Exactness, OpRule};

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

/// Whether `id` is a union or intersection of two scalars, and its operands.
pub fn group_of(scene: &Scene, id: NodeId) -> Option<(Kind, [NodeId; 2])> {
    let node = scene.field.graph.node(id);
    if node.ty != Ty::F32 {
        return None;
    }
    let (kind, args) = match &node.op {
        Op::Math(MathFn::Min, a) => (Kind::Union, a),
        Op::Math(MathFn::Max, a) => (Kind::Intersect, a),
        Op::Call(f, a) => match stdlib::entry(scene.function(*f).entry).map(|e| e.facts) {
            Some(EntryFacts::Operator(OpRule::Union)) => (Kind::Union, a),
            Some(EntryFacts::Operator(OpRule::Intersect)) => (Kind::Intersect, a),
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
