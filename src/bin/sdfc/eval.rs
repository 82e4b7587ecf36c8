//! `sdfc eval FILE --at X,Y,Z`

use std::path::PathBuf;

use sdfc::diagnostic::ColorChoice;
use sdfc::eval::{Evaluator32, Evaluator64};
use sdfc::span::SourceMap;

use crate::common::{self, parse_numbers};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file.
    pub file: PathBuf,
    /// A point, `X,Y,Z` for 3D scenes or `X,Y` for 2D ones; repeat for several points.
    #[arg(
        long = "at",
        value_name = "X,Y[,Z]",
        required = true,
        allow_hyphen_values = true
    )]
    pub points: Vec<String>,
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
    let mut points = Vec::new();
    for text in &args.points {
        match parse_numbers(text) {
            Some(p) if p.len() == scene.dim => points.push(p),
            Some(p) => {
                eprintln!(
                    "error: `--at {text}` has {} coordinates, but `{}` is a {}D scene",
                    p.len(),
                    args.file.display(),
                    scene.dim
                );
                return common::USAGE;
            }
            None => {
                eprintln!("error: `--at {text}` is not a comma-separated list of numbers");
                return common::USAGE;
            }
        }
    }
    let params = match common::parse_params(&scene, &args.params) {
        Ok(p) => p,
        Err(code) => return code,
    };
    if args.f32 {
        let mut ev = Evaluator32::new(&scene);
        for (i, v) in &params {
            ev.set_param(i, v);
        }
        for p in &points {
            let p: Vec<f32> = p.iter().map(|&x| x as f32).collect();
            println!("{}", short32(ev.field(&p)));
        }
    } else {
        let mut ev = Evaluator64::new(&scene);
        for (i, v) in &params {
            ev.set_param(i, v);
        }
        for p in &points {
            println!("{}", short64(ev.field(p)));
        }
    }
    common::OK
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
