//! The emitted shaders on a real GPU driver (in CI: Mesa's lavapipe) against the f32
//! interpreter: the compute entry at thousands of points, the fragment entry as an image.
//!
//! Without any adapter these tests print a loud SKIP; with `CI=true` they fail instead.

use std::sync::OnceLock;

use sdfc::gpu::Gpu;
use sdfc::interp::Evaluator32;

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
                eprintln!("\n*** SKIP: GPU tests need a Vulkan or GL adapter: {e} ***\n");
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

/// The fragment program of `codegen` for 3D scenes, step by step on the f32 interpreter:
/// same camera, same march, same normal and light. The reference for the offscreen render.
fn reference_image(scene: &sdfc::Scene, w: u32, h: u32) -> Vec<u8> {
    use glam::Vec3;
    let cam = scene.camera.unwrap_or(sdfc::gpu::DEFAULT_CAMERA);
    let v3 = |a: [f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
    let (eye, look_at) = (v3(cam.eye), v3(cam.target));
    let mut ev = Evaluator32::new(scene);
    let mut sdf = |p: Vec3| ev.field(&p.to_array());
    let to = look_at - eye;
    let forward = to / to.length().max(1e-12);
    let r0 = forward.cross(Vec3::Y);
    let right = if r0.length() > 1e-6 {
        r0 / r0.length().max(1e-6)
    } else {
        Vec3::X
    };
    let up = right.cross(forward);
    let tan_half = ((cam.fov as f32).to_radians() * 0.5).tan();
    let light = Vec3::new(0.6, 0.8, 0.4).normalize();
    let mut out = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
            let u = (fx * 2.0 - w as f32) / h as f32;
            let v = -((fy * 2.0 - h as f32) / h as f32);
            let rd = (right * u + up * v + forward * (1.0 / tan_half)).normalize();
            let (mut t, mut hit) = (0.0f32, false);
            for _ in 0..128 {
                let d = sdf(eye + rd * t);
                if d.abs() < 0.001 * t {
                    hit = true;
                    break;
                }
                t += d;
                if t > 100.0 {
                    break;
                }
            }
            let mut col =
                Vec3::new(0.08, 0.09, 0.12).lerp(Vec3::new(0.35, 0.4, 0.5), v * 0.5 + 0.5);
            if hit {
                let p = eye + rd * t;
                let e = 0.0005;
                let g = Vec3::new(
                    sdf(p + Vec3::X * e) - sdf(p - Vec3::X * e),
                    sdf(p + Vec3::Y * e) - sdf(p - Vec3::Y * e),
                    sdf(p + Vec3::Z * e) - sdf(p - Vec3::Z * e),
                );
                let n = if g.length() > 1e-12 {
                    g / g.length().max(1e-12)
                } else {
                    Vec3::Z
                };
                let diffuse = n.dot(light).max(0.0);
                col = Vec3::splat(0.85) * (0.15 + 0.85 * diffuse);
            }
            for c in col.to_array() {
                out.push((c.clamp(0.0, 1.0) * 255.0).round() as u8);
            }
            out.push(255);
        }
    }
    out
}

#[test]
fn offscreen_render_matches_the_interpreter() {
    let Some(gpu) = gpu() else { return };
    // Scenes without a `color` function (the reference mirrors the neutral material).
    for name in ["sphere.sdf", "snowman.sdf", "twisted.sdf"] {
        let scene = load_file(&examples_dir().join(name)).expect("loads");
        assert!(scene.color.is_none(), "{name} has a color function");
        let (w, h) = (64, 48);
        let got = gpu
            .render(&scene, w, h, &scene.default_params())
            .expect("render");
        let want = reference_image(&scene, w, h);
        assert_eq!(got.len(), want.len());
        // Pixels where a step lands exactly at the hit threshold may differ in hit/miss;
        // allow 2% of pixels to differ by more than 3/255.
        let bad = got
            .chunks(4)
            .zip(want.chunks(4))
            .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 3))
            .count();
        let share = bad as f64 / (w * h) as f64;
        eprintln!(
            "{name}: {bad} of {} pixels differ by more than 3/255",
            w * h
        );
        assert!(
            share <= 0.02,
            "{name}: {bad} pixels differ ({:.1}%)",
            share * 100.0
        );
        // And the image is not trivially uniform.
        let distinct: std::collections::HashSet<&[u8]> = got.chunks(4).collect();
        assert!(distinct.len() > 10, "{name}: the render looks blank");
    }
}
