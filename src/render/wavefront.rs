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

use crate::eval::tape::{Tape, Workspace};
use crate::eval::Real;
use crate::render::skip::SkipField;
use crate::render::trace::{self, tetra_normal, FieldEval, Ray, RayHit, RayState, Tracer};

/// Counts of one wavefront run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WaveStats {
    /// Field evaluations while marching (one per ray per iteration it was live).
    pub evaluations: u64,
    /// Marching iterations (batched evaluations of all live rays).
    pub iterations: u64,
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
            _ => self
                .tape
                .eval(&mut self.ws, &self.xs, &self.ys, &self.zs, &mut self.fs)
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
