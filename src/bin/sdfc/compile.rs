//! `sdfc compile FILE --target wgsl|glsl [--stage fragment|vertex|compute] [-o OUT]`

use std::io::Write as _;
use std::path::{Path, PathBuf};

use sdfc::codegen::{self, Stage, Target};
use sdfc::diagnostic::ColorChoice;
use sdfc::span::SourceMap;

use crate::common;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TargetArg {
    Wgsl,
    Glsl,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StageArg {
    Fragment,
    Vertex,
    Compute,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file.
    pub file: PathBuf,
    /// The shading language to write.
    #[arg(long, value_enum)]
    pub target: TargetArg,
    /// The pipeline stage whose entry point to write.
    #[arg(long, value_enum, default_value_t = StageArg::Fragment)]
    pub stage: StageArg,
    /// Write the shader to this file (atomically) instead of standard output.
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: Option<PathBuf>,
    /// Report the output's size and the number of library functions on standard error.
    #[arg(long)]
    pub verbose: bool,
    /// Guard the field's top union operands with `if dist_to_box < best` (rule K1; the
    /// header says whether it applied and whether values are unchanged).
    #[arg(long = "skip-bounded")]
    pub skip_bounded: bool,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    let mut files = SourceMap::new();
    let scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let options = codegen::Options {
        target: match args.target {
            TargetArg::Wgsl => Target::Wgsl,
            TargetArg::Glsl => Target::Glsl,
        },
        stage: match args.stage {
            StageArg::Fragment => Stage::Fragment,
            StageArg::Vertex => Stage::Vertex,
            StageArg::Compute => Stage::Compute,
        },
    };
    let extras = codegen::Extras {
        skip_bounded: args.skip_bounded,
    };
    let out = match codegen::compile_with(&scene, &options, &extras) {
        Ok(out) => out,
        Err(e) => {
            eprintln!("error: {}: {e}", args.file.display());
            return common::FAILED;
        }
    };
    let written = match &args.output {
        Some(path) => write_atomically(path, out.code.as_bytes()),
        None => {
            let mut stdout = std::io::stdout().lock();
            stdout
                .write_all(out.code.as_bytes())
                .and_then(|()| stdout.flush())
                .map_err(|e| format!("cannot write to standard output: {e}"))
        }
    };
    if let Err(msg) = written {
        eprintln!("error: {msg}");
        return common::USAGE;
    }
    if args.verbose {
        eprintln!(
            "{}: {} bytes, {} lines, {} library function{}",
            args.output
                .as_deref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "<stdout>".to_string()),
            out.bytes,
            out.code.lines().count(),
            out.functions,
            if out.functions == 1 { "" } else { "s" }
        );
    }
    common::OK
}

/// Writes `OUT.tmp-<pid>` beside `path`, then renames it over `path`.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    if name.is_empty() {
        return Err(format!("`{}` is not a file name", path.display()));
    }
    name.push(format!(".tmp-{}", std::process::id()));
    let tmp = path.with_file_name(name);
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot write `{}`: {e}", path.display())
    })
}
