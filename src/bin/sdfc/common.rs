//! What every subcommand shares: reading sources and printing diagnostics.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use sdfc::analysis;
use sdfc::diagnostic::{self, ColorChoice, Diagnostic, Severity};
use sdfc::ir::Scene;
use sdfc::span::{FileId, SourceMap, Span};

/// Exit status: success.
pub const OK: u8 = 0;
/// Exit status: the input has errors.
pub const FAILED: u8 = 1;
/// Exit status: bad usage or unreadable input.
pub const USAGE: u8 = 2;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Color {
    Auto,
    Always,
    Never,
}

impl Color {
    pub fn resolve(self) -> ColorChoice {
        match self {
            Color::Always => ColorChoice::Always,
            Color::Never => ColorChoice::Never,
            Color::Auto => {
                if std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none() {
                    ColorChoice::Always
                } else {
                    ColorChoice::Never
                }
            }
        }
    }
}

/// A source file read from disk, or why it could not be.
pub enum Source {
    Text(String),
    /// Not UTF-8: the text with replacement characters, and the first bad byte.
    NotUtf8(String, usize),
}

/// Reads at most `limit` bytes of `path`: its bytes, or why not (it cannot be opened or
/// read, or it is longer than `limit`, `what` naming the kind of file in the message).
/// Reads at most `limit + 1` bytes, so an endless file (`/dev/zero`, a pipe) costs no more
/// than a file just over the limit.
pub fn read_limited(path: &Path, limit: usize, what: &str) -> Result<Vec<u8>, String> {
    use std::io::Read as _;
    let cannot = |e: std::io::Error| format!("cannot read `{}`: {e}", path.display());
    let file = std::fs::File::open(path).map_err(cannot)?;
    let mut bytes = Vec::new();
    file.take(limit as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() > limit {
        return Err(format!(
            "cannot read `{}`: it is larger than the limit on {what} ({limit} bytes)",
            path.display()
        ));
    }
    Ok(bytes)
}

pub fn read_source(path: &Path) -> Result<Source, String> {
    let bytes = read_limited(path, sdfc::syntax::MAX_SOURCE_BYTES, "sources")?;
    match String::from_utf8(bytes) {
        Ok(s) => Ok(Source::Text(s)),
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            Ok(Source::NotUtf8(
                String::from_utf8_lossy(e.as_bytes()).into_owned(),
                at,
            ))
        }
    }
}

/// Loads a file into `files`: the scene, or `Err` after printing its diagnostics.
/// `Err(USAGE)` when it cannot be read, `Err(FAILED)` when it has errors.
pub fn load(files: &mut SourceMap, path: &Path, color: ColorChoice) -> Result<sdfc::Scene, u8> {
    let name = path.display().to_string();
    let source = match read_source(path) {
        Ok(s) => s,
        Err(msg) => {
            eprintln!("error: {msg}");
            return Err(USAGE);
        }
    };
    match source {
        Source::Text(text) => {
            let (_, result) = sdfc::load_into(files, &name, &text);
            match result {
                Ok(scene) => Ok(scene),
                Err(diags) => {
                    print_diagnostics(files, &diags.0, color);
                    Err(FAILED)
                }
            }
        }
        Source::NotUtf8(text, at) => {
            let file = files.add(name, text);
            let d = Diagnostic::error("E0007", "the file is not valid UTF-8")
                .at(Span::new(file, at, at + 1), "invalid byte here")
                .note("sdf sources are UTF-8 text");
            print_diagnostics(files, &[d], color);
            Err(FAILED)
        }
    }
}

pub fn print_diagnostics(files: &SourceMap, diags: &[Diagnostic], color: ColorChoice) {
    eprint!("{}", diagnostic::render(files, diags, color));
    let errors = diags
        .iter()
        .filter(|d| d.severity >= Severity::Error)
        .count();
    if errors > 0 {
        let file = diags
            .iter()
            .find_map(|d| d.span())
            .map(|s| files.name(s.file).to_string())
            .unwrap_or_default();
        let _ = FileId::STDLIB;
        eprintln!(
            "{file}: {errors} error{}",
            if errors == 1 { "" } else { "s" }
        );
    }
}

/// Parses `NAME=V` or `NAME=V1,V2,...` parameter settings against the scene's params,
/// printing the problem and returning `Err(USAGE)` on a bad one. Values outside a declared
/// range are allowed, with a warning.
pub fn parse_params(scene: &sdfc::Scene, texts: &[String]) -> Result<sdfc::ir::ParamValues, u8> {
    let mut params = sdfc::ir::ParamValues::new();
    for text in texts {
        let Some((name, value)) = text.split_once('=') else {
            eprintln!("error: `--param {text}` must be `NAME=VALUE`");
            return Err(USAGE);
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
            return Err(USAGE);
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
                return Err(USAGE);
            }
        };
        let mut v = [0.0; 4];
        for (i, slot) in v.iter_mut().enumerate().take(info.ty.width()) {
            // A param is an f32 uniform: its value is the nearest f32.
            *slot = (if values.len() == 1 {
                values[0]
            } else {
                values[i]
            }) as f32 as f64;
        }
        if let Some((lo, hi)) = info.range {
            if v[..info.ty.width()].iter().any(|&x| x < lo || x > hi) {
                eprintln!(
                    "warning: `{}` = {value} lies outside its declared range [{}, {}]",
                    info.name, lo as f32, hi as f32
                );
            }
        }
        params.set(index, v);
    }
    Ok(params)
}

/// A finite number, for float options (`value_parser = common::finite`): NaN and the
/// infinities are refused as usage errors, so no threshold or setting is silently off.
pub fn finite(text: &str) -> Result<f64, String> {
    let x: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("`{text}` is not a finite number"))
    }
}

/// A positive finite number (a clap value parser).
pub fn positive(text: &str) -> Result<f64, String> {
    let x = finite(text)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(format!("`{text}` is not a positive number"))
    }
}

/// A comma-separated list of finite numbers.
pub fn parse_numbers(text: &str) -> Option<Vec<f64>> {
    text.split(',')
        .map(|s| s.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect()
}

/// `--assume-precision Q` or `Q_INSIDE,Q_OUTSIDE`: a precision the user vouches for.
pub fn parse_precision(text: Option<&str>) -> Result<Option<sdfc::render::trace::Precision>, u8> {
    let Some(text) = text else {
        return Ok(None);
    };
    let q = match parse_numbers(text).as_deref() {
        Some(&[q]) => (q, q),
        Some(&[qi, qo]) => (qi, qo),
        _ => {
            eprintln!("error: `--assume-precision {text}` must be `Q` or `Q_INSIDE,Q_OUTSIDE`");
            return Err(USAGE);
        }
    };
    if !(q.0 > 0.0 && q.0 <= 1.0 && q.1 > 0.0 && q.1 <= 1.0) {
        eprintln!("error: `--assume-precision {text}`: q must lie in (0, 1]");
        return Err(USAGE);
    }
    Ok(Some(sdfc::render::trace::Precision {
        inside: q.0,
        outside: q.1,
        source: "asserted with --assume-precision, not proven by sdfc".to_string(),
    }))
}

/// The precision the analysis proves for the scene's field, when it proves one on both sides
/// of the surface and the field is a distance bound (the certified stop needs both).
pub fn proven_precision(scene: &sdfc::Scene) -> Option<sdfc::render::trace::Precision> {
    let opts = sdfc::analysis::Options {
        prove: prove_budget(scene, false, None),
        ..sdfc::analysis::Options::default()
    };
    let analysis = sdfc::analysis::analyze(scene, &opts);
    let facts = analysis.scene();
    let lipschitz = facts.lipschitz?;
    let ((q_in, rule_in), (q_out, rule_out)) = (facts.q_in?, facts.q_out?);
    (lipschitz <= 1.0 && q_in > 0.0 && q_out > 0.0).then(|| sdfc::render::trace::Precision {
        inside: q_in.min(1.0),
        outside: q_out.min(1.0),
        source: format!(
            "proven by the analysis (inside: rule {rule_in}, outside: rule {rule_out})"
        ),
    })
}

/// Whether `a` and `b` name the same existing file: the same device and inode where the
/// system has them (hard links, symbolic links, `./x` and `x` alike), else the same
/// canonical path.
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Refuses an output path that is one of the inputs (`sdfc compile x.sdf -o x.sdf`):
/// prints why and returns `Err(USAGE)`, before anything is computed or written, so the
/// input stays as it was.
pub fn refuse_input_as_output(output: &Path, inputs: &[&Path]) -> Result<(), u8> {
    if let Some(input) = inputs.iter().find(|i| same_file(output, i)) {
        eprintln!(
            "error: the output `{}` is the input `{}`; refusing to write over it",
            output.display(),
            input.display()
        );
        return Err(USAGE);
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename. Prints
/// the problem and returns `Err(USAGE)` when it cannot.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), u8> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_string());
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        eprintln!("error: cannot write `{}`: {e}", path.display());
        return Err(USAGE);
    }
    Ok(())
}

/// `--normalize`: the scene divided by its proven Lipschitz bound when that exceeds 1
/// (rule P4), with a sentence saying so; otherwise the scene as it is, after a note on
/// standard error saying why.
pub fn normalize(scene: &Scene, file: &Path) -> (Scene, Option<String>) {
    let opts = analysis::Options {
        normalize: true,
        prove: prove_budget(scene, false, None),
        ..analysis::Options::default()
    };
    let a = analysis::analyze(scene, &opts);
    if let Some(plan) = a.normalize {
        let note = format!(
            "the field is divided by {} (rule {}), its proven {}",
            plan.divisor,
            plan.rule,
            if a.scene().lipschitz().is_some() {
                "Lipschitz bound"
            } else {
                "closer factor"
            }
        );
        return (analysis::normalized_scene(scene, &plan), Some(note));
    }
    let why = match a.scene().lipschitz() {
        Some(l) => format!("its proven Lipschitz bound is {l}, at most 1"),
        None => "its Lipschitz bound is unknown".to_string(),
    };
    eprintln!(
        "{}: note: --normalize left the field as it is: {why}",
        file.display()
    );
    (scene.clone(), None)
}

/// GPU drivers (Mesa's) print errors about `XDG_RUNTIME_DIR` to stderr when it is unset or
/// not a private directory, which reads as if sdfc had failed. Before opening a GPU, point
/// it at a private directory in the temporary directory when it is unusable.
pub fn private_runtime_dir() {
    let usable = std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .is_some_and(|d| private_dir(&d));
    if usable {
        return;
    }
    let tag = own_uid().map_or_else(|| "user".to_string(), |u| u.to_string());
    let dir = std::env::temp_dir().join(format!("sdfc-runtime-{tag}"));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        if private_dir(&dir) {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

/// A directory only its owner, this process's user, can enter.
fn private_dir(d: &Path) -> bool {
    let Ok(meta) = std::fs::metadata(d) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        meta.is_dir() && meta.mode() & 0o077 == 0 && own_uid().is_none_or(|u| u == meta.uid())
    }
    #[cfg(not(unix))]
    {
        meta.is_dir()
    }
}

/// This process's user id, where the system tells it (`/proc/self` is owned by it).
fn own_uid() -> Option<u32> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        std::fs::metadata("/proc/self").ok().map(|m| m.uid())
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Refuses an output named for an image format sdfc does not write (`x.jpg`): every picture
/// is a PNG, and PNG bytes under another name would mislead.
pub fn require_png(path: &Path) -> Result<(), u8> {
    match path.extension().and_then(|e| e.to_str()) {
        None => Ok(()),
        Some(e) if e.eq_ignore_ascii_case("png") => Ok(()),
        Some(e) => {
            eprintln!(
                "error: `{}`: sdfc writes PNG images only, not `.{e}`; name the output `.png`",
                path.display()
            );
            Err(USAGE)
        }
    }
}

/// The prover's budget a command uses: the default for the scene unless turned off.
pub fn prove_budget(
    scene: &sdfc::Scene,
    off: bool,
    evals: Option<usize>,
) -> Option<sdfc::analysis::prove::Budget> {
    if off {
        return None;
    }
    let mut b = sdfc::analysis::prove::Budget::for_dim(scene.dim);
    if let Some(n) = evals {
        // The cap on instructions scales with the evaluations asked for, or a larger
        // budget would stop where the default does on a large scene.
        let scale = n as f64 / b.evals.max(1) as f64;
        b.work = (b.work as f64 * scale).min(u64::MAX as f64 / 2.0) as u64;
        b.evals = n;
    }
    Some(b)
}

/// Refuses a figure output named other than `.png` or `.svg` (no extension writes PNG).
pub fn require_figure(path: &Path) -> Result<(), u8> {
    if sdfc::report::FigureFormat::from_path(path).is_some() {
        return Ok(());
    }
    eprintln!(
        "error: `{}`: plots are written as PNG or SVG; name the output `.png` or `.svg`",
        path.display()
    );
    Err(USAGE)
}
