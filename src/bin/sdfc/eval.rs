//! `sdfc eval FILE --at X,Y,Z`

use std::path::PathBuf;

use sdfc::diagnostic::ColorChoice;
use sdfc::interp::{Evaluator32, Evaluator64};
use sdfc::span::SourceMap;

use crate::common;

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
    let mut params = Vec::new();
    for text in &args.params {
        let Some((name, value)) = text.split_once('=') else {
            eprintln!("error: `--param {text}` must be `NAME=VALUE`");
            return common::USAGE;
        };
        let Some(index) = scene.params.iter().position(|p| p.name == name.trim()) else {
            let known: Vec<&str> = scene.params.iter().map(|p| p.name.as_str()).collect();
            eprintln!(
                "error: the scene has no parameter `{}` (it has: {})",
                name.trim(),
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            );
            return common::USAGE;
        };
        let info = &scene.params[index];
        let values = match parse_numbers(value) {
            Some(v) if v.len() == info.ty.width() || v.len() == 1 => v,
            _ => {
                eprintln!(
                    "error: `--param {text}`: `{}` is `{}`, give {} number(s)",
                    info.name,
                    info.ty,
                    info.ty.width()
                );
                return common::USAGE;
            }
        };
        let mut v = [0.0; 4];
        for (i, slot) in v.iter_mut().enumerate().take(info.ty.width()) {
            *slot = if values.len() == 1 {
                values[0]
            } else {
                values[i]
            };
        }
        if let Some((lo, hi)) = info.range {
            if v[..info.ty.width()].iter().any(|&x| x < lo || x > hi) {
                eprintln!(
                    "warning: `{}` = {value} lies outside its declared range [{lo}, {hi}]",
                    info.name
                );
            }
        }
        params.push((index, v));
    }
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

fn parse_numbers(text: &str) -> Option<Vec<f64>> {
    text.split(',')
        .map(|s| s.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect()
}
