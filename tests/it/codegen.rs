//! Shader lowering: every program compiles for every target and stage, the output of a few
//! examples matches its snapshot, and GLSL output passes `glslangValidator` when present.

use std::path::{Path, PathBuf};
use std::process::Command;

use sdfc::codegen::{compile, Options, Output, Stage, Target};

use crate::support::*;

const TARGETS: [Target; 2] = [Target::Wgsl, Target::Glsl];
const STAGES: [Stage; 3] = [Stage::Fragment, Stage::Vertex, Stage::Compute];

fn corpus() -> Vec<PathBuf> {
    let mut files = sdf_files(&examples_dir());
    files.extend(sdf_files(&data_dir().join("ok")));
    files
}

fn compile_file(path: &Path, target: Target, stage: Stage) -> Output {
    let scene =
        load_file(path).unwrap_or_else(|e| panic!("{} does not load:\n{e}", path.display()));
    compile(&scene, &Options { target, stage }).unwrap_or_else(|e| {
        panic!(
            "{} ({target:?}, {stage:?}) does not compile: {e}",
            display_name(path)
        )
    })
}

fn example(name: &str) -> PathBuf {
    examples_dir().join(name)
}

#[test]
fn every_program_compiles_for_every_target_and_stage() {
    let files = corpus();
    assert!(
        files.len() >= 20,
        "expected the examples and the ok corpus, found {}",
        files.len()
    );
    let mut failures = Vec::new();
    for f in &files {
        let scene = load_file(f).unwrap_or_else(|e| panic!("{} does not load:\n{e}", f.display()));
        for target in TARGETS {
            for stage in STAGES {
                match compile(&scene, &Options { target, stage }) {
                    Ok(out) => {
                        assert_eq!(out.bytes, out.code.len());
                        assert!(out.code.starts_with(if target == Target::Glsl {
                            "#version"
                        } else {
                            "// "
                        }));
                        let entry = match (target, stage) {
                            (Target::Glsl, _) => "void main()",
                            (_, Stage::Fragment) => "fn fs_main(",
                            (_, Stage::Vertex) => "fn vs_main(",
                            (_, Stage::Compute) => "fn eval_points(",
                        };
                        assert!(
                            out.code.contains(entry),
                            "{}: no `{entry}` in\n{}",
                            display_name(f),
                            out.code
                        );
                        if stage != Stage::Vertex {
                            assert!(
                                out.code.contains("scene_sdf("),
                                "{}: no scene_sdf",
                                display_name(f)
                            );
                        }
                    }
                    Err(e) => {
                        failures.push(format!("{} ({target:?}, {stage:?}): {e}", display_name(f)))
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn sphere_fragment_wgsl_matches_its_snapshot() {
    let out = compile_file(&example("sphere.sdf"), Target::Wgsl, Stage::Fragment);
    insta::assert_snapshot!(out.code);
}

#[test]
fn circle_fragment_wgsl_matches_its_snapshot() {
    let out = compile_file(&example("circle.sdf"), Target::Wgsl, Stage::Fragment);
    insta::assert_snapshot!(out.code);
}

#[test]
fn snowman_compute_wgsl_matches_its_snapshot() {
    let out = compile_file(&example("snowman.sdf"), Target::Wgsl, Stage::Compute);
    insta::assert_snapshot!(out.code);
}

#[test]
fn crowd_compute_wgsl_matches_its_snapshot() {
    let out = compile_file(&example("crowd.sdf"), Target::Wgsl, Stage::Compute);
    insta::assert_snapshot!(out.code);
}

/// A union of spheres `sd_sphere(p - vec3(x, 0, 0), r)`, one per `(x, r)`, and a box if
/// `with_box`.
fn spheres(at: &[(f64, f64)], with_box: bool) -> String {
    let mut terms: Vec<String> = at
        .iter()
        .map(|(x, r)| format!("sd_sphere(p - vec3({x:?}, 0.0, 0.0), {r:?})"))
        .collect();
    if with_box {
        terms.push("sd_box(p, vec3(0.5))".into());
    }
    let mut e = terms[0].clone();
    for t in &terms[1..] {
        e = format!("min({e}, {t})");
    }
    format!("scene(p: vec3) -> f32 {{\n    return {e};\n}}\n")
}

/// How often `needle` occurs in `code`.
fn count(code: &str, needle: &str) -> usize {
    code.matches(needle).count()
}

/// A union of many operands of one shape becomes one loop over tables of their constants,
/// so each library function is called once, not once per operand; too few alike, or
/// operands of other shapes, stay as written.
#[test]
fn operands_of_one_shape_become_one_loop() {
    for target in TARGETS {
        for stage in [Stage::Fragment, Stage::Compute] {
            let out = compile_file(&example("crowd.sdf"), target, stage);
            let code = &out.code;
            assert!(code.contains(": 100 by `scene_shape_0`."), "{code}");
            for f in ["rotate_y(", "sd_torus(", "sd_round_box(", "sd_capsule("] {
                assert_eq!(
                    count(code, f),
                    2,
                    "{target:?} {stage:?}: {f} defined and called once"
                );
            }
            // The tables: the objects' x and z, and their angles (the last is 2.073).
            assert!(code.contains("scene_table_0_2"), "{code}");
            assert!(code.contains("2.073"), "{code}");
            assert_eq!(
                out.functions, 4,
                "rolled operands are not library functions"
            );
            // Unrolled on request: every object as its own code.
            let scene = load_file(&example("crowd.sdf")).expect("loads");
            let extras = sdfc::codegen::Extras {
                unrolled: true,
                ..Default::default()
            };
            let plain = sdfc::codegen::compile_with(&scene, &Options { target, stage }, &extras)
                .expect("compiles");
            assert!(!plain.code.contains("scene_shape_"));
            assert_eq!(count(&plain.code, "sd_torus("), 101);
        }
    }
    let opts = Options {
        target: Target::Wgsl,
        stage: Stage::Compute,
    };
    let build = |text: &str| {
        let scene = load_text("spheres.sdf", text).expect("loads");
        compile(&scene, &opts).expect("compiles").code
    };
    let three = build(&spheres(&[(1.0, 0.5), (2.0, 0.25), (3.0, 0.125)], false));
    assert!(!three.contains("scene_shape_"), "{three}");
    assert_eq!(count(&three, "sd_sphere("), 4);
    // (Not at x = 0, where `p - vec3(0.0)` folds to `p`: another shape.)
    let four = [(1.0, 0.5), (2.0, 0.25), (3.0, 0.125), (4.0, 0.75)];
    let code = build(&spheres(&four, false));
    assert!(code.contains(": 4 by `scene_shape_0`."), "{code}");
    assert!(!code.contains("after the other operands"), "{code}");
    assert_eq!(count(&code, "sd_sphere("), 2, "{code}");
    // One radius is the same in every sphere: a literal, not a table.
    let same_r: Vec<(f64, f64)> = four.iter().map(|(x, _)| (*x, 0.5)).collect();
    let code = build(&spheres(&same_r, false));
    assert!(code.contains("scene_table_0_0"), "{code}");
    assert!(!code.contains("scene_table_0_1"), "{code}");
    // Another shape beside them is folded first, as written.
    let code = build(&spheres(&four, true));
    assert!(
        code.contains(": 4 by `scene_shape_0`, after the other operands."),
        "{code}"
    );
    assert_eq!(count(&code, "sd_box("), 2, "{code}");
}

/// The identifiers of a text, split at every character that cannot be in one.
fn identifiers(code: &str) -> std::collections::HashSet<&str> {
    code.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| !w.is_empty())
        .collect()
}

/// Whether a function called `name` appears among `words`: naga's namer may append `_` (to
/// names ending in a digit) and `_N` (to overloads).
fn mentions(words: &std::collections::HashSet<&str>, name: &str) -> bool {
    words.iter().any(|w| {
        w.strip_prefix(name).is_some_and(|rest| {
            rest.is_empty()
                || rest
                    .strip_prefix('_')
                    .is_some_and(|n| n.chars().all(|c| c.is_ascii_digit()))
        })
    })
}

#[test]
fn only_the_library_functions_used_are_emitted() {
    let out = compile_file(&example("sphere.sdf"), Target::Wgsl, Stage::Fragment);
    let words = identifiers(&out.code);
    assert!(words.contains("sd_sphere"), "no sd_sphere in\n{}", out.code);
    let others: Vec<&str> = sdfc::stdlib::entries()
        .map(|e| e.name)
        .filter(|&n| n != "sd_sphere" && mentions(&words, n))
        .collect();
    assert!(
        others.is_empty(),
        "unused library functions {others:?} in\n{}",
        out.code
    );
    assert_eq!(out.functions, 1);
}

#[test]
fn mod_is_floored_and_not_the_remainder_operator() {
    let scene = load_text(
        "mod.sdf",
        "scene(p: vec3) -> f32 { return length(mod(p, 2.0) - vec3(1.0)) - 0.5 + mod(p.x, -3.0); }",
    )
    .expect("loads");
    let out = compile(&scene, &Options::default()).expect("compiles");
    assert!(!out.code.contains(" % "), "`%` in\n{}", out.code);
    assert!(out.code.contains("floor("), "no floor in\n{}", out.code);
}

#[test]
fn only_live_params_become_uniforms() {
    let scene = load_text(
        "params.sdf",
        "param unused: f32 = 1.0;\nparam radius: f32 = 0.5;\nparam shift: vec3 = vec3(1.0);\n\
         scene(p: vec3) -> f32 { return sd_sphere(p - shift, radius); }",
    )
    .expect("loads");
    let out = compile(&scene, &Options::default()).expect("compiles");
    assert!(out.code.contains("struct Params"), "{}", out.code);
    let code: Vec<&str> = out.code.lines().filter(|l| !l.starts_with("//")).collect();
    assert!(
        !code.join("\n").contains("unused"),
        "a dead param in\n{}",
        out.code
    );
    // The header says it has no slot, and the layout agrees.
    assert!(
        out.code.contains(
            "params this shader does not read (no slot; later offsets leave no room): unused"
        ),
        "{}",
        out.code
    );
    assert!(!out.layout.params[0].used && out.layout.params[0].offset.is_none());
    // WGSL layout: f32 at 0, vec3 aligned to 16.
    assert!(out.code.contains("offset   0: radius: f32"), "{}", out.code);
    assert!(
        out.code.contains("offset  16: shift: vec3<f32>"),
        "{}",
        out.code
    );
    assert!(out.code.contains("@group(0) @binding(0)"), "{}", out.code);

    let plain = load_file(&example("sphere.sdf")).expect("loads");
    let out = compile(&plain, &Options::default()).expect("compiles");
    assert!(
        !out.code.contains("Params"),
        "Params without params in\n{}",
        out.code
    );
}

#[test]
fn glsl_bindings_follow_the_wgsl_ones() {
    let out = compile_file(&example("snowman.sdf"), Target::Glsl, Stage::Compute);
    assert!(out.code.starts_with("#version 450"), "{}", out.code);
    for binding in ["binding = 0", "binding = 1", "binding = 2"] {
        assert!(
            out.code.contains(binding),
            "no `{binding}` in\n{}",
            out.code
        );
    }
    let out = compile_file(&example("snowman.sdf"), Target::Glsl, Stage::Fragment);
    assert!(out.code.starts_with("#version 300 es\n"), "{}", out.code);
}

#[test]
fn glsl_output_passes_glslang_validator() {
    if !glslang_found("GLSL output") {
        return;
    }
    // Every fragment shader; the vertex shader (which does not depend on the scene) once;
    // the compute kernel (the same code around `scene_sdf`) for a 2D and a 3D scene. Every
    // library function goes through two more scenes that call all of them.
    let mut shaders: Vec<(String, &str, String)> = Vec::new();
    let glsl = |scene: &sdfc::Scene, stage| {
        compile(
            scene,
            &Options {
                target: Target::Glsl,
                stage,
            },
        )
        .expect("compiles")
        .code
    };
    for f in corpus() {
        let scene = load_file(&f).expect("loads");
        let name = display_name(&f);
        if name.ends_with("snowman.sdf") {
            shaders.push((name.clone(), "vert", glsl(&scene, Stage::Vertex)));
        }
        if name.ends_with("snowman.sdf") || name.ends_with("circle.sdf") {
            shaders.push((name.clone(), "comp", glsl(&scene, Stage::Compute)));
        }
        shaders.push((name, "frag", glsl(&scene, Stage::Fragment)));
    }
    for dim in [2, 3] {
        let calls: Vec<String> = sdfc::stdlib::entries()
            .filter_map(call_of)
            .filter(|(d, _)| *d == dim)
            .map(|(_, body)| body)
            .collect();
        let src = format!(
            "scene(p: vec{dim}) -> f32 {{ return {}; }}",
            calls.join(" + ")
        );
        let scene = load_text("library.sdf", &src).expect("loads");
        assert!(scene.functions.len() >= calls.len(), "{src}");
        let name = format!("every {dim}D library function");
        shaders.push((name.clone(), "frag", glsl(&scene, Stage::Fragment)));
        shaders.push((name, "comp", glsl(&scene, Stage::Compute)));
    }
    assert!(shaders.len() >= 40, "{} shaders", shaders.len());

    let dir = std::env::temp_dir().join(format!("sdfc-glslang-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let jobs: Vec<(usize, &(String, &str, String))> = shaders.iter().enumerate().collect();
    let workers = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .clamp(1, 8);
    let failures: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = jobs
            .chunks(jobs.len().div_ceil(workers))
            .map(|chunk| {
                let dir = &dir;
                s.spawn(move || {
                    let mut failures = Vec::new();
                    for (i, (name, ext, code)) in chunk {
                        let path = dir.join(format!("shader{i}.{ext}"));
                        std::fs::write(&path, code).expect("write shader");
                        let result = Command::new("glslangValidator")
                            .arg(&path)
                            .output()
                            .expect("run glslangValidator");
                        if !result.status.success() {
                            failures.push(format!(
                                "{name} ({ext}):\n{}{}\n{code}",
                                String::from_utf8_lossy(&result.stdout),
                                String::from_utf8_lossy(&result.stderr)
                            ));
                        }
                    }
                    failures
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("worker"))
            .collect()
    });
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_color_function_shades_3d_fragments() {
    let out = compile_file(
        &data_dir().join("ok/color.sdf"),
        Target::Wgsl,
        Stage::Fragment,
    );
    assert!(out.code.contains("fn scene_color("), "{}", out.code);
    let out = compile_file(
        &data_dir().join("ok/color.sdf"),
        Target::Wgsl,
        Stage::Compute,
    );
    assert!(!out.code.contains("scene_color"), "{}", out.code);
}

#[test]
fn a_module_naga_rejects_is_an_error_not_a_panic() {
    use sdfc::ir::{BinaryOp, Node, Op, Ty};
    let mut scene = load_file(&example("sphere.sdf")).expect("loads");
    let g = &mut scene.field.graph;
    let span = g.span(scene.field.result);
    // `p < p` on vectors never type-checks, so naga must refuse it.
    let p = g.add(
        Node {
            op: Op::Arg(0),
            ty: Ty::Vec3,
        },
        span,
    );
    let bad = g.add(
        Node {
            op: Op::Binary(BinaryOp::Lt, p, p),
            ty: Ty::Bool,
        },
        span,
    );
    let d = scene.field.result;
    let zero = g.add(
        Node {
            op: Op::Const(sdfc::ir::F64(0.0)),
            ty: Ty::F32,
        },
        span,
    );
    scene.field.result = g.add(
        Node {
            op: Op::Select(bad, d, zero),
            ty: Ty::F32,
        },
        span,
    );
    match compile(&scene, &Options::default()) {
        Err(e @ sdfc::codegen::CodegenError::Validation(_)) => {
            let text = e.to_string();
            assert!(text.contains("internal compiler error"), "{text}");
            // The whole `source()` chain: the function, the expression, and the cause.
            assert!(text.contains("'scene_sdf' is invalid"), "{text}");
            assert!(text.contains("Expression"), "{text}");
            assert!(text.contains("boolean"), "{text}");
        }
        other => panic!("expected a validation error, got {other:?}"),
    }
}

#[test]
fn the_compile_command() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_sdfc"))
            .args(args)
            .env("NO_COLOR", "1")
            .output()
            .expect("run sdfc");
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let sphere = example("sphere.sdf").display().to_string();
    let (code, stdout, _) = run(&["compile", &sphere, "--target", "wgsl"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("@fragment"), "{stdout}");
    let (code, stdout, _) = run(&["compile", &sphere, "--target", "glsl", "--stage", "compute"]);
    assert_eq!(code, 0);
    assert!(stdout.starts_with("#version 450"), "{stdout}");

    let dir = std::env::temp_dir().join(format!("sdfc-compile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("sphere.wgsl");
    let out_s = out.display().to_string();
    let (code, stdout, stderr) = run(&[
        "compile",
        &sphere,
        "--target",
        "wgsl",
        "-o",
        &out_s,
        "--verbose",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.is_empty());
    let written = std::fs::read_to_string(&out).expect("output written");
    assert!(
        stderr.contains(&format!("{} bytes", written.len())),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!("{} lines", written.lines().count())),
        "{stderr}"
    );
    assert!(stderr.contains("1 library function"), "{stderr}");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .expect("read dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left behind");
    let _ = std::fs::remove_dir_all(&dir);

    let err = data_dir().join("err/empty.sdf").display().to_string();
    assert_eq!(run(&["compile", &err, "--target", "wgsl"]).0, 1);
    assert_eq!(
        run(&["compile", "/nonexistent/file.sdf", "--target", "wgsl"]).0,
        2
    );
    assert_eq!(run(&["compile", &sphere]).0, 2, "--target is required");
    assert_eq!(run(&["compile", &sphere, "--target", "hlsl"]).0, 2);
    assert_eq!(
        run(&[
            "compile",
            &sphere,
            "--target",
            "wgsl",
            "-o",
            "/nonexistent/dir/x.wgsl"
        ])
        .0,
        2
    );
}

/// A call of a library entry whose arguments all depend on the point, so none folds away:
/// `p` (or a swizzle of it) for vectors, `p.x` for `f32`s.
fn call_of(entry: &sdfc::stdlib::Entry) -> Option<(usize, String)> {
    let sig = entry.source.split('{').next()?;
    let (params, ret) = sig.split_once(')')?;
    let params = params.split_once('(')?.1;
    let tys: Vec<&str> = params
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.split_once(':').map(|(_, t)| t.trim()).unwrap_or(""))
        .collect();
    let dim = if tys.first() == Some(&"vec2") { 2 } else { 3 };
    let p = "p";
    let args: Vec<String> = tys
        .iter()
        .map(|t| match (*t, dim) {
            ("f32", _) => "(p.x * 0.1 + 0.5)".to_string(),
            ("vec2", 2) | ("vec3", 3) => p.to_string(),
            ("vec2", _) => "p.xy".to_string(),
            ("vec3", _) => "vec3(p, 0.5)".to_string(),
            ("vec4", 2) => "vec4(p, p)".to_string(),
            (_, _) => "vec4(p, 0.5)".to_string(),
        })
        .collect();
    let call = format!("{}({})", entry.name, args.join(", "));
    let body = match ret.split("->").nth(1).map(str::trim)? {
        "f32" => call,
        _ => format!("length({call}) - 1.0"),
    };
    Some((dim, body))
}

#[test]
fn every_library_function_lowers_to_valid_shaders() {
    let mut failures = Vec::new();
    for entry in sdfc::stdlib::entries() {
        let Some((dim, body)) = call_of(entry) else {
            failures.push(format!("cannot read the signature of {}", entry.name));
            continue;
        };
        let src = format!("scene(p: vec{dim}) -> f32 {{ return {body}; }}");
        let scene = match load_text("lib.sdf", &src) {
            Ok(s) => s,
            Err(e) => {
                failures.push(format!("{src}\n{e}"));
                continue;
            }
        };
        for (target, stage) in [
            (Target::Wgsl, Stage::Compute),
            (Target::Glsl, Stage::Fragment),
        ] {
            match compile(&scene, &Options { target, stage }) {
                Ok(out) => {
                    if !mentions(&identifiers(&out.code), entry.name) {
                        failures.push(format!("{src}: no `{}` in the output", entry.name));
                    }
                }
                Err(e) => failures.push(format!("{src} ({target:?}, {stage:?}): {e}")),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn skip_bounded_guards_unions_and_leaves_the_default_output_alone() {
    use sdfc::codegen::{compile_with, Extras};
    let on = Extras {
        skip_bounded: true,
        ..Extras::default()
    };
    for f in corpus() {
        let scene = load_file(&f).expect("loads");
        for target in TARGETS {
            for stage in [Stage::Fragment, Stage::Compute] {
                let opts = Options { target, stage };
                let plain = compile(&scene, &opts).expect("compiles");
                let same = compile_with(&scene, &opts, &Extras::default()).expect("compiles");
                assert_eq!(plain, same, "{}: the default changed", display_name(&f));
                // Validated by naga inside `compile_with`; an error here is a bad module.
                let guarded = compile_with(&scene, &opts, &on).unwrap_or_else(|e| {
                    panic!("{} ({target:?}, {stage:?}): {e}", display_name(&f))
                });
                assert!(
                    guarded.code.contains("skip_bounded: "),
                    "{}: the header does not say what the option did",
                    display_name(&f)
                );
            }
        }
    }
    let crowd = load_file(&example("crowd.sdf")).expect("loads");
    let opts = Options {
        target: Target::Wgsl,
        stage: Stage::Fragment,
    };
    let plain = compile(&crowd, &opts).expect("compiles");
    let guarded = compile_with(&crowd, &opts, &on).expect("compiles");
    assert!(guarded.code.contains("fn scene_part_0"), "{}", guarded.code);
    assert!(guarded.code.contains("values are unchanged"));
    assert!(!plain.code.contains("scene_part_"));
    assert_eq!(
        plain.functions, guarded.functions,
        "parts are not library functions"
    );
    // A single primitive has no union to guard.
    let sphere = load_file(&example("sphere.sdf")).expect("loads");
    let out = compile_with(&sphere, &opts, &on).expect("compiles");
    assert!(
        out.code.contains("skip_bounded: not applied"),
        "{}",
        out.code
    );
}

#[test]
fn skip_bounded_glsl_passes_glslang_validator() {
    use sdfc::codegen::{compile_with, Extras};
    if !glslang_found("skip_bounded GLSL") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("sdfc-glslang-k1-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut failures = Vec::new();
    for name in ["crowd.sdf", "snowman.sdf", "gallery.sdf", "logo.sdf"] {
        let scene = load_file(&example(name)).expect("loads");
        for (stage, ext) in [(Stage::Fragment, "frag"), (Stage::Compute, "comp")] {
            let opts = Options {
                target: Target::Glsl,
                stage,
            };
            let code = compile_with(
                &scene,
                &opts,
                &Extras {
                    skip_bounded: true,
                    ..Extras::default()
                },
            )
            .expect("compiles")
            .code;
            let path = dir.join(format!("{name}.{ext}"));
            std::fs::write(&path, &code).expect("write shader");
            let result = Command::new("glslangValidator")
                .arg(&path)
                .output()
                .expect("run glslangValidator");
            if !result.status.success() {
                failures.push(format!(
                    "{name} ({ext}):\n{}",
                    String::from_utf8_lossy(&result.stdout)
                ));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Whether `glslangValidator` is on PATH; without it the caller skips, saying what went
/// unvalidated, except under CI, which must run the check.
fn glslang_found(what: &str) -> bool {
    let found = Command::new("glslangValidator")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        assert!(
            !std::env::var("CI").is_ok_and(|v| v == "true"),
            "glslangValidator is not on PATH (install glslang-tools); CI must run this test"
        );
        skip_loudly(&format!("glslangValidator is not on PATH; {what} was NOT validated (apt-get install glslang-tools)"));
    }
    found
}

/// A float literal's value as decimal digits (no leading or trailing zeros) and the power of
/// ten of the first digit's place plus one: `0.d1 d2 ... * 10^exp`. `None` for zero.
fn decimal(lit: &str) -> Option<(String, i64)> {
    let (mant, exp) = match lit.find(['e', 'E']) {
        Some(i) => (&lit[..i], lit[i + 1..].parse::<i64>().ok()?),
        None => (lit, 0),
    };
    let (int, frac) = mant.split_once('.').unwrap_or((mant, ""));
    let digits = format!("{int}{frac}");
    let lead = digits.len() - digits.trim_start_matches('0').len();
    let digits = digits.trim_matches('0');
    if digits.is_empty() {
        return None;
    }
    Some((digits.to_string(), int.len() as i64 - lead as i64 + exp))
}

/// Whether the exact decimal value of a literal exceeds `f32::MAX` (whose exact value is
/// 340282346638528859811704183484516925440).
fn above_f32_max(lit: &str) -> bool {
    let Some((digits, exp)) = decimal(lit) else {
        return false;
    };
    let max = ("34028234663852885981170418348451692544", 39);
    exp > max.1 || (exp == max.1 && digits.as_str() > max.0)
}

/// The numeric literals of shader text (outside identifiers, without their suffix).
fn float_literals(code: &str) -> Vec<String> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    while i < b.len() {
        let starts = (b[i].is_ascii_digit()
            || (b[i] == b'.' && b.get(i + 1).is_some_and(u8::is_ascii_digit)))
            && (i == 0 || !ident(b[i - 1]));
        if !starts {
            i += 1;
            continue;
        }
        let s = i;
        while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
            i += 1;
        }
        if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
            let mut j = i + 1;
            if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                j += 1;
            }
            if j < b.len() && b[j].is_ascii_digit() {
                i = j;
                while i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
            }
        }
        out.push(code[s..i].to_string());
        while i < b.len() && ident(b[i]) {
            i += 1;
        }
    }
    out
}

#[test]
fn the_literal_scanner_finds_what_other_compilers_reject() {
    let code = "let a = 340282350000000000000000000000000000000f; b = 3.4028235e38; c = \
                3.4028234e38; d = 170141170000000000000000000000000000000f * 2f; e = 1e-30; \
                vec3_2 x0 = 0.5 0x7f;";
    let lits = float_literals(code);
    assert_eq!(
        lits,
        [
            "340282350000000000000000000000000000000",
            "3.4028235e38",
            "3.4028234e38",
            "170141170000000000000000000000000000000",
            "2",
            "1e-30",
            "0.5",
            "0"
        ]
    );
    let bad: Vec<&String> = lits.iter().filter(|l| above_f32_max(l)).collect();
    assert_eq!(
        bad,
        ["340282350000000000000000000000000000000", "3.4028235e38"]
    );
    assert!(!above_f32_max("340282346638528859811704183484516925440"));
    assert!(above_f32_max("340282346638528859811704183484516925440.5"));
}

/// Every literal of every output, with and without `skip_bounded`, is within f32's range
/// (some WGSL compilers reject `3.4028235e38`, the shortest decimal of `f32::MAX`, because
/// its exact value exceeds it), and no output spells an infinity or a NaN.
#[test]
fn emitted_literals_are_within_f32_range_everywhere() {
    use sdfc::codegen::{compile_with, Extras};
    let mut failures = Vec::new();
    let mut guarded = 0;
    for f in corpus() {
        let scene = load_file(&f).expect("loads");
        for target in TARGETS {
            for stage in STAGES {
                for skip_bounded in [false, true] {
                    let opts = Options { target, stage };
                    let Ok(out) = compile_with(
                        &scene,
                        &opts,
                        &Extras {
                            skip_bounded,
                            ..Extras::default()
                        },
                    ) else {
                        continue;
                    };
                    guarded += usize::from(out.code.contains("scene_part_0"));
                    // The header comment is no code.
                    let body: String = out
                        .code
                        .lines()
                        .filter(|l| !l.trim_start().starts_with("//"))
                        .collect::<Vec<_>>()
                        .join("\n");
                    let words = identifiers(&body);
                    for bad in ["inf", "nan", "NaN", "INF", "infinity"] {
                        if words.contains(bad) {
                            failures.push(format!(
                                "{} ({target:?}, {stage:?}, skip {skip_bounded}): `{bad}`",
                                display_name(&f)
                            ));
                        }
                    }
                    for lit in float_literals(&body) {
                        if above_f32_max(&lit) {
                            failures.push(format!(
                                "{} ({target:?}, {stage:?}, skip {skip_bounded}): {lit}",
                                display_name(&f)
                            ));
                        }
                    }
                }
            }
        }
    }
    assert!(
        guarded > 0,
        "no output was guarded: the scan saw no K1 code"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The numbers after `default` in a header line.
fn header_default(code: &str, field: &str) -> Vec<f32> {
    let line = code
        .lines()
        .find(|l| l.starts_with("//") && l.contains(&format!(": {field}: ")))
        .unwrap_or_else(|| panic!("no header line for `{field}`:\n{code}"));
    let at = line
        .find("default ")
        .unwrap_or_else(|| panic!("`{field}` has no default: {line}"));
    line[at + 8..]
        .trim_end_matches(')')
        .trim_matches(['(', ')'])
        .split(", ")
        .map(|x| {
            x.parse::<f32>()
                .unwrap_or_else(|_| panic!("`{x}` in {line}"))
        })
        .collect()
}

/// Fed the header's defaults, a host draws what `sdfc render` draws: in 3D the defaults are
/// the CPU renderer's camera, in 2D its region (centre and half extents).
#[test]
fn the_header_defaults_are_the_cpu_renderers_camera() {
    use sdfc::render::{camera_for, view_2d};
    let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    for f in sdf_files(&examples_dir()) {
        let scene = load_file(&f).expect("loads");
        for target in TARGETS {
            let out = compile_file(&f, target, Stage::Fragment);
            let name = display_name(&f);
            if scene.dim == 3 {
                let cam = camera_for(&scene);
                assert_eq!(header_default(&out.code, "eye"), f32s(&cam.eye), "{name}");
                assert_eq!(
                    header_default(&out.code, "look_at"),
                    f32s(&cam.target),
                    "{name}"
                );
                assert_eq!(header_default(&out.code, "fov"), f32s(&[cam.fov]), "{name}");
            } else {
                // The CPU's view of a square image: centre, and a pixel of 2 * half / side.
                let (c, px) = view_2d(&scene, 100, 100);
                assert_eq!(header_default(&out.code, "eye"), f32s(&c), "{name}");
                let half = header_default(&out.code, "look_at");
                let side = 2.0 * half[0].max(half[1]) as f64 / 100.0;
                assert!((side - px).abs() <= 1e-6 * px, "{name}: {half:?} vs {px}");
                // ... and of a wide and a tall one.
                for (w, h) in [(300, 100), (100, 300)] {
                    let (_, px) = view_2d(&scene, w, h);
                    let shader =
                        (2.0 * half[0] as f64 / w as f64).max(2.0 * half[1] as f64 / h as f64);
                    assert!((shader - px).abs() <= 1e-6 * px, "{name} {w}x{h}");
                }
            }
        }
    }
}

#[test]
fn the_layout_matches_its_snapshots() {
    for (name, target, stage) in [
        ("knobs.sdf", Target::Glsl, Stage::Fragment),
        ("snowman.sdf", Target::Wgsl, Stage::Fragment),
        ("star.sdf", Target::Glsl, Stage::Fragment),
        ("crowd.sdf", Target::Wgsl, Stage::Compute),
        ("sphere.sdf", Target::Glsl, Stage::Vertex),
    ] {
        let out = compile_file(&example(name), target, stage);
        let json = serde_json::to_string_pretty(&out.layout).expect("serialises");
        insta::assert_snapshot!(
            format!(
                "layout_{}_{target:?}_{stage:?}",
                name.trim_end_matches(".sdf")
            ),
            json
        );
    }
}

/// The layout, the `UniformLayout`, the code and its header agree, for every program,
/// target and stage: every buffer the code declares is listed with its GLSL block name,
/// every live param's offset is the header's, and the defaults are the header's.
#[test]
fn the_layout_agrees_with_the_code_and_the_header() {
    for f in corpus() {
        let scene = load_file(&f).expect("loads");
        let name = display_name(&f);
        for target in TARGETS {
            for stage in STAGES {
                let Ok(out) = compile(&scene, &Options { target, stage }) else {
                    continue;
                };
                let l = &out.layout;
                let header: Vec<&str> = out.code.lines().filter(|x| x.starts_with("//")).collect();
                let header = header.join("\n");
                for b in &l.buffers {
                    let mention =
                        format!("{} at @group({}) @binding({})", b.name, b.group, b.binding);
                    let mention = if b.kind == "uniform" {
                        format!("{} at @group({}) @binding({})", b.ty, b.group, b.binding)
                    } else {
                        mention
                    };
                    assert!(
                        header.contains(&mention),
                        "{name}: `{mention}` not in\n{header}"
                    );
                    match (&b.glsl_block, target) {
                        (Some(block), Target::Glsl) => {
                            assert!(
                                out.code.contains(&format!("uniform {block}"))
                                    || out.code.contains(&format!("buffer {block}")),
                                "{name}: block {block} not declared"
                            );
                            assert!(
                                header.contains(&format!("GLSL block `{block}`")),
                                "{name}: {block} not in the header"
                            );
                        }
                        (None, Target::Wgsl) => {}
                        other => panic!("{name} ({target:?}): GLSL block {other:?}"),
                    }
                }
                let live: Vec<(usize, u32)> = l
                    .params
                    .iter()
                    .enumerate()
                    .filter_map(|(i, p)| Some((i, p.offset?)))
                    .collect();
                if stage != Stage::Vertex {
                    assert_eq!(live, out.uniforms.params, "{name} ({target:?}, {stage:?})");
                }
                for p in l.params.iter().filter(|p| p.used) {
                    let line = format!("offset {:>3}: {}: {}", p.offset.unwrap_or(0), p.name, p.ty);
                    assert!(header.contains(&line), "{name}: `{line}` not in\n{header}");
                }
                assert_eq!(l.params.len(), scene.params.len());
                match stage {
                    Stage::Fragment => {
                        let d = l.defaults.as_ref().expect("fragment defaults");
                        if scene.dim == 3 {
                            assert_eq!(header_default(&out.code, "eye"), d.eye.to_vec(), "{name}");
                            assert_eq!(
                                header_default(&out.code, "look_at"),
                                d.look_at.to_vec(),
                                "{name}"
                            );
                        }
                        assert_eq!(l.invocation.vertices, Some(3));
                        assert!(header.contains("draw: 3 vertices"), "{name}");
                        assert!(header.contains("not an sRGB one"), "{name}");
                        assert_eq!(l.frame.len(), 4);
                    }
                    Stage::Vertex => assert!(l.buffers.is_empty(), "{name}: {:?}", l.buffers),
                    Stage::Compute => {
                        assert_eq!(l.invocation.workgroup_size, Some([64, 1, 1]));
                        assert!(l.defaults.is_none());
                    }
                }
            }
        }
    }
}

/// ShaderToy's uniforms, as the site declares them before an Image-tab program.
const SHADERTOY_PRELUDE: &str = "#version 300 es
precision highp float;
precision highp int;
precision mediump sampler3D;
uniform vec3 iResolution;
uniform float iTime;
uniform float iTimeDelta;
uniform float iFrameRate;
uniform int iFrame;
uniform float iChannelTime[4];
uniform vec3 iChannelResolution[4];
uniform vec4 iMouse;
uniform sampler2D iChannel0;
uniform sampler2D iChannel1;
uniform sampler2D iChannel2;
uniform sampler2D iChannel3;
uniform vec4 iDate;
uniform float iSampleRate;
";

const SHADERTOY_MAIN: &str = "
out vec4 shadertoy_out_color;
void main() {
    vec4 color = vec4(0.0);
    mainImage(color, gl_FragCoord.xy);
    shadertoy_out_color = color;
}
";

/// Every example's ShaderToy program compiles inside a wrapper that declares ShaderToy's
/// uniforms and calls `mainImage`, as the site does.
#[test]
fn shadertoy_programs_compile_in_a_shadertoy_wrapper() {
    let mut programs = Vec::new();
    for f in sdf_files(&examples_dir()) {
        let scene = load_file(&f).expect("loads");
        let program = sdfc::codegen::shadertoy(&scene)
            .unwrap_or_else(|e| panic!("{}: {e}", display_name(&f)));
        assert!(program.contains("void mainImage(out vec4 fragColor, in vec2 fragCoord)"));
        for forbidden in ["#version", "uniform ", "layout(", "void main()"] {
            assert!(
                !program.contains(forbidden),
                "{}: `{forbidden}` in the program",
                display_name(&f)
            );
        }
        for p in scene.params.iter() {
            assert!(
                program.contains(&format!("PARAM_{} = ", p.name)),
                "{}: param `{}` is no named constant",
                display_name(&f),
                p.name
            );
        }
        for lit in float_literals(&program) {
            assert!(!above_f32_max(&lit), "{}: {lit}", display_name(&f));
        }
        programs.push((display_name(&f), program));
    }
    let snowman = &programs
        .iter()
        .find(|(n, _)| n.contains("snowman"))
        .expect("snowman")
        .1;
    assert!(
        snowman.contains("mod(iTime, "),
        "`time` does not follow iTime"
    );
    if !glslang_found("ShaderToy programs") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("sdfc-shadertoy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut failures = Vec::new();
    for (name, program) in &programs {
        let path = dir.join(format!("{}.frag", name.replace(['/', '.'], "_")));
        std::fs::write(
            &path,
            format!("{SHADERTOY_PRELUDE}{program}{SHADERTOY_MAIN}"),
        )
        .expect("write shader");
        let result = Command::new("glslangValidator")
            .arg(&path)
            .output()
            .expect("run glslangValidator");
        if !result.status.success() {
            failures.push(format!(
                "{name}:\n{}",
                String::from_utf8_lossy(&result.stdout)
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// `compile --layout` writes the library's layout as JSON beside the shader; `export
/// --shadertoy` writes the library's program; bad uses are usage errors.
#[test]
fn the_layout_and_export_commands() {
    let dir = std::env::temp_dir().join(format!("sdfc-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let knobs = example("knobs.sdf");
    let knobs_s = knobs.display().to_string();
    let json = dir.join("layout.json");
    let json_s = json.display().to_string();
    let shader = dir.join("knobs.frag");
    let shader_s = shader.display().to_string();
    let (code, _, stderr) = sdfc(&[
        "compile", &knobs_s, "--target", "glsl", "-o", &shader_s, "--layout", &json_s,
    ]);
    assert_eq!(code, 0, "{stderr}");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("layout written"))
            .expect("valid JSON");
    let lib = compile_file(&knobs, Target::Glsl, Stage::Fragment);
    assert_eq!(
        std::fs::read_to_string(&json).expect("layout written"),
        serde_json::to_string_pretty(&lib.layout).expect("serialises") + "\n"
    );
    assert!(written["buffers"][0]["glsl_block"].is_string(), "{written}");
    assert_eq!(std::fs::read_to_string(&shader).expect("shader"), lib.code);
    let (code, _, stderr) = sdfc(&[
        "compile", &knobs_s, "--target", "glsl", "-o", &json_s, "--layout", &json_s,
    ]);
    assert_eq!(code, 2, "{stderr}");

    let toy = dir.join("knobs.glsl");
    let toy_s = toy.display().to_string();
    let (code, _, stderr) = sdfc(&["export", &knobs_s, "--shadertoy", &toy_s]);
    assert_eq!(code, 0, "{stderr}");
    let scene = load_file(&knobs).expect("loads");
    assert_eq!(
        std::fs::read_to_string(&toy).expect("program written"),
        sdfc::codegen::shadertoy(&scene).expect("exports")
    );
    let page = dir.join("knobs.html");
    let page_s = page.display().to_string();
    let (code, _, stderr) = sdfc(&["export", &knobs_s, "--html", &page_s]);
    assert_eq!(code, 0, "{stderr}");
    let page = std::fs::read_to_string(&page).expect("page written");
    assert!(page.contains("getContext('webgl2'"), "no WebGL2 canvas");
    assert!(page.contains("getContext('webgpu')"), "no WebGPU path");
    assert!(page.contains("<li>scene: "), "no facts in the panel");
    assert!(page.contains(r#""glsl_block":"Params_block_0Fragment""#));
    for p in ["radius", "blend", "spin", "gap", "offset"] {
        assert!(
            page.contains(&format!(r#""name":"{p}""#)),
            "no slider for {p}"
        );
    }
    assert!(!page.contains("http://") && !page.contains("https://"));
    let (code, _, stderr) = sdfc(&["export", &knobs_s]);
    assert_eq!(code, 2, "{stderr}");
    let (code, _, stderr) = sdfc(&["export", &knobs_s, "--shadertoy", &knobs_s]);
    assert_eq!(code, 2, "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The 3D fragment stage calls the field at one place (the march and the normal share one
/// loop): a software renderer inlines each call site, so each would copy the whole field
/// (first frames in SwiftShader took several times longer with six).
#[test]
fn the_3d_fragment_stage_calls_the_field_once() {
    use sdfc::codegen::{compile_with, Extras};
    let mut checked = 0;
    for path in corpus() {
        let scene = load_file(&path).expect("loads");
        if scene.dim != 3 {
            continue;
        }
        for target in [Target::Wgsl, Target::Glsl] {
            for skip_bounded in [false, true] {
                let opts = Options {
                    target,
                    stage: Stage::Fragment,
                };
                let out = compile_with(
                    &scene,
                    &opts,
                    &Extras {
                        skip_bounded,
                        ..Extras::default()
                    },
                )
                .expect("compiles");
                let body = out
                    .code
                    .split_once("fs_main(")
                    .or_else(|| out.code.split_once("void main("))
                    .map(|(_, b)| b)
                    .expect("an entry point");
                let calls = body.matches("scene_sdf(").count();
                assert_eq!(
                    calls,
                    1,
                    "{}: {calls} calls of scene_sdf in the entry point",
                    display_name(&path)
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 20, "only {checked} 3D shaders checked");
}
