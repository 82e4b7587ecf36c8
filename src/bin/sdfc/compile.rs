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
    /// Divide the field by its proven Lipschitz bound when that exceeds 1 (rule P4), so the
    /// shader's field is a distance bound; the header says by how much.
    #[arg(long)]
    pub normalize: bool,
    /// Guard the field's top union operands with `if dist_to_box < best` (rule K1; the
    /// header says whether it applied and whether values are unchanged).
    #[arg(long = "skip-bounded")]
    pub skip_bounded: bool,
    /// Also write the shader's layout as JSON to this file (atomically): buffers and their
    /// GLSL block names, every param's offset, default and range, the default camera, the
    /// bounds, the draw call and the colour encoding.
    #[arg(long, value_name = "LAYOUT")]
    pub layout: Option<PathBuf>,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    for out in args.output.iter().chain(&args.layout) {
        if let Err(code) = common::refuse_input_as_output(out, &[&args.file]) {
            return code;
        }
    }
    if args.layout.is_some() && args.layout == args.output {
        eprintln!("error: --layout and --output name the same file");
        return common::USAGE;
    }
    let mut files = SourceMap::new();
    let mut scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let note = if args.normalize {
        let (scaled, note) = common::normalize(&scene, &args.file);
        scene = scaled;
        note
    } else {
        None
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
        ..Default::default()
    };
    let mut out = match codegen::compile_with(&scene, &options, &extras) {
        Ok(out) => out,
        Err(e) => {
            eprintln!("error: {}: {e}", args.file.display());
            return common::FAILED;
        }
    };
    if let Some(note) = note {
        let line = format!("// Normalised: {note}.");
        out.code = with_header_line(&out.code, &line);
        out.bytes = out.code.len();
    }
    let written = match &args.output {
        Some(path) => write_atomically(path, out.code.as_bytes()),
        None => {
            let mut stdout = std::io::stdout().lock();
            stdout
                .write_all(out.code.as_bytes())
                .and_then(|()| stdout.flush())
                .or_else(|e| match e.kind() {
                    // The reader stopped early (`| head`): not an error of ours.
                    std::io::ErrorKind::BrokenPipe => Ok(()),
                    _ => Err(format!("cannot write to standard output: {e}")),
                })
        }
    };
    if let Err(msg) = written {
        eprintln!("error: {msg}");
        return common::USAGE;
    }
    if let Some(path) = &args.layout {
        let json = match serde_json::to_string_pretty(&out.layout) {
            Ok(j) => j + "\n",
            Err(e) => {
                eprintln!("error: cannot describe the layout: {e}");
                return common::FAILED;
            }
        };
        if let Err(msg) = write_atomically(path, json.as_bytes()) {
            eprintln!("error: {msg}");
            return common::USAGE;
        }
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

/// `code` with `line` after its first `// Generated by sdfc` comment (first, if none).
fn with_header_line(code: &str, line: &str) -> String {
    let mut out = String::with_capacity(code.len() + line.len() + 1);
    let mut done = false;
    for l in code.split_inclusive('\n') {
        out.push_str(l);
        if !done && l.starts_with("// Generated by sdfc") {
            out.push_str(line);
            out.push('\n');
            done = true;
        }
    }
    if !done {
        return format!("{line}\n{code}");
    }
    out
}

/// Writes `OUT.tmp-<pid>` beside `path`, then renames it over `path`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), String> {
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
