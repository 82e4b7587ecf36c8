//! `sdfc precision-map FILE -o map.png [--size N] [--slice z=0]`: the paper's Figure 2 for a
//! 2D scene, or for a plane slice of a 3D scene (default z = 0) with the 3D reference
//! distance.

use std::io::IsTerminal;
use std::path::PathBuf;

use sdfc::analysis::{self, PrecisionMap, Slice};
use sdfc::diagnostic::ColorChoice;
use sdfc::render::image::{encode_png, Image};
use sdfc::span::SourceMap;

use crate::common;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file (it needs `bounds`).
    pub file: PathBuf,
    /// The PNG to write: field, reference distance and ratio side by side.
    #[arg(short = 'o', long = "output", value_name = "PNG")]
    pub output: PathBuf,
    /// Pixels per panel side.
    #[arg(long, default_value_t = 256)]
    pub size: usize,
    /// For a 3D scene, the plane to draw: `x=V`, `y=V` or `z=V` (default `z=0`). The
    /// reference distance is still the 3D distance to the surface.
    #[arg(long, value_name = "AXIS=V", value_parser = parse_slice)]
    pub slice: Option<Slice>,
}

fn parse_slice(text: &str) -> Result<Slice, String> {
    Slice::parse(text).ok_or_else(|| format!("`{text}` is not `x=V`, `y=V` or `z=V`"))
}

/// A distance colour: orange outside, blue inside, with bands every `band`.
fn distance_rgb(v: f64, band: f64) -> [u8; 3] {
    let base = if v >= 0.0 {
        [0.9, 0.6, 0.3]
    } else {
        [0.4, 0.7, 0.85]
    };
    let t = (v.abs() / band).fract();
    let shade = 0.75 + 0.25 * (t * std::f64::consts::TAU).cos();
    let fade = 1.0 - (-v.abs() * 4.0 / band).exp() * 0.8;
    let near = v.abs() < band * 0.02;
    if near {
        return [255, 255, 255];
    }
    base.map(|c| (255.0 * c * shade * fade).clamp(0.0, 255.0) as u8)
}

/// Ratio colour: dark purple (0) through teal to yellow (>= 1); grey where undefined.
fn ratio_rgb(r: f64) -> [u8; 3] {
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

const GAP: usize = 4;

fn image(m: &PrecisionMap) -> Image {
    let (w, h) = (m.width, m.height);
    let total = 3 * w + 2 * GAP;
    let mut img = Image::new(total, h, [255, 255, 255]);
    let band = (m.domain.max[0] - m.domain.min[0]) / 8.0;
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            let panels = [
                distance_rgb(m.field[i], band),
                distance_rgb(m.reference[i], band),
                ratio_rgb(m.ratio[i]),
            ];
            for (p, rgb) in panels.iter().enumerate() {
                img.set((p * (w + GAP) + col) as i64, row as i64, *rgb);
            }
        }
    }
    // Mark the minimum ratio with a red cross in the third panel.
    let (mc, mr) = m.min_at;
    for d in -6i64..=6 {
        for (c, r) in [(mc as i64 + d, mr as i64), (mc as i64, mr as i64 + d)] {
            if c >= 0 && r >= 0 && (c as usize) < w && (r as usize) < h {
                img.set((2 * (w + GAP)) as i64 + c, r, [230, 20, 20]);
            }
        }
    }
    img
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    if let Err(code) = common::refuse_input_as_output(&args.output, &[&args.file])
        .and_then(|()| common::require_png(&args.output))
    {
        return code;
    }
    let mut files = SourceMap::new();
    let scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_message("sampling the reference surface");
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
        bar
    });
    let progress = |p: analysis::MapProgress| {
        let Some(b) = &bar else { return };
        match p {
            analysis::MapProgress::Reference => {}
            analysis::MapProgress::Rows { done, total } => {
                if b.length() != Some(total as u64) {
                    b.disable_steady_tick();
                    if let Ok(style) = indicatif::ProgressStyle::with_template(
                        "{bar:40} {pos}/{len} rows measured against the reference",
                    ) {
                        b.set_style(style);
                    }
                    b.set_length(total as u64);
                }
                b.set_position(done as u64);
            }
        }
    };
    let result =
        analysis::precision_map_with(&scene, args.size.clamp(16, 2048), args.slice, &progress);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let map = match result {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return common::USAGE;
        }
    };
    let facts = analysis::analyze(&scene, &analysis::Options::default());
    let bytes = match encode_png(&image(&map)) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot encode the picture: {e}");
            return common::USAGE;
        }
    };
    if let Err(code) = common::write_atomic(&args.output, &bytes) {
        return code;
    }
    let proven = match facts.scene().precision() {
        Some(p) => format!(
            "{} {} (rule {}, {})",
            p.value,
            p.region.name(),
            p.rule,
            p.status.name()
        ),
        None => "unknown".to_string(),
    };
    if let Some(s) = map.slice {
        println!(
            "slice {} (reference: the 3D distance to the surface)",
            s.name()
        );
    }
    println!(
        "measured minimum ratio |f| / d: {:.4} at pixel {:?} ({} pixels with d > 2h, h = {:.4})",
        map.min_ratio, map.min_at, map.samples, map.resolution
    );
    println!("precision from the analysis: {proven}");
    common::OK
}
