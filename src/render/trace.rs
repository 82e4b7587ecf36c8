//! Sphere tracing over the scene IR, in f64 (the reference) and in f32 (what a GPU computes).
//!
//! The tracer is generic over a [`FieldEval`]: [`Evaluator64`] and [`Evaluator32`] implement
//! it, and every piece of ray arithmetic (the point `o + t d`, the step, the stop test) runs in
//! the evaluator's own precision, so an f32 trace fails where a GPU would. Results are handed
//! back in f64 and are always finite: every division is guarded and a field value that is not
//! finite ends the ray with [`Stop::NonFinite`] instead of spreading.
//!
//! Variants ([`Variant`]):
//! - *plain*: step by the field value, stop when `|f| < ε`;
//! - *certified*: stop when `|f| + η < q_side ε` with the proven precision q of the side the
//!   point lies on, so the stop point is within ε of the surface (`d_f(x) < ε`). Without a q
//!   it falls back to plain and says so in [`Tracer::notes`];
//! - *over-relaxed* (Keinert et al. 2014): steps of `ω f`, with the overlap test and the
//!   fall-back to `ω = 1` that keeps it from tunnelling on any distance bound;
//! - *reference*: plain steps, then bisection on a sign change to near machine precision.
//!
//! Steps are signed towards the surface from the side the ray starts on: `s f` with `s` the
//! sign of f at the start. On a distance bound a step never passes the surface; when one does
//! anyway (over-relaxation, rounding, a field that is not a bound), the next step goes back.
//! Rays are clipped to the scene's bounds box when it has one (slab test): tracing starts at
//! the entry point and a ray that leaves the box is a miss.

use crate::eval::{Evaluator32, Evaluator64};
use crate::ir::{Aabb, Scene};

pub use crate::eval::{PointEval as FieldEval, Real};

/// How the tracer steps and when it stops.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Variant {
    Plain,
    Certified,
    OverRelaxed,
    Reference,
}

impl Variant {
    pub const ALL: [Variant; 4] = [
        Variant::Plain,
        Variant::Certified,
        Variant::OverRelaxed,
        Variant::Reference,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Variant::Plain => "plain",
            Variant::Certified => "certified",
            Variant::OverRelaxed => "over-relaxed",
            Variant::Reference => "reference",
        }
    }

    pub fn from_name(name: &str) -> Option<Variant> {
        Variant::ALL.iter().copied().find(|v| v.name() == name)
    }
}

/// A lower bound on the farther factor q (`|f| >= q d_f`) on each side of the surface.
///
/// It must come from a proof (the analysis pass, or an exact SDF such as a sphere, q = 1);
/// `source` says which, and reports repeat it beside every certificate that relies on it.
#[derive(Clone, Debug, PartialEq)]
pub struct Precision {
    /// q where `f < 0`.
    pub inside: f64,
    /// q where `f > 0`.
    pub outside: f64,
    pub source: String,
}

impl Precision {
    /// `q = 1` on both sides: the field is an exact signed distance.
    pub fn exact(source: &str) -> Precision {
        Precision {
            inside: 1.0,
            outside: 1.0,
            source: source.to_string(),
        }
    }

    pub fn is_exact(&self) -> bool {
        self.inside >= 1.0 && self.outside >= 1.0
    }

    fn valid(&self) -> bool {
        let ok = |q: f64| q > 0.0 && q <= 1.0;
        ok(self.inside) && ok(self.outside)
    }
}

/// Options of one trace. `Default` gives plain tracing with ε = 1e-3 and 256 steps.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceOptions {
    pub variant: Variant,
    /// The stop distance ε.
    pub epsilon: f64,
    /// The most steps (moves along the ray) before a ray gives up.
    pub max_steps: u32,
    /// The farthest distance along a ray (also past the bounds box, which clips first).
    pub t_max: f64,
    /// Proven precision; the certified variant needs it.
    pub precision: Option<Precision>,
    /// The over-relaxation factor ω in (1, 2); `None` picks 1.6 for a field known to be
    /// exact and 1.2 otherwise.
    pub omega: Option<f64>,
    /// A bound η on the floating-point error of one field evaluation, for the certified
    /// stop. `None` uses the estimate `8 u (1 + |x|∞ + |f|)` (u the unit roundoff), which is
    /// an estimate, not a proof; the notes say so.
    pub eta: Option<f64>,
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions {
            variant: Variant::Plain,
            epsilon: 1e-3,
            max_steps: 256,
            t_max: 1e3,
            precision: None,
            omega: None,
            eta: None,
        }
    }
}

/// Why a ray stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stop {
    /// The stop test passed: a hit.
    Converged,
    /// The ray left the bounds box (or passed `t_max`), or never entered it: a miss.
    LeftBounds,
    /// It used up its steps: a miss.
    StepLimit,
    /// A step no longer moved the point (it is below the spacing of numbers at t).
    Stalled,
    /// The field was NaN or infinite at a point on the ray.
    NonFinite,
}

impl Stop {
    pub const ALL: [Stop; 5] = [
        Stop::Converged,
        Stop::LeftBounds,
        Stop::StepLimit,
        Stop::Stalled,
        Stop::NonFinite,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stop::Converged => "converged",
            Stop::LeftBounds => "left bounds",
            Stop::StepLimit => "step limit",
            Stop::Stalled => "stalled",
            Stop::NonFinite => "non-finite field",
        }
    }
}

/// What happened to one ray. Every number is finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    pub hit: bool,
    /// Distance along the (unit) direction where the ray stopped.
    pub t: f64,
    /// Moves along the ray; the field was evaluated `steps + 1` times while marching.
    pub steps: u32,
    /// The field at the stop point (0 when it was not finite there).
    pub value: f64,
    pub stop: Stop,
    /// The stop point.
    pub point: [f64; 3],
}

impl RayHit {
    /// A placeholder for a ray not traced yet (stopped at the origin, no steps).
    pub const UNSET: RayHit = RayHit {
        hit: false,
        t: 0.0,
        steps: 0,
        value: 0.0,
        stop: Stop::NonFinite,
        point: [0.0; 3],
    };
}

/// A ray: origin and direction (normalised by the tracer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: [f64; 3],
    pub dir: [f64; 3],
}

/// The slab test: the interval of t in which `origin + t dir` lies in the box, if any.
/// `dir` need not be normalised; zero components are handled (no division by zero).
pub fn clip_to_box(ray: &Ray, bounds: &Aabb, dim: usize) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for axis in 0..dim.min(3) {
        let (o, d) = (ray.origin[axis], ray.dir[axis]);
        let (a, b) = (bounds.min[axis], bounds.max[axis]);
        if d.abs() < 1e-300 {
            if o < a || o > b {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((a - o) / d, (b - o) / d);
        let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
        lo = lo.max(t0);
        hi = hi.min(t1);
    }
    (lo <= hi).then_some((lo, hi))
}

/// The number of steps plain tracing needs head-on from distance `d0` on a field of
/// precision q (`f >= q r`): `ceil(ln(d0 / (q ε)) / ln(1 / (1 - q)))`, and 1 for q = 1
/// (the first step lands on the surface), 0 when already within ε. `None` for q outside (0, 1].
pub fn head_on_step_bound(d0: f64, q: f64, epsilon: f64) -> Option<u32> {
    if !(q > 0.0 && q <= 1.0 && epsilon > 0.0 && d0.is_finite()) {
        return None;
    }
    if d0.abs() < q * epsilon {
        return Some(0);
    }
    if q >= 1.0 {
        return Some(1);
    }
    let n = ((d0.abs() / (q * epsilon)).ln() / (1.0 / (1.0 - q)).ln()).ceil();
    Some(n.clamp(0.0, u32::MAX as f64) as u32)
}

/// A tracer for one scene and one set of options, over one evaluator.
pub struct Tracer<E: FieldEval> {
    eval: E,
    dim: usize,
    bounds: Option<Aabb>,
    opts: TraceOptions,
    /// The variant actually run (certified falls back to plain without q).
    variant: Variant,
    omega: f64,
    notes: Vec<String>,
}

impl<E: FieldEval> Tracer<E> {
    pub fn new(scene: &Scene, eval: E, opts: &TraceOptions) -> Tracer<E> {
        let mut notes = Vec::new();
        let mut opts = opts.clone();
        if !(opts.epsilon.is_finite() && opts.epsilon > 0.0) {
            notes.push(format!("ε = {} is not positive; using 1e-3", opts.epsilon));
            opts.epsilon = 1e-3;
        }
        if !(opts.t_max.is_finite() && opts.t_max > 0.0) {
            opts.t_max = 1e3;
        }
        if let Some(p) = &opts.precision {
            if !p.valid() {
                notes.push(format!(
                    "precision q = ({}, {}) is not in (0, 1]; ignored",
                    p.inside, p.outside
                ));
                opts.precision = None;
            }
        }
        let mut variant = opts.variant;
        if variant == Variant::Certified {
            match &opts.precision {
                None => {
                    notes.push(
                        "certified tracing needs a proven precision q; none is known for this \
                         scene, so it ran as plain tracing and certifies nothing"
                            .to_string(),
                    );
                    variant = Variant::Plain;
                }
                Some(p) => {
                    notes.push(format!(
                        "certified: every hit is within ε = {} of the surface, given q = {} \
                         inside and {} outside ({})",
                        opts.epsilon, p.inside, p.outside, p.source
                    ));
                    if opts.eta.is_none() {
                        notes.push(format!(
                            "the float evaluation error η is estimated ({}), not proven",
                            E::R::NAME
                        ));
                    }
                }
            }
        }
        let exact = opts.precision.as_ref().is_some_and(Precision::is_exact);
        let default_omega = if exact { 1.6 } else { 1.2 };
        let mut omega = opts.omega.unwrap_or(default_omega);
        if !(omega.is_finite() && (1.0..2.0).contains(&omega)) {
            notes.push(format!(
                "ω = {omega} is not in [1, 2); using the default {default_omega}{}",
                if exact { " for an exact field" } else { "" }
            ));
            omega = default_omega;
        }
        let bounds = scene.bounds.filter(|b| {
            (0..scene.dim.min(3)).all(|i| b.min[i].is_finite() && b.max[i].is_finite())
                && (0..scene.dim.min(3)).all(|i| b.min[i] <= b.max[i])
        });
        Tracer {
            eval,
            dim: scene.dim,
            bounds,
            opts,
            variant,
            omega,
            notes,
        }
    }

    /// What the tracer decided about its options (fallbacks, what a certificate rests on).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// The variant that runs: `Plain` when `Certified` was asked for without a q.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    pub fn options(&self) -> &TraceOptions {
        &self.opts
    }

    /// The error bound each hit carries: ε for certified tracing with a q, else `None`.
    pub fn certified_bound(&self) -> Option<f64> {
        (self.variant == Variant::Certified).then_some(self.opts.epsilon)
    }

    pub fn eval_mut(&mut self) -> &mut E {
        &mut self.eval
    }

    /// The field at a point given in f64 (rounded to the evaluator's precision), as f64.
    pub fn field_at(&mut self, p: [f64; 3]) -> f64 {
        let q = p.map(E::R::from_f64);
        self.eval.field(&q[..self.dim]).to_f64()
    }

    /// Traces one ray (the scalar reference driver: one field evaluation at a time).
    pub fn trace(&mut self, ray: &Ray) -> RayHit {
        let mut st = match self.start(ray) {
            Ok(st) => st,
            Err(miss) => return miss,
        };
        loop {
            let p = self.point(&st.ray, st.t);
            let f = self.eval.field(&p[..self.dim]);
            if let Some(hit) = self.advance(&mut st, f) {
                return self.finish(&st, hit);
            }
        }
    }

    /// Sets up a ray for marching: normalises its direction and clips it to the bounds.
    /// `Err` is a ray that misses before any evaluation.
    pub fn start(&self, ray: &Ray) -> Result<RayState<E::R>, RayHit> {
        let dir = normalize3(ray.dir).unwrap_or([0.0, 0.0, -1.0]);
        let ray = Ray {
            origin: ray.origin,
            dir,
        };
        let (mut t0, mut t1) = (0.0, self.opts.t_max);
        if let Some(b) = &self.bounds {
            match clip_to_box(&ray, b, self.dim) {
                Some((lo, hi)) if hi >= 0.0 => {
                    t0 = lo.max(0.0);
                    t1 = hi.min(self.opts.t_max);
                }
                _ => return Err(self.miss(&ray, 0.0, 0, 0.0, Stop::LeftBounds)),
            }
        }
        if t0 > t1 {
            return Err(self.miss(&ray, t0, 0, 0.0, Stop::LeftBounds));
        }
        let zero = E::R::from_f64(0.0);
        Ok(RayState {
            ray,
            t0,
            t1,
            t: E::R::from_f64(t0),
            t_end: E::R::from_f64(t1),
            side: E::R::from_f64(1.0),
            last: zero,
            steps: 0,
            omega: E::R::from_f64(self.omega),
            prev_radius: zero,
            step: zero,
        })
    }

    /// The point at which the field must be evaluated next for this ray (`dim` coordinates
    /// are used).
    pub fn next_point(&self, st: &RayState<E::R>) -> [E::R; 3] {
        self.point(&st.ray, st.t)
    }

    /// One step of the march, given the field `f` at [`Tracer::next_point`]: `Some` when the
    /// ray stopped (for the reference variant, before refinement: see [`Tracer::finish`]).
    /// The scalar and the wavefront tracer both step through here, so they agree exactly.
    pub fn advance(&self, st: &mut RayState<E::R>, f: E::R) -> Option<RayHit> {
        if self.variant == Variant::OverRelaxed {
            self.advance_relaxed(st, f)
        } else {
            self.advance_plain(st, f, self.variant == Variant::Certified)
        }
    }

    /// What a stopped ray finally reports: the reference variant refines a hit by bisection
    /// (scalar evaluations); every other variant returns `hit` as it is.
    pub fn finish(&mut self, st: &RayState<E::R>, hit: RayHit) -> RayHit {
        if self.variant == Variant::Reference {
            self.refine(&st.ray, hit, st.t0, st.t1)
        } else {
            hit
        }
    }

    fn point(&self, ray: &Ray, t: E::R) -> [E::R; 3] {
        let o = ray.origin.map(E::R::from_f64);
        let d = ray.dir.map(E::R::from_f64);
        [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]]
    }

    fn eval_at(&mut self, ray: &Ray, t: E::R) -> E::R {
        let p = self.point(ray, t);
        self.eval.field(&p[..self.dim])
    }

    /// The stop test at a point with field value `f`.
    fn stop_test(&self, ray: &Ray, t: E::R, f: E::R, certified: bool) -> bool {
        let a = f.abs().to_f64();
        let eps = self.opts.epsilon;
        if !certified {
            return a < eps;
        }
        let Some(prec) = &self.opts.precision else {
            return a < eps;
        };
        let q = if f.to_f64() < 0.0 {
            prec.inside
        } else {
            prec.outside
        };
        let eta = self.opts.eta.unwrap_or_else(|| {
            let p = self.point(ray, t).map(Real::to_f64);
            let scale = p[..self.dim].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            8.0 * E::R::EPS * (1.0 + scale + a)
        });
        a + eta < q * eps
    }

    fn hit(&self, ray: &Ray, t: E::R, steps: u32, f: E::R) -> RayHit {
        RayHit {
            hit: true,
            t: finite_or(t.to_f64(), 0.0),
            steps,
            value: finite_or(f.to_f64(), 0.0),
            stop: Stop::Converged,
            point: self.point(ray, t).map(|x| finite_or(x.to_f64(), 0.0)),
        }
    }

    fn miss(&self, ray: &Ray, t: f64, steps: u32, f: f64, stop: Stop) -> RayHit {
        let t = finite_or(t, 0.0);
        RayHit {
            hit: false,
            t,
            steps,
            value: finite_or(f, 0.0),
            stop,
            point: std::array::from_fn(|i| finite_or(ray.origin[i] + t * ray.dir[i], 0.0)),
        }
    }

    /// Plain (and certified) marching: step by `s f` until the stop test, `t1`, or the step
    /// limit.
    fn advance_plain(&self, st: &mut RayState<E::R>, f: E::R, certified: bool) -> Option<RayHit> {
        let ray = &st.ray;
        let (t, steps) = (st.t, st.steps);
        if !f.is_finite() {
            return Some(self.miss(ray, t.to_f64(), steps, st.last.to_f64(), Stop::NonFinite));
        }
        st.last = f;
        if steps == 0 && f.to_f64() < 0.0 {
            st.side = E::R::from_f64(-1.0);
        }
        if self.stop_test(ray, t, f, certified) {
            return Some(self.hit(ray, t, steps, f));
        }
        if steps == self.opts.max_steps {
            return Some(self.miss(ray, t.to_f64(), steps, f.to_f64(), Stop::StepLimit));
        }
        let next = t + st.side * f;
        self.move_to(st, next, f)
    }

    /// The end of every step: move the ray to `next`, or stop it when that leaves the
    /// bounds or does not move it at all (the step rounded to nothing).
    fn move_to(&self, st: &mut RayState<E::R>, next: E::R, f: E::R) -> Option<RayHit> {
        let (t, steps) = (st.t, st.steps);
        if next > st.t_end {
            return Some(self.miss(&st.ray, st.t1, steps + 1, f.to_f64(), Stop::LeftBounds));
        }
        if next == t {
            return Some(self.miss(&st.ray, t.to_f64(), steps, f.to_f64(), Stop::Stalled));
        }
        st.t = next;
        st.steps += 1;
        None
    }

    /// Over-relaxed sphere tracing (Keinert et al. 2014): steps of ω f while consecutive
    /// unbounding spheres overlap; on the first gap, step back and continue with ω = 1.
    fn advance_relaxed(&self, st: &mut RayState<E::R>, f: E::R) -> Option<RayHit> {
        let one = E::R::from_f64(1.0);
        let ray = &st.ray;
        let (t, steps) = (st.t, st.steps);
        if !f.is_finite() {
            return Some(self.miss(ray, t.to_f64(), steps, st.last.to_f64(), Stop::NonFinite));
        }
        st.last = f;
        if steps == 0 && f.to_f64() < 0.0 {
            st.side = -one;
        }
        let signed = st.side * f;
        let radius = signed.abs();
        let failed = st.omega > one && radius + st.prev_radius < st.step;
        if failed {
            // The spheres at the last two points do not overlap: the surface may lie in
            // the gap. Go back to the last safe point and stop relaxing.
            st.step = st.step - st.omega * st.step;
            st.omega = one;
        } else {
            if self.stop_test(ray, t, f, false) {
                return Some(self.hit(ray, t, steps, f));
            }
            st.step = signed * st.omega;
        }
        st.prev_radius = radius;
        if steps == self.opts.max_steps {
            return Some(self.miss(ray, t.to_f64(), steps, f.to_f64(), Stop::StepLimit));
        }
        let next = t + st.step;
        self.move_to(st, next, f)
    }

    /// The reference: after marching, find a sign change next to the stop point and bisect
    /// it down to adjacent floating-point numbers (at most 200 halvings).
    fn refine(&mut self, ray: &Ray, hit: RayHit, t0: f64, t1: f64) -> RayHit {
        if !hit.hit {
            return hit;
        }
        let f0 = self.eval_at(ray, E::R::from_f64(t0)).to_f64();
        let f = self.eval_at(ray, E::R::from_f64(hit.t)).to_f64();
        if !f0.is_finite() || !f.is_finite() || f0 == 0.0 || f == 0.0 {
            return hit;
        }
        // `near`: the sign of the side the ray starts on.
        let near = f0 > 0.0;
        let forward = (f > 0.0) == near;
        // Bracket: probe forward (still on the near side) or back (overshot) by growing steps.
        let mut h = (2.0 * self.opts.epsilon).max(f.abs() * 2.0);
        let mut bracket = None;
        for _ in 0..8 {
            let probe = if forward {
                (hit.t + h).min(t1)
            } else {
                (hit.t - h).max(t0)
            };
            let g = self.eval_at(ray, E::R::from_f64(probe)).to_f64();
            if g.is_finite() && g != 0.0 && (g > 0.0) != (f > 0.0) {
                bracket = Some(if forward {
                    (hit.t, probe)
                } else {
                    (probe, hit.t)
                });
                break;
            }
            h *= 2.0;
        }
        // A tangential touch has no sign change: keep the marched point.
        let Some((mut lo, mut hi)) = bracket else {
            return hit;
        };
        // Invariant: `lo` is on the near side, `hi` on the far side (or on the surface).
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            let (rl, rm, rh) = (E::R::from_f64(lo), E::R::from_f64(mid), E::R::from_f64(hi));
            if !(rm > rl && rm < rh) {
                break;
            }
            let g = self.eval_at(ray, rm).to_f64();
            if !g.is_finite() {
                break;
            }
            if g != 0.0 && (g > 0.0) == near {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let t = E::R::from_f64(hi);
        let f = self.eval_at(ray, t);
        if !f.is_finite() {
            return hit;
        }
        self.hit(ray, t, hit.steps, f)
    }

    /// The unit normal at `p` by central differences (six evaluations), or `None` where the
    /// gradient vanishes or is not finite.
    pub fn normal_central(&mut self, p: [f64; 3]) -> Option<[f64; 3]> {
        let h = self.normal_step(p);
        let mut g = [0.0; 3];
        for (axis, slot) in g.iter_mut().enumerate().take(self.dim) {
            let (mut a, mut b) = (p, p);
            a[axis] += h;
            b[axis] -= h;
            *slot = self.field_at(a) - self.field_at(b);
        }
        normalize3(g)
    }

    /// The unit normal by the tetrahedron technique (four evaluations), or `None` where the
    /// gradient vanishes or is not finite.
    pub fn normal_tetra(&mut self, p: [f64; 3]) -> Option<[f64; 3]> {
        if self.dim != 3 {
            return self.normal_central(p);
        }
        let points = self.tetra_points(p);
        let values = points.map(|q| self.field_at(q));
        tetra_normal(values)
    }

    /// The four points [`Tracer::normal_tetra`] evaluates the field at (3D scenes), so a
    /// batched evaluator can compute the same normal with [`tetra_normal`].
    pub fn tetra_points(&self, p: [f64; 3]) -> [[f64; 3]; 4] {
        let h = self.normal_step(p);
        TETRA.map(|k| [p[0] + k[0] * h, p[1] + k[1] * h, p[2] + k[2] * h])
    }

    /// The box rays are clipped to, if the scene has one.
    pub fn bounds(&self) -> Option<Aabb> {
        self.bounds
    }

    /// The scene's dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// A difference step large enough that rounding does not swamp the difference.
    fn normal_step(&self, p: [f64; 3]) -> f64 {
        let scale = p.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        (0.5 * self.opts.epsilon).max(4.0 * E::R::EPS.sqrt() * scale)
    }
}

const TETRA: [[f64; 3]; 4] = [
    [1.0, -1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [-1.0, 1.0, -1.0],
    [1.0, 1.0, 1.0],
];

/// The tetrahedron normal from the field (as f64) at [`Tracer::tetra_points`], in order.
pub fn tetra_normal(values: [f64; 4]) -> Option<[f64; 3]> {
    let mut g = [0.0; 3];
    for (k, f) in TETRA.iter().zip(values) {
        for i in 0..3 {
            g[i] += k[i] * f;
        }
    }
    normalize3(g)
}

/// The marching state of one ray between two field evaluations (see [`Tracer::start`] and
/// [`Tracer::advance`]).
#[derive(Clone, Copy, Debug)]
pub struct RayState<R> {
    /// The ray, its direction normalised.
    pub ray: Ray,
    t0: f64,
    t1: f64,
    t: R,
    t_end: R,
    side: R,
    last: R,
    steps: u32,
    omega: R,
    prev_radius: R,
    step: R,
}

impl<R: Real> RayState<R> {
    /// Moves made so far.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The stretch of the ray the march runs over, `[t0, t1]` (clipped to the bounds).
    pub fn span(&self) -> (f64, f64) {
        (self.t0, self.t1)
    }

    /// Where the ray is now.
    pub fn t(&self) -> R {
        self.t
    }
}

/// `v / |v|`, or `None` for a zero, tiny or non-finite vector.
pub fn normalize3(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (n.is_finite() && n > 1e-300).then(|| v.map(|x| x / n))
}

fn finite_or(x: f64, fallback: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        fallback
    }
}

/// A tracer in f64 over the scene with its default parameters.
pub fn tracer64<'s>(scene: &'s Scene, opts: &TraceOptions) -> Tracer<Evaluator64<'s>> {
    Tracer::new(scene, Evaluator64::new(scene), opts)
}

/// A tracer in f32 over the scene with its default parameters.
pub fn tracer32<'s>(scene: &'s Scene, opts: &TraceOptions) -> Tracer<Evaluator32<'s>> {
    Tracer::new(scene, Evaluator32::new(scene), opts)
}
