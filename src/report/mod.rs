//! What precision and tracing settings cost and buy on one scene, measured.
//!
//! [`report`] renders a small frame (96x96 by default) once per setting of a grid (ε, step
//! limit, variant, f32 or f64) and compares each against a reference frame (the reference
//! variant in f64, ε = 1e-7, many steps): steps per pixel, wall time, pixels whose hit or miss
//! disagrees, hit-distance errors `|t - t_ref|`, the bound the variant certifies, and the share
//! of rays that ran out of steps. For scenes with a known precision q it also traces a
//! head-on ray and sets its step count beside the bound `ceil(ln(d0 / (q ε)) / ln(1/(1-q)))`.
//! Warnings say where f32 cannot deliver what is asked, instead of leaving it to a picture.
//!
//! [`figure`] draws error against time, one curve per variant, precision and step limit,
//! with the Pareto front marked, and the precision map's panels.

pub mod figure;

use std::time::Instant;

use serde::Serialize;

pub use figure::{plot, plot_file, FigureError, FigureFormat};

use crate::ir::{FloatWidth, ParamValues, Scene};
use crate::render::trace::{
    clip_to_box, head_on_step_bound, tracer64, Precision, Ray, Stop, TraceOptions, Variant,
};
use crate::render::{
    camera_for, scale_warnings, trace_frame, Frame, RenderError, RenderOptions, View,
};

/// The grid a report measures.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportOptions {
    pub width: usize,
    pub height: usize,
    pub epsilons: Vec<f64>,
    pub step_limits: Vec<u32>,
    pub variants: Vec<Variant>,
    /// Which widths to run, in order.
    pub floats: Vec<FloatWidth>,
    pub precision: Option<Precision>,
    pub params: ParamValues,
    pub reference_epsilon: f64,
    pub reference_steps: u32,
    /// Each setting's frame is traced again until this many milliseconds have been spent on
    /// it (and at least [`ReportOptions::min_repetitions`] times); `time_ms` is the median.
    pub min_time_ms: f64,
    pub min_repetitions: u32,
}

/// The most times one setting's frame is traced for its timing.
pub const MAX_REPETITIONS: u32 = 1000;

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            width: 96,
            height: 96,
            epsilons: vec![1e-2, 1e-3, 1e-4],
            step_limits: vec![64, 256],
            variants: vec![Variant::Plain, Variant::Certified, Variant::OverRelaxed],
            floats: vec![FloatWidth::F32, FloatWidth::F64],
            precision: None,
            params: ParamValues::new(),
            reference_epsilon: 1e-7,
            reference_steps: 4096,
            min_time_ms: 100.0,
            min_repetitions: 3,
        }
    }
}

/// One setting, measured.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReportRow {
    /// The variant asked for.
    pub variant: &'static str,
    /// The variant that ran (certified runs as plain without a q).
    pub ran_as: &'static str,
    /// f32 or f64 (written `"f32"` or `"f64"`).
    pub precision: FloatWidth,
    pub epsilon: f64,
    pub max_steps_limit: u32,
    pub mean_steps: f64,
    pub max_steps: u32,
    /// The median wall time of one frame over `repetitions` traces.
    pub time_ms: f64,
    /// How many times the frame was traced for `time_ms`.
    pub repetitions: u32,
    /// Pixels whose hit or miss differs from the reference.
    pub hit_mismatch: usize,
    /// Mean and max of `|t - t_ref|` over pixels both hit; `None` when there are none.
    pub mean_error: Option<f64>,
    pub max_error: Option<f64>,
    /// The distance to the surface every hit is certified to be within: ε for the certified
    /// variant with a known q, else `None`.
    pub certified_bound: Option<f64>,
    pub step_limit_share: f64,
    pub stalled_share: f64,
    pub hit_share: f64,
}

/// A head-on ray: measured steps against the bound for precision q.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HeadOn {
    pub epsilon: f64,
    pub q: f64,
    /// The field's magnitude where the ray starts (inside the bounds box).
    pub d0: f64,
    pub steps: u32,
    pub bound: Option<u32>,
    pub stop: &'static str,
}

/// The reference frame's summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReferenceInfo {
    pub epsilon: f64,
    pub max_steps_limit: u32,
    pub hits: usize,
    pub step_limit_share: f64,
    pub time_ms: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub width: usize,
    pub height: usize,
    /// How `time_ms` was measured: each setting traced until `min_time_ms` were spent on
    /// it, at least `min_repetitions` times (at most [`MAX_REPETITIONS`]).
    pub min_time_ms: f64,
    pub min_repetitions: u32,
    /// Where the precision q came from, if one was given.
    pub precision_source: Option<String>,
    pub q_inside: Option<f64>,
    pub q_outside: Option<f64>,
    pub reference: ReferenceInfo,
    pub rows: Vec<ReportRow>,
    pub head_on: Vec<HeadOn>,
    /// Where a setting cannot deliver what it is asked (f32 most of all).
    pub warnings: Vec<String>,
    /// What the tracer decided (fallbacks, what certificates rest on), deduplicated.
    pub notes: Vec<String>,
}

/// Measures the grid on a 3D scene.
pub fn report(scene: &Scene, opts: &ReportOptions) -> Result<Report, RenderError> {
    report_with(scene, opts, None)
}

/// How many frame rows [`report_with`] traces (the reference and every setting), the
/// number of times it calls its `progress`.
pub fn report_rows(opts: &ReportOptions) -> usize {
    let settings =
        opts.floats.len() * opts.variants.len() * opts.epsilons.len() * opts.step_limits.len();
    (1 + settings) * opts.height
}

/// [`report`], calling `progress` once per traced frame row.
pub fn report_with(
    scene: &Scene,
    opts: &ReportOptions,
    progress: Option<&(dyn Fn() + Sync)>,
) -> Result<Report, RenderError> {
    let base = RenderOptions {
        width: opts.width,
        height: opts.height,
        view: View::Shaded,
        float: FloatWidth::F64,
        trace: TraceOptions {
            variant: Variant::Reference,
            epsilon: opts.reference_epsilon,
            max_steps: opts.reference_steps,
            precision: opts.precision.clone(),
            ..TraceOptions::default()
        },
        params: opts.params.clone(),
    };
    let start = Instant::now();
    let (reference, _) = trace_frame(scene, &base, progress)?;
    let ref_ms = start.elapsed().as_secs_f64() * 1e3;
    let n = reference.rays.len().max(1) as f64;
    let ref_info = ReferenceInfo {
        epsilon: opts.reference_epsilon,
        max_steps_limit: opts.reference_steps,
        hits: reference.hits(),
        step_limit_share: share(&reference, Stop::StepLimit),
        time_ms: ref_ms,
    };
    let mut rows = Vec::new();
    let mut notes: Vec<String> = Vec::new();
    let mut warnings = Vec::new();
    if ref_info.step_limit_share > 0.0 {
        warnings.push(format!(
            "the reference ran out of steps on {:.1}% of pixels; errors there are not measured",
            100.0 * ref_info.step_limit_share
        ));
    }
    for &float in &opts.floats {
        for &variant in &opts.variants {
            for &eps in &opts.epsilons {
                for &limit in &opts.step_limits {
                    let mut ro = base.clone();
                    ro.float = float;
                    ro.trace.variant = variant;
                    ro.trace.epsilon = eps;
                    ro.trace.max_steps = limit;
                    let start = Instant::now();
                    let (frame, row_notes) = trace_frame(scene, &ro, progress)?;
                    let mut times = vec![start.elapsed().as_secs_f64() * 1e3];
                    let mut spent = times[0];
                    while (spent < opts.min_time_ms || (times.len() as u32) < opts.min_repetitions)
                        && (times.len() as u32) < MAX_REPETITIONS
                    {
                        let start = Instant::now();
                        trace_frame(scene, &ro, None)?;
                        let ms = start.elapsed().as_secs_f64() * 1e3;
                        times.push(ms);
                        spent += ms;
                    }
                    let repetitions = times.len() as u32;
                    let ms = median(&mut times);
                    for note in row_notes {
                        let note = generic_note(&note);
                        if !notes.contains(&note) {
                            notes.push(note);
                        }
                    }
                    let ran = if variant == Variant::Certified && opts.precision.is_none() {
                        Variant::Plain
                    } else {
                        variant
                    };
                    let (mismatch, mean_e, max_e) = compare(&frame, &reference);
                    rows.push(ReportRow {
                        variant: variant.name(),
                        ran_as: ran.name(),
                        precision: float,
                        epsilon: eps,
                        max_steps_limit: limit,
                        mean_steps: frame.mean_steps(),
                        max_steps: frame.max_steps(),
                        time_ms: ms,
                        repetitions,
                        hit_mismatch: mismatch,
                        mean_error: mean_e,
                        max_error: max_e,
                        certified_bound: (ran == Variant::Certified).then_some(eps),
                        step_limit_share: share(&frame, Stop::StepLimit),
                        stalled_share: share(&frame, Stop::Stalled),
                        hit_share: frame.hits() as f64 / n,
                    });
                }
            }
        }
    }
    if let Some(&eps) = opts.epsilons.iter().max_by(|a, b| a.total_cmp(b)) {
        warnings.extend(
            scale_warnings(scene, eps, FloatWidth::F64)
                .into_iter()
                .filter(|w| !w.starts_with("f32")),
        );
    }
    warnings.extend(f32_warnings(scene, opts, &rows, n));
    let head_on = match &opts.precision {
        Some(p) => head_on(scene, opts, p),
        None => Vec::new(),
    };
    Ok(Report {
        width: opts.width,
        height: opts.height,
        min_time_ms: opts.min_time_ms,
        min_repetitions: opts.min_repetitions,
        precision_source: opts.precision.as_ref().map(|p| p.source.clone()),
        q_inside: opts.precision.as_ref().map(|p| p.inside),
        q_outside: opts.precision.as_ref().map(|p| p.outside),
        reference: ref_info,
        rows,
        head_on,
        warnings,
        notes,
    })
}

/// The median of `xs` (0 for none); sorts them.
fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    match xs.len() {
        0 => 0.0,
        n if n % 2 == 1 => xs[n / 2],
        n => 0.5 * (xs[n / 2 - 1] + xs[n / 2]),
    }
}

/// A tracer note with its ε taken out, so one note stands for all rows.
fn generic_note(note: &str) -> String {
    match note.find("within ε = ") {
        Some(i) => {
            let rest = &note[i + "within ε = ".len()..];
            let tail = rest.find(' ').map(|j| &rest[j..]).unwrap_or("");
            format!("{}within ε{}", &note[..i], tail)
        }
        None => note.to_string(),
    }
}

fn share(frame: &Frame, stop: Stop) -> f64 {
    let n = frame.rays.len().max(1) as f64;
    frame.rays.iter().filter(|r| r.stop == stop).count() as f64 / n
}

/// Hit/miss disagreements and the mean and max `|t - t_ref|` over pixels both hit.
/// Pixels where the reference ran out of steps are left out.
fn compare(frame: &Frame, reference: &Frame) -> (usize, Option<f64>, Option<f64>) {
    let (mut mismatch, mut sum, mut max, mut count) = (0, 0.0, 0.0f64, 0usize);
    for (a, r) in frame.rays.iter().zip(&reference.rays) {
        if r.stop == Stop::StepLimit {
            continue;
        }
        if a.hit != r.hit {
            mismatch += 1;
        } else if a.hit {
            let e = (a.t - r.t).abs();
            sum += e;
            max = max.max(e);
            count += 1;
        }
    }
    if count == 0 {
        (mismatch, None, None)
    } else {
        (mismatch, Some(sum / count as f64), Some(max))
    }
}

/// Where f32 cannot deliver: coordinates so large that f32 numbers are farther apart than ε,
/// and f32 rows that disagree with the reference much more than their f64 twins.
fn f32_warnings(scene: &Scene, opts: &ReportOptions, rows: &[ReportRow], n: f64) -> Vec<String> {
    let mut out = Vec::new();
    if !opts.floats.contains(&FloatWidth::F32) {
        return out;
    }
    for &eps in &opts.epsilons {
        out.extend(
            scale_warnings(scene, eps, FloatWidth::F32)
                .into_iter()
                .filter(|w| w.starts_with("f32")),
        );
    }
    let mut bad = Vec::new();
    for r in rows.iter().filter(|r| r.precision == FloatWidth::F32) {
        let Some(twin) = rows.iter().find(|t| {
            t.precision == FloatWidth::F64
                && t.variant == r.variant
                && t.epsilon == r.epsilon
                && t.max_steps_limit == r.max_steps_limit
        }) else {
            continue;
        };
        let slack = (0.01 * n).max(2.0);
        let mismatch = r.hit_mismatch as f64 > twin.hit_mismatch as f64 + slack;
        let err = match (r.mean_error, twin.mean_error) {
            (Some(a), Some(b)) => a > 10.0 * b.max(r.epsilon),
            _ => false,
        };
        let stalled = r.stalled_share > twin.stalled_share + 0.01;
        if mismatch || err || stalled {
            bad.push((r, mismatch, err, stalled));
        }
    }
    if let Some((worst, ..)) = bad.iter().max_by_key(|b| b.0.hit_mismatch) {
        let mut why = Vec::new();
        if bad.iter().any(|b| b.1) {
            why.push("hit/miss disagreements");
        }
        if bad.iter().any(|b| b.2) {
            why.push("hit-distance errors far above ε");
        }
        if bad.iter().any(|b| b.3) {
            why.push("stalled rays");
        }
        out.push(format!(
            "f32 is unreliable on this scene: {} of {} f32 settings show {} beyond their f64 \
             twins (worst: {} ε = {:e}, {} steps: {} pixels disagree with the reference)",
            bad.len(),
            rows.iter()
                .filter(|r| r.precision == FloatWidth::F32)
                .count(),
            why.join(", "),
            worst.variant,
            worst.epsilon,
            worst.max_steps_limit,
            worst.hit_mismatch
        ));
    }
    out
}

/// A ray from the camera straight at the nearest surface point (down the gradient), traced
/// certified in f64 at each ε, beside the bound for q.
fn head_on(scene: &Scene, opts: &ReportOptions, prec: &Precision) -> Vec<HeadOn> {
    let cam = camera_for(scene);
    let limit = opts
        .step_limits
        .iter()
        .copied()
        .max()
        .unwrap_or(256)
        .max(1024);
    let mut out = Vec::new();
    for &eps in &opts.epsilons {
        let topts = TraceOptions {
            variant: Variant::Certified,
            epsilon: eps,
            max_steps: limit,
            t_max: 1e30,
            precision: Some(prec.clone()),
            ..TraceOptions::default()
        };
        let mut tr = tracer64(scene, &topts);
        for (i, v) in &opts.params {
            crate::render::trace::FieldEval::set_param(tr.eval_mut(), i, v);
        }
        let f0 = tr.field_at(cam.eye);
        let Some(g) = tr.normal_central(cam.eye) else {
            continue;
        };
        let s = if f0 < 0.0 { 1.0 } else { -1.0 };
        let ray = Ray {
            origin: cam.eye,
            dir: g.map(|x| s * x),
        };
        let t0 = match scene.bounds {
            Some(b) => match clip_to_box(&ray, &b, scene.dim) {
                Some((lo, hi)) if hi >= 0.0 => lo.max(0.0),
                _ => continue,
            },
            None => 0.0,
        };
        let start: [f64; 3] = std::array::from_fn(|i| ray.origin[i] + t0 * ray.dir[i]);
        let d0 = tr.field_at(start);
        let q = if d0 < 0.0 { prec.inside } else { prec.outside };
        let hit = tr.trace(&ray);
        out.push(HeadOn {
            epsilon: eps,
            q,
            d0: d0.abs(),
            steps: hit.steps,
            bound: head_on_step_bound(d0, q, eps),
            stop: hit.stop.name(),
        });
    }
    out
}

/// The output formats of [`format_report`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// The columns that matter most, fitting [`TABLE_WIDTH`] columns.
    Table,
    /// Every column.
    WideTable,
    Markdown,
    Csv,
    Json,
}

/// The width the default table and its notes fit.
pub const TABLE_WIDTH: usize = 100;

const COLUMNS: [&str; 16] = [
    "variant",
    "ran_as",
    "precision",
    "epsilon",
    "max_steps_limit",
    "mean_steps",
    "max_steps",
    "time_ms",
    "repetitions",
    "hit_mismatch",
    "mean_error",
    "max_error",
    "certified_bound",
    "step_limit_share",
    "stalled_share",
    "hit_share",
];

fn cells(r: &ReportRow) -> Vec<String> {
    let opt = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2e}"));
    vec![
        r.variant.to_string(),
        r.ran_as.to_string(),
        r.precision.to_string(),
        format!("{:e}", r.epsilon),
        r.max_steps_limit.to_string(),
        format!("{:.2}", r.mean_steps),
        r.max_steps.to_string(),
        format!("{:.3}", r.time_ms),
        r.repetitions.to_string(),
        r.hit_mismatch.to_string(),
        opt(r.mean_error),
        opt(r.max_error),
        opt(r.certified_bound),
        format!("{:.3}", r.step_limit_share),
        format!("{:.3}", r.stalled_share),
        format!("{:.3}", r.hit_share),
    ]
}

/// A row that only copies another: certified tracing without a q runs as plain.
fn is_copy(r: &ReportRow) -> bool {
    r.ran_as != r.variant
}

type Cell = fn(&ReportRow) -> String;

/// The default table's columns: a short heading, the cell, and whether the column shows
/// (a column that is empty for every row is left out).
fn narrow_columns(rows: &[&ReportRow]) -> Vec<(&'static str, Cell)> {
    let mut cols: Vec<(&'static str, Cell)> = vec![
        ("variant", |r| r.variant.to_string()),
        ("prec", |r| r.precision.to_string()),
        ("eps", |r| format!("{:e}", r.epsilon)),
        ("limit", |r| r.max_steps_limit.to_string()),
        ("steps", |r| format!("{:.1}", r.mean_steps)),
        ("ms", |r| format!("{:.3}", r.time_ms)),
        ("miss", |r| r.hit_mismatch.to_string()),
        ("mean_err", |r| {
            r.mean_error.map_or("-".into(), |v| format!("{v:.1e}"))
        }),
        ("max_err", |r| {
            r.max_error.map_or("-".into(), |v| format!("{v:.1e}"))
        }),
    ];
    if rows.iter().any(|r| r.certified_bound.is_some()) {
        cols.push(("bound", |r| {
            r.certified_bound.map_or("-".into(), |v| format!("{v:.0e}"))
        }));
    }
    cols.push(("out%", |r| format!("{:.1}", 100.0 * r.step_limit_share)));
    if rows.iter().any(|r| r.stalled_share > 0.0) {
        cols.push(("stall%", |r| format!("{:.1}", 100.0 * r.stalled_share)));
    }
    cols
}

/// Cells right-aligned in columns two spaces apart.
fn aligned(header: &[String], rows: &[Vec<String>]) -> String {
    let widths: Vec<usize> = (0..header.len())
        .map(|i| {
            rows.iter()
                .map(|r| r[i].chars().count())
                .chain([header[i].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |c: &[String]| {
        c.iter()
            .zip(&widths)
            .map(|(x, w)| format!("{x:>w$}"))
            .collect::<Vec<_>>()
            .join("  ")
            .trim_end()
            .to_string()
            + "\n"
    };
    let mut s = line(header);
    for r in rows {
        s += &line(r);
    }
    s
}

/// `text` broken at spaces into lines of at most `width` characters (a longer word stands
/// alone), later lines indented by `indent` spaces.
fn wrap(text: &str, width: usize, indent: usize) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let len = line.chars().count();
        if len > 0 && len + 1 + word.chars().count() > width {
            out += line.trim_end();
            out.push('\n');
            line = " ".repeat(indent);
        } else if len > 0 && !line.trim().is_empty() {
            line.push(' ');
        }
        line += word;
    }
    out += line.trim_end();
    out.push('\n');
    out
}

/// The report as text in one of the formats. The tables and markdown leave out the rows
/// that only copy others (certified without a q) and say so once; CSV and JSON keep every
/// row.
pub fn format_report(report: &Report, format: Format) -> String {
    let shown: Vec<&ReportRow> = report.rows.iter().filter(|r| !is_copy(r)).collect();
    match format {
        Format::Json => serde_json::to_string_pretty(report).unwrap_or_else(|_| "{}".into()) + "\n",
        Format::Csv => {
            let mut s = COLUMNS.join(",") + "\n";
            for r in &report.rows {
                let mut c = cells(r);
                c[3] = format!("{:e}", r.epsilon);
                c[7] = format!("{}", r.time_ms);
                for (i, v) in [
                    (10, r.mean_error),
                    (11, r.max_error),
                    (12, r.certified_bound),
                ] {
                    c[i] = v.map_or(String::new(), |v| format!("{v:e}"));
                }
                s += &c.join(",");
                s.push('\n');
            }
            s
        }
        Format::Markdown => {
            let mut s = format!("| {} |\n|", COLUMNS.join(" | "));
            s += &"---|".repeat(COLUMNS.len());
            s.push('\n');
            for r in &shown {
                s += &format!("| {} |\n", cells(r).join(" | "));
            }
            s += &footer(report, "- ", None);
            s
        }
        Format::WideTable => {
            let header: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
            let rows: Vec<Vec<String>> = shown.iter().map(|r| cells(r)).collect();
            aligned(&header, &rows) + &footer(report, "", None)
        }
        Format::Table => {
            let cols = narrow_columns(&shown);
            let header: Vec<String> = cols.iter().map(|c| c.0.to_string()).collect();
            let rows: Vec<Vec<String>> = shown
                .iter()
                .map(|r| cols.iter().map(|c| (c.1)(r)).collect())
                .collect();
            let mut s = aligned(&header, &rows);
            let mut legend = "columns: prec f32 or f64; eps the ε asked for; limit the step \
                              limit; steps mean steps per pixel; ms median time per frame; miss \
                              pixels whose hit or miss differs from the reference; mean_err, \
                              max_err |t - t_ref| over pixels both hit;"
                .to_string();
            if cols.iter().any(|c| c.0 == "bound") {
                legend += " bound the distance every hit is certified within;";
            }
            legend += " out% rays out of steps;";
            if cols.iter().any(|c| c.0 == "stall%") {
                legend += " stall% rays that stalled;";
            }
            legend += " --wide shows every column";
            s += "\n";
            s += &wrap(&legend, TABLE_WIDTH, 2);
            s += &footer(report, "", Some(TABLE_WIDTH));
            s
        }
    }
}

fn footer(report: &Report, bullet: &str, width: Option<usize>) -> String {
    let mut s = format!(
        "{bullet}{}x{} pixels; reference: f64, ε = {:e}, up to {} steps, bisection refined: \
         {} hits, {:.1} ms (traced once)\n",
        report.width,
        report.height,
        report.reference.epsilon,
        report.reference.max_steps_limit,
        report.reference.hits,
        report.reference.time_ms
    );
    if let (Some(lo), Some(hi)) = (
        report.rows.iter().map(|r| r.repetitions).min(),
        report.rows.iter().map(|r| r.repetitions).max(),
    ) {
        let times = if lo == hi {
            format!("{lo}")
        } else {
            format!("{lo} to {hi}")
        };
        s += &format!(
            "{bullet}time_ms: the median of {times} traces of each setting's {}x{} frame (traced \
             until {} ms were spent on it, at least {} times, at most {MAX_REPETITIONS})\n",
            report.width, report.height, report.min_time_ms, report.min_repetitions
        );
    }
    match &report.precision_source {
        Some(src) => {
            s += &format!(
                "{bullet}precision q = {} inside, {} outside ({src})\n",
                report.q_inside.unwrap_or(0.0),
                report.q_outside.unwrap_or(0.0)
            );
        }
        None if report.rows.iter().any(is_copy) => {
            s += &format!(
                "{bullet}precision q: unknown, so the certified rows are left out here: without \
                 a q certified tracing runs as plain and its rows copy the plain ones (they stay \
                 in CSV and JSON, with ran_as = plain; --assume-precision Q certifies)\n"
            )
        }
        None => {
            s += &format!(
                "{bullet}precision q: unknown, so no certified rows (certified tracing needs a q: --assume-precision)\n"
            )
        }
    }
    for h in &report.head_on {
        s += &format!(
            "{bullet}head-on ray, ε = {:e}: {} steps from d0 = {:.4} ({}); bound for q = {}: {}\n",
            h.epsilon,
            h.steps,
            h.d0,
            h.stop,
            h.q,
            h.bound.map_or("-".to_string(), |b| b.to_string())
        );
    }
    for w in &report.warnings {
        s += &format!("{bullet}warning: {w}\n");
    }
    for n in &report.notes {
        s += &format!("{bullet}note: {n}\n");
    }
    let s = match width {
        Some(w) => s
            .lines()
            .map(|l| wrap(l, w, 2))
            .collect::<Vec<_>>()
            .concat(),
        None => s,
    };
    format!("\n{s}")
}

/// The rows on the Pareto front of (time, mean error): no other row is both faster and
/// more accurate. Rows without an error are left out. Indices into `rows`, by time.
pub fn pareto_front(rows: &[ReportRow]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..rows.len())
        .filter(|&i| rows[i].mean_error.is_some())
        .collect();
    idx.sort_by(|&a, &b| {
        rows[a]
            .time_ms
            .total_cmp(&rows[b].time_ms)
            .then(err(&rows[a]).total_cmp(&err(&rows[b])))
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in idx {
        if err(&rows[i]) < best {
            best = err(&rows[i]);
            front.push(i);
        }
    }
    front
}

fn err(r: &ReportRow) -> f64 {
    r.mean_error.unwrap_or(f64::INFINITY)
}
