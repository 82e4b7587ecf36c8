//! Intersections whose solid is proven empty: the `inside` boxes of the two operands are
//! disjoint, so no point is inside both and the intersection has no surface.
//!
//! Read from the facts side table and the field graph's operations only; a box fact
//! contains its set, so disjoint boxes are a proof, never a guess.

use super::boxes;
use super::Analysis;
use crate::analysis::skip::{group_of, Kind};
use crate::ir::{Aabb, NodeId, Scene};

/// An intersection whose operands' solids cannot meet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmptyIntersection {
    /// The intersection (`max` or `op_intersect`).
    pub node: NodeId,
    pub operands: [NodeId; 2],
    /// The operands' `inside` boxes, disjoint.
    pub boxes: [Aabb; 2],
}

/// The proven-empty solids of the scene's field.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EmptySolids {
    /// The intersections where emptiness starts: disjoint operand boxes, neither operand
    /// already empty.
    pub intersections: Vec<EmptyIntersection>,
    /// Whether the field's own solid is proven empty (through unions and intersections of
    /// empty solids): the scene has no surface at all.
    pub scene: bool,
}

/// Finds the intersections whose solids are proven empty, and whether the field's is.
pub fn empty_solids(scene: &Scene, analysis: &Analysis) -> EmptySolids {
    let g = &scene.field.graph;
    let mut empty = vec![false; g.len()];
    let mut out = EmptySolids::default();
    for (id, _) in g.nodes() {
        let Some((kind, [a, b])) = group_of(scene, id) else {
            continue;
        };
        let (ea, eb) = (empty[a.index()], empty[b.index()]);
        empty[id.index()] = match kind {
            // A union is empty when both operands are.
            Kind::Union => ea && eb,
            Kind::Intersect if ea || eb => true,
            Kind::Intersect => {
                let boxes = (
                    analysis.facts.get(a.index()).and_then(|f| f.inside.aabb),
                    analysis.facts.get(b.index()).and_then(|f| f.inside.aabb),
                );
                match boxes {
                    (Some(x), Some(y)) if disjoint(&x, &y, scene.dim) => {
                        out.intersections.push(EmptyIntersection {
                            node: id,
                            operands: [a, b],
                            boxes: [x, y],
                        });
                        true
                    }
                    _ => false,
                }
            }
        };
    }
    out.scene = empty
        .get(scene.field.result.index())
        .copied()
        .unwrap_or(false);
    out
}

/// Whether two boxes share no point: separated along some axis of the scene (boxes that
/// touch share their face and are not disjoint).
fn disjoint(a: &Aabb, b: &Aabb, dim: usize) -> bool {
    let apart = (0..dim.min(3)).any(|k| a.max[k] < b.min[k] || b.max[k] < a.min[k]);
    apart && boxes::meet(a, b).is_none()
}
