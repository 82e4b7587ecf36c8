//! sdfc: a compiler and precision linter for signed distance function scenes.
//!
//! The pipeline, in the order data flows (see `ARCHITECTURE.md`):
//!
//! 1. [`syntax::parse`]: source text to an AST with a logos lexer and a lalrpop grammar.
//!    Never fails; syntax errors come back as diagnostics beside a partial tree.
//! 2. [`sema::lower_file`]: names, types and lowering in one walk, producing the scene IR
//!    ([`ir::Scene`]) with user functions inlined, constants folded and nodes hash-consed.
//! 3. Consumers of the IR: the CPU interpreter ([`interp`]: evaluator, tape, tracer,
//!    renders, reports), the analysis ([`analysis`]: facts of the precision calculus in a
//!    side table), the linter over those facts ([`lint`]), the shader lowering
//!    ([`codegen`]) with its GPU runner ([`gpu`]), and the REPL core ([`repl`]).
//!
//! [`load`] runs steps 1 and 2. The library does no I/O and does not panic on user input:
//! every failure is a [`Diagnostics`] value with source spans.
#![cfg_attr(
    not(test),
    warn(
        clippy::unwrap_used,
        clippy::panic,
        clippy::todo,
        clippy::dbg_macro,
        clippy::print_stdout
    )
)]

pub mod analysis;
pub mod codegen;
pub mod diagnostic;
pub mod eval;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod interp;
pub mod ir;
pub mod lint;
pub mod look;
pub mod render;
pub mod repl;
pub mod report;
pub mod sema;
pub mod span;
pub mod stdlib;
pub mod syntax;

pub use diagnostic::{Diagnostic, Diagnostics};
pub use ir::Scene;
pub use span::{FileId, SourceMap, Span};

/// Parses, checks and lowers one source text added to `files` under `name`.
///
/// Returns the file's id (to render diagnostics against `files`) and the scene or the
/// diagnostics that prevent one.
pub fn load_into(
    files: &mut SourceMap,
    name: &str,
    source: &str,
) -> (FileId, Result<Scene, Diagnostics>) {
    let file = files.add(name, source);
    (file, frontend(file, source))
}

/// Parses, checks and lowers a source text on its own.
///
/// Diagnostics refer to `FileId(1)`: render them against a `SourceMap` to which the same
/// text was added first, as [`load_into`] does.
pub fn load(name: &str, source: &str) -> Result<Scene, Diagnostics> {
    let mut files = SourceMap::new();
    load_into(&mut files, name, source).1
}

fn frontend(file: FileId, source: &str) -> Result<Scene, Diagnostics> {
    let (tree, mut diags) = syntax::parse(file, source);
    let syntax_failed = diags.iter().any(Diagnostic::is_error);
    match sema::lower_file(file, &tree) {
        Ok(scene) if !syntax_failed => Ok(scene),
        Ok(_) => Err(Diagnostics(diags)),
        Err(more) => {
            // After a syntax error, "no scene" and "missing value" are usually echoes of it.
            diags.extend(
                more.into_iter()
                    .filter(|d| !syntax_failed || !matches!(d.code, "E0202" | "E0300")),
            );
            if diags.is_empty() {
                diags.push(Diagnostic::bug("the front end failed without a diagnostic"));
            }
            Err(Diagnostics(diags))
        }
    }
}
