//! Region evaluation and pruned 2D renders, measured side by side in one run.
//!
//! `cargo bench --bench region` prints, for a 100-circle union and the generated lettering
//! page (`common::lettering_source`, at least 5,000 tape instructions), at 1024x1024 in f32:
//! the tape over every pixel without pruning (the old cost of a 2D render with the tape),
//! the tiled distance view (every pixel evaluated, with its tile's simplified tape) and the
//! tiled sign view (tiles wholly inside or outside filled from their interval), on one
//! thread and on all; then the interval evaluation's cost per instruction beside the point
//! evaluator's, and what a simplification costs. Each figure is the best of `--runs N`
//! (default 5). `--size N` changes the frame size.

#[path = "common/mod.rs"]
mod common;

use std::time::Instant;

use common::arg;
use sdfc::eval::tape::region::Region;
use sdfc::eval::Tape;
use sdfc::render::{render_with, view_2d, Engine, RenderOptions, View};

fn best(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t = f64::INFINITY;
    for _ in 0..runs {
        let start = Instant::now();
        f();
        t = t.min(start.elapsed().as_secs_f64());
    }
    t
}

fn circles_source(n: usize, seed: u64) -> String {
    let mut rng = common::Rng(seed);
    let mut src = String::from(
        "bounds box(vec2(-1.0), vec2(1.0));\n\nscene(p: vec2) -> f32 {\n    let d0 = 1e3;\n",
    );
    for i in 0..n {
        src.push_str(&format!(
            "    let d{} = min(d{i}, sd_circle(p - vec2({:.4}, {:.4}), {:.4}));\n",
            i + 1,
            rng.range(-0.9, 0.9),
            rng.range(-0.9, 0.9),
            rng.range(0.02, 0.1)
        ));
    }
    src.push_str(&format!("    return d{n};\n}}\n"));
    src
}

fn main() {
    let runs = arg("--runs", 5).max(1);
    let size = arg("--size", 1024);
    let all = rayon::current_num_threads();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a thread pool");
    println!("{size}x{size}, f32, best of {runs}; threads: 1 and {all}");
    println!(
        "{:<22} {:>7} {:>7} | {:>10} {:>10} {:>10} | {:>9} {:>9}",
        "scene", "instrs", "threads", "tape ms", "dist ms", "sign ms", "dist gain", "sign gain"
    );
    let scenes = [
        ("100 circles", circles_source(100, 3)),
        ("lettering 8x9", common::lettering_source(8, 9, 7)),
    ];
    for (name, src) in &scenes {
        let scene = sdfc::load(name, src).expect("the generated scene loads");
        let tape = Tape::new(&scene);
        let instrs = tape.program32().instrs().len();
        // The unpruned baseline: the tape over every pixel centre, batched.
        let (c, px) = view_2d(&scene, size, size);
        let mut xs = Vec::with_capacity(size * size);
        let mut ys = Vec::with_capacity(size * size);
        for y in 0..size {
            for x in 0..size {
                xs.push((c[0] + (x as f64 + 0.5 - 0.5 * size as f64) * px) as f32);
                ys.push((c[1] - (y as f64 + 0.5 - 0.5 * size as f64) * px) as f32);
            }
        }
        let mut out = vec![0f32; size * size];
        let opts = |view| RenderOptions {
            width: size,
            height: size,
            view,
            float: sdfc::ir::FloatWidth::F32,
            ..RenderOptions::default()
        };
        let engine = Engine::default();
        for threads in [1, all] {
            let run = |f: &mut (dyn FnMut() + Send)| {
                if threads == 1 {
                    one.install(|| best(runs, f))
                } else {
                    best(runs, f)
                }
            };
            let t_tape = run(&mut || {
                tape.eval_many(&xs, &ys, &xs, &mut out).expect("evaluates");
            });
            let t_dist = run(&mut || {
                render_with(&scene, &opts(View::Shaded), &engine, None).expect("renders");
            });
            let t_sign = run(&mut || {
                render_with(&scene, &opts(View::Sign), &engine, None).expect("renders");
            });
            println!(
                "{:<22} {:>7} {:>7} | {:>10.1} {:>10.1} {:>10.1} | {:>8.1}x {:>8.1}x",
                name,
                instrs,
                threads,
                t_tape * 1e3,
                t_dist * 1e3,
                t_sign * 1e3,
                t_tape / t_dist,
                t_tape / t_sign
            );
        }
        // Interval evaluation against point evaluation, per instruction.
        let prog = tape.program32();
        let mut region = Region::<f32>::new();
        let bx = [[-0.5f32, -0.4], [0.1, 0.2], [0.0, 0.0]];
        let n_box = 2000;
        let t_box = best(runs, || {
            for _ in 0..n_box {
                std::hint::black_box(prog.eval_region(&mut region, bx));
            }
        }) / n_box as f64;
        let mut ws = sdfc::eval::Workspace32::new();
        let n_pts = 4096;
        let t_pts = best(runs, || {
            tape.eval(
                &mut ws,
                &xs[..n_pts],
                &ys[..n_pts],
                &xs[..n_pts],
                &mut out[..n_pts],
            )
            .expect("evaluates");
        }) / n_pts as f64;
        prog.eval_region(&mut region, [[-1.0, 1.0], [-1.0, 1.0], [0.0, 0.0]]);
        let t_simplify_root = best(runs, || {
            std::hint::black_box(prog.simplify(&region));
        });
        prog.eval_region(&mut region, [[-0.5, -0.375], [0.1, 0.225], [0.0, 0.0]]);
        let small = prog.simplify(&region);
        let t_simplify = best(runs, || {
            std::hint::black_box(prog.simplify(&region));
        });
        println!(
            "    interval: {:.2} ns per instruction per box; point: {:.3} ns per instruction per point ({:.0}x)",
            t_box * 1e9 / prog.ssa_len().max(1) as f64,
            t_pts * 1e9 / instrs.max(1) as f64,
            t_box / t_pts
        );
        println!(
            "    simplify: {:.1} us for a 1/16-width tile ({} of {} SSA instructions kept), {:.1} us for the whole frame",
            t_simplify * 1e6,
            small.ssa_len(),
            prog.ssa_len(),
            t_simplify_root * 1e6
        );
    }
}
