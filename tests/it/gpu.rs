//! The emitted shaders on a real GPU driver (in CI: Mesa's lavapipe) against the f32
//! interpreter: the compute entry at thousands of points, the fragment entry as an image.
//!
//! Without any adapter these tests print a loud SKIP on the terminal (outside cargo's
//! capture); with `CI=true` they fail instead.

use std::sync::OnceLock;

use sdfc::eval::Evaluator32;
use sdfc::gpu::Gpu;

use crate::support::*;

/// Relative tolerance of GPU against the f32 interpreter: `|gpu - cpu| <= TOL * (1 + |cpu|)`.
/// Measured on lavapipe: worst case about 3e-7 (one or two f32 steps); real GPUs use faster
/// transcendental functions, hence the margin.
const TOL: f32 = 1e-4;

fn gpu() -> Option<&'static Gpu> {
    static GPU: OnceLock<Option<Gpu>> = OnceLock::new();
    GPU.get_or_init(|| {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
        match Gpu::new() {
            Ok(g) => {
                eprintln!("gpu tests run on: {}", g.describe());
                Some(g)
            }
            Err(e) => {
                if std::env::var("CI").is_ok_and(|v| v == "true") {
                    panic!(
                        "CI=true but no GPU adapter: {e} (install mesa-vulkan-drivers libvulkan1)"
                    );
                }
                skip_loudly(&format!(
                    "GPU tests need a Vulkan or GL adapter: {e}; they did NOT run"
                ));
                None
            }
        }
    })
    .as_ref()
}

/// Fixed-seed points in [-4, 4]^3, plus the origin and points on the axes.
fn points(n: usize, dim: usize) -> Vec<[f32; 3]> {
    let mut seed = 0x9e37_79b9u32;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        (seed as f32 / u32::MAX as f32) * 8.0 - 4.0
    };
    let mut pts = vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    while pts.len() < n {
        pts.push([rnd(), rnd(), rnd()]);
    }
    if dim == 2 {
        for p in &mut pts {
            p[2] = 0.0;
        }
    }
    pts
}

fn compare_compute(gpu: &Gpu, name: &str, scene: &sdfc::Scene) -> Result<f32, String> {
    let pts = points(4096, scene.dim);
    let got = gpu
        .eval_points(scene, &pts, &scene.default_params())
        .map_err(|e| format!("{name}: {e}"))?;
    let mut ev = Evaluator32::new(scene);
    let mut worst = 0.0f32;
    for (p, g) in pts.iter().zip(&got) {
        let c = ev.field(&p[..scene.dim]);
        if c.is_nan() && g.is_nan() {
            continue;
        }
        let err = (g - c).abs() / (1.0 + c.abs());
        let within = err <= TOL; // false for NaN against a number
        if !within {
            return Err(format!(
                "{name}: at {p:?} the GPU gives {g}, the interpreter {c}"
            ));
        }
        worst = worst.max(err);
    }
    Ok(worst)
}

#[test]
fn compute_shader_matches_the_interpreter_on_every_example() {
    let Some(gpu) = gpu() else { return };
    let mut files = sdf_files(&examples_dir());
    files.extend(sdf_files(&data_dir().join("ok")));
    files.extend(sdf_files(&data_dir().join("eval")));
    let mut failures = Vec::new();
    let mut worst = 0.0f32;
    for f in &files {
        let scene = load_file(f).expect("loads");
        match compare_compute(gpu, &display_name(f), &scene) {
            Ok(w) => worst = worst.max(w),
            Err(e) => failures.push(e),
        }
    }
    eprintln!(
        "compute: {} scenes x 4096 points, worst relative error {worst:.2e}",
        files.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Random CSG trees over the library, from a fixed seed.
fn generated_scene(seed: u32) -> String {
    let mut s = seed.wrapping_mul(2_654_435_761).max(1);
    let mut next = move |n: u32| {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s % n
    };
    let prims = [
        "sd_sphere(q, 0.7)",
        "sd_box(q, vec3(0.5, 0.3, 0.6))",
        "sd_torus(q, vec2(0.8, 0.2))",
        "sd_capsule(q, vec3(-0.5, 0.0, 0.0), vec3(0.5, 0.2, 0.0), 0.25)",
        "sd_octahedron(q, 0.8)",
        "sd_round_box(q, vec3(0.6), 0.1)",
    ];
    // (function, extra argument)
    let ops = [
        ("min", ""),
        ("max", ""),
        ("op_subtract", ""),
        ("op_smooth_union", ", 0.3"),
        ("op_chamfer_union", ", 0.2"),
    ];
    let mut body = String::new();
    let n = 3 + next(6);
    for i in 0..n {
        let (x, y, z) = (
            next(30) as f32 / 10.0 - 1.5,
            next(30) as f32 / 10.0 - 1.5,
            next(30) as f32 / 10.0 - 1.5,
        );
        body.push_str(&format!(
            "    let q{i} = rotate_y(p - vec3({x:.1}, {y:.1}, {z:.1}), {a:.2});\n    let d{i} = {};\n",
            prims[next(prims.len() as u32) as usize].replace("(q,", &format!("(q{i},")),
            a = next(628) as f32 / 100.0
        ));
    }
    let mut acc = "d0".to_string();
    for i in 1..n {
        let (op, extra) = ops[next(ops.len() as u32) as usize];
        acc = format!("{op}({acc}, d{i}{extra})");
    }
    format!("scene(p: vec3) -> f32 {{\n{body}    return {acc};\n}}\n")
}

#[test]
fn compute_shader_matches_the_interpreter_on_generated_scenes() {
    let Some(gpu) = gpu() else { return };
    let mut failures = Vec::new();
    for seed in 1..=24 {
        let src = generated_scene(seed);
        let scene = match load_text("gen.sdf", &src) {
            Ok(s) => s,
            Err(e) => panic!("generated scene {seed} does not load:\n{src}\n{e}"),
        };
        if let Err(e) = compare_compute(gpu, &format!("generated {seed}"), &scene) {
            failures.push(format!("{e}\n{src}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Pixels (RGB) whose channels differ by more than `tol`.
fn differing(a: &[u8], b: &[u8], tol: u8) -> usize {
    a.chunks(3)
        .zip(b.chunks(3))
        .filter(|(x, y)| x.iter().zip(y.iter()).any(|(p, q)| p.abs_diff(*q) > tol))
        .count()
}

/// Renders `scene` on the CPU and on the GPU (with the shader's default framing, as the
/// header gives it) and checks that the pictures agree within the f32/f64 tolerance.
fn assert_gpu_matches_cpu(gpu: &Gpu, name: &str, scene: &sdfc::Scene, (w, h): (usize, usize)) {
    use sdfc::render::{render, RenderOptions};
    let cpu = render(
        scene,
        &RenderOptions {
            width: w,
            height: h,
            ..RenderOptions::default()
        },
        None,
    )
    .expect("cpu render");
    let rgba = gpu
        .render(
            scene,
            w as u32,
            h as u32,
            &sdfc::look::frame_camera(scene),
            &scene.default_params(),
        )
        .expect("gpu render");
    let rgb: Vec<u8> = rgba.chunks(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let want = cpu.image.rgb();
    assert_eq!(rgb.len(), want.len());
    // The GPU marches in f32 and takes normals with a fixed step; the CPU reference is
    // f64. Silhouette pixels may flip between hit and miss.
    let coarse = differing(&rgb, want, 24);
    let fine = differing(&rgb, want, 6);
    let n = (w * h) as f64;
    eprintln!(
        "{name}: {fine} pixels differ by more than 6/255, {coarse} by more than 24/255, of {}",
        w * h
    );
    assert!(
        coarse as f64 <= 0.03 * n,
        "{name}: {coarse} pixels differ by more than 24/255"
    );
    assert!(
        fine as f64 <= 0.10 * n,
        "{name}: {fine} pixels differ by more than 6/255"
    );
    let distinct: std::collections::HashSet<&[u8]> = rgb.chunks(3).collect();
    assert!(distinct.len() > 10, "{name}: the render looks blank");
}

#[test]
fn offscreen_render_matches_the_cpu_renderer() {
    let Some(gpu) = gpu() else { return };
    // 3D scenes with and without bounds, a `color` function and a camera, and 2D scenes
    // (the same palette on both sides).
    for name in [
        "sphere.sdf",
        "snowman.sdf",
        "twisted.sdf",
        "material.sdf",
        "gallery.sdf",
        "circle.sdf",
        "star.sdf",
    ] {
        let scene = load_file(&examples_dir().join(name)).expect("loads");
        assert_gpu_matches_cpu(gpu, name, &scene, (64, 48));
    }
    // A 2D view taller than wide widens the region the other way.
    let star = load_file(&examples_dir().join("star.sdf")).expect("loads");
    assert_gpu_matches_cpu(gpu, "star.sdf (tall)", &star, (40, 64));
}

/// Cameras the basis and the field-of-view clamp must treat alike on both sides: looking
/// almost straight down (the "up" vector switches), and a field of view the language
/// allows but the renderers clamp.
#[test]
fn extreme_cameras_render_alike_on_cpu_and_gpu() {
    let Some(gpu) = gpu() else { return };
    let body = "scene(p: vec3) -> f32 {\n\
                    let bar = sd_box(p - vec3(0.8, 0.0, 0.0), vec3(1.2, 0.3, 0.3));\n\
                    let ball = sd_sphere(p - vec3(0.0, 0.0, 1.2), 0.5);\n\
                    return min(min(bar, ball), sd_plane(p, vec3(0.0, 1.0, 0.0), 0.3));\n\
                }\n";
    for (name, camera) in [
        (
            "near-vertical",
            "camera { eye: vec3(0.2, 8.0, 0.15), target: vec3(0.0, 0.0, 0.0), fov: 40.0 }",
        ),
        (
            "straight down",
            "camera { eye: vec3(0.0, 8.0, 0.0), target: vec3(0.0, 0.0, 0.0), fov: 40.0 }",
        ),
        (
            "fov past the clamp",
            "camera { eye: vec3(2.0, 3.0, 4.0), target: vec3(0.0, 0.0, 0.0), fov: 178.0 }",
        ),
    ] {
        let text = format!("{camera}\n{body}");
        let scene = load_text(name, &text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_gpu_matches_cpu(gpu, name, &scene, (48, 48));
    }
}
