//! A brute-force reference distance to a field's zero set, with a known resolution.
//!
//! The domain is cut into `n` cells per axis and the field is sampled at the cell corners.
//! Every cell edge whose ends have opposite signs holds a zero, found by bisection to
//! [`BISECT_TOL`]. In 2D the crossings of each cell are joined into segments (marching
//! squares), bucketed by cell, and a query searches rings of cells outward. In 3D the
//! crossings are dense surface samples, and a query finds the nearest one in a k-d tree
//! ([`KdTree`]); both searches are exact for the pieces they hold.
//!
//! Resolution: every reference point lies in a cell that holds a zero of f, and every zero
//! of f in a cell with a sign change on an edge is in a cell with reference points, so the
//! reference distance differs from the true one by at most `h = cell diagonal + tolerance`
//! ([`ZeroSet::resolution`]), two-sided. Zeros without a sign change across an edge (an
//! unsigned field, an isolated contact point, a feature smaller than a cell) are invisible:
//! tests pick resolutions for the features they check.

use crate::ir::Aabb;

/// Bisection stops when the bracket is shorter than this fraction of an edge.
pub const BISECT_TOL: f64 = 1e-9;

/// Sampled zero set of a field on a grid.
pub struct ZeroSet {
    dim: usize,
    min: [f64; 3],
    cell: [f64; 3],
    n: usize,
    /// Per cell, the reference pieces: segments in 2D, points (a == b) in 3D.
    buckets: Vec<Vec<([f64; 3], [f64; 3])>>,
    /// Every piece, for far queries (2D).
    all: Vec<([f64; 3], [f64; 3])>,
    /// The surface samples (3D).
    tree: Option<KdTree>,
    count: usize,
    resolution: f64,
}

impl ZeroSet {
    /// Samples `f` on `n` cells per axis of `domain` (`dim` = 2 or 3), one point at a time.
    /// The same zero set as [`ZeroSet::sample_batch`] with the same values.
    pub fn sample(f: &dyn Fn(&[f64]) -> f64, domain: &Aabb, dim: usize, n: usize) -> ZeroSet {
        let batch = |xs: &[f64], ys: &[f64], zs: &[f64], out: &mut [f64]| {
            for (i, o) in out.iter_mut().enumerate() {
                *o = f(&[xs[i], ys[i], zs[i]][..dim]);
            }
        };
        ZeroSet::sample_batch(&batch, domain, dim, n)
    }

    /// Samples a field given over batches of points (`f(xs, ys, zs, out)`, structure of
    /// arrays: the tape's form; `zs` is zeros in 2D) on `n` cells per axis of `domain`. The
    /// grid corners go to `f` in slabs, and the bisections of every crossing edge advance in
    /// lockstep, one batch of points per step, so each edge performs the same steps at the
    /// same points as a bisection run alone.
    pub fn sample_batch(f: &BatchField, domain: &Aabb, dim: usize, n: usize) -> ZeroSet {
        let n = n.max(1);
        let mut cell = [0.0; 3];
        for (k, c) in cell.iter_mut().enumerate().take(dim) {
            *c = (domain.max[k] - domain.min[k]) / n as f64;
        }
        let corner = |idx: [usize; 3]| -> [f64; 3] {
            let mut p = [0.0; 3];
            for k in 0..dim {
                p[k] = domain.min[k] + idx[k] as f64 * cell[k];
            }
            p
        };
        let m = n + 1;
        let nz = if dim == 3 { m } else { 1 };
        let mut vals = vec![0.0; m * m * nz];
        let vid = |i: usize, j: usize, k: usize| (k * m + j) * m + i;
        // Rows of corners in slabs of about `SLAB` points, so the coordinates never cost
        // more than a slab's worth of memory.
        let rows_per_slab = (SLAB / m).max(1);
        let mut pts = Points::default();
        for (r0, chunk) in vals.chunks_mut(m * rows_per_slab).enumerate() {
            pts.clear();
            let first_row = r0 * rows_per_slab;
            for (r, _) in chunk.chunks(m).enumerate() {
                let row = first_row + r;
                let (j, k) = (row % m, row / m);
                for i in 0..m {
                    pts.push(corner([i, j, k]));
                }
            }
            pts.eval(f, chunk);
        }
        let cells_z = if dim == 3 { n } else { 1 };
        let mut buckets = vec![Vec::new(); n * n * cells_z];
        let mut count = 0;
        let crosses = |fa: f64, fb: f64| (fa < 0.0) != (fb < 0.0) || fa == 0.0 || fb == 0.0;
        // Each grid edge is bisected once (from its lower corner, along `axis`) and its
        // crossing shared by the 2 (2D) or 4 (3D) cells around it.
        let mut crossing: [Vec<Option<[f64; 3]>>; 3] = Default::default();
        let mut edges: Vec<(usize, usize, Bisection)> = Vec::new();
        for (axis, slot) in crossing.iter_mut().enumerate().take(dim) {
            *slot = vec![None; vals.len()];
            for k in 0..nz {
                for j in 0..m {
                    for i in 0..m {
                        let lo = [i, j, k];
                        let mut hi = lo;
                        hi[axis] += 1;
                        if hi[axis] >= m {
                            continue;
                        }
                        let fa = vals[vid(lo[0], lo[1], lo[2])];
                        let fb = vals[vid(hi[0], hi[1], hi[2])];
                        if crosses(fa, fb) {
                            let b = Bisection::new(corner(lo), corner(hi), fa, fb);
                            edges.push((axis, vid(i, j, k), b));
                        }
                    }
                }
            }
        }
        // Every edge's next point, evaluated together, until every bracket is closed.
        let mut live: Vec<usize> = (0..edges.len()).collect();
        let mut ts = Vec::new();
        let mut fs = Vec::new();
        while !live.is_empty() {
            pts.clear();
            ts.clear();
            live.retain(|&e| match edges[e].2.ask() {
                Some(p) => {
                    pts.push(p);
                    ts.push(e);
                    true
                }
                None => false,
            });
            if live.is_empty() {
                break;
            }
            fs.clear();
            fs.resize(ts.len(), 0.0);
            pts.eval(f, &mut fs);
            for (&e, &fv) in ts.iter().zip(&fs) {
                edges[e].2.feed(fv);
            }
        }
        for (axis, at, b) in &edges {
            crossing[*axis][*at] = Some(b.zero());
        }
        let edge_point = |a: [usize; 3], b: [usize; 3]| -> Option<[f64; 3]> {
            let (lo, axis) = (0..3).find_map(|k| {
                if a[k] < b[k] {
                    Some((a, k))
                } else if b[k] < a[k] {
                    Some((b, k))
                } else {
                    None
                }
            })?;
            crossing[axis][vid(lo[0], lo[1], lo[2])]
        };
        for ck in 0..cells_z {
            for cj in 0..n {
                for ci in 0..n {
                    let mut pts = Vec::new();
                    // Every edge of the cell puts its crossing in the cell, which the
                    // bucket search and the marching squares need.
                    let corners: Vec<[usize; 3]> = if dim == 2 {
                        vec![
                            [ci, cj, 0],
                            [ci + 1, cj, 0],
                            [ci + 1, cj + 1, 0],
                            [ci, cj + 1, 0],
                        ]
                    } else {
                        let mut v = Vec::new();
                        for dk in 0..2 {
                            for dj in 0..2 {
                                for di in 0..2 {
                                    v.push([ci + di, cj + dj, ck + dk]);
                                }
                            }
                        }
                        v
                    };
                    let edges: Vec<(usize, usize)> = if dim == 2 {
                        vec![(0, 1), (1, 2), (2, 3), (3, 0)]
                    } else {
                        vec![
                            (0, 1),
                            (2, 3),
                            (4, 5),
                            (6, 7),
                            (0, 2),
                            (1, 3),
                            (4, 6),
                            (5, 7),
                            (0, 4),
                            (1, 5),
                            (2, 6),
                            (3, 7),
                        ]
                    };
                    for (a, b) in edges {
                        if let Some(z) = edge_point(corners[a], corners[b]) {
                            pts.push(z);
                        }
                    }
                    let bucket = &mut buckets[(ck * n + cj) * n + ci];
                    if dim == 2 && pts.len() >= 2 {
                        // Join crossings in pairs (either pairing of an ambiguous cell stays
                        // inside the cell, which is all the resolution needs).
                        for pair in pts.chunks(2) {
                            let b = if pair.len() == 2 { pair[1] } else { pair[0] };
                            bucket.push((pair[0], b));
                        }
                    } else {
                        for p in pts {
                            bucket.push((p, p));
                        }
                    }
                    count += bucket.len();
                }
            }
        }
        let diag = cell.iter().map(|c| c * c).sum::<f64>().sqrt();
        let max_edge = cell.iter().copied().fold(0.0, f64::max);
        let (all, tree) = if dim == 3 {
            // Each crossing once (the buckets hold it once per cell around its edge).
            let pts = crossing.iter().flatten().flatten().copied().collect();
            (Vec::new(), Some(KdTree::new(pts)))
        } else {
            (buckets.iter().flatten().copied().collect(), None)
        };
        ZeroSet {
            dim,
            min: domain.min,
            cell,
            n,
            buckets,
            all,
            tree,
            count,
            resolution: diag + BISECT_TOL * max_edge * 2.0,
        }
    }

    /// The two-sided error bound h of [`ZeroSet::distance`] against the true distance.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Number of reference pieces (segments or points).
    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Reference points on the zero set (segment ends in 2D).
    pub fn points(&self) -> Vec<[f64; 3]> {
        let mut out = Vec::with_capacity(self.count * 2);
        for b in &self.buckets {
            for (a, c) in b {
                out.push(*a);
                if a != c {
                    out.push(*c);
                }
            }
        }
        out
    }

    /// Distance from `p` to the reference set (infinite when it is empty).
    pub fn distance(&self, p: &[f64]) -> f64 {
        self.distance_upto(p, f64::INFINITY)
    }

    /// The distance when it is at most `limit`, else infinity (a shorter search).
    pub fn distance_upto(&self, p: &[f64], limit: f64) -> f64 {
        if self.count == 0 {
            return f64::INFINITY;
        }
        let mut q = [0.0; 3];
        for (k, slot) in q.iter_mut().enumerate().take(self.dim) {
            *slot = p.get(k).copied().unwrap_or(0.0);
        }
        if let Some(tree) = &self.tree {
            return tree.nearest_upto(&q, limit);
        }
        let cells_z = if self.dim == 3 { self.n } else { 1 };
        let idx = |k: usize| -> i64 {
            let c = ((q[k] - self.min[k]) / self.cell[k]).floor();
            c.clamp(0.0, self.n as f64 - 1.0) as i64
        };
        let (ci, cj) = (idx(0), idx(1));
        let ck = if self.dim == 3 { idx(2) } else { 0 };
        // Distance from q to the domain: a lower bound on every piece's distance.
        let mut outside = 0.0f64;
        for k in 0..self.dim {
            let lo = self.min[k];
            let hi = self.min[k] + self.cell[k] * self.n as f64;
            let d = (lo - q[k]).max(q[k] - hi).max(0.0);
            outside += d * d;
        }
        let outside = outside.sqrt();
        let min_cell = self.cell[..self.dim]
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let mut best = f64::INFINITY;
        let n = self.n as i64;
        for r in 0..=n {
            // A point far from every piece scans them all instead: a ring search would
            // visit most cells.
            if r > 6 {
                for (a, c) in &self.all {
                    best = best.min(segment_distance(&q, a, c));
                }
                break;
            }
            // Every piece outside ring r - 1 is at least (r - 1) cells away from q's cell.
            let reach = outside.max((r - 1).max(0) as f64 * min_cell);
            if best <= reach {
                break;
            }
            if reach > limit {
                return f64::INFINITY;
            }
            let zr = if self.dim == 3 { r } else { 0 };
            for dk in -zr..=zr {
                for dj in -r..=r {
                    // Only the ring's boundary: all of a row on the outer faces, else its ends.
                    let full = dk.abs() == r || dj.abs() == r;
                    let step = if full || r == 0 { 1 } else { 2 * r as usize };
                    for di in (-r..=r).step_by(step) {
                        let (i, j, k) = (ci + di, cj + dj, ck + dk);
                        if i < 0 || j < 0 || k < 0 || i >= n || j >= n || k >= cells_z as i64 {
                            continue;
                        }
                        let b = &self.buckets
                            [((k as usize * self.n) + j as usize) * self.n + i as usize];
                        for (a, c) in b {
                            best = best.min(segment_distance(&q, a, c));
                        }
                    }
                }
            }
        }
        if best <= limit {
            best
        } else {
            f64::INFINITY
        }
    }
}

/// A field over a batch of points: `f(xs, ys, zs, out)` sets `out[i]` to the field at
/// `(xs[i], ys[i], zs[i])` (the first `dim` coordinates count).
pub type BatchField<'a> = dyn Fn(&[f64], &[f64], &[f64], &mut [f64]) + 'a;

/// Points per batch handed to a [`BatchField`] for the grid corners.
const SLAB: usize = 1 << 16;

/// Points in structure-of-arrays form.
#[derive(Default)]
struct Points {
    xyz: [Vec<f64>; 3],
}

impl Points {
    fn clear(&mut self) {
        self.xyz.iter_mut().for_each(Vec::clear);
    }

    fn push(&mut self, p: [f64; 3]) {
        for (c, x) in self.xyz.iter_mut().zip(p) {
            c.push(x);
        }
    }

    fn eval(&self, f: &BatchField, out: &mut [f64]) {
        let [xs, ys, zs] = &self.xyz;
        f(xs, ys, zs, out);
    }
}

/// A zero on the edge a-b (fa, fb of opposite signs, or one of them 0), to within
/// [`BISECT_TOL`] of the edge: the bracket [lo, hi] always has the sign of fa at lo and the
/// other sign (or 0) at hi. False-position guesses, each checked by evaluating a bracket of
/// width `BISECT_TOL` around it, alternate with bisection steps, so the bracket at least
/// halves every second step and a near-linear field ends in a few evaluations.
///
/// As a state machine: [`Bisection::ask`] names the point to evaluate next (none when the
/// bracket is closed) and [`Bisection::feed`] takes the field's value there, so many edges
/// can be advanced with one batch.
struct Bisection {
    a: [f64; 3],
    b: [f64; 3],
    fa: f64,
    lo: f64,
    hi: f64,
    flo: f64,
    fhi: f64,
    guess: bool,
    step: Pending,
    /// Where a zero end of the edge settles it at once.
    end: Option<[f64; 3]>,
}

/// What [`Bisection::ask`] asked for.
#[derive(Clone, Copy)]
enum Pending {
    None,
    /// The lower side of a guess's bracket (then possibly the upper side).
    Guess0(f64, f64),
    /// The upper side of a guess's bracket.
    Guess1(f64),
    Mid(f64),
}

impl Bisection {
    fn new(a: [f64; 3], b: [f64; 3], fa: f64, fb: f64) -> Bisection {
        let end = if fa == 0.0 {
            Some(a)
        } else if fb == 0.0 {
            Some(b)
        } else {
            None
        };
        Bisection {
            a,
            b,
            fa,
            lo: 0.0,
            hi: 1.0,
            flo: fa,
            fhi: fb,
            guess: true,
            step: Pending::None,
            end,
        }
    }

    fn at(&self, t: f64) -> [f64; 3] {
        let mut p = [0.0; 3];
        for k in 0..3 {
            p[k] = self.a[k] + (self.b[k] - self.a[k]) * t;
        }
        p
    }

    fn lo_side(&self, fm: f64) -> bool {
        (fm < 0.0) == (self.fa < 0.0) && fm != 0.0
    }

    /// The point whose value [`Self::feed`] wants next, or `None` when the bracket is closed.
    fn ask(&mut self) -> Option<[f64; 3]> {
        if self.end.is_some() {
            return None;
        }
        if let Pending::Guess1(g1) = self.step {
            return Some(self.at(g1));
        }
        if self.hi - self.lo <= BISECT_TOL {
            return None;
        }
        let (lo, hi) = (self.lo, self.hi);
        let t = self.flo / (self.flo - self.fhi);
        if self.guess && t.is_finite() {
            let g = lo + (hi - lo) * t.clamp(0.0, 1.0);
            let (g0, g1) = (
                (g - 0.5 * BISECT_TOL).max(lo),
                (g + 0.5 * BISECT_TOL).min(hi),
            );
            self.step = Pending::Guess0(g0, g1);
            Some(self.at(g0))
        } else {
            let mid = 0.5 * (lo + hi);
            self.step = Pending::Mid(mid);
            Some(self.at(mid))
        }
    }

    /// The field's value at the point [`Self::ask`] named.
    fn feed(&mut self, fv: f64) {
        let side = self.lo_side(fv);
        match self.step {
            Pending::None => return,
            Pending::Guess0(g0, g1) => {
                if side {
                    self.lo = g0;
                    self.flo = fv;
                    // The upper side is evaluated before the step ends.
                    self.step = Pending::Guess1(g1);
                    return;
                }
                self.hi = g0;
                self.fhi = fv;
            }
            Pending::Guess1(g1) | Pending::Mid(g1) => {
                if side {
                    self.lo = g1;
                    self.flo = fv;
                } else {
                    self.hi = g1;
                    self.fhi = fv;
                }
            }
        }
        self.step = Pending::None;
        self.guess = !self.guess;
    }

    /// The zero found.
    fn zero(&self) -> [f64; 3] {
        self.end
            .unwrap_or_else(|| self.at(0.5 * (self.lo + self.hi)))
    }
}

/// A k-d tree over points in 3D for exact nearest-point queries: the `kiddo` crate's
/// immutable tree (`cargo bench --bench kdtree` measures it against the hand-written tree it
/// replaced: 1.7x to 2.7x faster per query, with the same answers).
pub struct KdTree {
    tree: Option<kiddo::ImmutableKdTree<f64, 3>>,
    len: usize,
}

impl Clone for KdTree {
    fn clone(&self) -> KdTree {
        KdTree::new(self.points())
    }
}

impl std::fmt::Debug for KdTree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdTree").field("len", &self.len).finish()
    }
}

impl KdTree {
    pub fn new(pts: Vec<[f64; 3]>) -> KdTree {
        let len = pts.len();
        let tree = if pts.is_empty() {
            None
        } else {
            kiddo::ImmutableKdTree::new_from_slice(&pts).ok()
        };
        KdTree { tree, len }
    }

    fn points(&self) -> Vec<[f64; 3]> {
        let mut out = Vec::with_capacity(self.len);
        if let Some(t) = &self.tree {
            out.extend(t.iter().map(|(_, p)| p));
        }
        out
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The distance from `q` to the nearest point (infinite when there is none).
    pub fn nearest(&self, q: &[f64; 3]) -> f64 {
        match &self.tree {
            Some(t) => t
                .query(q)
                .nearest_one::<kiddo::SquaredEuclidean<f64>>()
                .execute()
                .distance
                .sqrt(),
            None => f64::INFINITY,
        }
    }

    /// The nearest distance when it is at most `limit`, else infinity.
    pub fn nearest_upto(&self, q: &[f64; 3], limit: f64) -> f64 {
        let d = self.nearest(q);
        if d <= limit {
            d
        } else {
            f64::INFINITY
        }
    }
}

fn segment_distance(p: &[f64; 3], a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let mut ab = [0.0; 3];
    let mut ap = [0.0; 3];
    for k in 0..3 {
        ab[k] = b[k] - a[k];
        ap[k] = p[k] - a[k];
    }
    let l2: f64 = ab.iter().map(|x| x * x).sum();
    let t = if l2 > 0.0 {
        (ap.iter().zip(&ab).map(|(x, y)| x * y).sum::<f64>() / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (0..3)
        .map(|k| (ap[k] - ab[k] * t).powi(2))
        .sum::<f64>()
        .sqrt()
}
