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
//! (the four points of a normal: that holds all four). Rays do not march in lockstep then:
//! each waits in the queue of the tape its next point needs, and the queue whose boxes are
//! nearest to the rays' origin runs next, so rays bound for a box gather before it runs.
//! Each tape gives the whole tape's bits in its box, and a ray's values do not depend on
//! when it is stepped, so hits, steps and normals are unchanged.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::{Arc, OnceLock};

use rustc_hash::FxHashMap;

use crate::eval::tape::region::{Region, Simplified};
use crate::eval::tape::{Program, Tape, Workspace};
use crate::eval::{BatchEval, Real};
use crate::render::skip::SkipField;
use crate::render::trace::{tetra_normal, FieldEval, Ray, RayHit, RayState, Tracer};

/// Counts of one wavefront run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WaveStats {
    /// Field evaluations while marching (one per ray per iteration it was live).
    pub evaluations: u64,
    /// Marching iterations (batched evaluations of all live rays; with region pruning,
    /// of one tape's queue).
    pub iterations: u64,
    /// Region pruning: evaluations (marching and normals) that ran a simplified tape.
    pub pruned: u64,
}

/// Region pruning's tree: boxes are halved along their longest axis until the tape
/// simplified for a box has at most `LEAF_SSA` instructions, or `MAX_DEPTH` halvings.
const LEAF_SSA: usize = 300;
const MAX_DEPTH: u32 = 11;
/// Subtrees above this depth are built on separate workers.
const PAR_DEPTH: u32 = 6;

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
    /// The box this one halves (the root: itself).
    parent: u32,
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
    /// the workers). Leaves with equal tapes share one.
    progs: Vec<LeafTape<R>>,
}

/// A leaf's tape in SSA form (shared by the leaves with equal tapes), and its runnable
/// form once a point has needed it.
type LeafTape<R> = (Arc<Simplified<R>>, OnceLock<Program<R>>);

/// A subtree as it is built (on any worker), before it is laid out in [`Prune::nodes`].
enum Built<R> {
    /// A leaf and its tape (`None`: the whole one).
    Leaf(Option<Arc<Simplified<R>>>),
    Split {
        axis: usize,
        split: R,
        halves: Box<[Built<R>; 2]>,
    },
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

/// The subtree over `bx` whose parent runs `parent` (`None`: the whole tape `prog`).
fn grow<R: Real>(
    prog: &Program<R>,
    parent: Option<&Arc<Simplified<R>>>,
    bx: [[R; 2]; 3],
    dim: usize,
    depth: u32,
    region: &mut Region<R>,
) -> Built<R> {
    match parent {
        None => prog.eval_region(region, bx),
        Some(t) => t.eval_region(region, bx),
    };
    let own: Option<Arc<Simplified<R>>> = if region.decided() > 0 {
        Some(Arc::new(match parent {
            None => prog.simplified(region),
            Some(t) => t.simplified(region),
        }))
    } else {
        parent.cloned()
    };
    let size = own.as_ref().map_or(prog.ssa_len(), |t| t.ssa_len());
    let axis = (0..dim)
        .max_by(|&a, &b| {
            let w = |k: usize| bx[k][1].to_f64() - bx[k][0].to_f64();
            w(a).total_cmp(&w(b))
        })
        .unwrap_or(0);
    let [a, b] = bx[axis];
    let split = R::from_f64(0.5 * (a.to_f64() + b.to_f64()));
    if size <= LEAF_SSA || depth >= MAX_DEPTH || !(a < split && split < b) {
        return Built::Leaf(own);
    }
    let (mut lower, mut upper) = (bx, bx);
    lower[axis][1] = split;
    upper[axis][0] = split;
    let own = own.as_ref();
    let halves = if depth < PAR_DEPTH {
        let (l, u) = rayon::join(
            || grow(prog, own, lower, dim, depth + 1, &mut Region::new()),
            || grow(prog, own, upper, dim, depth + 1, &mut Region::new()),
        );
        [l, u]
    } else {
        let l = grow(prog, own, lower, dim, depth + 1, region);
        let u = grow(prog, own, upper, dim, depth + 1, region);
        [l, u]
    };
    Built::Split {
        axis,
        split,
        halves: Box::new(halves),
    }
}

impl<R: Real> Prune<R> {
    /// The tree over the box `[lo, hi]` (`dim` axes) for `prog`; `None` where the box is
    /// empty or not finite, or where the whole tape is already a leaf's size (the tree
    /// would be one box: its bookkeeping costs more than it saves).
    pub fn build(prog: &Program<R>, lo: [f64; 3], hi: [f64; 3], dim: usize) -> Option<Prune<R>> {
        if !(0..dim).all(|a| lo[a].is_finite() && hi[a].is_finite() && lo[a] <= hi[a]) {
            return None;
        }
        if prog.ssa_len() <= LEAF_SSA {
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
        let built = grow(prog, None, bx, dim, 0, &mut Region::new());
        let mut tree = Prune {
            nodes: vec![Node {
                bx,
                prog: 0,
                axis: 0,
                split: R::ZERO,
                kids: 0,
                parent: 0,
            }],
            progs: Vec::new(),
        };
        // Lay the subtree out breadth-first-per-pair (halves next to each other), and give
        // each distinct leaf tape one slot.
        let mut seen: FxHashMap<u64, Vec<usize>> = FxHashMap::default();
        let mut todo: Vec<(usize, Built<R>)> = vec![(0, built)];
        while let Some((n, b)) = todo.pop() {
            match b {
                Built::Leaf(None) => {}
                Built::Leaf(Some(t)) => {
                    let h = t.content_hash();
                    let slots = seen.entry(h).or_default();
                    let slot = match slots.iter().find(|&&k| tree.progs[k].0.same(&t)) {
                        Some(&k) => k,
                        None => {
                            tree.progs.push((t, OnceLock::new()));
                            slots.push(tree.progs.len() - 1);
                            tree.progs.len() - 1
                        }
                    };
                    tree.nodes[n].prog = slot + 1;
                }
                Built::Split {
                    axis,
                    split,
                    halves,
                } => {
                    let kids = tree.nodes.len();
                    let bx = tree.nodes[n].bx;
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
                            parent: n as u32,
                        });
                    }
                    // An inner box is never the answer for one point (its halves cover
                    // it); for the four points of a normal that straddle its split, the
                    // whole tape.
                    let node = &mut tree.nodes[n];
                    node.axis = axis;
                    node.split = split;
                    node.kids = kids as u32;
                    let [l, u] = *halves;
                    todo.push((kids, l));
                    todo.push((kids + 1, u));
                }
            }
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
        prog.get_or_init(|| Simplified::clone(ssa).assemble())
    }

    /// The tape key for a point in `leaf` (found by [`Self::find_near`]; 0 where it is
    /// outside the tree, or for the whole tape).
    fn key_of(&self, leaf: usize, p: [R; 3]) -> usize {
        let node = &self.nodes[leaf];
        if leaf == 0 && !node.holds(p) {
            return 0;
        }
        node.prog
    }

    /// The leaf holding `p`, searched from the box `near` upwards (its last leaf, for a
    /// ray); `None` where the root does not hold it.
    fn find_near(&self, near: usize, p: [R; 3]) -> Option<usize> {
        let mut n = near;
        while !self.nodes[n].holds(p) {
            if n == 0 {
                return None;
            }
            n = self.nodes[n].parent as usize;
        }
        loop {
            let node = &self.nodes[n];
            if node.kids == 0 {
                return Some(n);
            }
            n = node.kids as usize + usize::from(p[node.axis] >= node.split);
        }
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

/// Points keyed by the tape they are evaluated with, then sorted by key (a counting
/// sort into one set of coordinate slices) so each tape runs once over its points.
struct Keyed<R> {
    keys: Vec<u32>,
    points: Vec<[R; 3]>,
    /// Per key: how many points it has; after sorting, where its points end.
    count: Vec<u32>,
    /// The keys with points, in the order first met, and where each one's points start.
    used: Vec<u32>,
    first: Vec<u32>,
    xs: Vec<R>,
    ys: Vec<R>,
    zs: Vec<R>,
    /// Per sorted point: its place in push order.
    tags: Vec<u32>,
    vals: Vec<R>,
}

impl<R> Default for Keyed<R> {
    fn default() -> Self {
        Keyed {
            keys: Vec::new(),
            points: Vec::new(),
            count: Vec::new(),
            used: Vec::new(),
            first: Vec::new(),
            xs: Vec::new(),
            ys: Vec::new(),
            zs: Vec::new(),
            tags: Vec::new(),
            vals: Vec::new(),
        }
    }
}

impl<R: Real> Keyed<R> {
    fn clear(&mut self) {
        self.keys.clear();
        self.points.clear();
    }

    fn push(&mut self, key: usize, p: [R; 3]) {
        self.keys.push(key as u32);
        self.points.push(p);
    }

    /// Sorts the points by key: afterwards the points of key `used[i]` are
    /// `first[i]..count[used[i]]` of the coordinate slices.
    fn sort(&mut self, n_keys: usize) {
        if self.count.len() < n_keys {
            self.count.resize(n_keys, 0);
        }
        self.used.clear();
        for &k in &self.keys {
            let c = &mut self.count[k as usize];
            if *c == 0 {
                self.used.push(k);
            }
            *c += 1;
        }
        // Each key's start; counting up as its points are placed gives its end.
        let mut at = 0u32;
        self.first.clear();
        for &k in &self.used {
            let c = self.count[k as usize];
            self.count[k as usize] = at;
            self.first.push(at);
            at += c;
        }
        let n = self.keys.len();
        for v in [&mut self.xs, &mut self.ys, &mut self.zs, &mut self.vals] {
            v.clear();
            v.resize(n, R::ZERO);
        }
        self.tags.clear();
        self.tags.resize(n, 0);
        for (j, (&k, p)) in self.keys.iter().zip(&self.points).enumerate() {
            let o = &mut self.count[k as usize];
            let i = *o as usize;
            *o += 1;
            self.xs[i] = p[0];
            self.ys[i] = p[1];
            self.zs[i] = p[2];
            self.tags[i] = j as u32;
        }
    }
}

/// Rays waiting for their next evaluation, by the key of the tape it needs.
#[derive(Default)]
struct Queues<R> {
    /// Per key: the rays waiting and their next points.
    rays: Vec<Vec<(u32, [R; 3])>>,
    /// The keys whose queue is not empty, nearest to the rays' origin first (the distance
    /// to the nearest of the key's boxes, as bits: they order as the distances do).
    active: BinaryHeap<Reverse<(u64, usize)>>,
    /// Per key: that distance.
    near: Vec<u64>,
    /// Per ray: the leaf box holding its next point (0: outside the tree).
    leaf: Vec<u32>,
}

impl<R> Queues<R> {
    fn enqueue(&mut self, key: usize, ray: u32, p: [R; 3]) {
        let q = &mut self.rays[key];
        if q.is_empty() {
            self.active.push(Reverse((self.near[key], key)));
        }
        q.push((ray, p));
    }

    /// The waiting key nearest to the origin, taken off the active list.
    fn nearest(&mut self) -> Option<usize> {
        self.active.pop().map(|Reverse((_, k))| k)
    }
}

/// Scratch space and the field of one worker's wavefront traces.
pub struct Wavefront<'a, R: Real> {
    tape: &'a Tape,
    skip: Option<&'a SkipField>,
    prune: Option<&'a Prune<R>>,
    keyed: Keyed<R>,
    queues: Queues<R>,
    states: Vec<RayState<R>>,
    owner: Vec<usize>,
    finished: Vec<(usize, RayHit)>,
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
            keyed: Keyed::default(),
            queues: Queues::default(),
            states: Vec::new(),
            owner: Vec::new(),
            finished: Vec::new(),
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

    /// Traces `rays` together into `out`, in `rays` order: `out[i]` becomes
    /// `tracer.trace(&rays[i])` (with the whole tape as the field). Where `out` is shorter
    /// than `rays`, the rays beyond it are not traced.
    pub fn trace<E: FieldEval<R = R>>(
        &mut self,
        tracer: &mut Tracer<E>,
        rays: &[Ray],
        out: &mut [RayHit],
    ) {
        let rays = &rays[..rays.len().min(out.len())];
        // Kept between calls: a worker's bands reuse the memory.
        let mut states = std::mem::take(&mut self.states);
        let mut owner = std::mem::take(&mut self.owner);
        let mut finished = std::mem::take(&mut self.finished);
        states.clear();
        owner.clear();
        finished.clear();
        for (i, ray) in rays.iter().enumerate() {
            match tracer.start(ray) {
                Ok(st) => {
                    states.push(st);
                    owner.push(i);
                }
                Err(miss) => out[i] = miss,
            }
        }
        let dim = tracer.dim();
        if let Some(prune) = self.prune {
            self.march_by_leaf(prune, tracer, &mut states, &mut finished);
        } else {
            self.march_lockstep(tracer, dim, &mut states, &mut finished);
        }
        for &(k, hit) in &finished {
            out[owner[k]] = tracer.finish(&states[k], hit);
        }
        self.states = states;
        self.owner = owner;
        self.finished = finished;
    }

    /// Plain marching: every live ray's next point in one batch per iteration.
    fn march_lockstep<E: FieldEval<R = R>>(
        &mut self,
        tracer: &Tracer<E>,
        dim: usize,
        states: &mut [RayState<R>],
        finished: &mut Vec<(usize, RayHit)>,
    ) {
        // `live` indexes `states`; it shrinks as rays stop.
        let mut live: Vec<usize> = (0..states.len()).collect();
        while !live.is_empty() {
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
    }

    /// Pruned marching: each ray waits in the queue of the tape its next point needs, and
    /// the queue of the boxes nearest to the rays' origin runs next, so that rays gather
    /// while other tapes run and each tape runs over many points at once. A ray's values do not depend on the order
    /// in which rays are stepped, so hits and steps are the lockstep march's.
    fn march_by_leaf<E: FieldEval<R = R>>(
        &mut self,
        prune: &Prune<R>,
        tracer: &Tracer<E>,
        states: &mut [RayState<R>],
        finished: &mut Vec<(usize, RayHit)>,
    ) {
        let dim = tracer.dim();
        let whole: &Program<R> = R::program(self.tape);
        let n_keys = prune.progs.len() + 1;
        let q = &mut self.queues;
        if q.rays.len() < n_keys {
            q.rays.resize_with(n_keys, Vec::new);
        }
        q.active.clear();
        // Rays move away from their origin: where boxes nearer to it run first, the rays
        // bound for a box have mostly arrived when it runs.
        q.near.clear();
        q.near.resize(n_keys, u64::MAX);
        q.near[0] = 0;
        let origin = states.first().map_or([0.0; 3], |st| st.ray.origin);
        for node in prune.nodes.iter().filter(|n| n.kids == 0 && n.prog != 0) {
            let d2: f64 = (0..3)
                .map(|a| {
                    let (lo, hi) = (node.bx[a][0].to_f64(), node.bx[a][1].to_f64());
                    let o = origin[a];
                    let g = if o < lo {
                        lo - o
                    } else if o > hi {
                        o - hi
                    } else {
                        0.0
                    };
                    g * g
                })
                .sum();
            let bits = d2.sqrt().to_bits();
            let near = &mut q.near[node.prog];
            *near = (*near).min(bits);
        }
        q.leaf.clear();
        for (k, st) in states.iter().enumerate() {
            let p = tracer.next_point(st);
            let leaf = prune.find_near(0, p).unwrap_or(0);
            q.leaf.push(leaf as u32);
            q.enqueue(prune.key_of(leaf, p), k as u32, p);
        }
        let mut batch: Vec<(u32, [R; 3])> = Vec::new();
        while let Some(key) = q.nearest() {
            std::mem::swap(&mut batch, &mut q.rays[key]);
            let program = match key {
                0 => whole,
                k => {
                    self.stats.pruned += batch.len() as u64;
                    prune.program(k)
                }
            };
            self.xs.clear();
            self.ys.clear();
            self.zs.clear();
            for &(_, p) in &batch {
                self.xs.push(p[0]);
                self.ys.push(p[1]);
                self.zs.push(p[2]);
            }
            self.fs.clear();
            self.fs.resize(batch.len(), R::ZERO);
            let z: &[R] = if dim == 3 { &self.zs } else { &self.xs };
            if program
                .eval_points(&mut self.ws, [&self.xs, &self.ys, z], &mut self.fs)
                .is_err()
            {
                self.fs.fill(R::from_f64(f64::NAN));
            }
            self.stats.evaluations += batch.len() as u64;
            self.stats.iterations += 1;
            for (&(k, _), &f) in batch.iter().zip(&self.fs) {
                let k = k as usize;
                if let Some(hit) = tracer.advance(&mut states[k], f) {
                    finished.push((k, hit));
                    continue;
                }
                let p = tracer.next_point(&states[k]);
                // Rays move little per step: the search starts at the last leaf.
                let leaf = prune.find_near(q.leaf[k] as usize, p).unwrap_or(0);
                q.leaf[k] = leaf as u32;
                q.enqueue(prune.key_of(leaf, p), k as u32, p);
            }
            batch.clear();
        }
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
            self.keyed.clear();
            for p in points {
                let qs = tracer
                    .tetra_points(*p)
                    .map(|q| q.map(<R as Real>::from_f64));
                let key = prune.find(&qs).map_or(0, |n| prune.nodes[n].prog);
                for q in qs {
                    self.keyed.push(key, q);
                }
            }
            self.eval_groups(prune, 3);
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

    /// The field at the keyed points into `fs`, in the order they were pushed, each key's
    /// points evaluated together with its tape (key 0: the whole tape).
    fn eval_groups(&mut self, prune: &Prune<R>, dim: usize) {
        let whole: &Program<R> = R::program(self.tape);
        let kd = &mut self.keyed;
        kd.sort(prune.progs.len() + 1);
        for (&key, &first) in kd.used.iter().zip(&kd.first) {
            let r = first as usize..kd.count[key as usize] as usize;
            kd.count[key as usize] = 0;
            let program = match key {
                0 => whole,
                k => {
                    self.stats.pruned += r.len() as u64;
                    prune.program(k as usize)
                }
            };
            let z: &[R] = if dim == 3 {
                &kd.zs[r.clone()]
            } else {
                &kd.xs[r.clone()]
            };
            let out = &mut kd.vals[r.clone()];
            if program
                .eval_points(&mut self.ws, [&kd.xs[r.clone()], &kd.ys[r.clone()], z], out)
                .is_err()
            {
                out.fill(R::from_f64(f64::NAN));
            }
        }
        self.fs.clear();
        self.fs.resize(kd.keys.len(), R::ZERO);
        for (&t, &f) in kd.tags.iter().zip(&kd.vals) {
            self.fs[t as usize] = f;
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
