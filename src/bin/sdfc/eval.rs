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
            ev.set_param(*i, *v);
        }
        for p in &points {
            let p: Vec<f32> = p.iter().map(|&x| x as f32).collect();
            println!("{}", ev.field(&p));
        }
    } else {
        let mut ev = Evaluator64::new(&scene);
        for (i, v) in &params {
            ev.set_param(*i, *v);
        }
        for p in &points {
            println!("{}", ev.field(p));
        }
    }
    common::OK
}
