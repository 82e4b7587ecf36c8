//! Compile time and memory for generated scenes of about 1k, 10k and 100k IR nodes.
//!
//! For each size, in the same run: parsing, checking and lowering (`sdfc::load`); lowering
//! that scene to a validated WGSL compute shader (`sdfc::codegen::compile`); building the
//! evaluation tape (`sdfc::eval::Tape::new`, f64 and f32); and, as a yardstick, naga
//! itself reading the WGSL we emitted back in (`naga::front::wgsl::parse_str`), validating
//! it (`naga::valid::Validator::validate`) and writing it out (`naga::back::wgsl`). Each
//! time is the best of several runs, as thread CPU time and as wall-clock time, with the
//! growth ratio from one size to the next: the sizes grow about 10x a row, so 10 is linear.
//!
//! Each size runs in a child process of its own (this binary with `--prims N`), so its
//! peak resident set (`VmHWM`, Linux) is that of one load, WGSL and tape build of the scene
//! in a process that held only the scene's source before. The parent prints the tables.
//!
//! The scenes are `common::csg_source_decimals` with six decimals, so that constants are
//! rarely shared and the IR nodes, the source and the library calls grow in step.
//!
//! Then a second shape, where the analysis once grew with the square of the scene: a 2D
//! union of N = 20, 80 and 320 small intersections (`common::intersections_source`), each
//! intersection a Theorem 1 site whose sampling reads only its own operands. It prints
//! the load, analysis and lint times with their growth (4 is linear: N grows 4x a row).
//!
//! `cargo bench --bench compile` runs criterion groups (source to WGSL and the tape build at
//! 1k and 10k nodes, in-process), then the child processes and their tables;
//! `cargo bench --bench compile -- --summary` only the tables, `-- --sites` only the second
//! shape's.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use sdfc::codegen::{Options, Stage, Target};
use sdfc::eval::Tape;

const WGSL: Options = Options {
    target: Target::Wgsl,
    stage: Stage::Compute,
};

const SIZES: [usize; 3] = [1_000, 10_000, 100_000];
/// Intersections in the union of the second table.
const SITES: [usize; 3] = [20, 80, 320];
const DECIMALS: usize = 6;

/// The calling thread's CPU time, where the system gives it (Linux).
#[cfg(target_os = "linux")]
fn cpu_time() -> Option<Duration> {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, out: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `t` is a valid, writable `struct timespec` (two 64-bit fields on 64-bit Linux).
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
    (rc == 0 && cfg!(target_pointer_width = "64"))
        .then(|| Duration::new(t.sec as u64, t.nsec as u32))
}

#[cfg(not(target_os = "linux"))]
fn cpu_time() -> Option<Duration> {
    None
}

/// A time in milliseconds: the best wall-clock time of several runs, and the best CPU
/// time of the thread (the wall time where there is no CPU clock). On a loaded machine the
/// CPU time is the steadier of the two: it leaves out the time the thread waited for a core.
#[derive(Clone, Copy, Debug, Default)]
struct Time {
    wall: f64,
    cpu: f64,
}

/// Best of several runs (at least `min_runs`, and at least `min_total` in all).
fn best_time(min_runs: usize, min_total: Duration, mut f: impl FnMut()) -> Time {
    let (mut wall, mut cpu) = (Duration::MAX, Duration::MAX);
    let start = Instant::now();
    let mut runs = 0;
    while runs < min_runs || start.elapsed() < min_total {
        let (t, c) = (Instant::now(), cpu_time());
        f();
        let w = t.elapsed();
        wall = wall.min(w);
        cpu = cpu.min(match (c, cpu_time()) {
            (Some(a), Some(b)) => b.saturating_sub(a),
            _ => w,
        });
        runs += 1;
    }
    Time {
        wall: wall.as_secs_f64() * 1e3,
        cpu: cpu.as_secs_f64() * 1e3,
    }
}

/// A field of `/proc/self/status` in KiB (`VmHWM`, `VmRSS`), if the system has it.
fn status_kib(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The number of primitives whose scene has about `target` IR nodes, and that count.
fn prims_for_nodes(target: usize) -> (usize, usize) {
    let nodes = |n_prims: usize| {
        let src = common::csg_source_decimals(n_prims, 3, DECIMALS);
        let scene = sdfc::load("gen.sdf", &src).expect("generated scene loads");
        scene.field.graph.len()
    };
    let mut n_prims = target / 10;
    let mut n = nodes(n_prims);
    for _ in 0..3 {
        if n.abs_diff(target) * 50 < target {
            break;
        }
        n_prims = (n_prims * target).div_ceil(n.max(1)).max(1);
        n = nodes(n_prims);
    }
    (n_prims, n)
}

/// One size's figures, as the child prints them and the parent reads them.
#[derive(Clone, Debug, Default)]
struct Row {
    nodes: usize,
    calls: usize,
    source_kib: usize,
    wgsl_kib: usize,
    tape_instrs: usize,
    load: Time,
    wgsl: Time,
    tape: Time,
    naga_parse: Time,
    naga_validate: Time,
    naga_write: Time,
    base_rss_kib: u64,
    peak_rss_kib: u64,
}

impl Row {
    fn times(&self) -> [Time; 6] {
        [
            self.load,
            self.wgsl,
            self.tape,
            self.naga_parse,
            self.naga_validate,
            self.naga_write,
        ]
    }

    fn to_line(&self) -> String {
        let mut line = format!(
            "row {} {} {} {} {} {} {}",
            self.nodes,
            self.calls,
            self.source_kib,
            self.wgsl_kib,
            self.tape_instrs,
            self.base_rss_kib,
            self.peak_rss_kib
        );
        for t in self.times() {
            line.push_str(&format!(" {} {}", t.wall, t.cpu));
        }
        line
    }

    fn from_line(line: &str) -> Option<Row> {
        let v: Vec<f64> = line
            .strip_prefix("row ")?
            .split_whitespace()
            .map(|x| x.parse().ok())
            .collect::<Option<_>>()?;
        if v.len() != 7 + 2 * 6 {
            return None;
        }
        let t = |k: usize| Time {
            wall: v[7 + 2 * k],
            cpu: v[8 + 2 * k],
        };
        Some(Row {
            nodes: v[0] as usize,
            calls: v[1] as usize,
            source_kib: v[2] as usize,
            wgsl_kib: v[3] as usize,
            tape_instrs: v[4] as usize,
            base_rss_kib: v[5] as u64,
            peak_rss_kib: v[6] as u64,
            load: t(0),
            wgsl: t(1),
            tape: t(2),
            naga_parse: t(3),
            naga_validate: t(4),
            naga_write: t(5),
        })
    }
}

/// Measures the scene of `n_prims` primitives (in the child process).
fn measure(n_prims: usize) -> Row {
    let src = common::csg_source_decimals(n_prims, 3, DECIMALS);
    let base_rss_kib = status_kib("VmRSS:").unwrap_or(0);
    // The peak of one load, WGSL and tape build, from a process holding only the source.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let scene = sdfc::load("gen.sdf", &src).expect("loads");
    let shader = sdfc::codegen::compile(&scene, &WGSL).expect("compiles to WGSL");
    let tape = Tape::new(&scene);
    let peak_rss_kib = status_kib("VmHWM:").unwrap_or(0);
    let nodes = scene.field.graph.len();
    let calls = scene
        .field
        .graph
        .nodes()
        .filter(|(_, n)| matches!(n.op, sdfc::ir::Op::Call(..)))
        .count();
    let tape_instrs = tape.program64().instrs().len();
    drop(tape);

    let big = nodes >= 50_000;
    let (runs, total) = if big {
        (5, Duration::from_secs(1))
    } else {
        (10, Duration::from_millis(500))
    };
    let load = best_time(runs, total, || {
        std::hint::black_box(sdfc::load("gen.sdf", &src).expect("loads"));
    });
    let wgsl = best_time(runs, total, || {
        std::hint::black_box(sdfc::codegen::compile(&scene, &WGSL).expect("compiles"));
    });
    let tape = best_time(runs, total, || {
        std::hint::black_box(Tape::new(&scene));
    });
    // naga reading back the WGSL we emitted: parse, validate, write.
    let code = shader.code.as_str();
    let (parse_runs, parse_total) = if big {
        (2, Duration::ZERO)
    } else {
        (runs, total)
    };
    let naga_parse = best_time(parse_runs, parse_total, || {
        std::hint::black_box(naga::front::wgsl::parse_str(code).expect("naga parses our WGSL"));
    });
    let module = naga::front::wgsl::parse_str(code).expect("naga parses our WGSL");
    let validator = || {
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
    };
    let naga_validate = best_time(runs, total, || {
        std::hint::black_box(validator().validate(&module).expect("naga validates it"));
    });
    let info = validator().validate(&module).expect("naga validates it");
    let naga_write = best_time(runs, total, || {
        std::hint::black_box(
            naga::back::wgsl::write_string(&module, &info, naga::back::wgsl::WriterFlags::empty())
                .expect("naga writes it"),
        );
    });
    Row {
        nodes,
        calls,
        source_kib: src.len() / 1024,
        wgsl_kib: shader.bytes / 1024,
        tape_instrs,
        load,
        wgsl,
        tape,
        naga_parse,
        naga_validate,
        naga_write,
        base_rss_kib,
        peak_rss_kib,
    }
}

fn ratio(now: f64, before: Option<f64>) -> String {
    before.map_or("-".to_string(), |b| format!("{:.1}x", now / b))
}

/// The time table, from the CPU or the wall-clock figures.
fn print_times(rows: &[Row], pick: fn(Time) -> f64) {
    println!(
        "{:>7} | {:>9} {:>6} | {:>8} {:>6} | {:>9} {:>6} | {:>8} {:>6} | {:>9} {:>6} | {:>9}",
        "nodes",
        "load ms",
        "ratio",
        "wgsl ms",
        "ratio",
        "to WGSL",
        "ratio",
        "tape ms",
        "ratio",
        "naga ms",
        "ratio",
        "us÷naga"
    );
    let mut prev: Option<[f64; 4]> = None;
    for r in rows {
        let load = pick(r.load);
        let wgsl = pick(r.wgsl);
        let tape = pick(r.tape);
        let naga = pick(r.naga_parse) + pick(r.naga_validate) + pick(r.naga_write);
        let now = [load, wgsl, tape, naga];
        let p = |k: usize| prev.map(|p| p[k]);
        println!(
            "{:>7} | {:>9.2} {:>6} | {:>8.2} {:>6} | {:>9.2} {:>6} | {:>8.2} {:>6} | {:>9.2} {:>6} | {:>8.2}x",
            r.nodes,
            load,
            ratio(load, p(0)),
            wgsl,
            ratio(wgsl, p(1)),
            load + wgsl,
            ratio(load + wgsl, prev.map(|p| p[0] + p[1])),
            tape,
            ratio(tape, p(2)),
            naga,
            ratio(naga, p(3)),
            (load + wgsl) / naga,
        );
        prev = Some(now);
    }
}

/// Criterion's statistics for source to WGSL and the tape build at 1k and 10k nodes (in
/// this process; the tables after them are the child processes' figures).
fn criterion_groups() {
    let mut c = criterion::Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    let mut g = c.benchmark_group("compile");
    for target in &SIZES[..2] {
        let (n_prims, _) = prims_for_nodes(*target);
        let src = common::csg_source_decimals(n_prims, 3, DECIMALS);
        let scene = sdfc::load("csg.sdf", &src).expect("loads");
        let nodes = scene.field.graph.len();
        g.bench_function(criterion::BenchmarkId::new("source to WGSL", nodes), |b| {
            b.iter(|| {
                let scene = sdfc::load("csg.sdf", &src).expect("loads");
                sdfc::codegen::compile(&scene, &WGSL).expect("compiles")
            })
        });
        g.bench_function(criterion::BenchmarkId::new("tape", nodes), |b| {
            b.iter(|| Tape::new(&scene))
        });
    }
    g.finish();
    c.final_summary();
}

/// Load, analysis and lint time of the union of `n` intersections, in this process (one
/// run each at the larger sizes: the analysis takes seconds there).
fn sites_row(n: usize) -> (usize, usize, [Time; 3]) {
    let src = common::intersections_source(n, 7);
    let scene = sdfc::load("sites.sdf", &src).expect("loads");
    let runs = if n > 100 { 1 } else { 3 };
    let load = best_time(runs, Duration::ZERO, || {
        std::hint::black_box(sdfc::load("sites.sdf", &src).expect("loads"));
    });
    let opts = sdfc::analysis::Options::default();
    let analysis = best_time(runs, Duration::ZERO, || {
        std::hint::black_box(sdfc::analysis::analyze(&scene, &opts));
    });
    let config = sdfc::lint::Config::default();
    let lint = best_time(runs, Duration::ZERO, || {
        let a = sdfc::analysis::analyze(&scene, &sdfc::lint::analysis_options(&config));
        std::hint::black_box(sdfc::lint::lint(&scene, &a, &src, &config));
    });
    (scene.field.graph.len(), src.len(), [load, analysis, lint])
}

fn print_sites() {
    println!();
    println!(
        "A 2D union of N small intersections (Theorem 1 sites), thread CPU ms, ratios row to row"
    );
    println!("(N grows 4x a row, so 4 is linear):");
    println!(
        "{:>5} {:>7} {:>8} | {:>9} {:>6} | {:>11} {:>6} | {:>9} {:>6}",
        "N", "nodes", "source", "load ms", "ratio", "analysis ms", "ratio", "lint ms", "ratio"
    );
    let mut prev: Option<[f64; 3]> = None;
    for n in SITES {
        let (nodes, bytes, t) = sites_row(n);
        let now = [t[0].cpu, t[1].cpu, t[2].cpu];
        let p = |k: usize| prev.map(|p| p[k]);
        println!(
            "{:>5} {:>7} {:>6}KB | {:>9.2} {:>6} | {:>11.1} {:>6} | {:>9.1} {:>6}",
            n,
            nodes,
            bytes / 1024,
            now[0],
            ratio(now[0], p(0)),
            now[1],
            ratio(now[1], p(1)),
            now[2],
            ratio(now[2], p(2)),
        );
        prev = Some(now);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--list") {
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--prims") {
        let n_prims = args
            .get(i + 1)
            .and_then(|s| s.parse().ok())
            .expect("--prims takes a count");
        println!("{}", measure(n_prims).to_line());
        return;
    }
    if args.iter().any(|a| a == "--sites") {
        print_sites();
        return;
    }
    if !args.iter().any(|a| a == "--summary") {
        criterion_groups();
    }
    let exe = std::env::current_exe().expect("the bench knows its own path");
    let mut rows: Vec<Row> = Vec::new();
    for target in SIZES {
        let (n_prims, _) = prims_for_nodes(target);
        let out = Command::new(&exe)
            .args(["--prims", &n_prims.to_string()])
            .output()
            .expect("the child process runs");
        let text = String::from_utf8_lossy(&out.stdout);
        match text.lines().find_map(Row::from_line) {
            Some(row) => rows.push(row),
            None => {
                eprintln!(
                    "the scene of {n_prims} primitives failed: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
                std::process::exit(1);
            }
        }
    }

    println!("Sizes (ratios row to row):");
    println!(
        "{:>7} {:>6} | {:>8} {:>6} | {:>8} {:>6} | {:>8} {:>6} | {:>8} {:>6} | {:>9} {:>6}",
        "nodes",
        "ratio",
        "calls",
        "ratio",
        "source",
        "ratio",
        "WGSL",
        "ratio",
        "tape",
        "ratio",
        "peak RSS",
        "ratio"
    );
    let mut prev: Option<&Row> = None;
    for r in &rows {
        let g = |f: fn(&Row) -> f64| ratio(f(r), prev.map(f));
        println!(
            "{:>7} {:>6} | {:>8} {:>6} | {:>6}KB {:>6} | {:>6}KB {:>6} | {:>8} {:>6} | {:>7.1}MB {:>6}",
            r.nodes,
            g(|r| r.nodes as f64),
            r.calls,
            g(|r| r.calls as f64),
            r.source_kib,
            g(|r| r.source_kib as f64),
            r.wgsl_kib,
            g(|r| r.wgsl_kib as f64),
            r.tape_instrs,
            g(|r| r.tape_instrs as f64),
            r.peak_rss_kib as f64 / 1024.0,
            g(|r| r.peak_rss_kib as f64),
        );
        prev = Some(r);
    }
    println!();
    println!(
        "Thread CPU time, best of several runs (ms; ratios row to row; 'to WGSL' is load + wgsl,"
    );
    println!("'naga' is naga parsing, validating and writing the WGSL we emitted):");
    print_times(&rows, |t| t.cpu);
    println!();
    println!("Wall-clock time, best of the same runs:");
    print_times(&rows, |t| t.wall);
    println!();
    println!("naga's parts (CPU ms): parse + validate + write");
    for r in &rows {
        println!(
            "  {:>7} nodes, {:>5} KB of WGSL: {:.2} + {:.2} + {:.2}",
            r.nodes, r.wgsl_kib, r.naga_parse.cpu, r.naga_validate.cpu, r.naga_write.cpu
        );
    }
    println!();
    println!(
        "Peak RSS of one load + WGSL + tape build, in a process holding only the source before:"
    );
    for r in &rows {
        let above = r.peak_rss_kib.saturating_sub(r.base_rss_kib);
        println!(
            "  {:>7} nodes: {:.1} MB, {:.1} MB above the {:.1} MB before loading ({:.2} KB per node)",
            r.nodes,
            r.peak_rss_kib as f64 / 1024.0,
            above as f64 / 1024.0,
            r.base_rss_kib as f64 / 1024.0,
            above as f64 / r.nodes.max(1) as f64
        );
    }
    print_sites();
}
