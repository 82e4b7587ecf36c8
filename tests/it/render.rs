//! The renderer and the report: golden images, views, the CLI, and the report's rows
//! checked for internal consistency.
//!
//! Golden images are 48x48 f64 renders compared byte for byte with
//! `tests/data/golden/*.png`; `UPDATE_GOLDEN=1 cargo test --test it golden` rewrites them
//! (look at them before committing).

use sdfc::render::image::{decode_png, encode_png, Image};
use sdfc::render::trace::{Precision, TraceOptions};
use sdfc::render::{render, RenderError, RenderOptions, View};
use sdfc::report::{
    format_report, pareto_front, plot, plot_file, report, FigureFormat, Format, ReportOptions,
};

use crate::support::*;

fn golden(name: &str, scene_file: &str, opts: &RenderOptions) {
    let scene = load_file(&examples_dir().join(scene_file)).expect("loads");
    let image = render(&scene, opts, None).expect("renders").image;
    let path = data_dir().join("golden").join(format!("{name}.png"));
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&path, encode_png(&image).expect("encodes")).expect("write golden");
        return;
    }
    let bytes = std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run with UPDATE_GOLDEN=1 to create it",
            path.display()
        )
    });
    let want = decode_png(&bytes).expect("golden decodes");
    if want != image {
        let diff = want
            .rgb()
            .iter()
            .zip(image.rgb())
            .filter(|(a, b)| a != b)
            .count();
        let out = std::env::temp_dir().join(format!("sdfc-golden-{name}.png"));
        let _ = std::fs::write(&out, encode_png(&image).expect("encodes"));
        panic!(
            "{name}: {diff} bytes differ from {}; this render is at {}",
            path.display(),
            out.display()
        );
    }
}

fn small(view: View) -> RenderOptions {
    RenderOptions {
        width: 48,
        height: 48,
        view,
        ..RenderOptions::default()
    }
}

#[test]
fn golden_snowman_shaded() {
    golden("snowman_shaded", "snowman.sdf", &small(View::Shaded));
}

#[test]
fn golden_material_shaded() {
    golden("material_shaded", "material.sdf", &small(View::Shaded));
}

#[test]
fn golden_gallery_steps() {
    golden("gallery_steps", "gallery.sdf", &small(View::Steps));
}

#[test]
fn golden_figure2_distance() {
    golden("figure2_field", "figure2.sdf", &small(View::Shaded));
}

#[test]
fn png_round_trips() {
    let mut img = Image::new(5, 3, [10, 20, 30]);
    img.set(4, 2, [255, 0, 7]);
    img.set(9, 9, [1, 1, 1]);
    let back = decode_png(&encode_png(&img).expect("encodes")).expect("decodes");
    assert_eq!(back, img);
    assert!(decode_png(b"not a png").is_err());
}

#[test]
fn every_view_of_every_example_renders() {
    for path in sdf_files(&examples_dir()) {
        let scene = load_file(&path).expect("loads");
        for view in [View::Shaded, View::Steps, View::Normals, View::Depth] {
            for f32 in [false, true] {
                let opts = RenderOptions {
                    width: 10,
                    height: 8,
                    view,
                    float: sdfc::ir::FloatWidth::f32_if(f32),
                    trace: TraceOptions {
                        max_steps: 64,
                        ..TraceOptions::default()
                    },
                    ..RenderOptions::default()
                };
                match render(&scene, &opts, None) {
                    Ok(r) => {
                        assert_eq!((r.image.width(), r.image.height()), (10, 8));
                        assert_eq!(r.frame.is_some(), scene.dim == 3);
                    }
                    Err(RenderError::ViewNeeds3D { .. }) => {
                        assert!(scene.dim == 2 && view != View::Shaded)
                    }
                    Err(e) => panic!("{}: {e}", path.display()),
                }
            }
        }
    }
    let scene = load_file(&examples_dir().join("sphere.sdf")).expect("loads");
    let bad = RenderOptions {
        width: 0,
        ..RenderOptions::default()
    };
    assert!(matches!(
        render(&scene, &bad, None),
        Err(RenderError::Size { .. })
    ));
}

#[test]
fn the_progress_callback_sees_every_row() {
    let scene = load_file(&examples_dir().join("snowman.sdf")).expect("loads");
    let rows = std::sync::atomic::AtomicUsize::new(0);
    let tick = || {
        rows.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    render(&scene, &small(View::Shaded), Some(&tick)).expect("renders");
    assert_eq!(rows.into_inner(), 48);
}

fn small_report(scene_file: &str, precision: Option<Precision>) -> sdfc::report::Report {
    let scene = load_file(&examples_dir().join(scene_file)).expect("loads");
    let opts = ReportOptions {
        width: 20,
        height: 20,
        precision,
        min_time_ms: 0.0,
        min_repetitions: 2,
        ..ReportOptions::default()
    };
    report(&scene, &opts).expect("reports")
}

#[test]
fn report_rows_are_internally_consistent() {
    let exact = Precision::exact("sd_sphere is exact (rule P0)");
    for (file, q) in [("sphere.sdf", Some(exact)), ("snowman.sdf", None)] {
        let rep = small_report(file, q.clone());
        assert_eq!(rep.rows.len(), 3 * 2 * 3 * 2);
        let n = (rep.width * rep.height) as f64;
        for r in &rep.rows {
            assert!(r.mean_steps <= r.max_steps as f64 + 1e-9, "{r:?}");
            assert!(r.max_steps <= r.max_steps_limit);
            if let (Some(mean), Some(max)) = (r.mean_error, r.max_error) {
                assert!(mean >= 0.0 && mean <= max + 1e-15, "{r:?}");
            }
            for s in [r.step_limit_share, r.stalled_share, r.hit_share] {
                assert!((0.0..=1.0).contains(&s), "{r:?}");
            }
            assert!(r.hit_mismatch as f64 <= n);
            assert!(r.time_ms.is_finite() && r.time_ms >= 0.0);
            let certified = r.variant == "certified" && q.is_some();
            assert_eq!(r.certified_bound, certified.then_some(r.epsilon), "{r:?}");
            assert_eq!(
                r.ran_as == "plain" && r.variant == "certified",
                q.is_none() && r.variant == "certified"
            );
        }
        // Errors shrink as ε shrinks, for every variant, precision and step limit in f64.
        for r in rep
            .rows
            .iter()
            .filter(|r| r.precision == sdfc::ir::FloatWidth::F64)
        {
            let finer = rep.rows.iter().find(|s| {
                s.variant == r.variant
                    && s.precision == r.precision
                    && s.max_steps_limit == r.max_steps_limit
                    && s.epsilon == r.epsilon / 10.0
            });
            if let (Some(s), Some(a), Some(b)) =
                (finer, r.mean_error, finer.and_then(|s| s.mean_error))
            {
                assert!(
                    b <= a,
                    "{file}: ε {} → {}: {a} → {b} ({:?})",
                    r.epsilon,
                    s.epsilon,
                    r.variant
                );
            }
        }
        // The front is sorted by time with strictly falling error.
        let front = pareto_front(&rep.rows);
        assert!(!front.is_empty());
        for pair in front.windows(2) {
            let (a, b) = (&rep.rows[pair[0]], &rep.rows[pair[1]]);
            assert!(a.time_ms <= b.time_ms && b.mean_error < a.mean_error);
        }
        let text = format_report(&rep, Format::Table);
        assert!(
            text.contains("mean_err") && text.contains("reference"),
            "{text}"
        );
        let json: serde_json::Value =
            serde_json::from_str(&format_report(&rep, Format::Json)).expect("valid JSON");
        assert_eq!(json["rows"].as_array().map(Vec::len), Some(rep.rows.len()));
        for key in [
            "mean_steps",
            "max_steps",
            "time_ms",
            "hit_mismatch",
            "mean_error",
            "max_error",
            "certified_bound",
            "step_limit_share",
            "variant",
            "epsilon",
            "max_steps_limit",
            "precision",
        ] {
            assert!(json["rows"][0].get(key).is_some(), "missing {key}");
        }
        let csv = format_report(&rep, Format::Csv);
        assert_eq!(csv.lines().count(), rep.rows.len() + 1);
        let md = format_report(&rep, Format::Markdown);
        assert!(md.starts_with("| variant |"));
        let img = plot(&rep, "a title", 640, 400).expect("plots");
        assert_eq!((img.width(), img.height()), (640, 400));
        // Every setting was traced the number of times asked for, and the text says how.
        assert!(
            rep.rows.iter().all(|r| r.repetitions == 2),
            "{:?}",
            rep.rows
        );
        assert!(text.contains("the median of 2 traces"), "{text}");
        // The default table fits 100 columns; the wide one has every column.
        for line in text.lines() {
            assert!(
                line.chars().count() <= 100,
                "{} columns: {line}",
                line.len()
            );
        }
        let wide = format_report(&rep, Format::WideTable);
        assert!(wide
            .lines()
            .next()
            .is_some_and(|l| l.contains("stalled_share")));
        assert!(wide.lines().next().is_some_and(|l| l.chars().count() > 100));
        // Without a q, the tables leave out the certified rows that copy the plain ones
        // and say why once; CSV and JSON keep them.
        let certified_lines = text
            .lines()
            .filter(|l| l.trim_start().starts_with("certified "))
            .count();
        if q.is_some() {
            assert_eq!(certified_lines, 12, "{text}");
        } else {
            assert_eq!(certified_lines, 0, "{text}");
            assert_eq!(text.matches("copy the plain ones").count(), 1, "{text}");
            assert!(csv.contains("certified,plain"), "{csv}");
        }
        // The SVG names its axes, and its legend every curve and the Pareto front.
        let svg = String::from_utf8(
            plot_file(&rep, "a title", 640, 400, FigureFormat::Svg).expect("svg"),
        )
        .expect("utf-8");
        assert!(svg.starts_with("<svg"), "{svg}");
        for label in [
            "a title",
            "time per frame (ms)",
            "mean |t - t_ref|",
            "plain, f64, 64 steps",
            "over-relaxed, f32, 256 steps",
            "Pareto front",
        ] {
            assert!(svg.contains(label), "no `{label}` in the SVG");
        }
        if q.is_some() {
            assert_eq!(rep.head_on.len(), 3);
            for h in &rep.head_on {
                assert_eq!(h.bound, Some(1), "{h:?}");
                assert!(h.steps <= 1, "{h:?}");
            }
        } else {
            assert!(rep.head_on.is_empty());
            assert!(text.contains("unknown"), "{text}");
        }
    }
}

#[test]
fn render_and_report_from_the_command_line() {
    let dir = std::env::temp_dir().join(format!("sdfc-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let out = dir.join("snow.png");
    let snowman = examples_dir().join("snowman.sdf").display().to_string();
    let (code, _, stderr) = sdfc(&[
        "render",
        &snowman,
        "-o",
        &out.display().to_string(),
        "--width",
        "32",
        "--height",
        "24",
        "--view",
        "steps",
        "--f32",
        "--variant",
        "over-relaxed",
        "--param",
        "time=2",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("steps per pixel"), "{stderr}");
    let img = decode_png(&std::fs::read(&out).expect("written")).expect("a png");
    assert_eq!((img.width(), img.height()), (32, 24));
    // No temporary file is left beside the output.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
    let circle = examples_dir().join("circle.sdf").display().to_string();
    let o = dir.join("c.png").display().to_string();
    assert_eq!(sdfc(&["render", &circle, "-o", &o, "--width", "16"]).0, 0);
    let (code, _, stderr) = sdfc(&["render", &circle, "-o", &o, "--view", "depth"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("needs a 3D scene"), "{stderr}");
    assert_eq!(sdfc(&["render", "/nonexistent.sdf", "-o", &o]).0, 2);
    assert_eq!(
        sdfc(&["render", &snowman, "-o", &o, "--param", "nope=1"]).0,
        2
    );
    assert_eq!(
        sdfc(&["render", &snowman, "-o", &o, "--epsilon", "-1"]).0,
        2
    );
    assert_eq!(
        sdfc(&[
            "render",
            &snowman,
            "-o",
            "/nonexistent-dir/x.png",
            "--width",
            "4"
        ])
        .0,
        2
    );
    // Certified without a precision says it fell back.
    let (code, _, stderr) = sdfc(&[
        "render",
        &snowman,
        "-o",
        &o,
        "--width",
        "8",
        "--variant",
        "certified",
    ]);
    assert_eq!(code, 0);
    assert!(stderr.contains("certifies nothing"), "{stderr}");
    let sphere = examples_dir().join("sphere.sdf").display().to_string();
    let plot_path = dir.join("plot.png");
    let (code, stdout, stderr) = sdfc(&[
        "report",
        &sphere,
        "--format",
        "json",
        "--width",
        "12",
        "--assume-precision",
        "1",
        "--plot",
        &plot_path.display().to_string(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    assert!(json["precision_source"]
        .as_str()
        .is_some_and(|s| s.contains("not proven")));
    assert!(json["rows"].as_array().is_some_and(|r| r.len() == 36));
    assert!(decode_png(&std::fs::read(&plot_path).expect("plot")).is_ok());
    // An SVG plot by its name; other names are refused before any work.
    let svg_path = dir.join("plot.svg");
    let (code, _, stderr) = sdfc(&[
        "report",
        &sphere,
        "--width",
        "8",
        "--min-time",
        "0",
        "--plot",
        &svg_path.display().to_string(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(std::fs::read_to_string(&svg_path)
        .expect("svg")
        .starts_with("<svg"));
    let jpg = dir.join("plot.jpg").display().to_string();
    let (code, _, stderr) = sdfc(&["report", &sphere, "--width", "8", "--plot", &jpg]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("PNG or SVG"), "{stderr}");
    assert!(!dir.join("plot.jpg").exists());
    assert_eq!(sdfc(&["report", &circle]).0, 2);
    // f32 at a million units from the origin is flagged, not rendered silently.
    let far = data_dir().join("stiff/far_away.sdf").display().to_string();
    let (code, _, stderr) = sdfc(&["render", &far, "-o", &o, "--width", "8", "--f32"]);
    assert_eq!(code, 0);
    assert!(stderr.contains("warning: f32 cannot resolve"), "{stderr}");
    let (_, _, stderr) = sdfc(&["render", &far, "-o", &o, "--width", "8"]);
    assert!(!stderr.contains("f32 cannot resolve"), "{stderr}");
    assert_eq!(sdfc(&["report", &sphere, "--assume-precision", "2"]).0, 2);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn k1_skipping_leaves_renders_of_exact_operands_unchanged() {
    use sdfc::render::{render_with, Engine, Tracing};
    let scene = load_file(&examples_dir().join("crowd.sdf")).expect("loads");
    for view in [View::Shaded, View::Steps, View::Normals] {
        for f32 in [false, true] {
            let opts = RenderOptions {
                width: 40,
                height: 32,
                view,
                float: sdfc::ir::FloatWidth::f32_if(f32),
                ..RenderOptions::default()
            };
            let engine = |skip_bounded| Engine {
                tracing: Tracing::Wavefront,
                skip_bounded,
                ..Engine::default()
            };
            let plain = render_with(&scene, &opts, &engine(false), None).expect("renders");
            let skipped = render_with(&scene, &opts, &engine(true), None).expect("renders");
            assert!(
                skipped
                    .notes
                    .iter()
                    .any(|n| n.contains("image is unchanged")),
                "{:?}",
                skipped.notes
            );
            assert_eq!(
                plain.frame, skipped.frame,
                "{view:?} f32={f32}: traces differ"
            );
            assert!(
                plain.image == skipped.image,
                "{view:?} f32={f32}: pixels differ"
            );
        }
    }
}

#[test]
fn render_reports_throughput_and_the_skip_note() {
    let out = std::env::temp_dir().join(format!("sdfc-k1-{}.png", std::process::id()));
    let path = examples_dir().join("crowd.sdf");
    let (code, _, err) = sdfc(&[
        "render",
        path.to_str().expect("utf-8 path"),
        "-o",
        out.to_str().expect("utf-8 path"),
        "--width",
        "16",
        "--skip-bounded",
    ]);
    let _ = std::fs::remove_file(&out);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("MP/s") && err.contains("M steps/s"), "{err}");
    assert!(err.contains("bounding-box skipping (K1)"), "{err}");
}
