//! What every subcommand shares: reading sources and printing diagnostics.

use std::io::IsTerminal;
use std::path::Path;

use sdfc::diagnostic::{self, ColorChoice, Diagnostic, Severity};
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

pub fn read_source(path: &Path) -> Result<Source, String> {
    let bytes =
        std::fs::read(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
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
