//! The stiff corpus (`tests/data/stiff/`, described in its README): scenes that are hard to
//! trace or hopeless in f32. On each: no NaN or infinity escapes, every ray stops and says
//! why, the f32-against-f64 difference is measured and printed, and where f32 goes badly
//! wrong the report says so.

use sdfc::ir::{FloatWidth, ParamValues};
use sdfc::render::trace::{Stop, TraceOptions, Variant};
use sdfc::render::{render, trace_frame, Frame, RenderOptions, View};
use sdfc::report::{report, ReportOptions};

use crate::support::*;

const SIZE: usize = 24;

fn frame(scene: &sdfc::Scene, float: FloatWidth, params: &ParamValues) -> Frame {
    let opts = RenderOptions {
        width: SIZE,
        height: SIZE,
        float,
        trace: TraceOptions {
            max_steps: 256,
            ..TraceOptions::default()
        },
        params: params.clone(),
        ..RenderOptions::default()
    };
    trace_frame(scene, &opts, None).expect("traces").0
}

fn stops(f: &Frame) -> String {
    f.stop_counts()
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(s, n)| format!("{}:{n}", short(*s)))
        .collect::<Vec<_>>()
        .join(" ")
}

fn short(s: Stop) -> &'static str {
    match s {
        Stop::Converged => "hit",
        Stop::LeftBounds => "out",
        Stop::StepLimit => "lim",
        Stop::Stalled => "stall",
        Stop::NonFinite => "nan",
    }
}

#[test]
fn stiff_corpus() {
    let files = sdf_files(&data_dir().join("stiff"));
    assert!(files.len() >= 12, "the corpus has {} cases", files.len());
    let mut table = format!(
        "{:<22} {:>5} {:>5} {:>6} {:>9} {:>9} {:>7} {:>7}  {:<24} {:<32} {}\n",
        "case",
        "hit64",
        "hit32",
        "differ",
        "mean dt",
        "max dt",
        "steps64",
        "steps32",
        "stops f64",
        "stops f32",
        "report warns"
    );
    for path in &files {
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let scene = load_file(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        // The division-by-zero case is traced at the bad end of its param range too.
        let settings: Vec<ParamValues> = if name == "param_div_zero" {
            vec![ParamValues::new(), vec![(0, [0.0; 4])].into()]
        } else {
            vec![ParamValues::new()]
        };
        for params in settings {
            let f64f = frame(&scene, FloatWidth::F64, &params);
            let f32f = frame(&scene, FloatWidth::F32, &params);
            for h in f64f.rays.iter().chain(&f32f.rays) {
                assert!(
                    h.t.is_finite() && h.value.is_finite() && h.point.iter().all(|x| x.is_finite()),
                    "{name}: {h:?}"
                );
                assert!(h.steps <= 256, "{name}: {h:?}");
                assert_eq!(h.hit, h.stop == Stop::Converged);
            }
            let (mut differ, mut sum, mut max, mut both) = (0, 0.0, 0.0f64, 0);
            for (a, b) in f64f.rays.iter().zip(&f32f.rays) {
                if a.hit != b.hit {
                    differ += 1;
                } else if a.hit {
                    let d = (a.t - b.t).abs();
                    sum += d;
                    max = max.max(d);
                    both += 1;
                }
            }
            let mean = if both > 0 { sum / both as f64 } else { 0.0 };
            assert!(mean.is_finite() && max.is_finite() && mean <= max + 1e-15);
            // The shaded f32 picture is made of finite bytes by construction; check its size
            // and that it rendered at all.
            let opts = RenderOptions {
                width: 12,
                height: 12,
                view: View::Shaded,
                float: FloatWidth::F32,
                params: params.clone(),
                ..RenderOptions::default()
            };
            let img = render(&scene, &opts, None).expect("renders").image;
            assert_eq!(img.rgb().len(), 12 * 12 * 3);
            // Where f32 differs from f64 a lot, the report must warn instead of staying silent.
            let ropts = ReportOptions {
                width: 12,
                height: 12,
                epsilons: vec![1e-3],
                step_limits: vec![256],
                variants: vec![Variant::Plain],
                params: params.clone(),
                ..ReportOptions::default()
            };
            let rep = report(&scene, &ropts).expect("reports");
            let warned = rep.warnings.iter().any(|w| w.contains("f32"));
            let row32 = rep
                .rows
                .iter()
                .find(|r| r.precision == FloatWidth::F32)
                .expect("f32 row");
            let row64 = rep
                .rows
                .iter()
                .find(|r| r.precision == FloatWidth::F64)
                .expect("f64 row");
            let garbage = row32.hit_mismatch > row64.hit_mismatch + 14
                || row32
                    .mean_error
                    .zip(row64.mean_error)
                    .is_some_and(|(a, b)| a > 10.0 * b.max(1e-3));
            assert!(
                !garbage || warned,
                "{name}: f32 is far off and the report is silent: {rep:#?}"
            );
            let mut kinds = Vec::new();
            if warned {
                kinds.push("f32");
            }
            if rep
                .warnings
                .iter()
                .any(|w| w.contains("not small against the scene"))
            {
                kinds.push("ε vs size");
            }
            let warn_kinds = if kinds.is_empty() {
                "-".to_string()
            } else {
                kinds.join(", ")
            };
            let label = if params.is_empty() {
                name.clone()
            } else {
                format!("{name} (s=0)")
            };
            table += &format!(
                "{:<22} {:>5} {:>5} {:>6} {:>9.2e} {:>9.2e} {:>7.1} {:>7.1}  {:<24} {:<32} {}\n",
                label,
                f64f.hits(),
                f32f.hits(),
                differ,
                mean,
                max,
                f64f.mean_steps(),
                f32f.mean_steps(),
                stops(&f64f),
                stops(&f32f),
                warn_kinds
            );
            if name == "far_away" {
                assert!(warned, "f32 at 1e6 must be flagged: {:?}", rep.warnings);
            }
            if !params.is_empty() {
                assert!(f64f.rays.iter().any(|h| h.stop == Stop::NonFinite));
            }
        }
    }
    println!("f32 against f64, plain tracing, ε = 1e-3, 256 steps, {SIZE}x{SIZE}:\n{table}");
}

/// Each stiff case's first line, `// lint: CODES` (or `(none)`), is the exact set of lint
/// codes the linter reports for it.
#[test]
fn the_linter_flags_what_the_corpus_says() {
    let mut failures = Vec::new();
    for path in crate::support::sdf_files(&crate::support::data_dir().join("stiff")) {
        let text = std::fs::read_to_string(&path).expect("read");
        let Some(first) = text.lines().next().and_then(|l| l.strip_prefix("// lint:")) else {
            failures.push(format!("{}: no `// lint:` line", path.display()));
            continue;
        };
        let mut want: Vec<&str> = first
            .split_whitespace()
            .filter(|c| *c != "(none)")
            .collect();
        want.sort_unstable();
        let scene = crate::support::load_file(&path).expect("loads");
        let config = sdfc::lint::Config::default();
        let analysis = sdfc::analysis::analyze(&scene, &sdfc::lint::analysis_options(&config));
        let mut got: Vec<&str> = sdfc::lint::lint(&scene, &analysis, &text, &config)
            .iter()
            .map(|f| f.code.code)
            .collect();
        got.sort_unstable();
        got.dedup();
        if got != want {
            failures.push(format!(
                "{}: expected {want:?}, the linter says {got:?}",
                path.display()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
