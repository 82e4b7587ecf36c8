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

use crate::analysis::skip::{box_distance, sub_body, Child, Kind, Node, Plan};
use crate::analysis::{self, Analysis};
use crate::eval::tape::{self, Tape, Workspace};
use crate::eval::Real;
use crate::ir::{Aabb, NodeId, ParamValues, Scene};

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
    pub fn new(scene: &Scene, analysis: &Analysis, params: &ParamValues) -> Option<SkipField> {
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
    pub fn analyse(scene: &Scene, params: &ParamValues) -> Option<SkipField> {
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
    pub fn eval<R: Real>(&self, ws: &mut Workspace<R>, dim: usize, pts: [&[R]; 3], out: &mut [R]) {
        let n = out.len();
        let idx: Vec<u32> = (0..n as u32).collect();
        let mut vals = vec![<R as Real>::ZERO; n];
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
    fn eval_node<R: Real>(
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
                    out.fill(<R as Real>::from_f64(f64::NAN));
                }
            }
            Node::Group(kind, children) => {
                let inf = <R as Real>::from_f64(f64::INFINITY);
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
    fn eval_group<R: Real>(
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
        let tol = 64.0 * <R as Real>::EPS;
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
                if near > 0.0 && Real::to_f64(out[j]) <= near {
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
                    let best = Real::to_f64(out[j]);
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
    fn eval_child<R: Real>(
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
        let mut vals = vec![<R as Real>::ZERO; sub.len()];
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

fn gather<R: Real>(pts: [&[R]; 3], idx: &[u32]) -> (Vec<R>, Vec<R>, Vec<R>) {
    let pick = |s: &[R]| idx.iter().map(|&k| s[k as usize]).collect::<Vec<R>>();
    (pick(pts[0]), pick(pts[1]), pick(pts[2]))
}

fn point_of<R: Real>(pts: [&[R]; 3], k: usize, dim: usize) -> [f64; 3] {
    std::array::from_fn(|i| {
        if i < dim {
            Real::to_f64(pts[i][k])
        } else {
            0.0
        }
    })
}

/// Whether every param set is where the facts hold: in its declared range, or at its
/// default when it has none (the analysis takes a param without a range at its default).
fn params_in_range(scene: &Scene, params: &ParamValues) -> bool {
    params.iter().all(|(i, v)| {
        let Some(p) = scene.params.get(i) else {
            return true;
        };
        (0..p.ty.width()).all(|k| match p.range {
            Some((lo, hi)) => v[k] >= lo && v[k] <= hi,
            None => v[k] == p.default[k],
        })
    })
}

/// The subtree at `id` as a field of its own, compiled to a tape with the params set.
fn leaf_tape(scene: &Scene, id: NodeId, params: &ParamValues) -> Tape {
    let sub = Scene {
        field: sub_body(scene, id),
        ..scene.clone()
    };
    let mut tape = Tape::new(&sub);
    for (i, v) in params {
        tape.set_param(i, v);
    }
    tape
}
