//! Field evaluation speed: the reference evaluator against the tape, single-threaded, in
//! f64 and f32, on a 100-sphere union and on a generated CSG scene of a few thousand
//! operations; and the tape against a hand-written batched closure for the sphere union.
//!
//! `cargo bench --bench eval` runs the criterion groups, then prints a summary in
//! nanoseconds per operation per point, where an operation is one tape instruction (the
//! tape's length in that precision), so the evaluators are compared on the same work.
//! `cargo bench --bench eval -- --summary` prints only the summary.

mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput};
use sdfc::interp::tape::{Real, Tape, Workspace};
use sdfc::interp::{Evaluator32, Evaluator64};

/// Points per measured call: 16 batches.
const N_POINTS: usize = 4096;

struct Case {
    name: &'static str,
    scene: sdfc::Scene,
    tape: Tape,
    /// For the sphere union: the spheres, for the closure.
    spheres: Option<Vec<common::Sphere>>,
}

fn cases() -> Vec<Case> {
    let spheres = common::spheres(100, 1);
    let union = sdfc::load("union.sdf", &common::sphere_union_source(&spheres)).expect("loads");
    let csg = sdfc::load("csg.sdf", &common::csg_source(300, 2)).expect("loads");
    vec![
        Case {
            name: "union100",
            tape: Tape::new(&union),
            scene: union,
            spheres: Some(spheres),
        },
        Case {
            name: "csg300",
            tape: Tape::new(&csg),
            scene: csg,
            spheres: None,
        },
    ]
}

/// The union of spheres written by hand, batched like the tape: for each sphere, one
/// pass over the points.
fn closure_union<R: Real>(spheres: &[(R, R, R, R)], xs: &[R], ys: &[R], zs: &[R], out: &mut [R]) {
    for chunk in 0..xs.len().div_ceil(256) {
        let r = chunk * 256..((chunk + 1) * 256).min(xs.len());
        let (xs, ys, zs, out) = (&xs[r.clone()], &ys[r.clone()], &zs[r.clone()], &mut out[r]);
        out.fill(R::from_f64(1e30));
        for &(cx, cy, cz, rad) in spheres {
            for i in 0..out.len() {
                let (dx, dy, dz) = (xs[i] - cx, ys[i] - cy, zs[i] - cz);
                let d = (dx * dx + dy * dy + dz * dz).sqrt() - rad;
                out[i] = if d < out[i] { d } else { out[i] };
            }
        }
    }
}

struct Points<R> {
    xs: Vec<R>,
    ys: Vec<R>,
    zs: Vec<R>,
}

fn points<R: Real>() -> Points<R> {
    let [xs, ys, zs] =
        common::points(N_POINTS, 7).map(|v| v.into_iter().map(R::from_f64).collect::<Vec<R>>());
    Points { xs, ys, zs }
}

fn reference64(scene: &sdfc::Scene, p: &Points<f64>, out: &mut [f64]) {
    let mut ev = Evaluator64::new(scene);
    for (i, o) in out.iter_mut().enumerate() {
        *o = ev.field(&[p.xs[i], p.ys[i], p.zs[i]]);
    }
}

fn reference32(scene: &sdfc::Scene, p: &Points<f32>, out: &mut [f32]) {
    let mut ev = Evaluator32::new(scene);
    for (i, o) in out.iter_mut().enumerate() {
        *o = ev.field(&[p.xs[i], p.ys[i], p.zs[i]]);
    }
}

fn tape_eval<R: Real>(tape: &Tape, ws: &mut Workspace<R>, p: &Points<R>, out: &mut [R]) {
    tape.eval(ws, &p.xs, &p.ys, &p.zs, out)
        .expect("lengths match");
}

fn sphere_tuples<R: Real>(spheres: &[common::Sphere]) -> Vec<(R, R, R, R)> {
    spheres
        .iter()
        .map(|(c, r)| {
            (
                R::from_f64(c[0]),
                R::from_f64(c[1]),
                R::from_f64(c[2]),
                R::from_f64(*r),
            )
        })
        .collect()
}

fn bench(c: &mut Criterion, cases: &[Case]) {
    let (p64, p32) = (points::<f64>(), points::<f32>());
    for case in cases {
        let mut g = c.benchmark_group(case.name);
        g.throughput(Throughput::Elements(N_POINTS as u64));
        let mut out64 = vec![0.0f64; N_POINTS];
        let mut out32 = vec![0.0f32; N_POINTS];
        g.bench_function(BenchmarkId::new("reference", "f64"), |b| {
            b.iter(|| reference64(&case.scene, &p64, &mut out64))
        });
        g.bench_function(BenchmarkId::new("reference", "f32"), |b| {
            b.iter(|| reference32(&case.scene, &p32, &mut out32))
        });
        let mut ws64 = Workspace::new();
        let mut ws32 = Workspace::new();
        g.bench_function(BenchmarkId::new("tape", "f64"), |b| {
            b.iter(|| tape_eval(&case.tape, &mut ws64, &p64, &mut out64))
        });
        g.bench_function(BenchmarkId::new("tape", "f32"), |b| {
            b.iter(|| tape_eval(&case.tape, &mut ws32, &p32, &mut out32))
        });
        if let Some(spheres) = &case.spheres {
            let (s64, s32) = (sphere_tuples::<f64>(spheres), sphere_tuples::<f32>(spheres));
            g.bench_function(BenchmarkId::new("closure", "f64"), |b| {
                b.iter(|| closure_union(&s64, &p64.xs, &p64.ys, &p64.zs, &mut out64))
            });
            g.bench_function(BenchmarkId::new("closure", "f32"), |b| {
                b.iter(|| closure_union(&s32, &p32.xs, &p32.ys, &p32.zs, &mut out32))
            });
        }
        g.finish();
    }
}

/// One timed run of `f`, long enough to measure, in ns per point.
fn time_once(f: &mut impl FnMut()) -> f64 {
    let start = Instant::now();
    let mut reps = 0u32;
    while start.elapsed() < Duration::from_millis(50) {
        f();
        reps += 1;
    }
    start.elapsed().as_nanos() as f64 / f64::from(reps) / N_POINTS as f64
}

/// The best of several timed runs of `f`, in ns per point.
fn ns_per_point(mut f: impl FnMut()) -> f64 {
    f();
    (0..7)
        .map(|_| time_once(&mut f))
        .fold(f64::INFINITY, f64::min)
}

/// `a` and `b` timed in alternation, so that both see the same load on a shared machine;
/// the best of several rounds of each, in ns per point.
fn race(mut a: impl FnMut(), mut b: impl FnMut()) -> (f64, f64) {
    a();
    b();
    let mut best = (f64::INFINITY, f64::INFINITY);
    for _ in 0..9 {
        best.0 = best.0.min(time_once(&mut a));
        best.1 = best.1.min(time_once(&mut b));
    }
    best
}

fn summary(cases: &[Case]) {
    let (p64, p32) = (points::<f64>(), points::<f32>());
    let mut out64 = vec![0.0f64; N_POINTS];
    let mut out32 = vec![0.0f32; N_POINTS];
    println!();
    println!("single thread, {N_POINTS} points per call; op = one tape instruction");
    println!(
        "{:<10} {:>4} {:>6} {:>5} | {:>12} {:>12} {:>12} | {:>8} {:>10}",
        "scene", "prec", "ops", "regs", "ref ns/op/pt", "tape", "closure", "speedup", "vs closure"
    );
    for case in cases {
        let mut ws64 = Workspace::new();
        let mut ws32 = Workspace::new();
        let ops64 = case.tape.program64().instrs().len() as f64;
        let ops32 = case.tape.program32().instrs().len() as f64;
        let r64 = ns_per_point(|| reference64(&case.scene, &p64, black_box(&mut out64)));
        let r32 = ns_per_point(|| reference32(&case.scene, &p32, black_box(&mut out32)));
        let mut tape64 = || tape_eval(&case.tape, &mut ws64, &p64, black_box(&mut out64));
        let mut tape32 = || tape_eval(&case.tape, &mut ws32, &p32, black_box(&mut out32));
        let (t64, c64, t32, c32) = match &case.spheres {
            Some(s) => {
                let (s64, s32) = (sphere_tuples::<f64>(s), sphere_tuples::<f32>(s));
                let mut o64 = vec![0.0f64; N_POINTS];
                let mut o32 = vec![0.0f32; N_POINTS];
                let (t64, c64) = race(&mut tape64, || {
                    closure_union(&s64, &p64.xs, &p64.ys, &p64.zs, black_box(&mut o64))
                });
                let (t32, c32) = race(&mut tape32, || {
                    closure_union(&s32, &p32.xs, &p32.ys, &p32.zs, black_box(&mut o32))
                });
                (t64, Some(c64), t32, Some(c32))
            }
            None => (
                ns_per_point(&mut tape64),
                None,
                ns_per_point(&mut tape32),
                None,
            ),
        };
        let rows = [
            ("f64", ops64, case.tape.program64().n_regs(), r64, t64, c64),
            ("f32", ops32, case.tape.program32().n_regs(), r32, t32, c32),
        ];
        for (prec, ops, regs, r, t, c) in rows {
            let (closure, ratio) = match c {
                Some(c) => (format!("{:.4}", c / ops), format!("{:.2}x", t / c)),
                None => ("-".into(), "-".into()),
            };
            println!(
                "{:<10} {:>4} {:>6} {:>5} | {:>12.4} {:>12.4} {:>12} | {:>7.1}x {:>10}",
                case.name,
                prec,
                ops,
                regs,
                r / ops,
                t / ops,
                closure,
                r / t,
                ratio
            );
        }
    }
}

fn main() {
    let cases = cases();
    let summary_only = std::env::args().any(|a| a == "--summary");
    if !summary_only {
        let mut c = Criterion::default()
            .sample_size(10)
            .warm_up_time(Duration::from_millis(300))
            .measurement_time(Duration::from_secs(1))
            .configure_from_args();
        bench(&mut c, &cases);
        c.final_summary();
    }
    summary(&cases);
}
