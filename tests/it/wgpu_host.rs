//! The README's wgpu host (`examples/wgpu_host.rs`, shown verbatim there) draws what
//! `sdfc render` draws, filling its buffers from `Output::layout` alone.
//!
//! Without an adapter this test prints a loud SKIP; with `CI=true` it fails instead.

use sdfc::render::{render, RenderOptions};

use crate::support::*;

#[allow(dead_code)] // its `main` is for `cargo run --example wgpu_host`
#[path = "../../examples/wgpu_host.rs"]
mod host;

#[test]
fn the_readme_wgpu_host_draws_what_sdfc_render_draws() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README");
    let code = std::fs::read_to_string(root.join("examples/wgpu_host.rs")).expect("host");
    assert!(
        readme.contains(&format!("```rust\n{code}```")),
        "README.md does not show examples/wgpu_host.rs as it is (in a ```rust block)"
    );
    std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    // knobs with a param the shader never reads, ahead of one it does.
    let knobs = std::fs::read_to_string(examples_dir().join("knobs.sdf")).expect("knobs");
    let unused = knobs.replace(
        "param offset:",
        "param unused: vec2 = vec2(7.0, 9.0);\nparam offset:",
    );
    let read = |p: &str| std::fs::read_to_string(p).expect("scene");
    let scenes = [
        ("snowman.sdf", read("examples/snowman.sdf")),
        ("star.sdf", read("examples/star.sdf")),
        ("params.sdf", read("tests/data/ok/params.sdf")),
        ("knobs with an unused param", unused),
        (
            "non-finite 2D field",
            crate::browser::NON_FINITE_2D.to_string(),
        ),
    ];
    let (w, h) = (64u32, 48u32);
    let mut failures = Vec::new();
    for (name, text) in &scenes {
        let scene = load_text(name, text).expect("loads");
        let layout = sdfc::codegen::compile(
            &scene,
            &sdfc::codegen::Options {
                target: sdfc::codegen::Target::Wgsl,
                stage: sdfc::codegen::Stage::Fragment,
            },
        )
        .expect("compiles")
        .layout;
        if name.contains("unused") {
            assert!(
                layout.params.iter().any(|p| !p.used),
                "{name}: every param is read"
            );
        }
        let rgba = match host::draw(&scene, w, h) {
            Ok(p) => p,
            Err(e) if !std::env::var("CI").is_ok_and(|v| v == "true") && name == &"snowman.sdf" => {
                skip_loudly(&format!(
                    "the wgpu host test needs a Vulkan or GL adapter: {e}; it did NOT run"
                ));
                return;
            }
            Err(e) => panic!("{name}: {e}"),
        };
        let cpu = render(
            &scene,
            &RenderOptions {
                width: w as usize,
                height: h as usize,
                ..RenderOptions::default()
            },
            None,
        )
        .expect("cpu render");
        let want = cpu.image.rgb();
        let got: Vec<u8> = rgba.chunks(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
        let off = got
            .chunks(3)
            .zip(want.chunks(3))
            .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 6))
            .count();
        eprintln!(
            "{name}: {off} of {} pixels differ by more than 6/255",
            w * h
        );
        if got.len() != want.len() || off as f64 > 0.02 * f64::from(w * h) {
            failures.push(format!("{name}: {off} pixels differ by more than 6/255"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
