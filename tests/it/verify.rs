//! The IR verifier (`ir::verify`): every scene the front end makes passes it, so do the
//! scene-to-scene steps (normalisation, the K1 plan's sub-bodies), and a scene broken on
//! purpose fails it with the body and node named.

use sdfc::analysis::{self, skip::Plan};
use sdfc::ir::verify::verify;
use sdfc::ir::{NodeId, Ty};

use crate::support::*;

fn scenes() -> Vec<(String, sdfc::Scene)> {
    let mut files = sdf_files(&examples_dir());
    for dir in ["ok", "eval", "tape", "stiff", "lint"] {
        files.extend(sdf_files(&data_dir().join(dir)));
    }
    files
        .iter()
        .filter_map(|p| load_file(p).ok().map(|s| (display_name(p), s)))
        .collect()
}

#[test]
fn every_scene_and_every_scene_to_scene_step_verifies() {
    let scenes = scenes();
    assert!(scenes.len() > 80, "only {} scenes", scenes.len());
    let (mut normalized, mut subs) = (0, 0);
    for (name, scene) in &scenes {
        if let Err(e) = verify(scene) {
            panic!("{name}: {e}");
        }
        let a = analysis::analyze(scene, &analysis::Options::default());
        if let Some(plan) = analysis::normalize(a.scene()) {
            let n = analysis::normalized_scene(scene, &plan);
            verify(&n).unwrap_or_else(|e| panic!("{name} normalised: {e}"));
            normalized += 1;
        }
        if let Some(plan) = Plan::new(scene, &a) {
            for leaf in &plan.leaves {
                let sub = sdfc::Scene {
                    field: analysis::skip::sub_body(scene, *leaf),
                    ..scene.clone()
                };
                verify(&sub).unwrap_or_else(|e| panic!("{name} sub-body: {e}"));
                subs += 1;
            }
        }
    }
    assert!(
        normalized > 0 && subs > 0,
        "{normalized} normalised, {subs} sub-bodies"
    );
}

#[test]
fn a_broken_scene_is_named_with_its_node() {
    let scene = load_text(
        "v.sdf",
        "param r: f32 = 1.0 in [0.5, 2.0];\nscene(p: vec3) -> f32 { return sd_sphere(p, r) + p.x; }",
    )
    .expect("loads");
    verify(&scene).expect("a lowered scene verifies");

    let mut bad = scene.clone();
    bad.field.result = NodeId(bad.field.graph.len() as u32 + 5);
    assert!(verify(&bad).is_err(), "a result outside the graph");

    let mut bad = scene.clone();
    bad.field.ret = Ty::Vec3;
    let e = verify(&bad).expect_err("a field returning vec3");
    assert_eq!(e.body, "field");

    let mut bad = scene.clone();
    bad.params.clear();
    let e = verify(&bad).expect_err("a param that does not exist");
    assert!(e.what.contains("param 0"), "{e}");

    let mut bad = scene.clone();
    bad.field.args[0].1 = Ty::Vec2;
    assert!(verify(&bad).is_err(), "a 3D scene reading a 2D point");

    let mut bad = scene.clone();
    bad.functions.clear();
    let e = verify(&bad).expect_err("a call of a function that is not there");
    assert!(e.what.contains("call"), "{e}");
}

/// Scenes broken on purpose, each in one way, with what is broken.
fn broken_scenes() -> Vec<(&'static str, sdfc::Scene)> {
    use sdfc::ir::{MathFn, Node, Op};
    let scene = load_text(
        "v.sdf",
        "param r: f32 = 1.0 in [0.5, 2.0];\n\
         scene(p: vec3) -> f32 { return min(sd_sphere(p, r), p.x + 2.0); }",
    )
    .expect("loads");
    verify(&scene).expect("a lowered scene verifies");
    let mut out = Vec::new();

    let mut bad = scene.clone();
    bad.field.result = NodeId(bad.field.graph.len() as u32 + 5);
    out.push(("a result outside the graph", bad));

    let mut bad = scene.clone();
    bad.field.ret = Ty::Vec3;
    out.push(("a field returning vec3", bad));

    let mut bad = scene.clone();
    bad.params.clear();
    out.push(("a param that does not exist", bad));

    let mut bad = scene.clone();
    bad.field.args[0].1 = Ty::Vec2;
    out.push(("a 3D scene reading a 2D point", bad));

    let mut bad = scene.clone();
    bad.functions.clear();
    out.push(("a call of a function that is not there", bad));

    // `min` of one argument: the evaluators would read only what is there.
    let mut bad = scene.clone();
    let x = bad
        .field
        .graph
        .nodes()
        .find_map(|(id, n)| (n.ty == Ty::F32 && !matches!(n.op, Op::Const(_))).then_some(id));
    let x = x.expect("a scalar node");
    let span = bad.field.graph.span(x);
    let one = bad.field.graph.add(
        Node {
            op: Op::Math(MathFn::Min, vec![x].into()),
            ty: Ty::F32,
        },
        span,
    );
    bad.field.result = one;
    out.push(("`min` of one argument", bad));

    let mut bad = scene.clone();
    bad.dim = 4;
    out.push(("a 4D scene", bad));
    out
}

/// One policy for malformed IR: every back end's checked entry reports a broken scene as
/// the verifier's own error, the same body, node and words.
#[test]
fn every_back_end_reports_a_malformed_scene_alike() {
    use sdfc::codegen::{compile, CodegenError, Options, Stage, Target};
    use sdfc::eval::nodes::{NodeEval, NodeEval32};
    use sdfc::eval::{eval_f32, eval_f64, EvalError, Evaluator32, Evaluator64, Tape};
    let broken = broken_scenes();
    assert!(broken.len() >= 7);
    for (what, bad) in &broken {
        let want = verify(bad).expect_err(what);
        let as_eval = EvalError::Malformed(want.clone());
        let mut got: Vec<(&str, Result<(), EvalError>)> = vec![
            ("eval_f64", eval_f64(bad, &[0.5; 3]).map(drop)),
            ("eval_f32", eval_f32(bad, &[0.5; 3]).map(drop)),
            ("Tape::try_new", Tape::try_new(bad).map(drop)),
            ("Evaluator64::try_new", Evaluator64::try_new(bad).map(drop)),
            ("Evaluator32::try_new", Evaluator32::try_new(bad).map(drop)),
            ("NodeEval::try_new", NodeEval::try_new(bad).map(drop)),
            ("NodeEval32::try_new", NodeEval32::try_new(bad).map(drop)),
        ];
        for target in [Target::Wgsl, Target::Glsl] {
            for stage in [Stage::Fragment, Stage::Vertex, Stage::Compute] {
                let r = match compile(bad, &Options { target, stage }) {
                    Ok(_) => Ok(()),
                    Err(CodegenError::Malformed(e)) => Err(EvalError::Malformed(e)),
                    Err(e) => panic!("{what}: codegen says {e}, not that the IR is malformed"),
                };
                got.push(("codegen::compile", r));
            }
        }
        for (back_end, r) in got {
            assert_eq!(r, Err(as_eval.clone()), "{what}: {back_end}");
        }
    }
}

/// The checked entries accept what verifies, with the values of the plain constructors.
#[test]
fn checked_entries_accept_a_scene_that_verifies() {
    use sdfc::eval::{eval_f64, Evaluator64, Tape};
    let scene = load_text(
        "ok.sdf",
        "scene(p: vec3) -> f32 { return length(p) - 1.0; }",
    )
    .expect("loads");
    assert!(Tape::try_new(&scene).is_ok());
    let mut ev = Evaluator64::try_new(&scene).expect("verifies");
    assert_eq!(ev.field(&[2.0, 0.0, 0.0]), 1.0);
    assert_eq!(eval_f64(&scene, &[0.0, 3.0, 0.0]), Ok(2.0));
}
