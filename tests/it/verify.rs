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
