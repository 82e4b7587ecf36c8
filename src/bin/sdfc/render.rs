//! `sdfc render FILE -o OUT.png`

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use sdfc::diagnostic::ColorChoice;
use sdfc::render::image::encode_png;
use sdfc::render::trace::{Stop, TraceOptions, Variant};
use sdfc::render::{render_with, Engine, RenderOptions, Tracing, View};
use sdfc::span::SourceMap;

use crate::common;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ViewArg {
    Shaded,
    Steps,
    Normals,
    Depth,
    Sign,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum VariantArg {
    Plain,
    Certified,
    OverRelaxed,
    Reference,
}

impl VariantArg {
    pub fn variant(self) -> Variant {
        match self {
            VariantArg::Plain => Variant::Plain,
            VariantArg::Certified => Variant::Certified,
            VariantArg::OverRelaxed => Variant::OverRelaxed,
            VariantArg::Reference => Variant::Reference,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file.
    pub file: PathBuf,
    /// The PNG to write (written to a temporary file first, then renamed).
    #[arg(short = 'o', long = "output", value_name = "OUT.png")]
    pub output: PathBuf,
    #[arg(long, default_value_t = 256)]
    pub width: usize,
    /// The height; the width when left out.
    #[arg(long)]
    pub height: Option<usize>,
    /// Trace and evaluate in f32, as a GPU would, instead of the f64 reference.
    #[arg(long)]
    pub f32: bool,
    /// What to show: shading, steps per pixel (a heat map), normals or depth (3D); for a
    /// 2D scene the distance field (`shaded`, the default) or `sign` (inside, outside, or
    /// within half a pixel of the surface).
    #[arg(long, value_enum, default_value_t = ViewArg::Shaded)]
    pub view: ViewArg,
    /// How the tracer steps and stops.
    #[arg(long, value_enum, default_value_t = VariantArg::Plain)]
    pub variant: VariantArg,
    /// Stop distance.
    #[arg(long, default_value_t = 1e-3, value_parser = common::finite)]
    pub epsilon: f64,
    /// Most steps per ray.
    #[arg(long = "max-steps", default_value_t = 256)]
    pub max_steps: u32,
    /// Over-relaxation factor in [1, 2) (default 1.6 for an exact field, else 1.2).
    #[arg(long, value_parser = common::finite)]
    pub omega: Option<f64>,
    /// A precision q (or `Q_INSIDE,Q_OUTSIDE`) you vouch for, for `--variant certified`.
    /// sdfc does not prove it; outputs say so.
    #[arg(long = "assume-precision", value_name = "Q")]
    pub assume_precision: Option<String>,
    /// Set a parameter: `NAME=V` or `NAME=V1,V2,...` for vectors; repeatable.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Where to render: the CPU tracer (all views and variants) or the emitted fragment
    /// shader on a GPU (shaded view; f32; plain tracing with ε = 1e-3 and 256 steps).
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
    /// The CPU tracer: rays marched together through the batched tape, or one at a time
    /// through the reference evaluator (the same results, slower). For 2D scenes:
    /// `wavefront` evaluates by tiles (intervals, tapes simplified per tile), `scalar`
    /// pixel by pixel; the same pixels.
    #[arg(long, value_enum, default_value_t = TracerArg::Wavefront)]
    pub tracer: TracerArg,
    /// Skip union operands whose bounding box is farther than the best value so far (rule
    /// K1; the image is unchanged where they are exact outside, the notes say whether).
    #[arg(long = "skip-bounded")]
    pub skip_bounded: bool,
    /// Evaluate every pixel (2D) or every ray's step (3D) with the whole tape, no tiles
    /// or boxes (the same picture, slower; for comparison).
    #[arg(long = "no-regions")]
    pub no_regions: bool,
    /// 3D: march with tapes simplified per box of the marched space (the same picture).
    /// The default; kept so that older command lines still run.
    #[arg(long = "prune-3d", hide = true)]
    pub prune_3d: bool,
    /// Trace the field divided by its proven Lipschitz bound when that exceeds 1 (rule P4),
    /// as `sdfc compile --normalize` emits it.
    #[arg(long)]
    pub normalize: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TracerArg {
    Wavefront,
    Scalar,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    Cpu,
    Gpu,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    if let Err(code) = common::refuse_input_as_output(&args.output, &[&args.file])
        .and_then(|()| common::require_png(&args.output))
    {
        return code;
    }
    let mut files = SourceMap::new();
    let mut scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    if args.normalize {
        let (scaled, note) = common::normalize(&scene, &args.file);
        scene = scaled;
        if let Some(note) = note {
            eprintln!("note: normalised: {note}");
        }
    }
    let params = match common::parse_params(&scene, &args.params) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let precision = match common::parse_precision(args.assume_precision.as_deref()) {
        // Without a precision vouched for, use the one the analysis proves, if any.
        Ok(p) => p.or_else(|| {
            matches!(
                args.variant,
                VariantArg::Certified | VariantArg::OverRelaxed
            )
            .then(|| common::proven_precision(&scene))
            .flatten()
        }),
        Err(code) => return code,
    };
    if !(args.epsilon.is_finite() && args.epsilon > 0.0) {
        eprintln!("error: `--epsilon` must be a positive number");
        return common::USAGE;
    }
    if let Some(w) = args.omega.filter(|w| !(1.0..2.0).contains(w)) {
        eprintln!("error: `--omega {w}`: the over-relaxation factor must lie in [1, 2)");
        return common::USAGE;
    }
    let opts = RenderOptions {
        width: args.width,
        height: args.height.unwrap_or(args.width),
        view: match args.view {
            ViewArg::Shaded => View::Shaded,
            ViewArg::Steps => View::Steps,
            ViewArg::Normals => View::Normals,
            ViewArg::Depth => View::Depth,
            ViewArg::Sign => View::Sign,
        },
        float: sdfc::ir::FloatWidth::f32_if(args.f32),
        trace: TraceOptions {
            variant: args.variant.variant(),
            epsilon: args.epsilon,
            max_steps: args.max_steps,
            precision,
            omega: args.omega,
            ..TraceOptions::default()
        },
        params,
    };
    // Said before the picture, so it is read even when the render is long.
    if scene.dim == 3 {
        for w in crate::trust::field_warnings(&scene, args.normalize) {
            eprintln!("warning: {w}");
        }
    }
    if args.backend == Backend::Gpu {
        return render_gpu(&args, &scene, &opts);
    }
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(opts.height as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} rows") {
            bar.set_style(style);
        }
        bar
    });
    let tick = || {
        if let Some(b) = &bar {
            b.inc(1);
        }
    };
    let start = Instant::now();
    let engine = Engine {
        tracing: match args.tracer {
            TracerArg::Wavefront => Tracing::Wavefront,
            TracerArg::Scalar => Tracing::Scalar,
        },
        skip_bounded: args.skip_bounded,
        regions: !args.no_regions,
        prune_3d: args.prune_3d || !args.no_regions,
    };
    let result = render_with(&scene, &opts, &engine, Some(&tick));
    let secs = start.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let rendered = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return common::USAGE;
        }
    };
    let bytes = match encode_png(&rendered.image) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}");
            return common::FAILED;
        }
    };
    if let Err(code) = common::write_atomic(&args.output, &bytes) {
        return code;
    }
    for note in &rendered.notes {
        eprintln!("note: {note}");
    }
    for warning in &rendered.warnings {
        eprintln!("warning: {warning}");
    }
    let prec = sdfc::ir::FloatWidth::f32_if(args.f32);
    match &rendered.frame {
        Some(frame) => {
            let n = frame.rays.len().max(1) as f64;
            let stops: Vec<String> = frame
                .stop_counts()
                .iter()
                .filter(|(_, c)| *c > 0)
                .map(|(s, c)| format!("{} {c}", s.name()))
                .collect();
            let steps: u64 = frame.rays.iter().map(|r| u64::from(r.steps)).sum();
            let per_s = |x: f64| x / secs.max(1e-9) / 1e6;
            eprintln!(
                "rendered {}x{} in {secs:.3} s ({:.2} MP/s, {:.1} M steps/s; {prec}, {}, ε = {:e}): \
                 {:.1}% hit, {:.2} steps per pixel (max {}); {}",
                opts.width,
                opts.height,
                per_s(n),
                per_s(steps as f64),
                crate::trust::ran_as(opts.trace.variant, opts.trace.precision.is_some()),
                opts.trace.epsilon,
                100.0 * frame.hits() as f64 / n,
                frame.mean_steps(),
                frame.max_steps(),
                stops.join(", ")
            );
            let limited = frame
                .rays
                .iter()
                .filter(|r| r.stop == Stop::StepLimit)
                .count();
            if let Some(w) =
                crate::trust::step_limit_warning(limited, frame.rays.len(), opts.trace.max_steps)
            {
                eprintln!("warning: {w}");
            }
        }
        None => eprintln!(
            "rendered the 2D {}, {}x{} in {secs:.3} s ({prec})",
            if opts.view == View::Sign {
                "sign view"
            } else {
                "distance field"
            },
            opts.width,
            opts.height
        ),
    }
    common::OK
}

#[cfg(feature = "gpu")]
fn render_gpu(args: &Args, scene: &sdfc::Scene, opts: &RenderOptions) -> u8 {
    use sdfc::render::image::Image;
    if opts.view != View::Shaded || args.f32 || args.variant != VariantArg::Plain {
        eprintln!(
            "error: `--backend gpu` renders the emitted shader: shaded view, f32 and plain tracing only"
        );
        return common::USAGE;
    }
    let (w, h) = (opts.width, opts.height);
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        eprintln!("error: image size {w}x{h} is too large");
        return common::USAGE;
    };
    // The shader's defaults are `render`'s own framing (3D camera, 2D region).
    let camera = sdfc::look::frame_camera(scene);
    let mut values = scene.default_params();
    for (i, v) in &opts.params {
        if let Some(slot) = values.get_mut(i) {
            *slot = v;
        }
    }
    common::private_runtime_dir();
    let start = Instant::now();
    let gpu = match sdfc::gpu::Gpu::new() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("error: {e}");
            return common::FAILED;
        }
    };
    let rgba = match gpu.render(scene, w32, h32, &camera, &values) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return common::FAILED;
        }
    };
    let rgb: Vec<u8> = rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let Some(image) = Image::from_rgb(w, h, rgb) else {
        eprintln!("error: the GPU returned an image of the wrong size");
        return common::FAILED;
    };
    let bytes = match encode_png(&image) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}");
            return common::FAILED;
        }
    };
    if let Err(code) = common::write_atomic(&args.output, &bytes) {
        return code;
    }
    eprintln!(
        "rendered {w}x{h} on {} in {:.3} s (the emitted fragment shader)",
        gpu.describe(),
        start.elapsed().as_secs_f64()
    );
    common::OK
}

#[cfg(not(feature = "gpu"))]
fn render_gpu(_: &Args, _: &sdfc::Scene, _: &RenderOptions) -> u8 {
    eprintln!("error: this sdfc was built without the `gpu` feature");
    common::USAGE
}
