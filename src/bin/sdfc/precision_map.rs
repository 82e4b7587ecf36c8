//! `sdfc precision-map FILE -o map.png [--size N] [--slice z=0]`: the paper's Figure 2 for a
//! 2D scene, or for a plane slice of a 3D scene (default z = 0) with the 3D reference
//! distance.

use std::io::IsTerminal;
use std::path::PathBuf;

use sdfc::analysis::{self, Slice};
use sdfc::diagnostic::ColorChoice;
use sdfc::report::figure::map_png;
use sdfc::span::SourceMap;

use crate::common;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file (it needs `bounds`).
    pub file: PathBuf,
    /// The PNG to write: field, reference distance and ratio side by side.
    #[arg(short = 'o', long = "output", value_name = "PNG")]
    pub output: PathBuf,
    /// Pixels along the longer side of each panel (the other keeps the bounds' aspect).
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
    let name = args.file.file_name().map_or_else(
        || args.file.display().to_string(),
        |n| n.to_string_lossy().into(),
    );
    let title = match map.slice {
        Some(s) => format!(
            "{name}, slice {}: the field against the 3D distance to its surface",
            s.name()
        ),
        None => format!("{name}: the field against the distance to its zero set"),
    };
    let bytes = match map_png(&map, &title) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot draw the picture: {e}");
            return common::FAILED;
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
