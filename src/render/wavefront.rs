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

use std::collections::HashMap;

use crate::eval::tape::region::Region;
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
    /// Region pruning: boxes evaluated, and evaluations that ran a simplified tape.
    pub boxes: u64,
    pub pruned: u64,
}

/// Region pruning's tiles: `COARSE` columns of the band, then `FINE` x `FINE` rays, each
/// with its stretch of depths cut into `SLABS` slabs.
const COARSE: usize = 32;
const FINE: usize = 8;
/// Below this many steps a coarse slab's tape is not simplified further.
const SMALL_STEPS: usize = 48;
const SLABS: usize = 8;

/// A slab of a tile: the box its rays sweep between two depths (in the precision the
/// rays are evaluated in) and the tape simplified for it (`None`: nothing to simplify).
struct Slab<R> {
    bx: [[R; 2]; 3],
    prog: Option<Box<Program<R>>>,
    /// For a fine slab, the coarse slab whose tape it was cut from.
    parent: usize,
}

impl<R: Real> Slab<R> {
    fn holds(&self, p: [R; 3]) -> bool {
        (0..3).all(|k| self.bx[k][0] <= p[k] && p[k] <= self.bx[k][1])
    }
}

/// A tile's rays and its depth range.
struct TileRays {
    rays: Vec<usize>,
    t_lo: f64,
    t_hi: f64,
}

/// Scratch space and the field of one worker's wavefront traces.
pub struct Wavefront<'a, R: Real> {
    tape: &'a Tape,
    skip: Option<&'a SkipField>,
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
            ws: Workspace::new(),
            xs: Vec::new(),
            ys: Vec::new(),
            zs: Vec::new(),
            fs: Vec::new(),
            stats: WaveStats::default(),
        }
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
        for (k, hit) in finished {
            out[owner[k]] = Some(tracer.finish(&states[k], hit));
        }
        out.into_iter()
            .map(|h| h.unwrap_or_else(|| unreachable_miss(rays)))
            .collect()
    }

    /// As [`Self::trace`], with region pruning: `rays` are `width` columns of a band, row
    /// by row. Each tile of rays has its depth range cut into slabs; the first time a ray
    /// of the tile steps in a slab, the field's interval over the box the tile's rays sweep
    /// there gives a tape simplified for that box (from the coarser tile's, itself from the
    /// whole tape). A ray's point is evaluated with the finest such tape whose box holds
    /// it (checked on the point itself), else with the whole tape: the simplified tapes give
    /// the whole tape's bits there, so hits, steps and stops are those of [`Self::trace`].
    pub fn trace_pruned<E: FieldEval<R = R>>(
        &mut self,
        tracer: &mut Tracer<E>,
        rays: &[Ray],
        width: usize,
    ) -> Vec<RayHit> {
        let mut out: Vec<Option<RayHit>> = vec![None; rays.len()];
        let mut states: Vec<RayState<R>> = Vec::with_capacity(rays.len());
        let mut owner: Vec<usize> = Vec::with_capacity(rays.len());
        let width = width.max(1);
        // Per state: its fine tile and coarse tile.
        let mut fine_of: Vec<usize> = Vec::with_capacity(rays.len());
        let mut coarse_of: Vec<usize> = Vec::with_capacity(rays.len());
        let mut fine_tiles: Vec<TileRays> = Vec::new();
        let mut coarse_tiles: Vec<TileRays> = Vec::new();
        let mut fine_index: HashMap<(usize, usize), usize> = HashMap::new();
        let mut coarse_index: HashMap<(usize, usize), usize> = HashMap::new();
        for (i, ray) in rays.iter().enumerate() {
            match tracer.start(ray) {
                Ok(st) => {
                    let (x, y) = (i % width, i / width);
                    let (t0, t1) = st.span();
                    let add = |tiles: &mut Vec<TileRays>, k: usize| {
                        let t = &mut tiles[k];
                        t.rays.push(states.len());
                        t.t_lo = t.t_lo.min(t0);
                        t.t_hi = t.t_hi.max(t1);
                    };
                    let n = fine_tiles.len();
                    let f = *fine_index.entry((x / FINE, y / FINE)).or_insert(n);
                    if f == n {
                        fine_tiles.push(TileRays::new());
                    }
                    add(&mut fine_tiles, f);
                    let n = coarse_tiles.len();
                    let c = *coarse_index.entry((x / COARSE, y / COARSE)).or_insert(n);
                    if c == n {
                        coarse_tiles.push(TileRays::new());
                    }
                    add(&mut coarse_tiles, c);
                    fine_of.push(f);
                    coarse_of.push(c);
                    states.push(st);
                    owner.push(i);
                }
                Err(miss) => out[i] = Some(miss),
            }
        }
        let dim = tracer.dim();
        let prog: &Program<R> = R::program(self.tape);
        let mut coarse_slabs: Vec<Option<Slab<R>>> = Vec::new();
        coarse_slabs.resize_with(coarse_tiles.len() * SLABS, || None);
        let mut fine_slabs: Vec<Option<Slab<R>>> = Vec::new();
        fine_slabs.resize_with(fine_tiles.len() * SLABS, || None);
        let mut region = Region::new();
        let mut live: Vec<usize> = (0..states.len()).collect();
        let mut finished: Vec<(usize, RayHit)> = Vec::new();
        // Rays grouped by the tape they run this iteration: key = slab index + 1 in the
        // fine (or, offset, coarse) table, 0 for the whole tape.
        let mut groups: HashMap<usize, Vec<(usize, [R; 3])>> = HashMap::new();
        let mut fs_of: Vec<R> = vec![R::ZERO; states.len()];
        while !live.is_empty() {
            for g in groups.values_mut() {
                g.clear();
            }
            for &k in &live {
                let p = tracer.next_point(&states[k]);
                let t = states[k].t().to_f64();
                let (f, c) = (fine_of[k], coarse_of[k]);
                let slab = |tile: &TileRays| {
                    let w = (tile.t_hi - tile.t_lo) / SLABS as f64;
                    if w > 0.0 && w.is_finite() {
                        (((t - tile.t_lo) / w).floor().max(0.0) as usize).min(SLABS - 1)
                    } else {
                        0
                    }
                };
                let (sf, sc) = (slab(&fine_tiles[f]), slab(&coarse_tiles[c]));
                let ci = c * SLABS + sc;
                if coarse_slabs[ci].is_none() {
                    coarse_slabs[ci] = Some(make_slab(
                        prog,
                        &mut region,
                        &coarse_tiles[c],
                        sc,
                        &states,
                        dim,
                    ));
                    self.stats.boxes += 1;
                }
                let mut key = 0;
                let coarse_small = coarse_slabs[ci]
                    .as_ref()
                    .and_then(|s| s.prog.as_deref())
                    .is_some_and(|p| p.steps().len() < SMALL_STEPS);
                if let Some(cs) = coarse_slabs[ci].as_ref().filter(|s| s.holds(p)) {
                    key = 1 + fine_slabs.len() + ci;
                    let fi = f * SLABS + sf;
                    if fine_slabs[fi].is_none() && !coarse_small {
                        let parent = cs.prog.as_deref().unwrap_or(prog);
                        let mut slab =
                            make_slab(parent, &mut region, &fine_tiles[f], sf, &states, dim);
                        slab.parent = ci;
                        fine_slabs[fi] = Some(slab);
                        self.stats.boxes += 1;
                    }
                    // The fine box was cut from the coarse slab's tape, so its own tape
                    // holds only inside the coarse box too: both are checked.
                    let fine_ok = fine_slabs[fi].as_ref().is_some_and(|s| {
                        s.holds(p)
                            && coarse_slabs
                                .get(s.parent)
                                .and_then(|c| c.as_ref())
                                .is_some_and(|c| c.holds(p))
                    });
                    if fine_ok {
                        key = 1 + fi;
                    }
                }
                groups.entry(key).or_default().push((k, p));
            }
            for (&key, group) in &groups {
                if group.is_empty() {
                    continue;
                }
                let program = if key == 0 {
                    prog
                } else if key <= fine_slabs.len() {
                    // A fine slab that decided nothing runs the tape it was cut from.
                    fine_slabs[key - 1]
                        .as_ref()
                        .and_then(|s| {
                            s.prog.as_deref().or_else(|| {
                                coarse_slabs
                                    .get(s.parent)
                                    .and_then(|c| c.as_ref())
                                    .and_then(|c| c.prog.as_deref())
                            })
                        })
                        .unwrap_or(prog)
                } else {
                    coarse_slabs[key - 1 - fine_slabs.len()]
                        .as_ref()
                        .and_then(|s| s.prog.as_deref())
                        .unwrap_or(prog)
                };
                if key != 0 {
                    self.stats.pruned += group.len() as u64;
                }
                self.xs.clear();
                self.ys.clear();
                self.zs.clear();
                for (_, p) in group {
                    self.xs.push(p[0]);
                    self.ys.push(p[1]);
                    self.zs.push(p[2]);
                }
                self.fs.clear();
                self.fs.resize(group.len(), R::ZERO);
                let z: &[R] = if dim == 3 { &self.zs } else { &self.xs };
                if program
                    .eval_points(&mut self.ws, [&self.xs, &self.ys, z], &mut self.fs)
                    .is_err()
                {
                    self.fs.fill(R::from_f64(f64::NAN));
                }
                for ((k, _), &f) in group.iter().zip(&self.fs) {
                    fs_of[*k] = f;
                }
            }
            self.stats.evaluations += live.len() as u64;
            self.stats.iterations += 1;
            live.retain(|&k| match tracer.advance(&mut states[k], fs_of[k]) {
                Some(hit) => {
                    finished.push((k, hit));
                    false
                }
                None => true,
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

impl TileRays {
    fn new() -> TileRays {
        TileRays {
            rays: Vec::new(),
            t_lo: f64::INFINITY,
            t_hi: f64::NEG_INFINITY,
        }
    }
}

/// Slab `k` of `tile`: the hull of its rays' points at the slab's two depths, a little
/// widened (rays are checked against it point by point, so the box need only be a good
/// guess), and `prog` simplified for it.
fn make_slab<R: Real>(
    prog: &Program<R>,
    region: &mut Region<R>,
    tile: &TileRays,
    k: usize,
    states: &[RayState<R>],
    dim: usize,
) -> Slab<R> {
    let w = (tile.t_hi - tile.t_lo) / SLABS as f64;
    let (ta, tb) = (tile.t_lo + k as f64 * w, tile.t_lo + (k + 1) as f64 * w);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &r in &tile.rays {
        let ray = &states[r].ray;
        for t in [ta, tb] {
            for a in 0..3 {
                let v = ray.origin[a] + t * ray.dir[a];
                lo[a] = lo[a].min(v);
                hi[a] = hi[a].max(v);
            }
        }
    }
    let bx: [[R; 2]; 3] = std::array::from_fn(|a| {
        if a >= dim || !(lo[a].is_finite() && hi[a].is_finite()) {
            return [R::ZERO, R::ZERO];
        }
        let m = 1e-6 * (hi[a] - lo[a]) + 1e-9 * (1.0 + lo[a].abs().max(hi[a].abs()));
        [R::from_f64(lo[a] - m), R::from_f64(hi[a] + m)]
    });
    if !(0..dim).all(|a| lo[a].is_finite() && hi[a].is_finite()) {
        // An empty or endless slab holds no point.
        let none = [R::from_f64(f64::INFINITY), R::from_f64(f64::NEG_INFINITY)];
        return Slab {
            bx: [none; 3],
            prog: None,
            parent: usize::MAX,
        };
    }
    prog.eval_region(region, bx);
    let prog = (region.decided() > 0).then(|| Box::new(prog.simplify(region)));
    Slab {
        bx,
        prog,
        parent: usize::MAX,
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
