//! Helpers shared by the test modules.

use std::path::{Path, PathBuf};

use sdfc::diagnostic::{render, ColorChoice};
use sdfc::span::SourceMap;

pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

pub fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples")
}

/// The `.sdf` files of a directory, sorted.
pub fn sdf_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "sdf"))
        .collect();
    files.sort();
    files
}

/// A name for a file relative to `tests/data` or the crate root, stable across machines.
pub fn display_name(path: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rel = path
        .strip_prefix(root.join("tests/data"))
        .or_else(|_| path.strip_prefix(root))
        .unwrap_or(path);
    rel.display().to_string().replace('\\', "/")
}

/// Loads a file; on failure, the rendered diagnostics.
pub fn load_file(path: &Path) -> Result<sdfc::Scene, String> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    load_text(&display_name(path), &text)
}

pub fn load_text(name: &str, text: &str) -> Result<sdfc::Scene, String> {
    let mut files = SourceMap::new();
    let (_, result) = sdfc::load_into(&mut files, name, text);
    result.map_err(|d| render(&files, &d.0, ColorChoice::Never))
}

/// Runs the `sdfc` binary without colour: exit code, stdout, stderr.
pub fn sdfc(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sdfc"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run sdfc");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Says that a test skipped, where the person running `cargo test` sees it: cargo captures
/// a passing test's stderr, so the line goes to the terminal (`/dev/tty`) when there is
/// one, and to stderr as well (shown with `--nocapture`, and in CI, where a skip fails).
pub fn skip_loudly(message: &str) {
    use std::io::Write as _;
    let line = format!("\n*** SKIP: {message} ***\n");
    if let Ok(mut tty) = std::fs::OpenOptions::new().write(true).open("/dev/tty") {
        let _ = tty.write_all(line.as_bytes());
    }
    eprintln!("{line}");
}
