//! Compile time and memory for generated scenes of about 1k, 10k and 100k IR nodes: parse,
//! check and lower (`sdfc::load`), lowering that scene to a validated WGSL compute shader
//! (`sdfc::codegen::compile`), and building the tape, each with the growth ratio from one
//! size to the next (10.0 means linear), and the peak resident set of each size.
//!
//! `cargo bench --bench compile` prints the table. Peak RSS is the process's `VmHWM`
//! (Linux), reset before each size through `/proc/self/clear_refs`, so each row shows the
//! most memory that size needed (the process's baseline included).

mod common;

use std::time::{Duration, Instant};

use sdfc::codegen::{Options, Stage, Target};
use sdfc::interp::Tape;

const WGSL: Options = Options {
    target: Target::Wgsl,
    stage: Stage::Compute,
};

/// Best of several runs (at least `min_runs`, and at least half a second in all).
fn best_time(min_runs: usize, mut f: impl FnMut()) -> Duration {
    let mut best = Duration::MAX;
    let start = Instant::now();
    let mut runs = 0;
    while runs < min_runs || start.elapsed() < Duration::from_millis(500) {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed());
        runs += 1;
    }
    best
}

/// Peak resident set in KiB since the last reset, if the system says.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// A CSG source whose field has about `target` IR nodes.
fn source_with_nodes(target: usize) -> (String, usize) {
    let nodes = |n_prims: usize| {
        let src = common::csg_source(n_prims, 3);
        let scene = sdfc::load("gen.sdf", &src).expect("generated scene loads");
        (src, scene.field.graph.len())
    };
    // Shared constants make nodes grow a little slower than primitives: scale and retry.
    let mut n_prims = target / 10;
    let (mut src, mut n) = nodes(n_prims);
    for _ in 0..3 {
        if n.abs_diff(target) * 20 < target {
            break;
        }
        n_prims = (n_prims * target).div_ceil(n.max(1)).max(1);
        (src, n) = nodes(n_prims);
    }
    (src, n)
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    println!(
        "{:>8} {:>8} {:>12} | {:>10} {:>7} | {:>10} {:>7} | {:>10} {:>7} | {:>9}",
        "nodes",
        "calls",
        "source",
        "load ms",
        "ratio",
        "wgsl ms",
        "ratio",
        "tape ms",
        "ratio",
        "peak RSS"
    );
    let mut prev: Option<(f64, f64, f64)> = None;
    for target in [1_000, 10_000, 100_000] {
        let (src, n_nodes) = source_with_nodes(target);
        reset_peak_rss();
        let scene = sdfc::load("gen.sdf", &src).expect("loads");
        let shader = sdfc::codegen::compile(&scene, &WGSL);
        let tape = Tape::new(&scene);
        let rss = peak_rss_kib();
        let calls = scene
            .field
            .graph
            .nodes()
            .filter(|(_, n)| matches!(n.op, sdfc::ir::Op::Call(..)))
            .count();
        let runs = if target >= 100_000 { 3 } else { 10 };
        let load = best_time(runs, || {
            std::hint::black_box(sdfc::load("gen.sdf", &src).expect("loads"));
        });
        let wgsl = best_time(runs, || {
            let _ = std::hint::black_box(sdfc::codegen::compile(&scene, &WGSL));
        });
        let build = best_time(runs, || {
            std::hint::black_box(Tape::new(&scene));
        });
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let (load_ms, wgsl_ms, tape_ms) = (ms(load), ms(wgsl), ms(build));
        let ratio = |now: f64, before: Option<f64>| {
            before.map_or("-".to_string(), |b| format!("{:.1}", now / b))
        };
        println!(
            "{:>8} {:>8} {:>10}KB | {:>10.2} {:>7} | {:>10} {:>7} | {:>10.2} {:>7} | {:>7}MB  \
             ({} tape instrs{})",
            n_nodes,
            calls,
            src.len() / 1024,
            load_ms,
            ratio(load_ms, prev.map(|p| p.0)),
            format!("{wgsl_ms:.2}"),
            ratio(wgsl_ms, prev.map(|p| p.1)),
            tape_ms,
            ratio(tape_ms, prev.map(|p| p.2)),
            rss.map_or("?".into(), |k| format!("{:.1}", k as f64 / 1024.0)),
            tape.program64().instrs().len(),
            match &shader {
                Ok(out) => format!(", {} KB of WGSL", out.bytes / 1024),
                Err(e) => format!(", codegen failed: {e}"),
            }
        );
        prev = Some((load_ms, wgsl_ms, tape_ms));
    }
}
