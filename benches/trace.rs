//! Tracer speed: 512x512 shaded f64 renders of examples with the wavefront tracer (the
//! default) and the scalar reference tracer, and K1 bounding-box skipping on the
//! many-object scene `examples/crowd.sdf`; megapixels and tracer steps per second, on all
//! cores (rayon). Then region pruning (the default) against the plain wavefront on every
//! example (`-- --prune`: that race only).
//!
//! `cargo bench --bench trace` runs criterion groups on small frames, then prints one line per
//! full-size render (`-- --summary`: those lines only). The scalar tracer is slow, so it
//! renders a 128x128 frame and its rate is reported per pixel like the others. Each figure
//! is the best of `--runs N` (default 3) renders, taken in alternation with the others.
//! `--size N` changes the wavefront frame size.

#[path = "common/mod.rs"]
mod common;

use std::path::Path;
use std::time::Instant;

use common::arg;
use sdfc::eval::Tape;
use sdfc::render::skip::SkipField;
use sdfc::render::{render_with, Engine, RenderOptions, Tracing};

/// The examples the 512x512 races run on.
const RACED: [&str; 5] = [
    "snowman.sdf",
    "gallery.sdf",
    "pillars.sdf",
    "material.sdf",
    "crowd.sdf",
];

fn load(name: &str) -> sdfc::Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("reads the example");
    sdfc::load(name, &text).expect("the example loads")
}

struct Run {
    secs: f64,
    pixels: usize,
    steps: u64,
    image: Vec<u8>,
}

fn render(scene: &sdfc::Scene, size: usize, engine: &Engine) -> Run {
    let opts = RenderOptions {
        width: size,
        height: size,
        ..RenderOptions::default()
    };
    let start = Instant::now();
    let r = render_with(scene, &opts, engine, None).expect("renders");
    let secs = start.elapsed().as_secs_f64();
    let frame = r.frame.expect("a 3D scene");
    Run {
        secs,
        pixels: size * size,
        steps: frame.rays.iter().map(|h| u64::from(h.steps)).sum(),
        image: r.image.rgb().to_vec(),
    }
}

fn line(label: &str, run: &Run) {
    println!(
        "{label:<34} {:>5}x{:<5} {:>8.3} s {:>8.3} MP/s {:>8.2} M steps/s",
        (run.pixels as f64).sqrt() as usize,
        (run.pixels as f64).sqrt() as usize,
        run.secs,
        run.pixels as f64 / run.secs / 1e6,
        run.steps as f64 / run.secs / 1e6
    );
}

fn best(runs: Vec<Run>) -> Run {
    runs.into_iter()
        .min_by(|a, b| a.secs.total_cmp(&b.secs))
        .expect("at least one run")
}

/// Criterion's statistics for two small frames: the wavefront tracer on `snowman.sdf`, and
/// K1 skipping on `crowd.sdf` (the tables after them are best-of figures at full size).
fn criterion_groups() {
    let mut c = criterion::Criterion::default()
        .sample_size(10)
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(2))
        .configure_from_args();
    let mut g = c.benchmark_group("trace");
    let snowman = load("snowman.sdf");
    let crowd = load("crowd.sdf");
    let skip = Engine {
        tracing: Tracing::Wavefront,
        skip_bounded: true,
        ..Engine::default()
    };
    g.bench_function("snowman wavefront 128x128", |b| {
        b.iter(|| render(&snowman, 128, &Engine::default()))
    });
    g.bench_function("crowd wavefront 128x128", |b| {
        b.iter(|| render(&crowd, 128, &Engine::default()))
    });
    g.bench_function("crowd wavefront + K1 128x128", |b| {
        b.iter(|| render(&crowd, 128, &skip))
    });
    g.finish();
    c.final_summary();
}

fn main() {
    // Criterion reads the command line too, and knows none of this bench's own flags.
    let own = ["--summary", "--runs", "--size", "--prune"];
    if !std::env::args().any(|a| own.contains(&a.as_str())) {
        criterion_groups();
    }
    let runs = arg("--runs", 3).max(1);
    let size = arg("--size", 512);
    if std::env::args().any(|a| a == "--prune") {
        println!(
            "{} threads; best of {runs}; f64, plain tracing, ε = 1e-3, 256 steps",
            rayon::current_num_threads()
        );
        prune_race(runs, size);
        return;
    }
    // The plain wavefront (no region pruning), as the tables before pruning measured it.
    let wave = Engine {
        prune_3d: false,
        ..Engine::default()
    };
    let scalar = Engine {
        tracing: Tracing::Scalar,
        skip_bounded: false,
        ..Engine::default()
    };
    let skip = Engine {
        tracing: Tracing::Wavefront,
        skip_bounded: true,
        ..Engine::default()
    };
    println!(
        "{} threads; best of {runs}; f64, plain tracing, ε = 1e-3, 256 steps",
        rayon::current_num_threads()
    );
    for name in RACED {
        let scene = load(name);
        let (mut w, mut s) = (Vec::new(), Vec::new());
        for _ in 0..runs {
            w.push(render(&scene, size, &wave));
            s.push(render(&scene, 128, &scalar));
        }
        let (w, s) = (best(w), best(s));
        line(&format!("{name} wavefront"), &w);
        line(&format!("{name} scalar"), &s);
        println!(
            "{:<34} {:.1}x the scalar tracer's pixel rate",
            "",
            (w.pixels as f64 / w.secs) / (s.pixels as f64 / s.secs)
        );
    }
    // K1 on the many-object scene, alternating with the plain wavefront.
    let scene = load("crowd.sdf");
    let start = Instant::now();
    let tape = Tape::new(&scene);
    let tape_ms = start.elapsed().as_secs_f64() * 1e3;
    let start = Instant::now();
    let field =
        SkipField::analyse(&scene, &Default::default()).expect("crowd.sdf has a union with boxes");
    let skip_ms = start.elapsed().as_secs_f64() * 1e3;
    println!(
        "crowd.sdf: tape of {} f64 instructions built in {tape_ms:.1} ms; analysis and {} \
         leaf tapes for K1 in {skip_ms:.1} ms ({} operands with boxes, exact: {})",
        tape.program64().instrs().len(),
        field.leaves(),
        field.skippable(),
        field.is_exact()
    );
    let (mut w, mut k) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        w.push(render(&scene, size, &wave));
        k.push(render(&scene, size, &skip));
    }
    let (w, k) = (best(w), best(k));
    line("crowd.sdf wavefront", &w);
    line("crowd.sdf wavefront + K1 skipping", &k);
    println!(
        "{:<34} K1 speedup {:.2}x; images {}",
        "",
        w.secs / k.secs,
        if w.image == k.image {
            "identical"
        } else {
            "DIFFER"
        }
    );
    prune_race(runs, size);
}

/// Region pruning against the plain wavefront on every example, in alternation (alone
/// with `-- --prune`).
fn prune_race(runs: usize, size: usize) {
    let plain = Engine {
        prune_3d: false,
        ..Engine::default()
    };
    let pruned = Engine {
        prune_3d: true,
        ..Engine::default()
    };
    for name in RACED {
        let scene = load(name);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..runs {
            a.push(render(&scene, size, &plain));
            b.push(render(&scene, size, &pruned));
        }
        let (a, b) = (best(a), best(b));
        line(&format!("{name} plain wavefront"), &a);
        line(&format!("{name} pruned by region"), &b);
        println!(
            "{:<34} pruning speedup {:.2}x; images {}",
            "",
            a.secs / b.secs,
            if a.image == b.image && a.steps == b.steps {
                "identical"
            } else {
                "DIFFER"
            }
        );
    }
}
