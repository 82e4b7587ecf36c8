//! The sphere tracer: step counts against the precision bound, certificates against exact
//! distances, termination and finiteness on every example and variant.

use sdfc::ir::Aabb;
use sdfc::render::trace::{
    clip_to_box, head_on_step_bound, tracer32, tracer64, Precision, Ray, RayHit, Stop,
    TraceOptions, Variant,
};
use sdfc::render::{trace_frame, RenderOptions};

use crate::support::*;

fn opts(variant: Variant, epsilon: f64, precision: Option<Precision>) -> TraceOptions {
    TraceOptions {
        variant,
        epsilon,
        max_steps: 1024,
        precision,
        ..TraceOptions::default()
    }
}

fn assert_finite(h: &RayHit) {
    assert!(
        h.t.is_finite() && h.value.is_finite() && h.point.iter().all(|x| x.is_finite()),
        "{h:?}"
    );
}

#[test]
fn head_on_at_an_exact_sphere_takes_one_step() {
    let scene = load_file(&examples_dir().join("sphere.sdf")).expect("loads");
    // The sphere is centred at (1, 0, 0) with radius 0.5: from z = 5 the surface is 4.5 away.
    let ray = Ray {
        origin: [1.0, 0.0, 5.0],
        dir: [0.0, 0.0, -1.0],
    };
    for variant in [Variant::Plain, Variant::Certified, Variant::OverRelaxed] {
        for eps in [1e-2, 1e-3, 1e-4] {
            let o = opts(
                variant,
                eps,
                Some(Precision::exact("sd_sphere is exact (rule P0)")),
            );
            let h64 = tracer64(&scene, &o).trace(&ray);
            let h32 = tracer32(&scene, &o).trace(&ray);
            let bound = head_on_step_bound(4.5, 1.0, eps);
            assert_eq!(bound, Some(1));
            for h in [h64, h32] {
                assert_eq!(h.stop, Stop::Converged, "{variant:?} {eps}: {h:?}");
                if variant == Variant::OverRelaxed {
                    // ω = 1.6 overshoots an exact sphere head-on, then falls back: 3 steps.
                    assert!(h.steps <= 3, "{h:?}");
                } else {
                    assert_eq!(Some(h.steps), bound, "{variant:?} {eps}: {h:?}");
                }
                assert!((h.t - 4.5).abs() < eps, "{h:?}");
            }
        }
    }
}

#[test]
fn head_on_steps_stay_within_the_precision_bound() {
    // 0.5 * (exact field) has precision q = 0.5 (rule P4): every step covers half the rest.
    let plane = load_text(
        "half_plane.sdf",
        "scene(p: vec3) -> f32 { return 0.5 * p.y; }",
    )
    .expect("loads");
    let sphere = load_text(
        "half_sphere.sdf",
        "scene(p: vec3) -> f32 { return 0.5 * sd_sphere(p, 1.0); }",
    )
    .expect("loads");
    let q = Precision {
        inside: 0.5,
        outside: 0.5,
        source: "0.5 times an exact field (rule P4)".into(),
    };
    let down = Ray {
        origin: [0.0, 10.0, 0.0],
        dir: [0.0, -1.0, 0.0],
    };
    // The design note's example: d0 = 10, ε = 1e-3 takes 14 steps (bound 15).
    let h = tracer64(&plane, &opts(Variant::Certified, 1e-3, Some(q.clone()))).trace(&down);
    assert_eq!((h.stop, h.steps), (Stop::Converged, 14), "{h:?}");
    assert_eq!(head_on_step_bound(10.0, 0.5, 1e-3), Some(15));
    for eps in [1e-2, 1e-3, 1e-4, 1e-5] {
        for (scene, d0) in [(&plane, 10.0), (&sphere, 9.0)] {
            // The certified stop is `q r + η < q ε`: the bound holds for ε - η / q, with the
            // tracer's η estimate 8 u (1 + |x|∞ + |f|) near the surface (|x| <= 1).
            let bound_for = |u: f64| {
                let eta = 8.0 * u * 2.01;
                head_on_step_bound(0.5 * d0, 0.5, eps - eta / 0.5).expect("bound")
            };
            let bound = bound_for(0.0);
            for (h, bound_eta) in [
                (
                    tracer64(scene, &opts(Variant::Certified, eps, Some(q.clone()))).trace(&down),
                    bound_for(f64::EPSILON),
                ),
                (
                    tracer32(scene, &opts(Variant::Certified, eps, Some(q.clone()))).trace(&down),
                    bound_for(f32::EPSILON as f64),
                ),
            ] {
                assert_eq!(h.stop, Stop::Converged, "{h:?}");
                assert!(
                    h.steps <= bound_eta,
                    "ε = {eps}: {} steps > bound {bound_eta}",
                    h.steps
                );
                assert!(
                    h.steps + 2 >= bound,
                    "the bound is nearly tight here: {h:?}"
                );
            }
        }
    }
    assert_eq!(head_on_step_bound(1e-5, 1.0, 1e-3), Some(0));
    // f32 cannot certify ε = 1e-6 near |x| = 1 (η alone is larger): the ray reaches the
    // surface but claims no hit.
    let sphere_ray = Ray {
        origin: [0.0, 5.0, 0.0],
        dir: [0.0, -1.0, 0.0],
    };
    let exact =
        load_text("s", "scene(p: vec3) -> f32 { return sd_sphere(p, 1.0); }").expect("loads");
    let o = opts(Variant::Certified, 1e-6, Some(Precision::exact("rule P0")));
    let h = tracer32(&exact, &o).trace(&sphere_ray);
    assert!(!h.hit && h.stop == Stop::Stalled, "{h:?}");
    assert!(tracer64(&exact, &o).trace(&sphere_ray).hit);
    assert_eq!(head_on_step_bound(1.0, 0.0, 1e-3), None);
    assert_eq!(head_on_step_bound(1.0, 1.5, 1e-3), None);
}

/// A scene's name, source, precision known by proof, and exact distance to its surface.
type Case = (&'static str, &'static str, Precision, fn([f64; 3]) -> f64);

/// Scenes with a precision known by proof.
fn certified_cases() -> Vec<Case> {
    fn len(p: [f64; 3]) -> f64 {
        (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
    }
    vec![
        (
            "sphere",
            "scene(p: vec3) -> f32 { return sd_sphere(p, 1.0); }",
            Precision::exact("sd_sphere is exact (rule P0)"),
            |p| (len(p) - 1.0).abs(),
        ),
        (
            "half sphere",
            "scene(p: vec3) -> f32 { return 0.5 * sd_sphere(p, 1.0); }",
            Precision {
                inside: 0.5,
                outside: 0.5,
                source: "rule P4".into(),
            },
            |p| (len(p) - 1.0).abs(),
        ),
        (
            "two disjoint spheres",
            "scene(p: vec3) -> f32 { return min(sd_sphere(p - vec3(-1.2, 0.0, 0.0), 0.8), \
             sd_sphere(p - vec3(1.2, 0.3, 0.0), 0.7)); }",
            Precision::exact("min of exact SDFs with disjoint inside boxes (rule M2)"),
            |p| {
                let a = len([p[0] + 1.2, p[1], p[2]]) - 0.8;
                let b = len([p[0] - 1.2, p[1] - 0.3, p[2]]) - 0.7;
                a.min(b).abs()
            },
        ),
    ]
}

#[test]
fn certified_hits_are_within_epsilon_of_the_surface() {
    for (name, src, q, dist) in certified_cases() {
        let scene = load_text(name, src).expect("loads");
        for eps in [1e-2, 1e-3, 1e-4] {
            for f32 in [false, true] {
                let ro = RenderOptions {
                    width: 24,
                    height: 24,
                    float: sdfc::ir::FloatWidth::f32_if(f32),
                    trace: opts(Variant::Certified, eps, Some(q.clone())),
                    ..RenderOptions::default()
                };
                let (frame, notes) = trace_frame(&scene, &ro, None).expect("traces");
                assert!(notes.iter().any(|n| n.contains("certified")), "{notes:?}");
                assert!(frame.hits() > 50, "{name}: too few hits to test");
                for h in frame.rays.iter().filter(|h| h.hit) {
                    let d = dist(h.point);
                    assert!(d < eps, "{name} f32={f32} ε={eps}: d = {d} at {h:?}");
                }
            }
        }
    }
}

#[test]
fn certified_without_a_precision_falls_back_to_plain() {
    let scene = load_file(&examples_dir().join("snowman.sdf")).expect("loads");
    let t = tracer64(&scene, &opts(Variant::Certified, 1e-3, None));
    assert_eq!(t.variant(), Variant::Plain);
    assert_eq!(t.certified_bound(), None);
    assert!(
        t.notes().iter().any(|n| n.contains("certifies nothing")),
        "{:?}",
        t.notes()
    );
}

#[test]
fn reference_refines_to_machine_precision() {
    let scene = load_file(&examples_dir().join("sphere.sdf")).expect("loads");
    // A ray through the sphere off-centre: the analytic hit is t = 5 - sqrt(0.25 - 0.3^2).
    let ray = Ray {
        origin: [1.3, 0.0, 5.0],
        dir: [0.0, 0.0, -1.0],
    };
    let exact = 5.0 - (0.25f64 - 0.09).sqrt();
    let h = tracer64(&scene, &opts(Variant::Reference, 1e-3, None)).trace(&ray);
    assert!(h.hit);
    assert!((h.t - exact).abs() < 1e-12, "{} vs {exact}", h.t);
    let plain = tracer64(&scene, &opts(Variant::Plain, 1e-3, None)).trace(&ray);
    assert!((plain.t - exact).abs() > (h.t - exact).abs());
}

#[test]
fn rays_are_clipped_to_the_bounds() {
    let b = Aabb {
        min: [-1.0; 3],
        max: [1.0; 3],
    };
    let ray = |o: [f64; 3], d: [f64; 3]| Ray { origin: o, dir: d };
    assert_eq!(
        clip_to_box(&ray([0.0, 0.0, 5.0], [0.0, 0.0, -1.0]), &b, 3),
        Some((4.0, 6.0))
    );
    // Parallel to a face, outside the slab: no interval, and no division by zero.
    assert_eq!(
        clip_to_box(&ray([0.0, 2.0, 5.0], [0.0, 0.0, -1.0]), &b, 3),
        None
    );
    let scene = load_file(&examples_dir().join("snowman.sdf")).expect("loads");
    let h =
        tracer64(&scene, &TraceOptions::default()).trace(&ray([0.0, 10.0, 10.0], [0.0, 0.0, 1.0]));
    assert_eq!((h.hit, h.stop, h.steps), (false, Stop::LeftBounds, 0));
    // A zero direction is replaced, not divided by.
    let h = tracer64(&scene, &TraceOptions::default()).trace(&ray([0.0, 0.0, 2.5], [0.0; 3]));
    assert_finite(&h);
}

#[test]
fn normals_are_unit_and_guarded() {
    let scene =
        load_text("s", "scene(p: vec3) -> f32 { return sd_sphere(p, 1.0); }").expect("loads");
    let mut t = tracer64(&scene, &TraceOptions::default());
    let s = 1.0 / 3f64.sqrt();
    for n in [t.normal_central([s, s, s]), t.normal_tetra([s, s, s])] {
        let n = n.expect("a normal");
        for v in n {
            assert!((v - s).abs() < 1e-6, "{n:?}");
        }
    }
    let flat = load_text("c", "scene(p: vec3) -> f32 { return 1.0; }").expect("loads");
    let mut t = tracer64(&flat, &TraceOptions::default());
    assert_eq!(t.normal_central([0.0; 3]), None);
    assert_eq!(t.normal_tetra([0.0; 3]), None);
    let nan = load_text(
        "n",
        "scene(p: vec3) -> f32 { return sqrt(-1.0 - p.x * p.x); }",
    )
    .expect("loads");
    let mut t = tracer64(&nan, &TraceOptions::default());
    assert_eq!(t.normal_tetra([0.0; 3]), None);
}

#[test]
fn every_example_and_variant_terminates_with_finite_results() {
    for path in sdf_files(&examples_dir()) {
        let scene = load_file(&path).expect("examples load");
        if scene.dim != 3 {
            continue;
        }
        for variant in [
            Variant::Plain,
            Variant::Certified,
            Variant::OverRelaxed,
            Variant::Reference,
        ] {
            for f32 in [false, true] {
                let ro = RenderOptions {
                    width: 12,
                    height: 12,
                    float: sdfc::ir::FloatWidth::f32_if(f32),
                    trace: TraceOptions {
                        variant,
                        max_steps: 128,
                        ..TraceOptions::default()
                    },
                    ..RenderOptions::default()
                };
                let (frame, _) = trace_frame(&scene, &ro, None).expect("traces");
                for h in &frame.rays {
                    assert_finite(h);
                    assert!(h.steps <= 128);
                    assert_eq!(
                        h.hit,
                        h.stop == Stop::Converged,
                        "{}: {h:?}",
                        path.display()
                    );
                }
            }
        }
    }
}

#[test]
fn a_field_that_is_nan_stops_every_ray_with_a_reason() {
    let scene = load_file(&data_dir().join("stiff/param_div_zero.sdf")).expect("loads");
    let ro = RenderOptions {
        width: 8,
        height: 8,
        params: vec![(0, [0.0; 4])].into(),
        ..RenderOptions::default()
    };
    let (frame, _) = trace_frame(&scene, &ro, None).expect("traces");
    for h in &frame.rays {
        assert_finite(h);
        assert!(
            matches!(h.stop, Stop::NonFinite | Stop::LeftBounds),
            "{h:?}"
        );
    }
    assert!(frame.rays.iter().any(|h| h.stop == Stop::NonFinite));
}

#[test]
fn over_relaxation_matches_the_reference_on_exact_scenes() {
    for (name, src, q, _) in certified_cases() {
        let scene = load_text(name, src).expect("loads");
        let mk = |variant| RenderOptions {
            width: 24,
            height: 24,
            trace: opts(variant, 1e-4, Some(q.clone())),
            ..RenderOptions::default()
        };
        let (relaxed, _) = trace_frame(&scene, &mk(Variant::OverRelaxed), None).expect("traces");
        let (reference, _) = trace_frame(&scene, &mk(Variant::Reference), None).expect("traces");
        let (plain, _) = trace_frame(&scene, &mk(Variant::Plain), None).expect("traces");
        let mismatch = relaxed
            .rays
            .iter()
            .zip(&reference.rays)
            .filter(|(a, b)| a.hit != b.hit)
            .count();
        assert!(mismatch <= 2, "{name}: {mismatch} pixels disagree");
        // On exact fields ω = 1.6 overshoots near the surface and falls back: it costs at
        // most a few steps more than plain tracing per ray.
        assert!(
            relaxed.mean_steps() < plain.mean_steps() + 3.0,
            "{name}: {} vs {}",
            relaxed.mean_steps(),
            plain.mean_steps()
        );
    }
}

/// Whether the f32 tape is bit-for-bit the f32 reference evaluator here (x86 with SSE2, see
/// `eval::tape`); elsewhere only the f64 traces are compared exactly.
const F32_EXACT: bool = cfg!(all(
    any(target_arch = "x86", target_arch = "x86_64"),
    target_feature = "sse2"
));

#[test]
fn the_wavefront_tracer_traces_exactly_as_the_scalar_tracer() {
    use sdfc::render::{trace_frame_with, Engine, Tracing};
    let mut scenes: Vec<_> = sdf_files(&examples_dir());
    scenes.extend(sdf_files(&data_dir().join("stiff")));
    let mut compared = 0;
    for path in scenes {
        let scene = load_file(&path).expect("loads");
        if scene.dim != 3 {
            continue;
        }
        // A precision the certified variant can run with (these are test settings, not
        // claims about the scenes).
        let q = Precision {
            inside: 0.5,
            outside: 0.5,
            source: "assumed by the test".into(),
        };
        for variant in Variant::ALL {
            for f32 in [false, true] {
                if f32 && !F32_EXACT {
                    continue;
                }
                let ro = RenderOptions {
                    width: 14,
                    height: 12,
                    float: sdfc::ir::FloatWidth::f32_if(f32),
                    trace: TraceOptions {
                        variant,
                        max_steps: 128,
                        precision: Some(q.clone()),
                        ..TraceOptions::default()
                    },
                    ..RenderOptions::default()
                };
                let engine = |tracing| Engine {
                    tracing,
                    skip_bounded: false,
                    ..Engine::default()
                };
                let (scalar, n1) =
                    trace_frame_with(&scene, &ro, &engine(Tracing::Scalar), None).expect("traces");
                let (wave, n2) = trace_frame_with(&scene, &ro, &engine(Tracing::Wavefront), None)
                    .expect("traces");
                assert_eq!(n1, n2);
                for (i, (a, b)) in scalar.rays.iter().zip(&wave.rays).enumerate() {
                    assert_eq!(
                        a,
                        b,
                        "{} {variant:?} f32={f32}: pixel {i} differs",
                        display_name(&path)
                    );
                }
                assert_eq!(scalar, wave);
                compared += 1;
            }
        }
    }
    assert!(compared >= 40, "only {compared} frames compared");
}

/// Points spread over a scene's bounds (a fixed sequence, the same on every run).
fn points_in(b: &Aabb, n: usize) -> Vec<[f64; 3]> {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| std::array::from_fn(|k| b.min[k] + (b.max[k] - b.min[k]) * next()))
        .collect()
}

/// The K1 field and the whole tape at `pts`, in f64.
fn skip_and_whole(scene: &sdfc::Scene, pts: &[[f64; 3]]) -> (Vec<f64>, Vec<f64>, bool) {
    use sdfc::eval::{Tape, Workspace64};
    use sdfc::render::skip::SkipField;
    let skip = SkipField::analyse(scene, &Default::default()).expect("a union with boxes");
    let tape = Tape::new(scene);
    let [xs, ys, zs]: [Vec<f64>; 3] = std::array::from_fn(|k| pts.iter().map(|p| p[k]).collect());
    let mut ws = Workspace64::new();
    let mut k1 = vec![0.0; pts.len()];
    skip.eval(&mut ws, scene.dim, [&xs, &ys, &zs], &mut k1);
    let mut whole = vec![0.0; pts.len()];
    tape.eval_f64(&mut ws, &xs, &ys, &zs, &mut whole)
        .expect("evaluates");
    (k1, whole, skip.is_exact())
}

#[test]
fn k1_skipping_changes_no_value_where_the_operands_are_exact_outside() {
    // A hundred objects, each a union of exact primitives: exact outside (rule U1).
    let scene = load_file(&examples_dir().join("crowd.sdf")).expect("loads");
    let b = scene.bounds.expect("bounds");
    let pts = points_in(&b, 4000);
    let (k1, whole, exact) = skip_and_whole(&scene, &pts);
    assert!(exact, "every operand of crowd.sdf is proven exact outside");
    for (i, (a, w)) in k1.iter().zip(&whole).enumerate() {
        assert_eq!(a.to_bits(), w.to_bits(), "at {:?}: K1 {a} vs {w}", pts[i]);
    }
}

#[test]
fn k1_values_are_distance_bounds_where_operands_are_not_exact() {
    // Half an exact sphere is a distance bound with precision 1/2 (rule P4), not exact: K1
    // may return a value above the union's there, but never above the distance.
    let src = std::fs::read_to_string(data_dir().join("ok/k1_spheres.sdf")).expect("reads");
    let scene = load_text("k1_spheres.sdf", &src).expect("loads");
    let centres: [([f64; 3], f64); 4] = [
        ([-2.0, 0.0, 0.0], 0.5),
        ([2.0, 0.0, 0.0], 0.7),
        ([0.0, 2.0, 0.5], 0.4),
        ([0.0, -2.0, -0.5], 0.6),
    ];
    let dist = |p: [f64; 3]| {
        centres
            .iter()
            .map(|(c, r)| {
                let d: f64 = (0..3).map(|k| (p[k] - c[k]).powi(2)).sum();
                d.sqrt() - r
            })
            .fold(f64::INFINITY, f64::min)
    };
    let b = scene.bounds.expect("bounds");
    let pts = points_in(&b, 4000);
    let (k1, whole, exact) = skip_and_whole(&scene, &pts);
    assert!(!exact, "half spheres are not exact outside");
    let mut raised = 0;
    for (i, p) in pts.iter().enumerate() {
        let (v, w, d) = (k1[i], whole[i], dist(*p));
        // Skipping drops operands of a min: never below the whole field.
        assert!(v >= w, "at {p:?}: K1 {v} below the field {w}");
        // Still a bound: |v| <= the distance to the union's surface (same sign).
        assert!(
            v.abs() <= d.abs() + 1e-12,
            "at {p:?}: K1 {v} exceeds distance {d}"
        );
        assert_eq!(v < 0.0, w < 0.0, "at {p:?}: K1 {v} changed side ({w})");
        if v > w {
            raised += 1;
        }
    }
    assert!(
        raised > 0,
        "the test should reach points where K1 skipped a smaller value"
    );
}

#[test]
fn k1_skips_intersection_operands_outside_their_outside_box() {
    // A slab with three spherical holes: `max(slab, -sphere)` with each `-sphere` exact,
    // negative outside its ball's box. Where the point is outside that box and the best
    // value is at least minus the distance to it, the hole cannot raise the value.
    let src = "bounds box(vec3(-3.0), vec3(3.0));\n\
        scene(p: vec3) -> f32 {\n\
            let slab = sd_box(p, vec3(2.5, 0.5, 2.5));\n\
            let a = -sd_sphere(p - vec3(-1.5, 0.0, 0.0), 0.4);\n\
            let b = -sd_sphere(p - vec3(1.5, 0.0, 0.0), 0.4);\n\
            let c = -sd_sphere(p - vec3(0.0, 0.0, 1.5), 0.4);\n\
            return max(max(slab, a), max(b, c));\n\
        }\n";
    let scene = load_text("holes.sdf", src).expect("loads");
    use sdfc::render::skip::SkipField;
    // The holes' pair `max(b, c)` is one operand (small), with an `outside` box.
    let skip =
        SkipField::analyse(&scene, &Default::default()).expect("the holes have outside boxes");
    assert!(skip.skippable() >= 1, "{}", skip.skippable());
    let pts = points_in(&scene.bounds.expect("bounds"), 4000);
    let (k1, whole, exact) = skip_and_whole(&scene, &pts);
    assert!(exact, "each hole is exact inside");
    for (i, (a, w)) in k1.iter().zip(&whole).enumerate() {
        assert_eq!(a.to_bits(), w.to_bits(), "at {:?}: K1 {a} vs {w}", pts[i]);
    }
}
