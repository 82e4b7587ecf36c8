//! Wavefront tracing: many rays marched together, the field evaluated for all of them at once.
//!
//! Each iteration gathers the next point of every ray still marching into coordinate slices,
//! evaluates the field there in one call (the batched [`Tape`], or the K1 [`SkipField`]), and
//! hands each ray its value through [`Tracer::advance`], the very stepping rule the scalar
//! tracer uses. Rays that stop drop out, so the batches stay full of live rays. Because the
//! tape gives the reference evaluator's values bit for bit (f64; f32 on x86), a wavefront
//! trace gives the scalar trace's hits, steps and stop reasons exactly; with a skip field it
//! gives them wherever the skipped subtrees are exact outside (see [`super::skip`]).
//!
//! Normals are batched the same way ([`Wavefront::normals`]): the four tetrahedron points of
//! every hit, one tape call. The reference variant's bisection and the `color` function stay
//! scalar (they run once per pixel).
//!
//! With region pruning ([`Prune`], [`Wavefront::pruned`]) each point is evaluated with the
//! tape simplified for the smallest box of a k-d tree over the marched space that holds it
//! (the four points of a normal: that holds all four); rays are grouped by tape in each
//! iteration. Each tape gives the whole tape's bits in its box, so hits, steps and normals
//! are unchanged.

use std::sync::OnceLock;

use crate::eval::tape::region::{Region, Simplified};
use crate::eval::tape::{Program, Tape, Workspace};
use crate::eval::{BatchEval, Real};
use crate::render::skip::SkipField;
use crate::render::trace::{self, tetra_normal, FieldEval, Ray, RayHit, RayState, Tracer};

/// Counts of one wavefront run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WaveStats {
    /// Field evaluations while marching (one per ray per iteration it was live).
    pub evaluations: u64,
    /// Marching iterations (batched evaluations of all live rays).
    pub iterations: u64,
    /// Region pruning: evaluations (marching and normals) that ran a simplified tape.
    pub pruned: u64,
}

/// Region pruning's tree: boxes are halved along their longest axis until the tape
/// simplified for a box has at most `LEAF_SSA` instructions, or `MAX_DEPTH` halvings.
const LEAF_SSA: usize = 200;
const MAX_DEPTH: u32 = 12;

/// One box of a [`Prune`] tree and the tape for it (`prog`: 0 the whole tape, else
/// `Prune::progs[prog - 1]`); an inner box has two halves, split at `split` on `axis`.
#[derive(Clone, Debug)]
struct Node<R> {
    bx: [[R; 2]; 3],
    prog: usize,
    axis: usize,
    split: R,
    /// The lower half's index (the upper one follows it); 0 for a leaf.
    kids: u32,
}

impl<R: Real> Node<R> {
    fn holds(&self, p: [R; 3]) -> bool {
        (0..3).all(|k| self.bx[k][0] <= p[k] && p[k] <= self.bx[k][1])
    }
}

/// Region pruning for 3D marching: the space the rays march through, cut into boxes
/// (a k-d tree, halving each box along its longest axis), each with the tape simplified
/// for it from its parent's, down to boxes whose tape is small. A point is evaluated with
/// the tape of the smallest box that holds it: every tape gives the whole tape's bits in
/// its box, so marching with it gives the plain wavefront's hits, steps and normals.
#[derive(Clone, Debug)]
pub struct Prune<R> {
    nodes: Vec<Node<R>>,
    /// The leaves' tapes, in SSA form, each fused and allocated the first time a point
    /// needs it (so leaves no ray reaches cost no fusing, and the fusing is spread over
    /// the workers).
    progs: Vec<(Simplified<R>, OnceLock<Program<R>>)>,
}

/// Counts of a pruning tree.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PruneStats {
    pub boxes: usize,
    pub leaves: usize,
    pub tapes: usize,
    /// SSA instructions of the root's tape, and the most and mean of the leaves' tapes.
    pub whole_steps: usize,
    pub max_leaf_steps: usize,
    pub mean_leaf_steps: f64,
}

impl<R: Real> Prune<R> {
    /// The tree over the box `[lo, hi]` (`dim` axes) for `prog`; `None` where the box is
    /// empty or not finite.
    pub fn build(prog: &Program<R>, lo: [f64; 3], hi: [f64; 3], dim: usize) -> Option<Prune<R>> {
        if !(0..dim).all(|a| lo[a].is_finite() && hi[a].is_finite() && lo[a] <= hi[a]) {
            return None;
        }
        // A little wider than asked: points computed in `R` near the faces still fall in.
        let bx: [[R; 2]; 3] = std::array::from_fn(|a| {
            if a >= dim {
                return [R::ZERO, R::ZERO];
            }
            let m = 1e-6 * (hi[a] - lo[a]) + 1e-9 * (1.0 + lo[a].abs().max(hi[a].abs()));
            [R::from_f64(lo[a] - m), R::from_f64(hi[a] + m)]
        });
        let mut tree = Prune {
            nodes: vec![Node {
                bx,
                prog: 0,
                axis: 0,
                split: R::ZERO,
                kids: 0,
            }],
            progs: Vec::new(),
        };
        let mut region = Region::new();
        // Interior boxes keep their tape in SSA form only (what smaller boxes evaluate and
        // simplify); a leaf's is fused and allocated, once per distinct tape.
        let mut simps: Vec<Simplified<R>> = Vec::new();
        let mut runnable: Vec<usize> = Vec::new();
        // (node, its parent's tape: 0 the whole one, else `simps[k - 1]`, depth)
        let mut todo: Vec<(usize, usize, u32)> = vec![(0, 0, 0)];
        while let Some((n, parent, depth)) = todo.pop() {
            let bx = tree.nodes[n].bx;
            match parent {
                0 => prog.eval_region(&mut region, bx),
                k => simps[k - 1].eval_region(&mut region, bx),
            };
            let mut key = parent;
            if region.decided() > 0 {
                let simple = match parent {
                    0 => prog.simplified(&region),
                    k => simps[k - 1].simplified(&region),
                };
                simps.push(simple);
                runnable.push(0);
                key = simps.len();
            }
            let size = match key {
                0 => prog.ssa_len(),
                k => simps[k - 1].ssa_len(),
            };
            let axis = (0..dim)
                .max_by(|&a, &b| {
                    let w = |k: usize| bx[k][1].to_f64() - bx[k][0].to_f64();
                    w(a).total_cmp(&w(b))
                })
                .unwrap_or(0);
            let [a, b] = bx[axis];
            let split = R::from_f64(0.5 * (a.to_f64() + b.to_f64()));
            if size <= LEAF_SSA || depth >= MAX_DEPTH || !(a < split && split < b) {
                if key != 0 {
                    if runnable[key - 1] == 0 {
                        tree.progs.push((simps[key - 1].clone(), OnceLock::new()));
                        runnable[key - 1] = tree.progs.len();
                    }
                    tree.nodes[n].prog = runnable[key - 1];
                }
                continue;
            }
            let kids = tree.nodes.len();
            let (mut lower, mut upper) = (bx, bx);
            lower[axis][1] = split;
            upper[axis][0] = split;
            for half in [lower, upper] {
                tree.nodes.push(Node {
                    bx: half,
                    prog: 0,
                    axis: 0,
                    split: R::ZERO,
                    kids: 0,
                });
            }
            // An inner box is never the answer for one point (its halves cover it); for
            // the four points of a normal that straddle its split, the whole tape.
            let node = &mut tree.nodes[n];
            node.prog = 0;
            node.axis = axis;
            node.split = split;
            node.kids = kids as u32;
            todo.push((kids, key, depth + 1));
            todo.push((kids + 1, key, depth + 1));
        }
        Some(tree)
    }

    /// The tree's counts.
    pub fn stats(&self) -> PruneStats {
        let steps = |k: usize| match k {
            0 => None,
            k => Some(self.progs[k - 1].0.ssa_len()),
        };
        let leaves: Vec<&Node<R>> = self.nodes.iter().filter(|n| n.kids == 0).collect();
        let whole = self.nodes.first().map_or(0, |n| n.prog);
        let leaf_steps: Vec<usize> = leaves.iter().filter_map(|n| steps(n.prog)).collect();
        PruneStats {
            boxes: self.nodes.len(),
            leaves: leaves.len(),
            tapes: self.progs.len(),
            whole_steps: steps(whole).unwrap_or(0),
            max_leaf_steps: leaf_steps.iter().copied().max().unwrap_or(0),
            mean_leaf_steps: leaf_steps.iter().sum::<usize>() as f64
                / leaf_steps.len().max(1) as f64,
        }
    }

    /// The runnable tape of key `k` (at least 1).
    fn program(&self, k: usize) -> &Program<R> {
        let (ssa, prog) = &self.progs[k - 1];
        prog.get_or_init(|| ssa.clone().assemble())
    }

    /// The smallest box holding every point of `ps`; `None` where the root does not.
    fn find(&self, ps: &[[R; 3]]) -> Option<usize> {
        let mut n = 0;
        if !ps.iter().all(|p| self.nodes[0].holds(*p)) {
            return None;
        }
        loop {
            let node = &self.nodes[n];
            if node.kids == 0 {
                return Some(n);
            }
            let upper = |p: &[R; 3]| p[node.axis] >= node.split;
            let up = upper(&ps[0]);
            if ps[1..].iter().any(|p| upper(p) != up) {
                return Some(n);
            }
            // The halves share the split plane and cover the box, so the half a point's
            // side names holds it.
            n = node.kids as usize + usize::from(up);
        }
    }
}

/// Points grouped by the tape they are evaluated with.
struct Group<R> {
    tags: Vec<usize>,
    xs: Vec<R>,
    ys: Vec<R>,
    zs: Vec<R>,
}

impl<R> Default for Group<R> {
    fn default() -> Self {
        Group {
            tags: Vec::new(),
            xs: Vec::new(),
            ys: Vec::new(),
            zs: Vec::new(),
        }
    }
}

struct Groups<R> {
    by_key: Vec<Group<R>>,
    used: Vec<usize>,
}

impl<R> Default for Groups<R> {
    fn default() -> Self {
        Groups {
            by_key: Vec::new(),
            used: Vec::new(),
        }
    }
}

impl<R: Copy> Groups<R> {
    fn clear(&mut self) {
        for &k in &self.used {
            let g = &mut self.by_key[k];
            g.tags.clear();
            g.xs.clear();
            g.ys.clear();
            g.zs.clear();
        }
        self.used.clear();
    }

    fn push(&mut self, key: usize, tag: usize, p: [R; 3]) {
        if self.by_key.len() <= key {
            self.by_key.resize_with(key + 1, Group::default);
        }
        let g = &mut self.by_key[key];
        if g.tags.is_empty() {
            self.used.push(key);
        }
        g.tags.push(tag);
        g.xs.push(p[0]);
        g.ys.push(p[1]);
        g.zs.push(p[2]);
    }
}

/// Scratch space and the field of one worker's wavefront traces.
pub struct Wavefront<'a, R: Real> {
    tape: &'a Tape,
    skip: Option<&'a SkipField>,
    prune: Option<&'a Prune<R>>,
    groups: Groups<R>,
    /// Per state of the trace under way: the leaf box its last point fell in.
    leaf_of: Vec<usize>,
    ws: Workspace<R>,
    xs: Vec<R>,
    ys: Vec<R>,
    zs: Vec<R>,
    fs: Vec<R>,
    stats: WaveStats,
}

impl<'a, R: Real> Wavefront<'a, R> {
    /// A wavefront over `tape` (params already set); with `skip`, marching evaluates the
    /// skip field instead (normals always use the whole tape).
    pub fn new(tape: &'a Tape, skip: Option<&'a SkipField>) -> Wavefront<'a, R> {
        Wavefront {
            tape,
            skip,
            prune: None,
            groups: Groups::default(),
            leaf_of: Vec::new(),
            ws: Workspace::new(),
            xs: Vec::new(),
            ys: Vec::new(),
            zs: Vec::new(),
            fs: Vec::new(),
            stats: WaveStats::default(),
        }
    }

    /// A wavefront over `tape` that evaluates each point with the tape `prune` has
    /// simplified for the smallest box holding it (marching and normals).
    pub fn pruned(tape: &'a Tape, prune: &'a Prune<R>) -> Wavefront<'a, R> {
        let mut w = Wavefront::new(tape, None);
        w.prune = Some(prune);
        w
    }

    pub fn stats(&self) -> WaveStats {
        self.stats
    }

    /// Traces `rays` together; the result is in `rays` order and equals
    /// `rays.iter().map(|r| tracer.trace(r))` (with the whole tape as the field).
    pub fn trace<E: FieldEval<R = R>>(
        &mut self,
        tracer: &mut Tracer<E>,
        rays: &[Ray],
    ) -> Vec<RayHit> {
        let mut out: Vec<Option<RayHit>> = vec![None; rays.len()];
        let mut states: Vec<RayState<R>> = Vec::with_capacity(rays.len());
        let mut owner: Vec<usize> = Vec::with_capacity(rays.len());
        for (i, ray) in rays.iter().enumerate() {
            match tracer.start(ray) {
                Ok(st) => {
                    states.push(st);
                    owner.push(i);
                }
                Err(miss) => out[i] = Some(miss),
            }
        }
        let dim = tracer.dim();
        // `live` indexes `states`; it shrinks as rays stop.
        let mut live: Vec<usize> = (0..states.len()).collect();
        let mut finished: Vec<(usize, RayHit)> = Vec::new();
        self.leaf_of.clear();
        self.leaf_of.resize(states.len(), 0);
        while !live.is_empty() {
            if let Some(prune) = self.prune {
                self.groups.clear();
                for (j, &k) in live.iter().enumerate() {
                    let p = tracer.next_point(&states[k]);
                    // Rays move little per step: the last leaf is tried first.
                    let last = self.leaf_of[k];
                    let node = if last != 0 && prune.nodes[last].holds(p) {
                        Some(last)
                    } else {
                        prune.find(&[p])
                    };
                    if let Some(n) = node {
                        self.leaf_of[k] = n;
                    }
                    let key = node.map_or(0, |n| prune.nodes[n].prog);
                    self.groups.push(key, j, p);
                }
                self.eval_groups(prune, dim, live.len());
            } else {
                self.xs.clear();
                self.ys.clear();
                self.zs.clear();
                for &k in &live {
                    let p = tracer.next_point(&states[k]);
                    self.xs.push(p[0]);
                    self.ys.push(p[1]);
                    self.zs.push(p[2]);
                }
                self.eval_gathered(dim, false);
            }
            self.stats.evaluations += live.len() as u64;
            self.stats.iterations += 1;
            let fs = &self.fs;
            let mut j = 0;
            live.retain(|&k| {
                let f = fs[j];
                j += 1;
                match tracer.advance(&mut states[k], f) {
                    Some(hit) => {
                        finished.push((k, hit));
                        false
                    }
                    None => true,
                }
            });
        }
        for (k, hit) in finished {
            out[owner[k]] = Some(tracer.finish(&states[k], hit));
        }
        out.into_iter()
            .map(|h| h.unwrap_or_else(|| unreachable_miss(rays)))
            .collect()
    }

    /// The tetrahedron normal at each point, equal to [`Tracer::normal_tetra`] there (3D;
    /// with a skip field only where it [changes no value](SkipField::is_exact)).
    pub fn normals<E: FieldEval<R = R>>(
        &mut self,
        tracer: &mut Tracer<E>,
        points: &[[f64; 3]],
    ) -> Vec<Option<[f64; 3]>> {
        if tracer.dim() != 3 {
            return points.iter().map(|p| tracer.normal_tetra(*p)).collect();
        }
        if let Some(prune) = self.prune {
            // Each hit's four points with the smallest box holding all four.
            self.groups.clear();
            for (i, p) in points.iter().enumerate() {
                let qs = tracer
                    .tetra_points(*p)
                    .map(|q| q.map(<R as Real>::from_f64));
                let key = prune.find(&qs).map_or(0, |n| prune.nodes[n].prog);
                for (j, q) in qs.into_iter().enumerate() {
                    self.groups.push(key, 4 * i + j, q);
                }
            }
            self.eval_groups(prune, 3, 4 * points.len());
            return self
                .fs
                .chunks_exact(4)
                .map(|v| tetra_normal([0, 1, 2, 3].map(|i| Real::to_f64(v[i]))))
                .collect();
        }
        self.xs.clear();
        self.ys.clear();
        self.zs.clear();
        for p in points {
            for q in tracer.tetra_points(*p) {
                self.xs.push(<R as Real>::from_f64(q[0]));
                self.ys.push(<R as Real>::from_f64(q[1]));
                self.zs.push(<R as Real>::from_f64(q[2]));
            }
        }
        // A skip field that changes no value gives the same normals for less work.
        let whole = !self.skip.is_some_and(SkipField::is_exact);
        self.eval_gathered(3, whole);
        self.fs
            .chunks_exact(4)
            .map(|v| tetra_normal([0, 1, 2, 3].map(|i| Real::to_f64(v[i]))))
            .collect()
    }

    /// The field at the grouped points into `fs` (`n` values, each at its point's tag),
    /// each group evaluated with its tape (key 0: the whole tape).
    fn eval_groups(&mut self, prune: &Prune<R>, dim: usize, n: usize) {
        let whole: &Program<R> = R::program(self.tape);
        self.fs.clear();
        self.fs.resize(n, R::ZERO);
        let mut vals: Vec<R> = Vec::new();
        for &key in &self.groups.used {
            let group = &self.groups.by_key[key];
            let program = match key {
                0 => whole,
                k => {
                    self.stats.pruned += group.tags.len() as u64;
                    prune.program(k)
                }
            };
            vals.clear();
            vals.resize(group.tags.len(), R::ZERO);
            let z: &[R] = if dim == 3 { &group.zs } else { &group.xs };
            if program
                .eval_points(&mut self.ws, [&group.xs, &group.ys, z], &mut vals)
                .is_err()
            {
                vals.fill(R::from_f64(f64::NAN));
            }
            for (&t, &f) in group.tags.iter().zip(&vals) {
                self.fs[t] = f;
            }
        }
    }

    /// The field at the gathered points into `fs`; `whole` forces the whole tape.
    fn eval_gathered(&mut self, dim: usize, whole: bool) {
        let n = self.xs.len();
        self.fs.clear();
        self.fs.resize(n, <R as Real>::ZERO);
        let ok = match self.skip {
            Some(skip) if !whole => {
                skip.eval(
                    &mut self.ws,
                    dim,
                    [&self.xs, &self.ys, &self.zs],
                    &mut self.fs,
                );
                true
            }
            _ => BatchEval::eval_batch(
                self.tape,
                &mut self.ws,
                &self.xs,
                &self.ys,
                &self.zs,
                &mut self.fs,
            )
            .is_ok(),
        };
        if !ok {
            // The slices have equal lengths by construction; should that ever fail, the
            // rays stop with a non-finite field rather than use stale values.
            self.fs.fill(<R as Real>::from_f64(f64::NAN));
        }
    }
}

/// Every ray gets a result above; this is what a missing one would read as (never used).
fn unreachable_miss(rays: &[Ray]) -> RayHit {
    let origin = rays.first().map_or([0.0; 3], |r| r.origin);
    RayHit {
        hit: false,
        t: 0.0,
        steps: 0,
        value: 0.0,
        stop: trace::Stop::NonFinite,
        point: origin,
    }
}
