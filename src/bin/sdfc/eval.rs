//! `sdfc eval FILE --at X,Y,Z` or `sdfc eval FILE --points FILE`
//!
//! The points are evaluated in batches with the tape ([`sdfc::eval::Tape`]), whose f64
//! values are the reference evaluator's bit for bit, as are its f32 values where
//! [`sdfc::eval::F32_TAPE_EXACT`] holds; elsewhere `--f32` keeps the f32 reference.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use sdfc::diagnostic::ColorChoice;
use sdfc::eval::{EvalError, Evaluator32, Tape, F32_TAPE_EXACT};
use sdfc::ir::ParamValues;
use sdfc::span::SourceMap;

use crate::common::{self, parse_numbers};

/// The most bytes `--points` reads (about ten million 3D points).
pub const MAX_POINTS_BYTES: usize = 512 << 20;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file.
    pub file: PathBuf,
    /// A point, `X,Y,Z` for 3D scenes or `X,Y` for 2D ones; repeat for several points.
    #[arg(
        long = "at",
        value_name = "X,Y[,Z]",
        required_unless_present = "points_file",
        allow_hyphen_values = true
    )]
    pub points: Vec<String>,
    /// A file of points, one per line (coordinates separated by commas or spaces; blank
    /// lines and lines starting with `#` are skipped); `-` reads standard input. Its points
    /// are printed after those of `--at`.
    #[arg(long = "points", value_name = "FILE")]
    pub points_file: Option<PathBuf>,
    /// Evaluate in f32, as a GPU would, instead of the f64 reference.
    #[arg(long)]
    pub f32: bool,
    /// Set a parameter: `NAME=V` or `NAME=V1,V2,...` for vectors; repeatable.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    let mut files = SourceMap::new();
    let scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let dim = scene.dim;
    let wrong_dim = |what: &str, n: usize| {
        eprintln!(
            "error: {what} has {n} coordinates, but `{}` is a {dim}D scene",
            args.file.display(),
        );
        common::USAGE
    };
    // Structure of arrays, as the tape reads them.
    let mut xyz: [Vec<f64>; 3] = Default::default();
    let mut push = |p: &[f64]| {
        for (k, c) in xyz.iter_mut().enumerate() {
            c.push(p.get(k).copied().unwrap_or(0.0));
        }
    };
    for text in &args.points {
        match parse_numbers(text) {
            Some(p) if p.len() == dim => push(&p),
            Some(p) => return wrong_dim(&format!("`--at {text}`"), p.len()),
            None => {
                eprintln!("error: `--at {text}` is not a comma-separated list of numbers");
                return common::USAGE;
            }
        }
    }
    if let Some(path) = &args.points_file {
        let text = match read_points_text(path) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: {e}");
                return common::USAGE;
            }
        };
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let where_ = format!("`{}` line {}", path.display(), i + 1);
            match parse_point_line(line) {
                Some(p) if p.len() == dim => push(&p),
                Some(p) => return wrong_dim(&where_, p.len()),
                None => {
                    eprintln!("error: {where_} is not a list of finite numbers: `{line}`");
                    return common::USAGE;
                }
            }
        }
    }
    let params = match common::parse_params(&scene, &args.params) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let lines = if args.f32 {
        field32(&scene, &params, &xyz).map(|v| v.into_iter().map(short32).collect::<Vec<_>>())
    } else {
        field64(&scene, &params, &xyz).map(|v| v.into_iter().map(short64).collect::<Vec<_>>())
    };
    let lines = match lines {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return common::FAILED;
        }
    };
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for l in &lines {
        if writeln!(out, "{l}").is_err() {
            // A closed pipe (`| head`) ends the output, as it does for other tools.
            return common::OK;
        }
    }
    let _ = out.flush();
    common::OK
}

/// The text of `--points`: a file, or standard input for `-`.
fn read_points_text(path: &Path) -> Result<String, String> {
    use std::io::Read as _;
    let bytes = if path.as_os_str() == "-" {
        let mut bytes = Vec::new();
        std::io::stdin()
            .lock()
            .take(MAX_POINTS_BYTES as u64 + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| format!("cannot read standard input: {e}"))?;
        if bytes.len() > MAX_POINTS_BYTES {
            return Err(format!(
                "standard input is larger than the limit on point files ({MAX_POINTS_BYTES} bytes)"
            ));
        }
        bytes
    } else {
        common::read_limited(path, MAX_POINTS_BYTES, "point files")?
    };
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "`{}` is not UTF-8 text (byte {})",
            path.display(),
            e.utf8_error().valid_up_to()
        )
    })
}

/// A line of `--points`: finite numbers separated by commas and/or whitespace.
fn parse_point_line(line: &str) -> Option<Vec<f64>> {
    line.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect()
}

/// The field at every point in f64: the tape, batches spread over threads.
fn field64(
    scene: &sdfc::Scene,
    params: &ParamValues,
    [xs, ys, zs]: &[Vec<f64>; 3],
) -> Result<Vec<f64>, EvalError> {
    let mut tape = Tape::new(scene);
    for (i, v) in params.iter() {
        tape.set_param(i, v);
    }
    let mut out = vec![0.0; xs.len()];
    tape.eval_many(xs, ys, zs, &mut out)?;
    Ok(out)
}

/// The field at every point in f32 (coordinates rounded to f32 first): the tape where it is
/// the f32 reference bit for bit, else the reference.
fn field32(
    scene: &sdfc::Scene,
    params: &ParamValues,
    xyz: &[Vec<f64>; 3],
) -> Result<Vec<f32>, EvalError> {
    let [xs, ys, zs] = xyz
        .each_ref()
        .map(|c| c.iter().map(|&x| x as f32).collect::<Vec<_>>());
    let n = xs.len();
    if F32_TAPE_EXACT {
        let mut tape = Tape::new(scene);
        for (i, v) in params.iter() {
            tape.set_param(i, v);
        }
        let mut out = vec![0.0f32; n];
        tape.eval_many(&xs, &ys, &zs, &mut out)?;
        return Ok(out);
    }
    let mut ev = Evaluator32::new(scene);
    for (i, v) in params.iter() {
        ev.set_param(i, v);
    }
    Ok((0..n)
        .map(|i| ev.field(&[xs[i], ys[i], zs[i]][..scene.dim]))
        .collect())
}

/// The shortest digits that read back as the same f64, in scientific notation when the
/// plain form would be long (`1.1102230246251565e-16`, not `0.000000000000000111...`).
pub fn short64(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e16).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// [`short64`] for an f32: the shortest digits that read back as the same f32.
pub fn short32(x: f32) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_short_and_round_trip() {
        assert_eq!(short64(1.1102230246251565e-16), "1.1102230246251565e-16");
        assert_eq!(short64(0.25), "0.25");
        assert_eq!(short64(-1.5), "-1.5");
        assert_eq!(short32(0.1), "0.1");
        assert_eq!(short32(1.0e-10), "1e-10");
        for x in [1e-300, 3.0e20, 0.1 + 0.2, -7.25e-9] {
            assert_eq!(short64(x).parse::<f64>().unwrap(), x);
        }
    }
}
