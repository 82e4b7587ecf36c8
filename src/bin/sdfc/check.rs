//! `sdfc check FILE...`

use std::path::PathBuf;

use sdfc::diagnostic::ColorChoice;
use sdfc::span::SourceMap;

use crate::common;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` files to check.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    let mut worst = common::OK;
    for path in &args.files {
        let mut files = SourceMap::new();
        if let Err(code) = common::load(&mut files, path, color) {
            worst = worst.max(code);
        }
    }
    worst
}
