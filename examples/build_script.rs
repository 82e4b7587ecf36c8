//! What a `build.rs` does to compile a scene at build time.
//!
//! In your crate: add `sdfc` under `[build-dependencies]` (with `default-features = false`
//! if you do not need the GPU runner), put this body in `build.rs`, and include the shader
//! with `include_str!(concat!(env!("OUT_DIR"), "/scene.wgsl"))`. Here it runs as an example:
//! `cargo run --example build_script -- examples/snowman.sdf /tmp/out`.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let input = PathBuf::from(args.next().unwrap_or_else(|| "examples/snowman.sdf".into()));
    let out_dir = PathBuf::from(
        args.next()
            .or_else(|| std::env::var("OUT_DIR").ok())
            .unwrap_or_else(|| std::env::temp_dir().display().to_string()),
    );
    // In a build script: rebuild when the scene changes.
    println!("cargo:rerun-if-changed={}", input.display());

    let source = std::fs::read_to_string(&input)?;
    let mut files = sdfc::SourceMap::new();
    let (_, result) = sdfc::load_into(&mut files, &input.display().to_string(), &source);
    let scene = match result {
        Ok(scene) => scene,
        Err(diags) => {
            // Diagnostics with source spans, as `sdfc check` prints them.
            let text =
                sdfc::diagnostic::render(&files, &diags.0, sdfc::diagnostic::ColorChoice::Never);
            return Err(format!("{} has errors:\n{text}", input.display()).into());
        }
    };
    for (stage, name) in [
        (sdfc::codegen::Stage::Fragment, "scene.wgsl"),
        (sdfc::codegen::Stage::Compute, "scene_compute.wgsl"),
    ] {
        let opts = sdfc::codegen::Options {
            target: sdfc::codegen::Target::Wgsl,
            stage,
        };
        let shader = sdfc::codegen::compile(&scene, &opts)?;
        std::fs::write(out_dir.join(name), &shader.code)?;
        eprintln!(
            "wrote {} ({} bytes; params buffer {} bytes)",
            out_dir.join(name).display(),
            shader.bytes,
            shader.uniforms.params_size
        );
    }
    Ok(())
}
