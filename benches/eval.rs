//! Field evaluation speed: the reference evaluator against the tape, single-threaded, in
//! f64 and f32, on a 100-sphere union and on a generated CSG scene of a few thousand
//! operations; and the tape against a hand-written batched closure for the sphere union.
//!
//! `cargo bench --bench eval` runs the criterion groups, then prints a summary in
//! nanoseconds per operation per point, where an operation is one tape instruction (the
//! tape's length in that precision), so the evaluators are compared on the same work.
//! `cargo bench --bench eval -- --summary` prints only the summary; `-- --quick` only its
//! tape and closure columns; `-- --mix [FILE.sdf [--f64]]` prints the kinds of fused step each scene runs (or that
//! file's f32 or f64 steps).

mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput};
use sdfc::eval::tape::{Real, Tape, Workspace};
use sdfc::eval::{Evaluator32, Evaluator64};

/// Points per measured call.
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
    // Nineteen different primitives, most of them run instruction by instruction: what a
    // scene gets from the tape beyond the primitives it fuses.
    let gallery =
        sdfc::load("gallery.sdf", include_str!("../examples/gallery.sdf")).expect("loads");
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
        Case {
            name: "gallery",
            tape: Tape::new(&gallery),
            scene: gallery,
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

/// The functions timed in alternation, so that all see the same load on a shared
/// machine; the best of several rounds of each, in ns per point.
fn race(fs: &mut [&mut dyn FnMut()]) -> Vec<f64> {
    for f in fs.iter_mut() {
        f();
    }
    let mut best = vec![f64::INFINITY; fs.len()];
    for _ in 0..9 {
        for (b, f) in best.iter_mut().zip(fs.iter_mut()) {
            *b = b.min(time_once(f));
        }
    }
    best
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Times raced, in ns per point.
struct Times {
    /// The fused tape, with the loops for the widest vectors the CPU has.
    tape: f64,
    /// The fused tape in the instruction set the crate was compiled for.
    portable: f64,
    /// The unfused tape (widest vectors).
    unfused: f64,
    /// The hand-written closure (sphere union only), compiled like `portable`.
    closure: Option<f64>,
}

/// The tape fused (both ways) and unfused and (for the sphere union) the closure, raced.
fn tape_times<R: Real>(case: &Case, p: &Points<R>) -> Times {
    let mut ws = Workspace::new();
    let mut ws2 = Workspace::new();
    let mut ws3 = Workspace::portable();
    let mut out = vec![R::ZERO; N_POINTS];
    let mut out2 = vec![R::ZERO; N_POINTS];
    let mut out3 = vec![R::ZERO; N_POINTS];
    let mut out4 = vec![R::ZERO; N_POINTS];
    let mut fused = || tape_eval(&case.tape, &mut ws, p, black_box(&mut out));
    let mut unfused = || {
        case.tape
            .eval_unfused(&mut ws2, &p.xs, &p.ys, &p.zs, black_box(&mut out2))
            .expect("lengths match")
    };
    let mut portable = || tape_eval(&case.tape, &mut ws3, p, black_box(&mut out4));
    match &case.spheres {
        Some(s) => {
            let s = sphere_tuples::<R>(s);
            let mut closure = || closure_union(&s, &p.xs, &p.ys, &p.zs, black_box(&mut out3));
            let t = race(&mut [&mut fused, &mut unfused, &mut portable, &mut closure]);
            Times {
                tape: t[0],
                unfused: t[1],
                portable: t[2],
                closure: Some(t[3]),
            }
        }
        None => {
            let t = race(&mut [&mut fused, &mut unfused, &mut portable]);
            Times {
                tape: t[0],
                unfused: t[1],
                portable: t[2],
                closure: None,
            }
        }
    }
}

/// `quick`: the tapes and the closure only (the reference evaluator takes most of the time).
fn summary(cases: &[Case], quick: bool) {
    let (p64, p32) = (points::<f64>(), points::<f32>());
    let mut out64 = vec![0.0f64; N_POINTS];
    let mut out32 = vec![0.0f32; N_POINTS];
    println!();
    println!("single thread, {N_POINTS} points per call; op = one tape instruction (unfused)");
    println!(
        "tape and unfused: the widest vectors the CPU has (AVX2: {}); portable: the build's \
         own (SSE2); the closure is built like portable and compared with it",
        if has_avx2() { "yes" } else { "no" }
    );
    println!(
        "{:<9} {:>4} {:>5} {:>5} {:>4} | {:>7} {:>8} {:>7} {:>8} {:>7} | {:>7} {:>7} {:>7}",
        "scene",
        "prec",
        "ops",
        "steps",
        "regs",
        "ref",
        "unfused",
        "tape",
        "portable",
        "closure",
        "speedup",
        "fusing",
        "vs clos"
    );
    println!("{:<31} | ns per op per point{:<23} |", "", "");
    for case in cases {
        let (r64, r32) = if quick {
            (f64::NAN, f64::NAN)
        } else {
            (
                ns_per_point(|| reference64(&case.scene, &p64, black_box(&mut out64))),
                ns_per_point(|| reference32(&case.scene, &p32, black_box(&mut out32))),
            )
        };
        let (t64, t32) = (tape_times(case, &p64), tape_times(case, &p32));
        let (g64, g32) = (case.tape.program64(), case.tape.program32());
        let rows = [
            (
                "f64",
                g64.instrs().len(),
                g64.steps().len(),
                g64.steps_n_regs(),
                r64,
                t64,
            ),
            (
                "f32",
                g32.instrs().len(),
                g32.steps().len(),
                g32.steps_n_regs(),
                r32,
                t32,
            ),
        ];
        for (prec, ops, steps, regs, r, t) in rows {
            let per_op = |x: f64| x / ops as f64;
            let (closure, ratio) = match t.closure {
                Some(c) => (
                    format!("{:.4}", per_op(c)),
                    format!("{:.2}x", t.portable / c),
                ),
                None => ("-".into(), "-".into()),
            };
            let speedup = if quick {
                "-".to_string()
            } else {
                format!("{:.0}x", r / t.tape)
            };
            println!(
                "{:<9} {:>4} {:>5} {:>5} {:>4} | {:>7.3} {:>8.4} {:>7.4} {:>8.4} {:>7} | {:>7} {:>6.2}x {:>7}",
                case.name,
                prec,
                ops,
                steps,
                regs,
                per_op(r),
                per_op(t.unfused),
                per_op(t.tape),
                per_op(t.portable),
                closure,
                speedup,
                t.unfused / t.tape,
                ratio
            );
        }
    }
}

/// The kinds of step in each case's f32 fused program, most frequent first: what is left
/// for fusing to take.
fn mix(cases: &[Case]) {
    use sdfc::eval::tape::Step;
    for case in cases {
        let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
        for step in case.tape.program32().steps() {
            let key = match step {
                Step::Op(ins) => format!("{:?}", ins.op),
                other => format!("{other:?}")
                    .split([' ', '{'])
                    .next()
                    .unwrap_or("?")
                    .to_string(),
            };
            *counts.entry(key).or_default() += 1;
        }
        let mut counts: Vec<_> = counts.into_iter().collect();
        counts.sort_by_key(|c| std::cmp::Reverse(c.1));
        println!(
            "{}: {} steps",
            case.name,
            case.tape.program32().steps().len()
        );
        for (k, n) in counts {
            println!("  {n:>6}  {k}");
        }
    }
}

fn main() {
    let cases = cases();
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--mix") {
        // `--mix FILE.sdf`: that scene's steps, one per line, then their mix.
        if let Some(path) = args.get(i + 1).filter(|a| a.ends_with(".sdf")) {
            let src = std::fs::read_to_string(path).expect("readable scene");
            let scene = sdfc::load(path, &src).expect("scene loads");
            let tape = Tape::new(&scene);
            let steps = if args.iter().any(|a| a == "--f64") {
                tape.program64().steps()
            } else {
                tape.program32().steps()
            };
            for step in steps {
                println!("{step:?}");
            }
            mix(&[Case {
                name: "file",
                tape,
                scene,
                spheres: None,
            }]);
        } else {
            mix(&cases);
        }
        return;
    }
    let quick = std::env::args().any(|a| a == "--quick");
    let summary_only = quick || std::env::args().any(|a| a == "--summary");
    if !summary_only {
        let mut c = Criterion::default()
            .sample_size(10)
            .warm_up_time(Duration::from_millis(300))
            .measurement_time(Duration::from_secs(1))
            .configure_from_args();
        bench(&mut c, &cases);
        c.final_summary();
    }
    summary(&cases, quick);
}
