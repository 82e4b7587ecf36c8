//! `sdfc report FILE`

use std::io::IsTerminal;
use std::path::PathBuf;

use sdfc::diagnostic::ColorChoice;
use sdfc::render::trace::Variant;
use sdfc::report::{
    format_report, plot_file, report_rows, report_with, FigureFormat, Format, ReportOptions,
};
use sdfc::span::SourceMap;

use crate::common;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    Table,
    Markdown,
    Csv,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file (a 3D scene).
    pub file: PathBuf,
    #[arg(long, value_enum, default_value_t = FormatArg::Table)]
    pub format: FormatArg,
    /// Show every column in the table (the default fits 100 columns).
    #[arg(long)]
    pub wide: bool,
    /// Trace each setting's frame until this many milliseconds were spent on it (at least
    /// 3 times); its time is the median.
    #[arg(long = "min-time", value_name = "MS", default_value_t = 100.0)]
    pub min_time_ms: f64,
    /// Also draw error against time per frame, with the Pareto front, into this file
    /// (`.png` or `.svg`).
    #[arg(long, value_name = "OUT.png|OUT.svg")]
    pub plot: Option<PathBuf>,
    /// Width of the frame each setting renders.
    #[arg(long, default_value_t = 96)]
    pub width: usize,
    /// Its height; the width when left out.
    #[arg(long)]
    pub height: Option<usize>,
    /// A precision q (or `Q_INSIDE,Q_OUTSIDE`) you vouch for: enables the certified rows
    /// and the head-on step bound. sdfc does not prove it; outputs say so.
    #[arg(long = "assume-precision", value_name = "Q")]
    pub assume_precision: Option<String>,
    /// Set a parameter: `NAME=V` or `NAME=V1,V2,...` for vectors; repeatable.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    if let Some(plot) = &args.plot {
        if let Err(code) = common::refuse_input_as_output(plot, &[&args.file])
            .and_then(|()| common::require_figure(plot))
        {
            return code;
        }
    }
    if !(args.min_time_ms.is_finite() && args.min_time_ms >= 0.0) {
        eprintln!(
            "error: --min-time {} is not a number of milliseconds >= 0",
            args.min_time_ms
        );
        return common::USAGE;
    }
    let mut files = SourceMap::new();
    let scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    if scene.dim != 3 {
        eprintln!(
            "error: `{}` is a 2D scene; reports trace rays and need a 3D one",
            args.file.display()
        );
        return common::USAGE;
    }
    let params = match common::parse_params(&scene, &args.params) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let precision = match common::parse_precision(args.assume_precision.as_deref()) {
        // Without a precision vouched for, use the one the analysis proves, if any.
        Ok(p) => p.or_else(|| common::proven_precision(&scene)),
        Err(code) => return code,
    };
    let mut opts = ReportOptions {
        width: args.width,
        height: args.height.unwrap_or(args.width),
        precision,
        params,
        min_time_ms: args.min_time_ms,
        ..ReportOptions::default()
    };
    if opts.precision.is_none() {
        // Certified tracing without a q is plain tracing: its rows would copy the plain ones.
        opts.variants.retain(|v| *v != Variant::Certified);
    }
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(report_rows(&opts) as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:40} {percent}% of the settings' frames, {elapsed} elapsed, about {eta} left",
        ) {
            bar.set_style(style);
        }
        bar
    });
    let tick = || {
        if let Some(b) = &bar {
            b.inc(1);
        }
    };
    let result = report_with(&scene, &opts, Some(&tick));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let rep = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return common::USAGE;
        }
    };
    let format = match args.format {
        FormatArg::Table if args.wide => Format::WideTable,
        FormatArg::Table => Format::Table,
        FormatArg::Markdown => Format::Markdown,
        FormatArg::Csv => Format::Csv,
        FormatArg::Json => Format::Json,
    };
    let mut rep = rep;
    let mut warnings = crate::trust::field_warnings(&scene, false);
    warnings.append(&mut rep.warnings);
    rep.warnings = warnings;
    if let Some(w) = rep
        .rows
        .iter()
        .filter(|r| r.step_limit_share > 0.0)
        .max_by(|a, b| a.step_limit_share.total_cmp(&b.step_limit_share))
        .map(|r| {
            format!(
                "rays ran out of steps in {} of {} settings (worst: {:.2}% of pixels at ε = {:e}, {} steps, {} {}): their errors are not the tracer's at convergence; see the out% column (step_limit_share with --wide)",
                rep.rows.iter().filter(|r| r.step_limit_share > 0.0).count(),
                rep.rows.len(),
                100.0 * r.step_limit_share,
                r.epsilon,
                r.max_steps_limit,
                r.variant,
                r.precision
            )
        })
    {
        rep.warnings.push(w);
    }
    print!("{}", format_report(&rep, format));
    if format == Format::Csv || format == Format::Json {
        for w in &rep.warnings {
            eprintln!("warning: {w}");
        }
    }
    if let Some(path) = &args.plot {
        let format = FigureFormat::from_path(path).unwrap_or(FigureFormat::Png);
        let name = args.file.file_name().map_or_else(
            || args.file.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let title = format!(
            "{name}: mean hit-distance error against time ({}x{} frame)",
            rep.width, rep.height
        );
        let bytes = match plot_file(&rep, &title, 900, 520, format) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: {e}");
                return common::FAILED;
            }
        };
        if let Err(code) = common::write_atomic(path, &bytes) {
            return code;
        }
    }
    common::OK
}
