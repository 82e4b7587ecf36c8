//! `sdfc export FILE [--shadertoy OUT.glsl] [--html OUT.html]`: the scene for other hosts.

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
    /// Write one self-contained page (nothing fetched) to this file (atomically): a canvas
    /// drawn with WebGPU where the browser has it (WebGL2 otherwise), with orbit and zoom, a slider per param, and the scene's facts and findings.
    #[arg(long, value_name = "OUT")]
    pub html: Option<PathBuf>,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    if args.shadertoy.is_none() && args.html.is_none() {
        eprintln!("error: nothing to export: give --shadertoy OUT.glsl and/or --html OUT.html");
        return common::USAGE;
    }
    for out in args.shadertoy.iter().chain(&args.html) {
        if let Err(code) = common::refuse_input_as_output(out, &[&args.file]) {
            return code;
        }
    }
    if args.shadertoy.is_some() && args.shadertoy == args.html {
        eprintln!("error: --shadertoy and --html name the same file");
        return common::USAGE;
    }
    let mut files = SourceMap::new();
    let scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let mut outputs = Vec::new();
    if let Some(out) = &args.shadertoy {
        match sdfc::codegen::shadertoy(&scene) {
            Ok(p) => outputs.push((out, p)),
            Err(e) => {
                eprintln!("error: {}: {e}", args.file.display());
                return common::FAILED;
            }
        }
    }
    if let Some(out) = &args.html {
        let panel = panel(&scene, files.text(scene.file));
        let title = args
            .file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        match sdfc::codegen::html(&scene, &title, &panel) {
            Ok(p) => outputs.push((out, p)),
            Err(e) => {
                eprintln!("error: {}: {e}", args.file.display());
                return common::FAILED;
            }
        }
    }
    for (path, text) in outputs {
        if let Err(msg) = crate::compile::write_atomically(path, text.as_bytes()) {
            eprintln!("error: {msg}");
            return common::USAGE;
        }
    }
    common::OK
}

/// The page's panel: the field's facts and the default lint findings.
fn panel(scene: &sdfc::Scene, source: &str) -> Vec<String> {
    use sdfc::lint::{self, Config};
    let config = Config::default();
    let analysis = sdfc::analysis::analyze(scene, &lint::analysis_options(&config));
    let mut lines = vec![sdfc::analysis::describe("scene", analysis.scene())];
    let found = lint::lint(scene, &analysis, source, &config);
    if found.is_empty() {
        lines.push("lint: no findings".to_string());
    }
    for f in found {
        lines.push(format!(
            "{} {} [{}]: {}",
            f.level.name(),
            f.code.code,
            f.code.name,
            f.message
        ));
    }
    lines
}
