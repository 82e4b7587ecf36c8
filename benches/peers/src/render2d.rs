//! The 2D render race: one 1024x1024 frame of the same square region, drawn by fidget
//! 0.5's 2D rasteriser (VM and JIT, interval-pruned tiles) and by sdfc's tiled 2D render
//! (sign view and distance view, f32, interval-pruned tiles), on one and two threads.
//!
//! Each time is the best of five renders after one warm-up, and includes what each
//! renderer does per frame: fidget builds its tapes (and JIT code) from the shape, sdfc
//! its tape from the scene. Building the fidget shape from the tree is not timed.

use std::collections::BTreeSet;
use std::time::Instant;

use fidget::eval::Function;
use fidget::jit::JitShape;
use fidget::raster::pixel::{self, EvalConfig, RenderConfig};
use fidget::render::RenderHints;
use fidget::render::{ImageSize, ThreadPool};
use fidget::shape::{BoundShape, Shape};
use fidget::vm::VmShape;
use nalgebra::Matrix3;
use sdfc::eval::tape::Tape;
use sdfc::render::tiles::SignClass;
use sdfc::render::{render_with, view_2d, Engine, RenderOptions, View};

use crate::common;

const SIZE: usize = 1024;
const RUNS: usize = 5;
const THREADS: [usize; 2] = [1, 2];

/// The best of [`RUNS`] timed calls of `f` (after one untimed), in ms.
fn best_ms(mut f: impl FnMut()) -> f64 {
    f();
    (0..RUNS)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

/// `n` circles in `[-0.9, 0.9]^2`, radii in `[0.02, 0.1]`, as one chain of `min`, drawn
/// over the box `[-1, 1]^2`.
pub fn circle_union_source(n: usize, seed: u64) -> String {
    let mut rng = common::Rng(seed);
    let mut src = String::from(
        "bounds box(vec2(-1.0), vec2(1.0));\n\nscene(p: vec2) -> f32 {\n    let d0 = 1e30;\n",
    );
    for i in 0..n {
        let (x, y, r) = (
            rng.range(-0.9, 0.9),
            rng.range(-0.9, 0.9),
            rng.range(0.02, 0.1),
        );
        src.push_str(&format!(
            "    let d{} = min(d{i}, sd_circle(p - vec2({x:.3}, {y:.3}), {r:.3}));\n",
            i + 1
        ));
    }
    src.push_str(&format!("    return d{n};\n}}\n"));
    src
}

/// fidget's frame of the region sdfc draws: sdfc puts pixel `(i, j)` (row `j` from the
/// top) at `c + ((i + 0.5 - w/2) px, (h/2 - j - 0.5) px)`; fidget evaluates pixel
/// `(i, j)` at the world point `((i - w/2) 2/w, (h/2 - 1 - j) 2/h)` and maps it through
/// `world_to_model`, so a scale of `w/2 px` and a shift of `c + px/2` give the same points.
fn fidget_config(c: [f64; 2], px: f64) -> RenderConfig {
    let s = (0.5 * SIZE as f64 * px) as f32;
    let (tx, ty) = ((c[0] + 0.5 * px) as f32, (c[1] + 0.5 * px) as f32);
    RenderConfig {
        world_to_model: Matrix3::new(s, 0.0, tx, 0.0, s, ty, 0.0, 0.0, 1.0),
        ..RenderConfig::from_size(ImageSize::new(SIZE as u32, SIZE as u32))
    }
}

/// fidget's frame: inside (`true`) or not, per pixel, rows top to bottom.
fn fidget_render<F: Function + RenderHints>(
    shape: &Shape<F>,
    cfg: &RenderConfig,
    threads: Option<&ThreadPool>,
) -> Vec<bool> {
    let bound = BoundShape::try_from(shape.clone()).expect("the shape has no variables");
    let eval = EvalConfig {
        threads,
        ..Default::default()
    };
    let image = pixel::render(bound, cfg, &eval).expect("not cancelled");
    image.iter().map(|p| p.inside()).collect()
}

struct Row {
    renderer: &'static str,
    instrs: usize,
    threads: usize,
    ms: f64,
}

/// Races the renderers on one scene, prints what it found, and returns its rows of the
/// table.
pub fn race(name: &str, scene: &sdfc::Scene) -> Vec<String> {
    let tape = Tape::new(scene);
    let instrs = tape.program32().instrs().len();
    let (c, px) = view_2d(scene, SIZE, SIZE);
    let mut approx = BTreeSet::new();
    let tree = match crate::tree_of(tape.program32(), &mut approx) {
        Ok(t) => Some(t),
        Err(op) => {
            println!("{name}: fidget has no counterpart of {op}; fidget not raced");
            None
        }
    };
    let sign_opts = RenderOptions {
        width: SIZE,
        height: SIZE,
        view: View::Sign,
        float: sdfc::ir::FloatWidth::F32,
        ..Default::default()
    };
    let dist_opts = RenderOptions {
        view: View::Shaded,
        ..sign_opts.clone()
    };
    let engine = Engine::default();
    let pools: Vec<rayon::ThreadPool> = THREADS
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .expect("a thread pool")
        })
        .collect();

    let mut rows = Vec::new();
    let sdfc_sign = render_with(scene, &sign_opts, &engine, None).expect("renders");
    for (pool, &n) in pools.iter().zip(&THREADS) {
        for (renderer, opts) in [("sdfc sign", &sign_opts), ("sdfc distance", &dist_opts)] {
            let ms = best_ms(|| {
                pool.install(|| {
                    std::hint::black_box(render_with(scene, opts, &engine, None).expect("renders"));
                })
            });
            rows.push(Row {
                renderer,
                instrs,
                threads: n,
                ms,
            });
        }
    }

    if let Some(tree) = tree {
        let vm = VmShape::from(tree.clone());
        let jit = JitShape::from(tree);
        let size = vm.size();
        let cfg = fidget_config(c, px);
        let fidget_pools: Vec<ThreadPool> = THREADS
            .iter()
            .map(|&n| {
                ThreadPool::Custom(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .build()
                        .expect("a thread pool"),
                )
            })
            .collect();
        // One thread: fidget's own single-threaded path (no pool).
        let threads_of = |i: usize| (THREADS[i] > 1).then(|| &fidget_pools[i]);
        // fidget's distance counterpart: `pixel_perfect`, every pixel's value.
        let cfg_dist = RenderConfig {
            pixel_perfect: true,
            ..cfg
        };
        for (i, &n) in THREADS.iter().enumerate() {
            for (renderer, dist) in [
                ("fidget VM", false),
                ("fidget JIT", false),
                ("fidget JIT dist", true),
            ] {
                let cfg = if dist { &cfg_dist } else { &cfg };
                let ms = if renderer.contains("VM") {
                    best_ms(|| {
                        std::hint::black_box(fidget_render(&vm, cfg, threads_of(i)));
                    })
                } else {
                    best_ms(|| {
                        std::hint::black_box(fidget_render(&jit, cfg, threads_of(i)));
                    })
                };
                rows.push(Row {
                    renderer,
                    instrs: size,
                    threads: n,
                    ms,
                });
            }
        }
        // Do they draw the same shape? sdfc's sign view against fidget's inside test,
        // over the pixels sdfc calls inside or outside (not those within half a pixel of
        // the zero set, where f32 rounding of the two pixel grids may differ).
        let classes: Vec<Option<bool>> = sdfc_sign
            .image
            .rgb()
            .chunks(3)
            .map(|p| {
                let p = [p[0], p[1], p[2]];
                if p == SignClass::Inside.colour() {
                    Some(true)
                } else if p == SignClass::Outside.colour() {
                    Some(false)
                } else {
                    None
                }
            })
            .collect();
        let decided = classes.iter().filter(|k| k.is_some()).count();
        for (renderer, shape_inside) in [
            ("VM", fidget_render(&vm, &cfg, None)),
            ("JIT", fidget_render(&jit, &cfg, None)),
        ] {
            let differ = classes
                .iter()
                .zip(&shape_inside)
                .filter(|(k, f)| k.is_some_and(|k| k != **f))
                .count();
            let inside = shape_inside.iter().filter(|f| **f).count();
            println!(
                "{name}: sign images, sdfc vs fidget {renderer}: {differ} of {decided} decided pixels differ ({:.2e}); {} pixels within half a pixel of the surface; fidget inside {inside}, sdfc inside {}",
                differ as f64 / decided.max(1) as f64,
                classes.len() - decided,
                classes.iter().filter(|k| **k == Some(true)).count(),
            );
        }
    }
    if !approx.is_empty() {
        let list: Vec<&str> = approx.into_iter().collect();
        println!(
            "{name}: near (not bit-equal) fidget counterparts used: {}",
            list.join(", ")
        );
    }
    for note in sdfc_sign.notes.iter().chain(&sdfc_sign.warnings) {
        println!("{name}: sdfc sign view: {note}");
    }
    let sdfc_dist = render_with(scene, &dist_opts, &engine, None).expect("renders");
    for note in sdfc_dist.notes.iter().chain(&sdfc_dist.warnings) {
        println!("{name}: sdfc distance view: {note}");
    }

    // Each row against fidget's JIT drawing the same kind of image on as many threads.
    let jit_ms = |r: &Row| {
        let peer = if r.renderer.contains("dist") {
            "fidget JIT dist"
        } else {
            "fidget JIT"
        };
        rows.iter()
            .find(|q| q.renderer == peer && q.threads == r.threads)
            .map(|q| q.ms)
    };
    rows.iter()
        .map(|r| {
            let vs = jit_ms(r)
                .map(|j| format!("{:.2}x", r.ms / j))
                .unwrap_or_else(|| "-".into());
            format!(
                "{:<12} {:>6} {:<14} {:>7} {:>10.1} {:>9}",
                name, r.instrs, r.renderer, r.threads, r.ms, vs
            )
        })
        .collect()
}

/// The 2D scenes of the race, by name, and the table's heading.
pub fn main() {
    let circles = sdfc::load("circles.sdf", &circle_union_source(100, 3)).expect("loads");
    // The smallest page of these whose f32 tape has at least 5,000 instructions.
    let mut grids = [(6, 8), (8, 10), (10, 12), (12, 14), (14, 16)].into_iter();
    let (rows, cols, lettering) = loop {
        let (rows, cols) = grids.next().expect("a grid");
        let scene =
            sdfc::load("lettering.sdf", &common::lettering_source(rows, cols, 5)).expect("loads");
        let tape = Tape::new(&scene);
        if tape.program32().instrs().len() >= 5000 || grids.len() == 0 {
            println!(
                "lettering {rows}x{cols} glyphs: {} f32 tape instructions, {} fused steps",
                tape.program32().instrs().len(),
                tape.program32().steps().len()
            );
            break (rows, cols, scene);
        }
    };
    println!();
    let letter_name = format!("letter{rows}x{cols}");
    let mut table = Vec::new();
    for (name, scene) in [("circles100", &circles), (letter_name.as_str(), &lettering)] {
        table.extend(race(name, scene));
    }
    println!(
        "2D render, {SIZE}x{SIZE}, f32, the same region; best of {RUNS} (ms) after a warm-up; instrs: the sdfc f32 tape's, fidget's VM tape's for fidget rows; fidget fills tiles from intervals as sdfc's sign view does, `dist` (pixel_perfect) gives every pixel's value as sdfc's distance view does; vs JIT: the time over fidget JIT's (dist rows over JIT dist) on as many threads"
    );
    println!(
        "{:<12} {:>6} {:<14} {:>7} {:>10} {:>9}",
        "scene", "instrs", "renderer", "threads", "best ms", "vs JIT"
    );
    for line in table {
        println!("{line}");
    }
}
