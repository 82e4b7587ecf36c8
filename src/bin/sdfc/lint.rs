//! `sdfc lint FILE... [--min-precision Q] [--max-lipschitz L] [--deny CODE|warnings]
//! [--format human|json|sarif|github]`

use std::path::{Path, PathBuf};

use sdfc::diagnostic::ColorChoice;
use sdfc::lint::{self, format, Config, Level};
use sdfc::span::SourceMap;

use crate::common;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Human,
    Json,
    Sarif,
    Github,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` files to lint; a folder stands for the `.sdf` files directly in it.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Report a precision below Q (SDF004).
    #[arg(long, value_name = "Q", value_parser = common::finite)]
    pub min_precision: Option<f64>,
    /// Report a Lipschitz bound above L (SDF001); default 1.
    #[arg(long, value_name = "L", value_parser = common::finite)]
    pub max_lipschitz: Option<f64>,
    /// Treat a lint (code or name) as an error, or `warnings` for all; repeatable.
    #[arg(long, value_name = "CODE|warnings")]
    pub deny: Vec<String>,
    /// Analyse the field divided by its Lipschitz bound when that exceeds 1.
    #[arg(long)]
    pub normalize: bool,
    /// Prove what the rules leave open over each scene's bounds by subdivision (rules
    /// D0-D12; up to a few seconds a scene): SDF002 and SDF003 then fire only where the proof
    /// fails too, naming the box where it stopped.
    #[arg(long)]
    pub prove: bool,
    /// Theorem 1's δ, the distance from the surface beyond which its precision holds: the
    /// tracer's tolerance ε (hence the alias); default 1e-3.
    #[arg(long, visible_alias = "epsilon", value_name = "D", value_parser = common::positive)]
    pub delta: Option<f64>,
    #[arg(long, value_enum, default_value_t = Format::Human)]
    pub format: Format,
}

/// The `sdfc.toml` next to the file, else the one in the current directory.
pub fn find_config(file: &Path) -> Option<PathBuf> {
    let beside = file.parent().map(|d| d.join("sdfc.toml"));
    beside
        .filter(|p| p.is_file())
        .or_else(|| Some(PathBuf::from("sdfc.toml")).filter(|p| p.is_file()))
}

/// The configuration for one file: defaults, then `sdfc.toml`, then flags.
pub fn config_for(file: &Path, flags: &Args) -> Result<Config, String> {
    let mut config = Config::default();
    if let Some(path) = find_config(file) {
        let bytes = common::read_limited(&path, lint::MAX_CONFIG_BYTES, "configuration files")?;
        let text = String::from_utf8(bytes)
            .map_err(|_| format!("cannot read `{}`: it is not valid UTF-8", path.display()))?;
        config
            .apply_toml(&text)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Some(q) = flags.min_precision {
        config.min_precision = q;
    }
    if let Some(l) = flags.max_lipschitz {
        config.max_lipschitz = l;
    }
    for d in &flags.deny {
        config.deny(d).map_err(|e| e.to_string())?;
    }
    config.normalize |= flags.normalize;
    config.prove |= flags.prove;
    if let Some(d) = flags.delta {
        config.delta = d;
    }
    config.check().map_err(|e| e.to_string())?;
    Ok(config)
}

/// The files `paths` name: a folder gives the `.sdf` files directly in it, sorted by name.
fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for path in paths {
        if !path.is_dir() {
            out.push(path.clone());
            continue;
        }
        let cannot = |e: std::io::Error| format!("cannot read `{}`: {e}", path.display());
        let mut inside = Vec::new();
        for entry in std::fs::read_dir(path).map_err(cannot)? {
            let p = entry.map_err(cannot)?.path();
            if p.extension().is_some_and(|e| e == "sdf") && p.is_file() {
                inside.push(p);
            }
        }
        inside.sort();
        out.extend(inside);
    }
    Ok(out)
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    let mut worst = common::OK;
    let mut files = SourceMap::new();
    let mut all = Vec::new();
    let mut notes = Vec::new();
    let paths = match expand(&args.files) {
        Ok(p) => p,
        Err(msg) => {
            eprintln!("error: {msg}");
            return common::USAGE;
        }
    };
    for path in &paths {
        let config = match config_for(path, &args) {
            Ok(c) => c,
            Err(msg) => {
                eprintln!("error: {msg}");
                return common::USAGE;
            }
        };
        let scene = match common::load(&mut files, path, color) {
            Ok(s) => s,
            Err(code) => {
                worst = worst.max(if code == common::FAILED {
                    common::USAGE
                } else {
                    code
                });
                continue;
            }
        };
        let analysis =
            sdfc::analysis::analyze(&scene, &lint::analysis_options_for(&config, &scene));
        if let Some(n) = analysis.normalize {
            notes.push(format!(
                "{}: normalised: the field is divided by {} (rule {})",
                path.display(),
                n.divisor,
                n.rule
            ));
        }
        let text = files.text(scene.file).to_string();
        let found = lint::lint(&scene, &analysis, &text, &config);
        if found.iter().any(|f| f.level == Level::Error) {
            worst = worst.max(common::FAILED);
        }
        all.extend(found);
    }
    let summary = lint::Summary::of(paths.len(), &all);
    match args.format {
        Format::Human => {
            eprint!("{}", format::human(&files, &all, color));
            for n in &notes {
                eprintln!("note: {n}");
            }
            eprintln!("sdfc lint: {}", summary.line());
        }
        Format::Json => println!("{:#}", format::json_with_summary(&files, &all, &summary)),
        Format::Sarif => println!("{:#}", format::sarif_with_summary(&files, &all, &summary)),
        Format::Github => {
            print!("{}", format::github(&files, &all));
            print!("{}", format::github_summary(&summary));
        }
    }
    worst
}
