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
    assert!(
        !out.code.contains("unused"),
        "a dead param in\n{}",
        out.code
    );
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
    let on = Extras { skip_bounded: true };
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
            let code = compile_with(&scene, &opts, &Extras { skip_bounded: true })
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
