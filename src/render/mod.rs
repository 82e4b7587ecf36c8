//! The CPU renderer: one sphere-traced ray per pixel, in parallel (rayon).
//!
//! By default ([`Tracing::Wavefront`]) the frame is cut into bands of rows, the bands are
//! spread over the cores, and each band's rays march together through the batched tape
//! ([`wavefront`]), which gives the scalar tracer's results exactly.
//! [`Tracing::Scalar`] traces one ray at a time through the reference evaluator, and
//! [`Engine::skip_bounded`] adds K1 bounding-box skipping ([`skip`]).
//!
//! 3D scenes are traced from the scene's camera, or from a default framing of its bounds
//! (or from (0, 0, 5) towards the origin), and shown as a shaded image, a heat map of the
//! steps each ray took (with a legend bar), the normals, or the depth. 2D scenes are drawn as
//! a distance-field picture: warm outside, cool inside, isolines, and the zero contour in
//! white. The pixels of every view are finite bytes, whatever the field does: a pixel whose
//! field value is not finite is drawn magenta and counted.

pub mod image;
pub mod skip;
pub mod tiles;
pub mod trace;
pub mod wavefront;

use rayon::prelude::*;

use crate::eval::{Evaluator32, Evaluator64, Tape};
use crate::ir::{Camera, FloatWidth, ParamValues, Scene};
use crate::look;
use crate::render::image::{gamma_u8, heat, to_u8, Image};
use crate::render::skip::SkipField;
use crate::render::trace::{normalize3, FieldEval, Ray, RayHit, Real, Stop, TraceOptions, Tracer};
use crate::render::wavefront::{Prune, Wavefront};

/// What a render shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum View {
    Shaded,
    Steps,
    Normals,
    Depth,
    /// 2D only: inside, outside, or within half a pixel of the surface; tiles wholly on
    /// one side are filled without evaluating their pixels.
    Sign,
}

impl View {
    pub fn name(self) -> &'static str {
        match self {
            View::Shaded => "shaded",
            View::Steps => "steps",
            View::Normals => "normals",
            View::Depth => "depth",
            View::Sign => "sign",
        }
    }
}

/// Options of one render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    pub width: usize,
    pub height: usize,
    pub view: View,
    /// Trace and evaluate in f32 (as a GPU would) or f64.
    pub float: FloatWidth,
    pub trace: TraceOptions,
    /// Parameter values by index into `Scene::params`.
    pub params: ParamValues,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 256,
            height: 256,
            view: View::Shaded,
            float: FloatWidth::F64,
            trace: TraceOptions::default(),
            params: ParamValues::new(),
        }
    }
}

/// How a frame's rays are traced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Tracing {
    /// One ray at a time through the reference evaluator: the reference.
    Scalar,
    /// Bands of rays marched together through the batched tape; the same results.
    #[default]
    Wavefront,
}

/// How a render runs (not what it shows): the tracing engine, region pruning and K1
/// skipping.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Engine {
    pub tracing: Tracing,
    /// Skip union operands whose box is farther than the best value (rule K1), and the
    /// dual for intersections, while marching (wavefront only; normals evaluate the whole
    /// field). Images are unchanged where the skipped operands are exact outside; elsewhere
    /// the value is still a distance bound. Off by default.
    pub skip_bounded: bool,
    /// 2D pictures by tiles ([`tiles`]: intervals, tapes simplified per tile; on by
    /// default). The same pixels.
    pub regions: bool,
    /// 3D marching by region (wavefront only, without K1; on by default, and only with
    /// `regions`): a k-d tree of boxes over the marched space, each with the tape simplified
    /// for it ([`wavefront::Prune`]); every point runs the tape of the smallest box holding
    /// it. The same hits, steps and pixels.
    pub prune_3d: bool,
}

impl Default for Engine {
    fn default() -> Self {
        Engine {
            tracing: Tracing::Wavefront,
            skip_bounded: false,
            regions: true,
            prune_3d: true,
        }
    }
}

/// Why a render could not be made.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RenderError {
    #[error("the image size {width}x{height} is not between 1x1 and 16384x16384")]
    Size { width: usize, height: usize },
    #[error("the {view} view needs a 3D scene; 2D scenes have the distance-field and sign views")]
    ViewNeeds3D { view: &'static str },
    #[error("the sign view needs a 2D scene")]
    ViewNeeds2D,
}

/// The per-pixel trace results of a 3D frame, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rays: Vec<RayHit>,
}

impl Frame {
    /// How many rays stopped for each reason, in [`Stop::ALL`] order.
    pub fn stop_counts(&self) -> [(Stop, usize); 5] {
        let mut counts = Stop::ALL.map(|s| (s, 0));
        for r in &self.rays {
            if let Some(c) = counts.iter_mut().find(|c| c.0 == r.stop) {
                c.1 += 1;
            }
        }
        counts
    }

    pub fn mean_steps(&self) -> f64 {
        let n = self.rays.len().max(1) as f64;
        self.rays.iter().map(|r| r.steps as f64).sum::<f64>() / n
    }

    pub fn max_steps(&self) -> u32 {
        self.rays.iter().map(|r| r.steps).max().unwrap_or(0)
    }

    pub fn hits(&self) -> usize {
        self.rays.iter().filter(|r| r.hit).count()
    }
}

/// A finished render.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub image: Image,
    /// The trace results (3D scenes only).
    pub frame: Option<Frame>,
    /// What the tracer decided (fallbacks, certificates).
    pub notes: Vec<String>,
    /// Where the picture cannot be trusted: ε against the scene's scale, f32 resolution,
    /// stalled rays, non-finite field values.
    pub warnings: Vec<String>,
}

/// A pinhole camera turned into rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraRays {
    pub eye: [f64; 3],
    forward: [f64; 3],
    right: [f64; 3],
    up: [f64; 3],
    tan_half: f64,
}

impl CameraRays {
    pub fn new(cam: &Camera) -> CameraRays {
        let look::Basis { forward, right, up } = look::basis(cam.eye, cam.target);
        let fov = look::fov(cam.fov);
        CameraRays {
            eye: cam.eye,
            forward,
            right,
            up,
            tan_half: (fov.to_radians() / 2.0).tan(),
        }
    }

    /// The ray through the centre of pixel (x, y) of a `w` x `h` image.
    pub fn ray(&self, x: usize, y: usize, w: usize, h: usize) -> Ray {
        let (wf, hf) = (w.max(1) as f64, h.max(1) as f64);
        let aspect = wf / hf;
        let sx = (2.0 * (x as f64 + 0.5) / wf - 1.0) * self.tan_half * aspect;
        let sy = (1.0 - 2.0 * (y as f64 + 0.5) / hf) * self.tan_half;
        let d = std::array::from_fn(|i| self.forward[i] + sx * self.right[i] + sy * self.up[i]);
        Ray {
            origin: self.eye,
            dir: normalize3(d).unwrap_or(self.forward),
        }
    }
}

/// The camera a render uses: the scene's, or a framing of its bounds ([`look::camera`]).
pub fn camera_for(scene: &Scene) -> Camera {
    look::camera(scene)
}

/// The largest coordinate magnitude rays meet: the bounds' corners and the camera's eye.
pub fn coordinate_magnitude(scene: &Scene) -> f64 {
    let cam = camera_for(scene);
    let mut mag = cam.eye.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if let Some(b) = scene.bounds {
        mag = b.min.iter().chain(&b.max).fold(mag, |m, x| m.max(x.abs()));
    }
    mag
}

/// Warnings about ε against the scene's scale: a stop distance larger than the whole scene,
/// and (for f32) coordinates so large that f32 numbers are farther apart than ε / 4.
pub fn scale_warnings(scene: &Scene, epsilon: f64, width: FloatWidth) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(b) = scene.bounds {
        let extent = (0..scene.dim.min(3)).fold(0.0f64, |m, i| m.max(b.max[i] - b.min[i]));
        if extent.is_finite() && epsilon >= 0.25 * extent {
            out.push(format!(
                "ε = {epsilon:e} is not small against the scene, which is {extent:.3e} across: \
                 rays stop as soon as they come near it"
            ));
        }
    }
    let mag = coordinate_magnitude(scene);
    let spacing = mag * f32::EPSILON as f64;
    if width.is_f32() && spacing > 0.25 * epsilon {
        out.push(format!(
            "f32 cannot resolve ε = {epsilon:e} here: coordinates reach {mag:.3e}, where neighbouring \
             f32 numbers are up to {spacing:.2e} apart, so f32 results are not trustworthy"
        ));
    }
    out
}

/// The trace options a render runs with: `t_max` widened to reach past the bounds box.
pub fn frame_trace_options(scene: &Scene, cam: &Camera, opts: &TraceOptions) -> TraceOptions {
    let mut o = opts.clone();
    if let Some(b) = scene.bounds {
        let far = b
            .min
            .iter()
            .zip(&b.max)
            .zip(&cam.eye)
            .map(|((lo, hi), e)| (e - lo).abs().max((e - hi).abs()))
            .fold(0.0f64, |a, x| a + x * x)
            .sqrt();
        if far.is_finite() {
            o.t_max = o.t_max.max(far * 1.01);
        }
    }
    o
}

/// Traces every pixel of a 3D scene (no shading): what reports time and compare.
pub fn trace_frame(
    scene: &Scene,
    opts: &RenderOptions,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Result<(Frame, Vec<String>), RenderError> {
    trace_frame_with(scene, opts, &Engine::default(), progress)
}

/// [`trace_frame`] with a chosen engine.
pub fn trace_frame_with(
    scene: &Scene,
    opts: &RenderOptions,
    engine: &Engine,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Result<(Frame, Vec<String>), RenderError> {
    check_size(opts)?;
    if scene.dim != 3 {
        return Err(RenderError::ViewNeeds3D { view: "traced" });
    }
    let (traced, notes) = trace_rows(scene, opts, false, engine, progress);
    let frame = Frame {
        width: opts.width,
        height: opts.height,
        rays: traced.hits,
    };
    Ok((frame, notes))
}

/// Renders a scene. `progress` is called once per finished row.
pub fn render(
    scene: &Scene,
    opts: &RenderOptions,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Result<Rendered, RenderError> {
    render_with(scene, opts, &Engine::default(), progress)
}

/// [`render`] with a chosen engine.
pub fn render_with(
    scene: &Scene,
    opts: &RenderOptions,
    engine: &Engine,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Result<Rendered, RenderError> {
    check_size(opts)?;
    if scene.dim == 2 {
        if !matches!(opts.view, View::Shaded | View::Sign) {
            return Err(RenderError::ViewNeeds3D {
                view: opts.view.name(),
            });
        }
        let sign = opts.view == View::Sign;
        // As in 3D: f32 by tiles only where the f32 tape is the f32 reference bit for bit.
        let tracing = if opts.float.is_f32() && !F32_TAPE_EXACT {
            Tracing::Scalar
        } else {
            engine.tracing
        };
        return Ok(match (tracing, opts.float) {
            (Tracing::Scalar, FloatWidth::F32) => render_2d(
                scene,
                || with_params(Evaluator32::new(scene), &opts.params),
                opts,
                sign,
                progress,
            ),
            (Tracing::Scalar, FloatWidth::F64) => render_2d(
                scene,
                || with_params(Evaluator64::new(scene), &opts.params),
                opts,
                sign,
                progress,
            ),
            (Tracing::Wavefront, FloatWidth::F32) if engine.regions => {
                render_2d_tiles::<f32>(scene, opts, sign, progress)
            }
            (Tracing::Wavefront, FloatWidth::F64) if engine.regions => {
                render_2d_tiles::<f64>(scene, opts, sign, progress)
            }
            (_, FloatWidth::F32) => render_2d(
                scene,
                || with_params(Evaluator32::new(scene), &opts.params),
                opts,
                sign,
                progress,
            ),
            (_, FloatWidth::F64) => render_2d(
                scene,
                || with_params(Evaluator64::new(scene), &opts.params),
                opts,
                sign,
                progress,
            ),
        });
    }
    if opts.view == View::Sign {
        return Err(RenderError::ViewNeeds2D);
    }
    let (traced, notes) = trace_rows(scene, opts, true, engine, progress);
    let (w, h) = (opts.width, opts.height);
    let mut image = Image::from_rgb(w, h, traced.rgb).unwrap_or_else(|| Image::new(w, h, [0; 3]));
    let frame = Frame {
        width: w,
        height: h,
        rays: traced.hits,
    };
    match opts.view {
        View::Depth => depth_view(&mut image, &frame),
        View::Steps => steps_view(&mut image, &frame),
        _ => {}
    }
    let mut warnings = scale_warnings(scene, opts.trace.epsilon, opts.float);
    let stalled = frame
        .rays
        .iter()
        .filter(|r| r.stop == Stop::Stalled)
        .count();
    if opts.float.is_f32() && stalled * 100 > frame.rays.len() {
        warnings.push(format!(
            "{stalled} ray(s) stalled: their steps fell below the spacing of f32 numbers \
             before |f| < ε; f64 may not stall here"
        ));
    }
    let bad = frame
        .rays
        .iter()
        .filter(|r| r.stop == Stop::NonFinite)
        .count();
    if bad > 0 {
        warnings.push(format!(
            "{bad} ray(s) met a field value that is not finite and were stopped there"
        ));
    }
    Ok(Rendered {
        image,
        frame: Some(frame),
        notes,
        warnings,
    })
}

fn check_size(opts: &RenderOptions) -> Result<(), RenderError> {
    let ok = |n: usize| (1..=16384).contains(&n);
    if ok(opts.width) && ok(opts.height) {
        Ok(())
    } else {
        Err(RenderError::Size {
            width: opts.width,
            height: opts.height,
        })
    }
}

fn with_params<E: FieldEval>(mut e: E, params: &ParamValues) -> E {
    for (i, v) in params {
        e.set_param(i, v);
    }
    e
}

/// A traced frame: every ray's hit, row by row, and (where shaded) its pixel's colour
/// (three bytes a pixel; zeros where not shaded).
struct Traced {
    hits: Vec<RayHit>,
    rgb: Vec<u8>,
}

impl Traced {
    /// A `w` x `h` frame to be filled in (every hit a placeholder until traced).
    fn new(w: usize, h: usize) -> Traced {
        Traced {
            hits: vec![RayHit::UNSET; w * h],
            rgb: vec![0; w * h * 3],
        }
    }

    /// The frame in bands of `band` rows, each band's hits and colours, in parallel, with
    /// the index of each band's first row.
    fn bands(
        &mut self,
        w: usize,
        band: usize,
    ) -> impl IndexedParallelIterator<Item = (usize, (&mut [RayHit], &mut [u8]))> {
        let band = band.max(1);
        let rays = band * w.max(1);
        self.hits
            .par_chunks_mut(rays)
            .zip(self.rgb.par_chunks_mut(rays * 3))
            .enumerate()
            .map(move |(b, chunk)| (b * band, chunk))
    }
}

/// Every row of a 3D frame from the scene's camera, in the precision `opts` asks for;
/// `shade` also computes what the shaded views need at hits.
fn trace_rows(
    scene: &Scene,
    opts: &RenderOptions,
    shade: bool,
    engine: &Engine,
    progress: Option<&(dyn Fn() + Sync)>,
) -> (Traced, Vec<String>) {
    let cam = camera_for(scene);
    let rays = CameraRays::new(&cam);
    let topts = frame_trace_options(scene, &cam, &opts.trace);
    let run = (shade, engine);
    if opts.float.is_f32() {
        let make = || with_params(Evaluator32::new(scene), &opts.params);
        rows_3d(scene, make, &topts, &rays, opts, run, progress)
    } else {
        let make = || with_params(Evaluator64::new(scene), &opts.params);
        rows_3d(scene, make, &topts, &rays, opts, run, progress)
    }
}

/// Traces (and, if `shade`, colours) every row in parallel, one tracer per worker.
fn rows_3d<E: FieldEval, F: Fn() -> E + Sync>(
    scene: &Scene,
    make: F,
    topts: &TraceOptions,
    rays: &CameraRays,
    opts: &RenderOptions,
    (shade, engine): (bool, &Engine),
    progress: Option<&(dyn Fn() + Sync)>,
) -> (Traced, Vec<String>)
where
    E::R: Real,
{
    let mut notes = Tracer::new(scene, make(), topts).notes().to_vec();
    // The f32 tape equals the f32 reference evaluator bit for bit only where glam's vector
    // type is the SSE2 one (see `tape`); elsewhere f32 frames keep the scalar tracer, so
    // the default never changes a picture.
    let exact = E::R::WIDTH == FloatWidth::F64 || F32_TAPE_EXACT;
    if engine.tracing == Tracing::Wavefront && exact {
        let mut tape = Tape::new(scene);
        for (i, v) in &opts.params {
            tape.set_param(i, v);
        }
        let skip = if engine.skip_bounded {
            let skip = SkipField::analyse(scene, &opts.params);
            notes.push(skip_note(skip.as_ref()));
            skip
        } else {
            None
        };
        let traced = rows_wavefront(
            scene,
            &make,
            topts,
            rays,
            opts,
            shade,
            progress,
            &tape,
            skip.as_ref(),
            engine.prune_3d && engine.regions,
        );
        return (traced, notes);
    }
    if engine.skip_bounded {
        notes.push("bounding-box skipping needs the wavefront tracer; the scalar tracer evaluates every operand".into());
    }
    let (w, h) = (opts.width, opts.height);
    let mut traced = Traced::new(w, h);
    traced.bands(w, 1).for_each_init(
        || Tracer::new(scene, make(), topts),
        |tracer, (y, (hits, rgb))| {
            for (x, (slot, c)) in hits.iter_mut().zip(rgb.chunks_exact_mut(3)).enumerate() {
                let ray = rays.ray(x, y, w, h);
                let hit = tracer.trace(&ray);
                if shade {
                    let n = if needs_normal(opts.view, &hit) {
                        tracer.normal_tetra(hit.point)
                    } else {
                        None
                    };
                    c.copy_from_slice(&shade_pixel(tracer, &ray, &hit, opts.view, n));
                }
                *slot = hit;
            }
            if let Some(p) = progress {
                p();
            }
        },
    );
    (traced, notes)
}

/// Whether the f32 tape is bit-for-bit the f32 reference evaluator on this target.
const F32_TAPE_EXACT: bool = cfg!(all(
    any(target_arch = "x86", target_arch = "x86_64"),
    target_feature = "sse2"
));

/// What the render notes about K1 skipping.
fn skip_note(skip: Option<&SkipField>) -> String {
    match skip {
        None => "bounding-box skipping (K1): the field's top is no union or intersection with a \
                 bounded operand (or a param lies outside its range); nothing is skipped"
            .into(),
        Some(s) if s.is_exact() => format!(
            "bounding-box skipping (K1): {} operand(s) with boxes, all exact on the skipped \
             side, so the image is unchanged",
            s.skippable()
        ),
        Some(s) => format!(
            "bounding-box skipping (K1): {} operand(s) with boxes, not all proven exact on \
             the skipped side: values there are still distance bounds, the image may differ",
            s.skippable()
        ),
    }
}

/// Rays per band of rows the wavefront tracer marches together.
const BAND_RAYS: usize = 4096;
/// The same with region pruning, where a band's rays split into queues by the tape they
/// run (more rays, fuller tape calls; fewer, the cores' loads evener).
const PRUNED_BAND_RAYS: usize = 2 * BAND_RAYS;

/// The wavefront path: bands of rows over the cores, each band's rays marched together.
#[allow(clippy::too_many_arguments)]
fn rows_wavefront<E: FieldEval, F: Fn() -> E + Sync>(
    scene: &Scene,
    make: &F,
    topts: &TraceOptions,
    rays: &CameraRays,
    opts: &RenderOptions,
    shade: bool,
    progress: Option<&(dyn Fn() + Sync)>,
    tape: &Tape,
    skip: Option<&SkipField>,
    regions: bool,
) -> Traced
where
    E::R: Real,
{
    let (w, h) = (opts.width, opts.height);
    let prune = if regions && skip.is_none() {
        prune_tree::<E::R>(&Tracer::new(scene, make(), topts), tape, rays, w, h)
    } else {
        None
    };
    // Pruned bands are larger: their rays split into groups by the tape they run.
    let per_band = if prune.is_some() {
        PRUNED_BAND_RAYS
    } else {
        BAND_RAYS
    };
    let band = (per_band / w.max(1)).clamp(1, h.max(1));
    let mut traced = Traced::new(w, h);
    traced.bands(w, band).for_each_init(
        || {
            let wave = match &prune {
                Some(p) => Wavefront::pruned(tape, p),
                None => Wavefront::new(tape, skip),
            };
            (
                Tracer::new(scene, make(), topts),
                wave,
                BandScratch::default(),
            )
        },
        |(tracer, wave, scratch), (y0, (hits, rgb))| {
            let y1 = (y0 + band).min(h);
            let BandScratch {
                rays: band_rays,
                want,
                points,
            } = scratch;
            band_rays.clear();
            band_rays.extend((y0..y1).flat_map(|y| (0..w).map(move |x| rays.ray(x, y, w, h))));
            wave.trace(tracer, band_rays, hits);
            if shade {
                want.clear();
                want.extend((0..hits.len()).filter(|&i| needs_normal(opts.view, &hits[i])));
                points.clear();
                points.extend(want.iter().map(|&i| hits[i].point));
                let normals = wave.normals(tracer, points);
                let mut normals = want.iter().copied().zip(normals).peekable();
                for (i, (ray, c)) in band_rays.iter().zip(rgb.chunks_exact_mut(3)).enumerate() {
                    let n = match normals.peek() {
                        Some(&(j, n)) if j == i => {
                            normals.next();
                            n
                        }
                        _ => None,
                    };
                    c.copy_from_slice(&shade_pixel(tracer, ray, &hits[i], opts.view, n));
                }
            }
            if let Some(p) = progress {
                for _ in y0..y1 {
                    p();
                }
            }
        },
    );
    traced
}

/// A worker's buffers for one band of the wavefront path, kept between its bands.
#[derive(Default)]
struct BandScratch {
    rays: Vec<Ray>,
    want: Vec<usize>,
    points: Vec<[f64; 3]>,
}

/// The region-pruning tree over the space the frame's rays march through: the scene's
/// bounds box, or (without one) the hull of every ray's stretch; `None` where that is not
/// finite (3D only).
fn prune_tree<R: Real>(
    tracer: &Tracer<impl FieldEval<R = R>>,
    tape: &Tape,
    rays: &CameraRays,
    w: usize,
    h: usize,
) -> Option<Prune<R>> {
    let dim = tracer.dim();
    if dim != 3 {
        return None;
    }
    let (lo, hi) = match tracer.bounds() {
        Some(b) => (b.min, b.max),
        None => {
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for y in 0..h {
                for x in 0..w {
                    let Ok(st) = tracer.start(&rays.ray(x, y, w, h)) else {
                        continue;
                    };
                    let (t0, t1) = st.span();
                    for t in [t0, t1] {
                        for k in 0..3 {
                            let v = st.ray.origin[k] + t * st.ray.dir[k];
                            lo[k] = lo[k].min(v);
                            hi[k] = hi[k].max(v);
                        }
                    }
                }
            }
            (lo, hi)
        }
    };
    Prune::build(R::program(tape), lo, hi, dim)
}

/// Whether a pixel's colour needs the normal at its hit.
fn needs_normal(view: View, hit: &RayHit) -> bool {
    hit.hit && matches!(view, View::Normals | View::Shaded)
}

/// A pixel's colour; `normal` is [`Tracer::normal_tetra`] at the hit where
/// [`needs_normal`] says so.
fn shade_pixel<E: FieldEval>(
    tracer: &mut Tracer<E>,
    ray: &Ray,
    hit: &RayHit,
    view: View,
    normal: Option<[f64; 3]>,
) -> [u8; 3] {
    let dir = normalize3(ray.dir).unwrap_or([0.0, 0.0, -1.0]);
    match view {
        // Steps and depth are normalised over the frame afterwards.
        View::Steps | View::Depth | View::Sign => [0; 3],
        View::Normals | View::Shaded if !hit.hit => {
            if view == View::Shaded {
                gamma_u8(look::background(dir))
            } else {
                [0; 3]
            }
        }
        View::Normals | View::Shaded => {
            let n = normal.unwrap_or_else(|| dir.map(|x| -x));
            if view == View::Normals {
                return to_u8(n.map(|x| 0.5 + 0.5 * x));
            }
            let base = material(tracer, hit.point, n).unwrap_or(look::NEUTRAL);
            gamma_u8(look::shade(base, n))
        }
    }
}

fn material<E: FieldEval>(tracer: &mut Tracer<E>, p: [f64; 3], n: [f64; 3]) -> Option<[f64; 3]> {
    let c = tracer
        .eval_mut()
        .color(p.map(E::R::from_f64), n.map(E::R::from_f64))?;
    let c = c.map(Real::to_f64);
    c.iter()
        .all(|x| x.is_finite())
        .then(|| c.map(|x| x.clamp(0.0, 1.0)))
}

fn depth_view(image: &mut Image, frame: &Frame) {
    let ts = frame.rays.iter().filter(|r| r.hit).map(|r| r.t);
    let (lo, hi) = ts.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
        (a.min(t), b.max(t))
    });
    let span = (hi - lo).max(1e-30);
    for (i, r) in frame.rays.iter().enumerate() {
        let c = if r.hit {
            let s = 1.0 - 0.85 * ((r.t - lo) / span);
            to_u8([s, s, s])
        } else {
            [0; 3]
        };
        image.set((i % frame.width) as i64, (i / frame.width) as i64, c);
    }
}

/// Steps per pixel as a heat map from 0 to the frame's most steps, with a legend bar along
/// the bottom, labelled when the image is large enough for the digits.
fn steps_view(image: &mut Image, frame: &Frame) {
    let max_steps = frame.max_steps().max(1);
    for (i, r) in frame.rays.iter().enumerate() {
        let c = heat(r.steps as f64 / max_steps as f64);
        image.set((i % frame.width) as i64, (i / frame.width) as i64, c);
    }
    let (w, h) = (image.width() as i64, image.height() as i64);
    let bar = (h / 16).max(3);
    let y0 = h - bar;
    for x in 0..w {
        let c = heat(x as f64 / (w - 1).max(1) as f64);
        image.fill_rect(x, y0, 1, bar, c);
    }
    image.fill_rect(0, y0 - 1, w, 1, [0; 3]);
    if h >= 64 && w >= 64 {
        let scale = if h >= 256 { 2 } else { 1 };
        let th = 5 * scale;
        let label_y = y0 - th - 2 * scale;
        let hi = max_steps.to_string();
        let hw = crate::render::image::text_width(&hi, scale);
        image.fill_rect(
            0,
            label_y - scale,
            4 * scale + 2 * scale,
            th + 2 * scale,
            [0; 3],
        );
        image.text(scale, label_y, "0", scale, [255; 3]);
        image.fill_rect(
            w - hw - 2 * scale,
            label_y - scale,
            hw + 2 * scale,
            th + 2 * scale,
            [0; 3],
        );
        image.text(w - hw - scale, label_y, &hi, scale, [255; 3]);
    }
}

/// The region a 2D view shows ([`look::region_2d`]), widened to the image's aspect.
/// Returns the centre and the size of one pixel.
pub fn view_2d(scene: &Scene, width: usize, height: usize) -> ([f64; 2], f64) {
    let (c, half) = look::region_2d(scene);
    (c, look::pixel_2d(half, width, height))
}

/// The pixel centres of a 2D frame, left to right and top to bottom.
fn pixel_centres(scene: &Scene, w: usize, h: usize) -> (Vec<f64>, Vec<f64>, f64) {
    let (c, px) = view_2d(scene, w, h);
    let xs = (0..w)
        .map(|x| c[0] + (x as f64 + 0.5 - 0.5 * w as f64) * px)
        .collect();
    let ys = (0..h)
        .map(|y| c[1] - (y as f64 + 0.5 - 0.5 * h as f64) * px)
        .collect();
    (xs, ys, px)
}

/// The 2D views by region ([`tiles`]): the same pixels as [`render_2d`].
fn render_2d_tiles<R: Real>(
    scene: &Scene,
    opts: &RenderOptions,
    sign: bool,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Rendered {
    let (w, h) = (opts.width, opts.height);
    let (xs, ys, px) = pixel_centres(scene, w, h);
    let extent = px * w.max(h) as f64;
    let xr: Vec<R> = xs.iter().map(|&x| R::from_f64(x)).collect();
    let yr: Vec<R> = ys.iter().map(|&y| R::from_f64(y)).collect();
    let half = R::from_f64(0.5 * px).to_f64();
    let (pixels, stats) = tiles::render_tiles::<R>(
        scene,
        &opts.params,
        &xr,
        &yr,
        sign.then_some(half),
        progress,
    );
    let mut bad = 0;
    let rgb: Vec<u8> = match pixels {
        tiles::Pixels::Values(v) => v
            .into_iter()
            .flat_map(|d| {
                if d.is_finite() {
                    distance_colour(d, px, extent)
                } else {
                    bad += 1;
                    [255, 0, 255]
                }
            })
            .collect(),
        tiles::Pixels::Classes(c) => c
            .into_iter()
            .flat_map(|k| {
                bad += usize::from(k == tiles::SignClass::Bad);
                k.colour()
            })
            .collect(),
    };
    let mut warnings = scale_warnings(scene, px, opts.float);
    if bad > 0 {
        warnings.push(format!(
            "{bad} pixel(s) have a field value that is not finite (drawn magenta)"
        ));
    }
    let notes = vec![format!(
        "tiles: {} boxes, {} pixels filled from intervals, {} evaluated with {:.1} of {} steps on average",
        stats.boxes, stats.filled, stats.evaluated, stats.mean_steps, stats.full_steps
    )];
    Rendered {
        image: Image::from_rgb(w, h, rgb).unwrap_or_else(|| Image::new(w, h, [0; 3])),
        frame: None,
        notes,
        warnings,
    }
}

fn render_2d<E: FieldEval, F: Fn() -> E + Sync>(
    scene: &Scene,
    make: F,
    opts: &RenderOptions,
    sign: bool,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Rendered {
    let (w, h) = (opts.width, opts.height);
    let (c, px) = view_2d(scene, w, h);
    let extent = px * w.max(h) as f64;
    let half = E::R::from_f64(0.5 * px).to_f64();
    let rows: Vec<(Vec<u8>, usize)> = (0..h)
        .into_par_iter()
        .map_init(&make, |ev, y| {
            let mut row = Vec::with_capacity(w * 3);
            let mut bad = 0;
            for x in 0..w {
                let p = [
                    c[0] + (x as f64 + 0.5 - 0.5 * w as f64) * px,
                    c[1] - (y as f64 + 0.5 - 0.5 * h as f64) * px,
                ];
                let d = ev.field(&p.map(E::R::from_f64)).to_f64();
                if sign {
                    let k = tiles::SignClass::of(d, half);
                    bad += usize::from(k == tiles::SignClass::Bad);
                    row.extend_from_slice(&k.colour());
                    continue;
                }
                if !d.is_finite() {
                    bad += 1;
                    row.extend_from_slice(&[255, 0, 255]);
                    continue;
                }
                row.extend_from_slice(&distance_colour(d, px, extent));
            }
            if let Some(p) = progress {
                p();
            }
            (row, bad)
        })
        .collect();
    let bad: usize = rows.iter().map(|r| r.1).sum();
    let rgb: Vec<u8> = rows.into_iter().flat_map(|r| r.0).collect();
    let mut warnings = scale_warnings(scene, px, opts.float);
    if bad > 0 {
        warnings.push(format!(
            "{bad} pixel(s) have a field value that is not finite (drawn magenta)"
        ));
    }
    Rendered {
        image: Image::from_rgb(w, h, rgb).unwrap_or_else(|| Image::new(w, h, [0; 3])),
        frame: None,
        notes: Vec::new(),
        warnings,
    }
}

fn distance_colour(d: f64, px: f64, extent: f64) -> [u8; 3] {
    to_u8(look::distance_colour(d, px, extent))
}
