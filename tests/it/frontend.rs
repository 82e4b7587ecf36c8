//! Front-end golden tests: `tests/data/ok` must load cleanly, `tests/data/err` must fail with
//! exactly the diagnostics in its snapshot, and every example must load.

use crate::support::*;

#[test]
fn ok_programs_load() {
    let files = sdf_files(&data_dir().join("ok"));
    assert!(
        files.len() >= 10,
        "expected the ok corpus, found {} files",
        files.len()
    );
    let failures: Vec<String> = files
        .iter()
        .filter_map(|f| load_file(f).err().map(|e| format!("{}:\n{e}", f.display())))
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn examples_load() {
    let files = sdf_files(&examples_dir());
    assert!(
        files.len() >= 8,
        "expected at least 8 examples, found {}",
        files.len()
    );
    for f in &files {
        if let Err(e) = load_file(f) {
            panic!("{} does not load:\n{e}", f.display());
        }
    }
}

#[test]
fn error_programs_match_their_snapshots() {
    insta::glob!("../data/err", "*.sdf", |path| {
        let rendered = match load_file(path) {
            Ok(_) => panic!("{} loaded, but it is in the error corpus", path.display()),
            Err(e) => e,
        };
        assert!(
            !rendered.contains("bug["),
            "internal error for {}:\n{rendered}",
            path.display()
        );
        insta::assert_snapshot!(rendered);
    });
}

#[test]
fn the_standard_library_checks_cleanly() {
    let diags = sdfc::sema::check_stdlib();
    assert!(diags.is_empty(), "{:#?}", diags);
}

#[test]
fn the_smallest_programs_work_as_written() {
    let s3 = sdfc::load(
        "a.sdf",
        "scene(p: vec3) -> f32 { return sd_sphere(p - vec3(1.0, 0.0, 0.0), 0.5); }",
    )
    .expect("3D sphere");
    assert_eq!(sdfc::eval::eval_f64(&s3, &[1.0, 0.0, 0.0]), Ok(-0.5));
    assert_eq!(sdfc::eval::eval_f64(&s3, &[3.0, 0.0, 0.0]), Ok(1.5));
    let s2 = sdfc::load(
        "b.sdf",
        "scene(p: vec2) -> f32 { return sd_circle(p - vec2(1.0, 0.0), 0.5); }",
    )
    .expect("2D circle");
    assert_eq!(s2.dim, 2);
    assert_eq!(sdfc::eval::eval_f64(&s2, &[1.0, 2.0]), Ok(1.5));
    assert_eq!(sdfc::eval::eval_f32(&s2, &[1.0, 0.0]), Ok(-0.5));
}

#[test]
fn user_functions_are_inlined_and_shared() {
    // `shape(p)` is called twice with the same argument: one copy of its nodes remains.
    let src = "fn shape(p: vec3) -> f32 { return sd_sphere(p, 1.0) + 0.5 * p.x; }\n\
               scene(p: vec3) -> f32 { return min(shape(p), shape(p)); }";
    let scene = sdfc::load("t.sdf", src).expect("loads");
    let calls = scene
        .field
        .graph
        .nodes()
        .filter(|(_, n)| matches!(n.op, sdfc::ir::Op::Call(..)))
        .count();
    assert_eq!(calls, 1, "the sphere call should be hash-consed");
    assert_eq!(scene.functions.len(), 1);
    assert_eq!(scene.functions[0].name, "sd_sphere");
    // min(x, x) stays (no folding of non-constant min), but is cheap.
    assert_eq!(sdfc::eval::eval_f64(&scene, &[2.0, 0.0, 0.0]), Ok(2.0));
}

#[test]
fn constants_are_folded() {
    let src = "const R = 2.0 * 0.25 + sin(0.0);\nscene(p: vec3) -> f32 { let c = vec3(1.0, 2.0, 3.0).y * R; return length(p) - c; }";
    let scene = sdfc::load("t.sdf", src).expect("loads");
    let consts: Vec<f64> = scene
        .field
        .graph
        .nodes()
        .filter_map(|(_, n)| match n.op {
            sdfc::ir::Op::Const(x) => Some(x.0),
            _ => None,
        })
        .collect();
    assert_eq!(
        consts,
        vec![1.0],
        "only the folded radius should remain, found {consts:?}"
    );
}

#[test]
fn early_return_and_if_chains_select() {
    let src = "scene(p: vec2) -> f32 {\n  if p.x > 1.0 { return 10.0; }\n  let y = if p.y > 0.0 { 1.0 } else if p.y < -1.0 { 2.0 } else { 3.0 };\n  return y;\n}";
    let scene = sdfc::load("t.sdf", src).expect("loads");
    let at = |x: f64, y: f64| sdfc::eval::eval_f64(&scene, &[x, y]).expect("2D");
    assert_eq!(at(2.0, 0.0), 10.0);
    assert_eq!(at(0.0, 0.5), 1.0);
    assert_eq!(at(0.0, -2.0), 2.0);
    assert_eq!(at(0.0, -0.5), 3.0);
}
