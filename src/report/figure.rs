//! Figures drawn with the plotting library: the report's error-against-time plot and the
//! precision map's three panels, as PNG (the library's bitmap backend into
//! [`encode_png`]) or SVG. Text uses the font shipped in `assets/fonts`, so a figure looks
//! the same on every machine and needs none of the system's fonts.
//!
//! The CPU renders (`sdfc render`) are not drawn here: they are pixels of the tracer.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{pareto_front, Report, ReportRow};
use crate::analysis::PrecisionMap;
use crate::render::image::{encode_png, Image, ImageError};

/// The sans-serif face every figure's text is set in.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// The file formats a figure is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FigureFormat {
    Png,
    Svg,
}

impl FigureFormat {
    /// The format a path's extension names (`.png`, `.svg`, any case); PNG without one.
    pub fn from_path(path: &Path) -> Option<FigureFormat> {
        match path.extension().and_then(|e| e.to_str()) {
            None => Some(FigureFormat::Png),
            Some(e) if e.eq_ignore_ascii_case("png") => Some(FigureFormat::Png),
            Some(e) if e.eq_ignore_ascii_case("svg") => Some(FigureFormat::Svg),
            Some(_) => None,
        }
    }
}

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("the figure's font could not be loaded")]
    Font,
    #[error("drawing the figure failed: {0}")]
    Draw(String),
    #[error(transparent)]
    Image(#[from] ImageError),
}

fn font_ready() -> Result<(), FigureError> {
    static READY: OnceLock<bool> = OnceLock::new();
    let ok = *READY
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(FigureError::Font)
    }
}

fn draw_err<E: std::fmt::Display>(e: E) -> FigureError {
    FigureError::Draw(e.to_string())
}

/// Runs `draw` on a bitmap of `width` x `height` pixels.
fn on_bitmap(
    width: u32,
    height: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<(), FigureError>,
) -> Result<Image, FigureError> {
    font_ready()?;
    let (w, h) = (width.max(1), height.max(1));
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    Image::from_rgb(w as usize, h as usize, buf)
        .ok_or_else(|| FigureError::Draw("the bitmap has the wrong size".into()))
}

/// Runs `draw` on an SVG canvas of `width` x `height` units.
fn on_svg(
    width: u32,
    height: u32,
    draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), FigureError>,
) -> Result<String, FigureError> {
    font_ready()?;
    let mut out = String::new();
    {
        let root =
            SVGBackend::with_string(&mut out, (width.max(1), height.max(1))).into_drawing_area();
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

const VARIANT_COLOURS: [(&str, RGBColor); 4] = [
    ("plain", RGBColor(50, 100, 210)),
    ("certified", RGBColor(30, 150, 70)),
    ("over-relaxed", RGBColor(225, 120, 20)),
    ("reference", RGBColor(140, 50, 160)),
];

/// Errors below this are drawn at it (the plot's axis is logarithmic).
const ERROR_FLOOR: f64 = 1e-12;

fn plot_error(r: &ReportRow) -> Option<f64> {
    r.mean_error
        .filter(|e| e.is_finite())
        .map(|e| e.max(ERROR_FLOOR))
}

/// One curve of the plot: the settings of one variant, precision and step limit, joined
/// from the coarsest ε to the finest.
struct Curve {
    label: String,
    colour: RGBColor,
    filled: bool,
    square: bool,
    points: Vec<(f64, f64)>,
}

fn curves(report: &Report) -> Vec<Curve> {
    let mut limits: Vec<u32> = report.rows.iter().map(|r| r.max_steps_limit).collect();
    limits.sort_unstable();
    limits.dedup();
    let mut out = Vec::new();
    for (name, colour) in VARIANT_COLOURS {
        for prec in ["f64", "f32"] {
            for (k, &limit) in limits.iter().enumerate() {
                let mut rows: Vec<&ReportRow> = report
                    .rows
                    .iter()
                    .filter(|r| r.variant == name && r.precision.name() == prec)
                    .filter(|r| r.max_steps_limit == limit && plot_error(r).is_some())
                    .collect();
                if rows.is_empty() {
                    continue;
                }
                rows.sort_by(|a, b| b.epsilon.total_cmp(&a.epsilon));
                let ran = if rows.iter().any(|r| r.ran_as != r.variant) {
                    format!(" (ran as {})", rows[0].ran_as)
                } else {
                    String::new()
                };
                out.push(Curve {
                    label: format!("{name}{ran}, {prec}, {limit} steps"),
                    colour,
                    filled: prec == "f64",
                    square: k % 2 == 1,
                    points: rows
                        .iter()
                        .filter_map(|r| Some((r.time_ms, plot_error(r)?)))
                        .collect(),
                });
            }
        }
    }
    out
}

/// A marker at pixel offset `at` from a legend entry's anchor.
fn marker<DB: DrawingBackend>(c: &Curve, at: (i32, i32)) -> DynElement<'static, DB, (i32, i32)> {
    let style = if c.filled {
        c.colour.filled()
    } else {
        c.colour.stroke_width(2)
    };
    if c.square {
        Rectangle::new([(at.0 - 4, at.1 - 4), (at.0 + 4, at.1 + 4)], style).into_dyn()
    } else {
        Circle::new(at, 4, style).into_dyn()
    }
}

fn draw_plot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &Report,
    title: &str,
) -> Result<(), FigureError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(draw_err)?;
    let curves = curves(report);
    let tmax = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .fold(0.0f64, f64::max)
        .max(1e-3)
        * 1.08;
    let (elo, ehi) = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
            (a.min(e), b.max(e))
        });
    let (lo, hi) = if elo.is_finite() {
        (
            10f64.powf(elo.log10().floor() - 0.15),
            10f64.powf(ehi.log10().ceil().max(elo.log10().floor() + 1.0) + 0.05),
        )
    } else {
        (1e-6, 1.0)
    };
    let (w, h) = root.dim_in_pixel();
    let (main, side) = root.split_horizontally(w.saturating_sub(LEGEND_WIDTH));
    let (main, foot) = main.split_vertically(h.saturating_sub(24));
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (FAMILY, 17))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..tmax, (lo..hi).log_scale())
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("time per frame (ms)")
        .y_desc("mean |t - t_ref| over pixels both hit")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style((FAMILY, 12))
        .axis_desc_style((FAMILY, 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_err)?;
    let line_style = |c: &Curve| {
        if c.filled {
            c.colour.stroke_width(2)
        } else {
            c.colour.mix(0.55).stroke_width(1)
        }
    };
    for c in &curves {
        chart
            .draw_series(LineSeries::new(c.points.iter().copied(), line_style(c)))
            .map_err(draw_err)?;
        chart
            .draw_series(
                c.points
                    .iter()
                    .map(|&p| EmptyElement::at(p) + marker::<DB>(c, (0, 0))),
            )
            .map_err(draw_err)?;
    }
    // The Pareto front: a staircase through the settings no other beats on both axes.
    let front: Vec<(f64, f64)> = pareto_front(&report.rows)
        .into_iter()
        .filter_map(|i| Some((report.rows[i].time_ms, plot_error(&report.rows[i])?)))
        .collect();
    if !front.is_empty() {
        let mut stairs = Vec::new();
        for (k, &(t, e)) in front.iter().enumerate() {
            if k > 0 {
                stairs.push((t, front[k - 1].1));
            }
            stairs.push((t, e));
        }
        chart
            .draw_series(LineSeries::new(stairs, BLACK.stroke_width(1)))
            .map_err(draw_err)?;
        chart
            .draw_series(
                front
                    .iter()
                    .map(|&p| Cross::new(p, 6, BLACK.stroke_width(2))),
            )
            .map_err(draw_err)?;
    }
    // The legend, beside the plot so it hides no point.
    let text = (FAMILY, 12).into_font();
    let mut y = 44;
    side.draw(&Text::new("legend", (4, y - 22), (FAMILY, 13).into_font()))
        .map_err(draw_err)?;
    for c in &curves {
        side.draw(&PathElement::new(vec![(4, y), (28, y)], line_style(c)))
            .map_err(draw_err)?;
        side.draw(&(EmptyElement::at((16, y)) + marker::<DB>(c, (0, 0))))
            .map_err(draw_err)?;
        side.draw(&Text::new(c.label.clone(), (36, y - 6), text.clone()))
            .map_err(draw_err)?;
        y += 18;
    }
    if !front.is_empty() {
        y += 6;
        side.draw(&PathElement::new(vec![(4, y), (28, y)], BLACK))
            .map_err(draw_err)?;
        side.draw(&Cross::new((16, y), 5, BLACK.stroke_width(2)))
            .map_err(draw_err)?;
        side.draw(&Text::new(
            "Pareto front: no other",
            (36, y - 6),
            text.clone(),
        ))
        .map_err(draw_err)?;
        side.draw(&Text::new(
            "setting is faster and",
            (36, y + 8),
            text.clone(),
        ))
        .map_err(draw_err)?;
        side.draw(&Text::new("more accurate", (36, y + 22), text.clone()))
            .map_err(draw_err)?;
        y += 40;
    }
    for (k, l) in [
        "filled: f64, hollow: f32",
        "circles, squares: the step limits",
        "each curve joins its settings",
        "from the largest ε to the smallest",
    ]
    .iter()
    .enumerate()
    {
        side.draw(&Text::new(
            *l,
            (4, y + 8 + 15 * k as i32),
            (FAMILY, 11).into_font().color(&RGBColor(90, 90, 90)),
        ))
        .map_err(draw_err)?;
    }
    let reps = match (
        report.rows.iter().map(|r| r.repetitions).min(),
        report.rows.iter().map(|r| r.repetitions).max(),
    ) {
        (Some(a), Some(b)) if a != b => format!("{a} to {b}"),
        (Some(a), _) => a.to_string(),
        _ => "no".to_string(),
    };
    foot.draw(&Text::new(
        format!(
            "time: the median of {reps} traces of each setting's {}x{} frame; error: against an f64 \
             reference at ε = {:e}",
            report.width, report.height, report.reference.epsilon
        ),
        (12, 4),
        (FAMILY, 11).into_font().color(&RGBColor(90, 90, 90)),
    ))
    .map_err(draw_err)?;
    Ok(())
}

/// The width of the legend beside the plot.
const LEGEND_WIDTH: u32 = 250;

/// The report's plot as pixels: mean hit-distance error (log scale) against time per frame,
/// one curve per variant, precision and step limit (joined from the largest ε to the
/// smallest), the Pareto front as a black staircase, a legend naming every marker.
pub fn plot(report: &Report, title: &str, width: u32, height: u32) -> Result<Image, FigureError> {
    on_bitmap(width.max(LEGEND_WIDTH + 320), height.max(300), |root| {
        draw_plot(root, report, title)
    })
}

/// [`plot`] as the bytes of a file in `format`.
pub fn plot_file(
    report: &Report,
    title: &str,
    width: u32,
    height: u32,
    format: FigureFormat,
) -> Result<Vec<u8>, FigureError> {
    match format {
        FigureFormat::Png => Ok(encode_png(&plot(report, title, width, height)?)?),
        FigureFormat::Svg => Ok(
            on_svg(width.max(LEGEND_WIDTH + 320), height.max(300), |root| {
                draw_plot(root, report, title)
            })?
            .into_bytes(),
        ),
    }
}

/// A distance colour: orange outside, blue inside, banded every `band`, white at the
/// surface.
pub fn distance_rgb(v: f64, band: f64) -> [u8; 3] {
    if !v.is_finite() {
        return [90, 90, 90];
    }
    let base = if v >= 0.0 {
        [0.9, 0.6, 0.3]
    } else {
        [0.4, 0.7, 0.85]
    };
    let t = (v.abs() / band).fract();
    let shade = 0.75 + 0.25 * (t * std::f64::consts::TAU).cos();
    let fade = 1.0 - (-v.abs() * 4.0 / band).exp() * 0.8;
    if v.abs() < band * 0.02 {
        return [255, 255, 255];
    }
    base.map(|c| (255.0 * c * shade * fade).clamp(0.0, 255.0) as u8)
}

/// The ratio colour: dark purple (0) through teal to yellow (1 and above); grey where the
/// ratio is not measured.
pub fn ratio_rgb(r: f64) -> [u8; 3] {
    if !r.is_finite() {
        return [90, 90, 90];
    }
    let t = r.clamp(0.0, 1.0);
    let stops = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let x = t * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let mut out = [0u8; 3];
    for k in 0..3 {
        out[k] = (stops[i][k] * (1.0 - f) + stops[i + 1][k] * f) as u8;
    }
    out
}

/// The colour of the minimum's cross.
pub const MINIMUM_MARK: [u8; 3] = [230, 20, 20];

/// The names of the picture's axes: `x`, `y` for a 2D scene, the slice's plane otherwise.
fn axis_names(map: &PrecisionMap) -> (&'static str, &'static str) {
    const NAMES: [&str; 3] = ["x", "y", "z"];
    let (u, v) = map.slice.map_or((0, 1), |s| s.plane_axes());
    (NAMES[u], NAMES[v])
}

/// Panel pixels of `values` coloured by `colour`, resampled (nearest) to `w` x `h`.
fn panel_pixels(
    map: &PrecisionMap,
    values: &[f64],
    colour: &dyn Fn(f64) -> [u8; 3],
    (w, h): (u32, u32),
) -> Vec<u8> {
    let mut out = Vec::with_capacity(w as usize * h as usize * 3);
    for y in 0..h as usize {
        let row = (y * map.height / h.max(1) as usize).min(map.height - 1);
        for x in 0..w as usize {
            let col = (x * map.width / w.max(1) as usize).min(map.width - 1);
            out.extend_from_slice(&colour(values[row * map.width + col]));
        }
    }
    out
}

const PANEL_LEFT: u32 = 52;
const PANEL_BOTTOM: u32 = 40;
const PANEL_TOP: u32 = 30;
const MARGIN: u32 = 8;
const BAR_WIDTH: u32 = 110;
const TITLE: u32 = 34;
const FOOT: u32 = 22;

/// The figure's size for a map: three panels, two colour bars, a title.
fn map_size(map: &PrecisionMap) -> (u32, u32) {
    let (w, h) = (map.width as u32, map.height as u32);
    let panel_w = w + PANEL_LEFT + 2 * MARGIN;
    let panel_h = h + PANEL_BOTTOM + PANEL_TOP + 2 * MARGIN;
    (3 * panel_w + 2 * BAR_WIDTH, panel_h + TITLE + FOOT)
}

fn draw_map<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &PrecisionMap,
    title: &str,
) -> Result<(), FigureError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(draw_err)?;
    let w = map.width as u32;
    let panel_w = w + PANEL_LEFT + 2 * MARGIN;
    let (head, body) = root.split_vertically(TITLE);
    let (body, foot) = body.split_vertically(body.dim_in_pixel().1.saturating_sub(FOOT));
    head.draw(&Text::new(
        title,
        (MARGIN as i32, 9),
        (FAMILY, 16).into_font(),
    ))
    .map_err(draw_err)?;
    let (p1, rest) = body.split_horizontally(panel_w);
    let (p2, rest) = rest.split_horizontally(panel_w);
    let (bar1, rest) = rest.split_horizontally(BAR_WIDTH);
    let (p3, bar2) = rest.split_horizontally(panel_w);
    let dom = map.domain;
    let (xs, ys) = (dom.min[0]..dom.max[0], dom.min[1]..dom.max[1]);
    let (un, vn) = axis_names(map);
    let band = (dom.max[0] - dom.min[0]).max(dom.max[1] - dom.min[1]) / 8.0;
    let dist = move |v: f64| distance_rgb(v, band);
    let ratio = |r: f64| ratio_rgb(r);
    let panels: [Panel<DB>; 3] = [
        (&p1, "field f", &map.field, &dist),
        (
            &p2,
            "reference distance d (sign of f)",
            &map.reference,
            &dist,
        ),
        (&p3, "ratio |f| / d (grey: d < 2h)", &map.ratio, &ratio),
    ];
    for (k, (area, name, values, colour)) in panels.into_iter().enumerate() {
        let mut chart = ChartBuilder::on(area)
            .caption(name, (FAMILY, 13))
            .margin(MARGIN)
            .x_label_area_size(PANEL_BOTTOM)
            .y_label_area_size(PANEL_LEFT)
            .build_cartesian_2d(xs.clone(), ys.clone())
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(un)
            .y_desc(vn)
            .x_labels(4)
            .y_labels(4)
            .label_style((FAMILY, 11))
            .axis_desc_style((FAMILY, 12))
            .draw()
            .map_err(draw_err)?;
        let size = chart.plotting_area().dim_in_pixel();
        let pixels = panel_pixels(map, values, colour, size);
        let image = BitMapElement::with_owned_buffer((dom.min[0], dom.max[1]), size, pixels)
            .ok_or_else(|| FigureError::Draw("panel buffer of the wrong size".into()))?;
        chart.plotting_area().draw(&image).map_err(draw_err)?;
        if k == 2 && map.min_ratio.is_finite() {
            let (c, r) = map.min_at;
            let x = dom.min[0] + (dom.max[0] - dom.min[0]) * (c as f64 + 0.5) / map.width as f64;
            let y = dom.max[1] - (dom.max[1] - dom.min[1]) * (r as f64 + 0.5) / map.height as f64;
            let red = RGBColor(MINIMUM_MARK[0], MINIMUM_MARK[1], MINIMUM_MARK[2]);
            chart
                .plotting_area()
                .draw(&Cross::new((x, y), 6, red.stroke_width(2)))
                .map_err(draw_err)?;
        }
    }
    let dmax = map
        .reference
        .iter()
        .chain(&map.field)
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(1e-9);
    colour_bar(&bar1, "distance", -dmax..dmax, &dist)?;
    colour_bar(&bar2, "|f| / d", 0.0..1.0, &ratio)?;
    let note = format!(
        "red cross: the smallest ratio |f| / d, {:.4}, over {} pixels with d > 2h \
         (h = {:.4}, the reference's resolution); ratios of 1 and above are yellow",
        map.min_ratio, map.samples, map.resolution
    );
    foot.draw(&Text::new(
        note,
        (MARGIN as i32, 4),
        (FAMILY, 10).into_font().color(&RGBColor(90, 90, 90)),
    ))
    .map_err(draw_err)?;
    Ok(())
}

/// A panel's area, title, values and colouring.
type Panel<'a, DB> = (
    &'a DrawingArea<DB, Shift>,
    &'a str,
    &'a [f64],
    &'a dyn Fn(f64) -> [u8; 3],
);

/// A vertical colour bar for `colour` over `range`, with its scale.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    name: &str,
    range: std::ops::Range<f64>,
    colour: &dyn Fn(f64) -> [u8; 3],
) -> Result<(), FigureError>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(name, (FAMILY, 12))
        .margin(MARGIN)
        .margin_right(4)
        .x_label_area_size(PANEL_BOTTOM)
        .right_y_label_area_size(56)
        .build_cartesian_2d(0f64..1f64, range.clone())
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(5)
        .y_label_formatter(&|v| format!("{v:.2}"))
        .label_style((FAMILY, 10))
        .draw()
        .map_err(draw_err)?;
    let steps = chart.plotting_area().dim_in_pixel().1.max(2) as usize;
    let span = range.end - range.start;
    chart
        .draw_series((0..steps).map(|k| {
            let a = range.start + span * k as f64 / steps as f64;
            let b = range.start + span * (k + 1) as f64 / steps as f64;
            let [r, g, bl] = colour(0.5 * (a + b));
            Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
        }))
        .map_err(draw_err)?;
    Ok(())
}

/// The precision map as pixels: the field, the reference distance and their ratio side by
/// side, each panel with its axes in scene units (square pixels, so non-square bounds keep
/// their shape), a colour bar for the distances and one for the ratio, the minimum marked.
pub fn map_image(map: &PrecisionMap, title: &str) -> Result<Image, FigureError> {
    let (w, h) = map_size(map);
    on_bitmap(w, h, |root| draw_map(root, map, title))
}

/// [`map_image`] as PNG bytes. (The map is PNG only: its panels are pixels, which the SVG
/// backend would write one element each.)
pub fn map_png(map: &PrecisionMap, title: &str) -> Result<Vec<u8>, FigureError> {
    Ok(encode_png(&map_image(map, title)?)?)
}
