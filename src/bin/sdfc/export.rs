//! `sdfc export FILE --shadertoy OUT.glsl`: the scene as a program for other hosts.

use std::path::PathBuf;

use sdfc::diagnostic::ColorChoice;
use sdfc::span::SourceMap;

use crate::common;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file.
    pub file: PathBuf,
    /// Write one ShaderToy Image-tab program (`mainImage` with `iResolution`, `iTime` and
    /// `iMouse`; params as constants at their defaults) to this file (atomically).
    #[arg(long, value_name = "OUT")]
    pub shadertoy: Option<PathBuf>,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    let Some(out) = &args.shadertoy else {
        eprintln!("error: nothing to export: give --shadertoy OUT.glsl");
        return common::USAGE;
    };
    if let Err(code) = common::refuse_input_as_output(out, &[&args.file]) {
        return code;
    }
    let mut files = SourceMap::new();
    let scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let program = match sdfc::codegen::shadertoy(&scene) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {}: {e}", args.file.display());
            return common::FAILED;
        }
    };
    if let Err(msg) = crate::compile::write_atomically(out, program.as_bytes()) {
        eprintln!("error: {msg}");
        return common::USAGE;
    }
    common::OK
}
