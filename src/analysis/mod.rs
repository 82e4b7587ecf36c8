//! The analysis: facts of the precision calculus for every node of the scene's field.
//!
//! It reads the scene IR and nothing else, and writes a side table indexed by
//! [`NodeId`]: one [`Facts`] per node of `scene.field` (Lipschitz bound, precision with its
//! region, exactness class, `inside` / `outside` / `surface` boxes, value ranges, stretch
//! facts of point-valued nodes), each with the rule that produced it and whether it is
//! proven or estimated by sampling. The rules are those of
//! `shared/design/precision-calculus.md`; the code cites them (`// rule T1`).
//!
//! The analysis domain is the scene's `bounds` when it has them, else all of space (ranges
//! are then mostly unbounded, and rules that need a sup, L5 and L6, answer unknown). Library
//! calls are analysed through their bodies with the caller's argument facts, refined by what
//! their [`crate::stdlib::Entry`] declares ([`crate::stdlib::EntryFacts`]).
//!
//! The one law: a fact never claims more than is true; unknown is an honest answer.

// Index loops over lanes and coordinates read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod axial;
mod boxes;
mod cells;
pub use cells::symmetric_axes;
mod csg;
mod describe;
mod empty;
mod facts;
pub mod interval;
mod map;
pub mod mirror;
mod prims;
pub mod prove;
pub mod reference;
mod rule;
mod rules;
pub mod sigma;
pub mod skip;
/// The old path of [`crate::eval::nodes`], kept for one release.
pub use crate::eval::nodes as eval;
pub mod periodic;
mod t1;

use std::cell::OnceCell;

use glam::DVec4;

pub use describe::{describe, exactness_name};
pub use empty::{empty_solids, EmptyIntersection, EmptySolids};
pub use facts::{
    Affine, BoxFact, CellLane, Cells, Contact, Facts, Form, Hazard, Precision, Region, Status, Warp,
};
pub use interval::Interval;
pub use map::{
    precision_map, precision_map_by, precision_map_slice, precision_map_with, MapError,
    MapProgress, PrecisionMap, Sampling, Slice,
};
pub use rule::{text as rule_text, Rule};

use crate::eval::nodes::NodeEval;
use crate::eval::Tape;
use crate::ir::{Aabb, BinaryOp, Node, NodeId, Op, Scene, Ty, F64};

/// δ of Theorem 1 when none is given: the tracers' default tolerance ε, as in the paper,
/// where δ is the distance below which sphere tracing stops.
pub const DEFAULT_DELTA: f64 = 1e-3;

/// How the analysis samples and what it reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// δ of Theorem 1's region; default [`DEFAULT_DELTA`] (the tracers' ε).
    pub delta: Option<f64>,
    /// Cells per axis of the sampled zero sets (rule S2) in 2D and 3D.
    pub grid_2d: usize,
    pub grid_3d: usize,
    /// Divide a field whose Lipschitz bound exceeds 1 by that bound ([`normalize`]).
    pub normalize: bool,
    /// Prove over the bounds by subdivision ([`prove`]) what the rules leave open, within
    /// this budget. Off by default: a proof takes up to a few seconds.
    pub prove: Option<prove::Budget>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            delta: None,
            grid_2d: 256,
            grid_3d: 20,
            normalize: false,
            prove: None,
        }
    }
}

/// The facts of one scene.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// Facts per node of `scene.field.graph`, indexed by [`NodeId`].
    pub facts: Vec<Facts>,
    pub result: NodeId,
    /// The analysis domain (`None`: all of space).
    pub domain: Option<Aabb>,
    /// The normalisation plan, when one was asked for and applies.
    pub normalize: Option<Normalize>,
    /// The proof over the bounds, when one was asked for and the scene has bounds.
    pub proof: Option<prove::Proof>,
}

impl Analysis {
    /// The facts of the scene's field.
    pub fn scene(&self) -> &Facts {
        &self.facts[self.result.index()]
    }

    pub fn node(&self, id: NodeId) -> &Facts {
        &self.facts[id.index()]
    }
}

/// Dividing the field by `divisor` (its Lipschitz bound, above 1) makes it a distance
/// bound; precision divides by the same factor (rule P4 with k = 1 / divisor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normalize {
    pub divisor: f64,
    pub rule: Rule,
}

/// The normalisation plan for facts: `Some` when the Lipschitz bound is known and above 1.
pub fn normalize(facts: &Facts) -> Option<Normalize> {
    // The Lipschitz bound when known; else a closer factor, which is all that dividing
    // needs for the field never to over-estimate the distance (Definition 3).
    let (l, rule) = match facts.lipschitz() {
        Some(l) => (l, Rule::P4),
        None => (facts.closer.map(|(q, _)| q)?, Rule::P4Closer),
    };
    (l > 1.0).then_some(Normalize { divisor: l, rule })
}

/// The scene whose field is `k * field`, with `k` the largest `f32` at or below
/// `1 / plan.divisor`: what `sdfc compile --normalize` and `sdfc render --normalize` run.
/// Rounding `k` down keeps the product a distance bound in both precisions (the constant
/// is read as f64 by the reference and rounded once to f32 by the shader and the f32
/// evaluator, and both roundings give the same value).
pub fn normalized_scene(scene: &Scene, plan: &Normalize) -> Scene {
    let mut out = scene.clone();
    let k = scale_below(plan.divisor);
    let span = out.field.graph.span(out.field.result);
    let c = out.field.graph.add(
        Node {
            op: Op::Const(F64(k)),
            ty: Ty::F32,
        },
        span,
    );
    out.field.result = scaled_into_groups(&mut out, scene, scene.field.result, c);
    out
}

/// `k * f` for the node `id` of `scene`'s field (`k` the node `c` of `out`'s), with the
/// product taken into the operands of the unions and intersections at the top:
/// `min(k * a, k * b)` is `k * min(a, b)` to the bit for `k > 0` (rounding is monotonic),
/// and keeps the operands apart for rule K1 (`--skip-bounded`).
fn scaled_into_groups(out: &mut Scene, scene: &Scene, id: NodeId, c: NodeId) -> NodeId {
    let graph = &scene.field.graph;
    let span = graph.span(id);
    if let Some((_, [a, b])) = crate::analysis::skip::group_of(scene, id) {
        // The group's own operation (a `min`/`max`, or a call of `op_union`/`op_intersect`)
        // over the scaled operands.
        let rebuilt = |sa: NodeId, sb: NodeId| match &graph.node(id).op {
            Op::Math(m, _) => Some(Op::Math(*m, vec![sa, sb].into())),
            Op::Call(f, _) => Some(Op::Call(*f, vec![sa, sb].into())),
            _ => None,
        };
        if rebuilt(a, b).is_some() {
            let sa = scaled_into_groups(out, scene, a, c);
            let sb = scaled_into_groups(out, scene, b, c);
            if let Some(op) = rebuilt(sa, sb) {
                return out.field.graph.add(Node { op, ty: Ty::F32 }, span);
            }
        }
    }
    out.field.graph.add(
        Node {
            op: Op::Binary(BinaryOp::Mul, id, c),
            ty: Ty::F32,
        },
        span,
    )
}

/// The largest f32 value at or below `1 / divisor` (for `divisor > 1`).
fn scale_below(divisor: f64) -> f64 {
    let exact = 1.0 / divisor;
    let mut k = exact as f32;
    if f64::from(k) > exact && k > 0.0 {
        k = f32::from_bits(k.to_bits() - 1);
    }
    f64::from(k)
}

/// What the rules share while they walk one scene.
pub(crate) struct Ctx<'s> {
    pub scene: &'s Scene,
    pub dim: usize,
    pub domain: Option<Aabb>,
    pub delta: f64,
    pub opts: &'s Options,
    pub eval: NodeEval<'s>,
    witness_points: OnceCell<Vec<[f64; 3]>>,
    /// Precision outside that the prover proved of nodes of the scene's field on their own,
    /// which the rules above them then use (rule D12).
    proven: Vec<(NodeId, f64)>,
}

impl Ctx<'_> {
    /// The field graph's scalar node `id` compiled alone to a tape (only the nodes it
    /// depends on, params at their defaults): what the sampled rules evaluate on many
    /// points. Its f64 values are `eval`'s values of the node, bit for bit.
    pub(crate) fn node_tape(&self, id: NodeId) -> Tape {
        let f = &self.scene.field;
        let (graph, result) = f.graph.compact(id);
        let ret = graph.node(result).ty;
        let sub = Scene {
            file: self.scene.file,
            dim: self.dim,
            field: crate::ir::Body {
                graph,
                args: f.args.clone(),
                ret,
                result,
            },
            color: None,
            functions: self.scene.functions.clone(),
            params: self.scene.params.clone(),
            bounds: self.scene.bounds,
            camera: None,
        };
        Tape::new(&sub)
    }

    /// The field at many points given as `[x, y, z]`, evaluated with `tape` over threads.
    pub(crate) fn eval_points(tape: &Tape, pts: &[[f64; 3]]) -> Vec<f64> {
        let [xs, ys, zs] = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).collect::<Vec<_>>());
        let mut out = vec![f64::NAN; pts.len()];
        // The slices are built with one length, so the tape cannot refuse them.
        let _ = tape.eval_many(&xs, &ys, &zs, &mut out);
        out
    }

    /// A grid over the domain: the witness points.
    fn witness_points(&self) -> &[[f64; 3]] {
        self.witness_points.get_or_init(|| {
            let Some(d) = self.domain else {
                return Vec::new();
            };
            let n: usize = if self.dim == 2 { 64 } else { 16 };
            let mut out = Vec::new();
            let nz = if self.dim == 3 { n } else { 1 };
            for k in 0..nz {
                for j in 0..n {
                    for i in 0..n {
                        let t = |c: usize, k: usize| {
                            d.min[k] + (d.max[k] - d.min[k]) * (c as f64 + 0.5) / n as f64
                        };
                        out.push([t(i, 0), t(j, 1), if self.dim == 3 { t(k, 2) } else { 0.0 }]);
                    }
                }
            }
            out
        })
    }

    /// Whether sampled points show `h` (min / max of the two nodes, b negated for a
    /// difference) both below and above zero by more than rounding could explain.
    /// A thin solid can fall between grid points, so the lowest and highest grid points
    /// start a pattern search before the answer is no. Only the two operands' nodes are
    /// evaluated, so a site costs the size of its operands, not of the scene.
    pub(crate) fn witnesses(&self, (a, b, kind): (NodeId, NodeId, t1::Kind)) -> bool {
        let h_of = |v: &[DVec4]| {
            let (x, y) = (v[a.index()].x, v[b.index()].x);
            let h = match kind {
                t1::Kind::Union => x.min(y),
                t1::Kind::Intersect => x.max(y),
                t1::Kind::Subtract => x.max(-y),
            };
            (h, 1e-9 * (1.0 + x.abs() + y.abs()))
        };
        let Some(d) = self.domain else { return false };
        let cone = self.eval.cone(&[a, b]);
        let buf = std::cell::RefCell::new(Vec::new());
        let h_at = |p: &[f64; 3]| {
            let mut buf = buf.borrow_mut();
            self.eval.eval_cone(&cone, &p[..self.dim], &mut buf);
            h_of(&buf)
        };
        let (mut lo, mut hi) = ((f64::INFINITY, [0.0; 3]), (f64::NEG_INFINITY, [0.0; 3]));
        // The grid on the operands' tapes, in one batch each: the same values as `h_at`.
        let grid = self.witness_points();
        let xa = Self::eval_points(&self.node_tape(a), grid);
        let xb = Self::eval_points(&self.node_tape(b), grid);
        let mut v = vec![DVec4::ZERO; a.index().max(b.index()) + 1];
        for (i, p) in grid.iter().enumerate() {
            v[a.index()].x = xa[i];
            v[b.index()].x = xb[i];
            let (h, _) = h_of(&v);
            if h < lo.0 {
                lo = (h, *p);
            }
            if h > hi.0 {
                hi = (h, *p);
            }
        }
        let search = |start: [f64; 3], sign: f64| -> bool {
            let mut p = start;
            let mut step = (d.max[0] - d.min[0]) / 64.0;
            let mut best = sign * h_at(&p).0;
            for _ in 0..200 {
                let (h, m) = h_at(&p);
                if sign * h < -m {
                    return true;
                }
                let mut moved = false;
                for k in 0..self.dim {
                    for s in [-1.0, 1.0] {
                        let mut q = p;
                        q[k] = (q[k] + s * step).clamp(d.min[k], d.max[k]);
                        let hq = sign * h_at(&q).0;
                        if hq < best {
                            best = hq;
                            p = q;
                            moved = true;
                        }
                    }
                }
                if !moved {
                    step *= 0.5;
                    if step < 1e-9 {
                        break;
                    }
                }
            }
            false
        };
        search(lo.1, 1.0) && search(hi.1, -1.0)
    }
}

/// What the prover takes from the rules' facts of each node of the field (rules D0 per
/// node, D5 and D6): nothing of a node that may be NaN.
pub fn node_facts(facts: &[Facts]) -> Vec<prove::NodeFact> {
    facts
        .iter()
        .map(|f| prove::NodeFact {
            lipschitz: f.lipschitz.filter(|_| f.ty == Ty::F32 && !f.may_nan),
            q_out: f.q_out.map(|(q, _)| q).filter(|_| !f.may_nan),
            q_in: f.q_in.map(|(q, _)| q).filter(|_| !f.may_nan),
            blend: f
                .blend
                .filter(|_| !f.may_nan)
                .map(|(a, b, kind, k)| (a.index(), b.index(), kind, k)),
        })
        .collect()
}

/// Analyses the scene's field.
pub fn analyze(scene: &Scene, opts: &Options) -> Analysis {
    let domain = scene.bounds.filter(|b| {
        (0..scene.dim).all(|k| b.min[k].is_finite() && b.max[k].is_finite() && b.min[k] < b.max[k])
    });
    let delta = opts.delta.unwrap_or(DEFAULT_DELTA);
    let mut cx = Ctx {
        scene,
        dim: scene.dim,
        domain,
        delta,
        opts,
        eval: NodeEval::new(scene),
        witness_points: OnceCell::new(),
        proven: Vec::new(),
    };
    let p = rules::point_facts(scene.dim, domain.as_ref());
    let mut facts = rules::body_facts(&cx, &scene.field, std::slice::from_ref(&p), true);
    let result = scene.field.result;
    let mut proof = None;
    if let (Some(mut budget), Some(dom)) = (opts.prove, domain) {
        let wanted = d12_nodes(scene, &facts);
        // Only where the rules would then prove the scene's precision outside.
        let open = facts.get(result.index()).is_some_and(|f| f.q_out.is_none());
        let helps = open && !wanted.is_empty() && {
            cx.proven = wanted.iter().map(|&id| (id, 1e-9)).collect();
            let trial = rules::body_facts(&cx, &scene.field, std::slice::from_ref(&p), true);
            cx.proven.clear();
            trial.get(result.index()).is_some_and(|f| f.q_out.is_some())
        };
        let (proven, used) = if helps {
            prove_nodes(scene, &dom, budget, &facts, &wanted)
        } else {
            (Vec::new(), None)
        };
        if !proven.is_empty() {
            cx.proven = proven;
            facts = rules::body_facts(&cx, &scene.field, &[p], true);
        }
        if let Some(share) = used {
            budget.work = budget.work.saturating_sub(share.work).max(1);
        }
        let nodes = node_facts(&facts);
        if let Some(f) = facts.get_mut(result.index()) {
            proof = prove_scene(scene, &dom, budget, f, &nodes);
        }
    }
    let mut plan = None;
    if opts.normalize {
        if let Some(f) = facts.get_mut(result.index()) {
            plan = normalize(f);
            if let Some(n) = plan {
                apply_normalize(f, n.divisor);
            }
        }
    }
    Analysis {
        facts,
        result,
        domain,
        normalize: plan,
        proof,
    }
}

/// The most nodes rule D12 proves on their own, and the share of the budget they take.
const D12_NODES: usize = 4;
const D12_SHARE: usize = 8;

/// Rule D12: the prover on single nodes of the field. A node the rules leave without a
/// precision outside, whose operands have theirs and which is an operand of a `min`, is
/// proven on its own over the domain (every node is a function of the scene point, so
/// its precision on the domain is what the rules above it combine: `min` takes the least
/// outside, rule U1). Returns the proven precisions, and the budget they were given
/// (`None` when no node was tried).
fn prove_nodes(
    scene: &Scene,
    domain: &Aabb,
    budget: prove::Budget,
    facts: &[Facts],
    wanted: &[NodeId],
) -> (Vec<(NodeId, f64)>, Option<prove::Budget>) {
    // An eighth of the work; a node's tape is short, so as many box evaluations as the
    // scene's proof may make (they are not taken from it).
    let share = prove::Budget {
        evals: budget.evals,
        work: budget.work / D12_SHARE as u64,
        ..budget
    };
    let each = prove::Budget {
        evals: share.evals / wanted.len(),
        work: share.work / wanted.len() as u64,
        ..budget
    };
    let nodes = node_facts(facts);
    let mut proven = Vec::new();
    for &id in wanted {
        let f = &facts[id.index()];
        let mut sub = scene.clone();
        sub.field.result = id;
        // Only the outside: what `min` combines (the inside is left out, as if known).
        let want = prove::Wanted {
            lipschitz: false,
            precision: true,
            exact_outside: false,
            exact_inside: true,
        };
        let proof = prove::prove(&sub, domain, want, each, f.lipschitz.is_some(), &nodes);
        if let Some(o) = proof.outside.value() {
            proven.push((id, o));
        }
    }
    (proven, Some(share))
}

/// The nodes rule D12 would prove: those the rules leave without a precision outside whose
/// operands have theirs and which are operands of a `min` (at most [`D12_NODES`]).
fn d12_nodes(scene: &Scene, facts: &[Facts]) -> Vec<NodeId> {
    let g = &scene.field.graph;
    let result = scene.field.result;
    let field = |f: &Facts| f.ty == Ty::F32 && !f.is_constant() && !f.may_nan;
    let mut under_min = vec![false; facts.len()];
    for (_, node) in g.nodes() {
        if let Op::Math(crate::ir::MathFn::Min, args) = &node.op {
            for a in args.iter() {
                if let Some(u) = under_min.get_mut(a.index()) {
                    *u = true;
                }
            }
        }
    }
    let mut wanted = Vec::new();
    for (id, node) in g.nodes() {
        let Some(f) = facts.get(id.index()) else {
            continue;
        };
        if id == result || !field(f) || f.q_out.is_some() || !under_min[id.index()] {
            continue;
        }
        let lowest = node.op.args().iter().all(|a| {
            facts
                .get(a.index())
                .is_some_and(|o| !field(o) || o.q_out.is_some())
        });
        if lowest {
            wanted.push(id);
        }
    }
    if wanted.len() > D12_NODES {
        wanted.clear();
    }
    wanted
}

/// Runs the prover for what the rules left open on the scene's field and takes what it
/// proves where it is better (rules D1-D13).
fn prove_scene(
    scene: &Scene,
    domain: &Aabb,
    budget: prove::Budget,
    f: &mut Facts,
    nodes: &[prove::NodeFact],
) -> Option<prove::Proof> {
    if f.is_constant() || f.ty != Ty::F32 {
        return None;
    }
    let bound = f.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9);
    let exact = |q: Option<(f64, Rule)>| q.is_some_and(|(q, _)| q >= 1.0);
    let wanted = prove::Wanted {
        lipschitz: !bound,
        precision: !(exact(f.q_out) && exact(f.q_in)),
        exact_outside: exact(f.q_out),
        exact_inside: exact(f.q_in),
    };
    if !wanted.lipschitz && !wanted.precision {
        return None;
    }
    let proof = prove::prove(scene, domain, wanted, budget, f.lipschitz.is_some(), nodes);
    if let Some(l) = proof.lipschitz.value() {
        if f.lipschitz.is_none_or(|old| l < old) {
            f.lipschitz = Some(l);
            f.lipschitz_rule = Some(Rule::D1);
        }
    }
    let better = |old: Option<(f64, Rule)>, new: Option<f64>| match new {
        Some(q) if old.is_none_or(|(o, _)| q > o) => Some((q, Rule::D2D4)),
        _ => old,
    };
    f.q_out = better(f.q_out, proof.outside.value());
    f.q_in = better(f.q_in, proof.inside.value());
    Some(proof)
}

/// The facts of `f / divisor` (rule P4 with k = 1 / divisor).
fn apply_normalize(f: &mut Facts, divisor: f64) {
    let k = 1.0 / divisor;
    f.lipschitz = f.lipschitz.map(|l| l * k);
    f.lipschitz_rule = f.lipschitz.is_some().then_some(Rule::P4);
    f.closer = f.closer.map(|(q, _)| (q * k, Rule::P4));
    f.q_out = f.q_out.map(|(q, _)| (q * k, Rule::P4));
    f.q_in = f.q_in.map(|(q, _)| (q * k, Rule::P4));
    f.regional = f.regional.map(|p| Precision {
        value: p.value * k,
        ..p
    });
    for r in f.range.iter_mut() {
        *r = r.mul(Interval::point(k));
    }
    f.normalized_by = Some(divisor);
}
