//! The `sdfc` command line: one module per subcommand. This is the only place that prints,
//! reads files and chooses exit codes.

mod check;
mod common;
mod compile;
mod eval;
mod export;
mod facts;
mod lint;
mod precision_map;
mod render;
mod repl;
mod report;
mod trust;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// A compiler and precision linter for signed distance function scenes.
#[derive(Parser, Debug)]
#[command(name = "sdfc", version, about, long_about = None)]
struct Cli {
    /// When to colour diagnostics.
    #[arg(long, value_enum, default_value_t = common::Color::Auto, global = true)]
    color: common::Color,

    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Parse, type-check and lower files; report every problem found.
    ///
    /// Exit status: 0 when every file is clean, 1 when any has an error, 2 on usage errors
    /// or unreadable files.
    Check(check::Args),
    /// Print the field's value at points, one per line.
    Eval(eval::Args),
    /// Compile a scene to a WGSL or GLSL shader.
    ///
    /// Exit status: 0 on success, 1 when the file has errors or cannot be compiled, 2 on
    /// usage errors or unreadable or unwritable files.
    Compile(compile::Args),
    /// Export a scene for another host: a ShaderToy Image-tab program, a self-contained web page.
    ///
    /// Exit status: 0 on success, 1 when the file has errors or cannot be compiled, 2 on
    /// usage errors or unreadable or unwritable files.
    Export(export::Args),
    /// Sphere-trace a scene into a PNG (2D scenes: the distance field).
    Render(render::Args),
    /// Measure tracing settings (ε, step limits, variants, f32 and f64) against a reference.
    Report(report::Args),
    /// Lint scenes: precision, distance-bound and robustness findings.
    ///
    /// Exit status: 0 when nothing at or above the deny level fires, 1 when something does,
    /// 2 on usage errors or unreadable or invalid files.
    Lint(lint::Args),
    /// Print the analysis' facts of a scene and of its named sub-expressions.
    Facts(facts::Args),
    /// Draw a 2D scene's field, its reference distance and their ratio (the paper's
    /// Figure 2) into a PNG, and print the measured minimum ratio.
    PrecisionMap(precision_map::Args),
    /// An interactive session: evaluate expressions, keep definitions, inspect a scene.
    ///
    /// Reads commands line by line, printing only the answers, when standard input is not
    /// a terminal. Exit status: 0, or 1 when an input failed in that mode.
    Repl(repl::Args),
}

/// When the reader of standard output goes away (`sdfc facts x.sdf | head -1`), stop
/// quietly with status 0 instead of reporting the failed write as a crash.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("os error 32") {
            std::process::exit(0);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return match e.kind() {
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion => {
                    ExitCode::SUCCESS
                }
                _ => ExitCode::from(2),
            };
        }
    };
    let color = cli.color.resolve();
    let code = match cli.command {
        Command::Check(args) => check::run(args, color),
        Command::Eval(args) => eval::run(args, color),
        Command::Compile(args) => compile::run(args, color),
        Command::Export(args) => export::run(args, color),
        Command::Render(args) => render::run(args, color),
        Command::Report(args) => report::run(args, color),
        Command::Lint(args) => lint::run(args, color),
        Command::Facts(args) => facts::run(args, color),
        Command::PrecisionMap(args) => precision_map::run(args, color),
        Command::Repl(args) => repl::run(args, cli.color),
    };
    ExitCode::from(code)
}
