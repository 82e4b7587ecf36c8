//! The prover (rules D0-D13, `sdfc::analysis::prove`) on scenes built to defeat it: every
//! proven claim is hunted by pairs and steepest-pair climbs and checked against the
//! brute-force reference distance with the params at their defaults and range ends; the
//! claims themselves are a reviewed snapshot.

use sdfc::analysis::prove::{Budget, Claim, Proof};
use sdfc::analysis::reference::ZeroSet;
use sdfc::analysis::{self, Analysis, Rule};
use sdfc::eval::nodes::NodeEval;

use crate::support::{data_dir, display_name, load_file, sdf_files};

fn opts() -> analysis::Options {
    analysis::Options {
        prove: Some(Budget {
            evals: 30_000,
            max_depth: 24,
            work: 6_000_000,
        }),
        ..analysis::Options::default()
    }
}

fn claim(c: &Claim) -> String {
    match c {
        Claim::Proven { value, .. } => format!("{value:.4}"),
        Claim::Unknown { why, .. } => format!("unknown ({why:?})"),
        Claim::NotAsked => "-".into(),
    }
}

fn proof_line(p: &Proof) -> String {
    format!(
        "L {}; outside {}; inside {}{}{}",
        claim(&p.lipschitz),
        claim(&p.outside),
        claim(&p.inside),
        if p.continuous { "; D0" } else { "" },
        if p.witness.is_some() { "; witness" } else { "" }
    )
}

/// Uniform numbers in [0, 1) from a seed (a linear congruential generator).
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut seed = seed;
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn analyse(name: &str) -> (sdfc::Scene, Analysis) {
    let path = data_dir().join("prove").join(name);
    let scene = load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    let a = analysis::analyze(&scene, &opts());
    (scene, a)
}

#[test]
fn proofs_over_the_bounds_hold_against_the_reference() {
    let mut lines = Vec::new();
    for path in sdf_files(&data_dir().join("prove")) {
        let name = display_name(&path);
        let src = std::fs::read_to_string(&path).expect("read");
        let scene = load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let a = analysis::analyze(&scene, &opts());
        let proof = a
            .proof
            .as_ref()
            .unwrap_or_else(|| panic!("{name}: no proof ran"));
        lines.push(format!("{name}: {}", proof_line(proof)));
        if let Err(r) = crate::hunt::hunt_with(&name, &src, 0x9f00f, true, &opts()) {
            panic!("{name}: {}", r.what);
        }
    }
    insta::assert_snapshot!(lines.join("\n"));
}

/// At the default budget the precision phase works in two halves of the domain (on two
/// threads where there are two cores), stage 2 measuring from the surface points of both:
/// the scenes of `tests/data/prove_default` are proven there, and every claim holds
/// against the reference. One has chamfers the prover reads piece by piece (rule D10) and
/// is even in x and z (rule D13); one has a param range.
#[test]
fn proofs_at_the_default_budget_hold_against_the_reference() {
    let mut lines = Vec::new();
    for path in sdf_files(&data_dir().join("prove_default")) {
        let name = display_name(&path);
        let src = std::fs::read_to_string(&path).expect("read");
        let scene = load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let opts = analysis::Options {
            prove: Some(Budget::for_dim(scene.dim)),
            ..analysis::Options::default()
        };
        let a = analysis::analyze(&scene, &opts);
        let proof = a
            .proof
            .as_ref()
            .unwrap_or_else(|| panic!("{name}: no proof ran"));
        assert!(
            proof.outside.value().is_some_and(|q| q > 0.0),
            "{name}: {:?}",
            proof.outside
        );
        lines.push(format!(
            "{name}: {}; mirrored {:?}",
            proof_line(proof),
            proof.mirrored
        ));
        if let Err(r) = crate::hunt::hunt_with(&name, &src, 0x9f01f, true, &opts) {
            panic!("{name}: {}", r.what);
        }
    }
    insta::assert_snapshot!(lines.join("\n"));
}

#[test]
fn figure2_gets_a_proven_precision_on_both_sides() {
    let (_, a) = analyse("figure2.sdf");
    let f = a.scene();
    let (q_out, q_in) = (f.q_out.expect("q outside"), f.q_in.expect("q inside"));
    assert!(q_out.0 >= 0.2 && q_in.0 >= 0.2, "{q_out:?} {q_in:?}");
    // Outside, the rules combine the prover's figure for `max(right, lower)` with the
    // circle's (rule D12, then M1) where that beats the scene's own proof.
    assert!(matches!(q_out.1, Rule::D2D4 | Rule::M1), "{q_out:?}");
    assert_eq!(q_in.1, Rule::D2D4);
    let proof = a.proof.as_ref().expect("a proof");
    assert!(
        proof.outside.value().is_some_and(|q| q >= 0.2),
        "{:?}",
        proof.outside
    );
}

/// The reference's smallest `|f| / (d - h)` on one side: what a claimed q may not exceed.
fn measured_min_ratio(scene: &sdfc::Scene, outside: bool) -> f64 {
    let dom = scene.bounds.expect("bounds");
    let dim = scene.dim;
    let ev = NodeEval::new(scene);
    let field = |p: &[f64]| ev.field_nodes(p)[scene.field.result.index()].x;
    let mut big = dom;
    for k in 0..dim {
        big.min[k] -= 1.0;
        big.max[k] += 1.0;
    }
    let zs = ZeroSet::sample(&field, &big, dim, 256);
    let h = zs.resolution();
    let mut min = f64::INFINITY;
    let n = 200;
    for i in 0..n {
        for j in 0..n {
            let x = dom.min[0] + (dom.max[0] - dom.min[0]) * (i as f64 + 0.5) / n as f64;
            let y = dom.min[1] + (dom.max[1] - dom.min[1]) * (j as f64 + 0.5) / n as f64;
            let v = field(&[x, y]);
            if (v > 0.0) != outside || v == 0.0 {
                continue;
            }
            let d = zs.distance(&[x, y]);
            if d > 4.0 * h {
                min = min.min(v.abs() / (d - h));
            }
        }
    }
    min
}

/// The checks can fail: three times the proven figure is refuted by the reference.
#[test]
fn a_tripled_precision_claim_is_refuted_by_the_reference() {
    let (scene, a) = analyse("figure2.sdf");
    let q = a.scene().q_out.expect("q outside").0;
    let measured = measured_min_ratio(&scene, true);
    assert!(q <= measured, "proven {q} above the measured {measured}");
    assert!(3.0 * q > measured, "3 x {q} is not refuted by {measured}");
}

#[test]
fn discontinuous_fields_are_never_proven_and_get_a_witness() {
    for name in ["jump_on_face.sdf", "select_jump.sdf", "small_jump.sdf"] {
        let (scene, a) = analyse(name);
        let p = a.proof.as_ref().expect("proof");
        assert!(!p.continuous, "{name}");
        for c in [&p.lipschitz, &p.outside, &p.inside] {
            assert!(c.value().is_none(), "{name}: {}", proof_line(p));
        }
        assert!(a.scene().lipschitz.is_none(), "{name}");
        if name != "select_jump.sdf" {
            let w = p.witness.expect("a witness across the jump");
            let ev = NodeEval::new(&scene);
            let f = |x: [f64; 3]| ev.field_nodes(&x[..2])[scene.field.result.index()].x;
            let d = ((w.a[0] - w.b[0]).powi(2) + (w.a[1] - w.b[1]).powi(2)).sqrt();
            assert!((f(w.a) - f(w.b)).abs() > d, "{w:?}");
            assert!(w.slope > 1.0);
        }
    }
}

#[test]
fn surfaces_that_only_touch_get_no_precision() {
    let (_, a) = analyse("touching_point.sdf");
    let p = a.proof.as_ref().expect("proof");
    assert!(p.outside.value().is_none(), "{}", proof_line(p));
    // What stops it is the contact, at the depth limit: no budget would do.
    assert!(
        matches!(p.outside, Claim::Unknown { why, .. } if why != sdfc::analysis::prove::Why::Budget),
        "{}",
        proof_line(p)
    );
}

/// A proof the budget cuts short says so, with the box it had not decided, rather than
/// what was failing in that box when it stopped (figure 2 is proven at the tests' budget).
#[test]
fn a_proof_cut_short_says_the_budget_stopped_it() {
    let path = data_dir().join("prove/figure2.sdf");
    let scene = load_file(&path).expect("figure2");
    let small = analysis::Options {
        prove: Some(Budget {
            evals: 300,
            max_depth: 24,
            work: 6_000_000,
        }),
        ..analysis::Options::default()
    };
    let a = analysis::analyze(&scene, &small);
    let p = a.proof.as_ref().expect("proof");
    for c in [&p.outside, &p.inside] {
        assert!(
            matches!(
                c,
                Claim::Unknown {
                    why: sdfc::analysis::prove::Why::Budget,
                    ..
                }
            ),
            "{}",
            proof_line(p)
        );
    }
}

/// The library's ellipsoid bound jumps at its centre (its limit along x is -0.8, along z
/// -0.4, and its value there -0.4): the prover finds no Lipschitz bound and shows a pair of
/// points that proves none exists.
#[test]
fn the_ellipsoid_is_shown_discontinuous_at_its_centre() {
    let (scene, a) = analyse("ellipse3.sdf");
    let p = a.proof.as_ref().expect("proof");
    assert!(p.lipschitz.value().is_none(), "{}", proof_line(p));
    let w = p.witness.expect("a witness at the centre");
    let ev = NodeEval::new(&scene);
    let f = |x: [f64; 3]| ev.field_nodes(&x)[scene.field.result.index()].x;
    let d = (0..3)
        .map(|k| (w.a[k] - w.b[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!((f(w.a) - f(w.b)).abs() > d, "{w:?}");
    assert!(w.a.iter().chain(&w.b).all(|c| c.abs() < 0.02), "{w:?}");
}

/// `sdfc lint --prove`: SDF003 stops firing where the proof decides, a discontinuous field
/// gets SDF001 with the witness, and an undecided claim names the box where it stopped.
#[test]
fn lint_with_proofs_fires_only_where_the_proof_fails() {
    let file = |n: &str| data_dir().join("prove").join(n).display().to_string();
    let lint = |args: &[&str]| {
        let (code, out, err) = crate::support::sdfc(args);
        (code, format!("{out}{err}"))
    };
    let fig = file("figure2.sdf");
    let (_, plain) = lint(&["lint", &fig]);
    assert!(plain.contains("SDF003"), "{plain}");
    let (code, proved) = lint(&["lint", "--prove", &fig]);
    assert!(!proved.contains("SDF003"), "{proved}");
    assert_eq!(code, 0, "{proved}");
    let (code, out) = lint(&["lint", "--prove", &file("jump_on_face.sdf")]);
    assert_ne!(code, 0);
    assert!(
        out.contains("SDF001") && out.contains("not a distance bound"),
        "{out}"
    );
    let (_, out) = lint(&["lint", "--prove", &file("touching_point.sdf")]);
    assert!(
        out.contains("SDF003") && out.contains("the proof over the bounds"),
        "{out}"
    );
}

/// Rule D5: on a hexagon's edges the interval gradient of `length(q) * sign(q.y)` spans
/// both directions, so D2 alone leaves the smooth union unknown there; where the blend is
/// decided away the field is the hexagon, exact by the rules, and both sides are proven.
/// The figure stays below what the reference measures, and a doubled one would not.
#[test]
fn a_node_the_rules_know_exactly_lends_its_precision_rule_d5() {
    let (scene, a) = analyse("hexagon_blend.sdf");
    let f = a.scene();
    let (q_out, q_in) = (f.q_out.expect("q outside"), f.q_in.expect("q inside"));
    assert_eq!(q_out.1, sdfc::analysis::Rule::D2D4);
    for (q, outside) in [(q_out.0, true), (q_in.0, false)] {
        let measured = measured_min_ratio(&scene, outside);
        assert!(q > 0.2 && q <= measured, "proven {q}, measured {measured}");
    }
}

/// At a point the gradient evaluator decides every select: a condition that is false
/// there reads as exactly 0 (it was widened to a range around 0 once, which left the
/// octahedron's and the pyramid's branches undecided even at a point, as wide as a box).
#[test]
fn selects_are_decided_at_a_point() {
    use sdfc::eval::tape::grad::GradRegion;
    let src = "scene(p: vec3) -> f32 { return min(sd_octahedron(p, 0.8), \
               sd_pyramid(p - vec3(2.5, 0.0, 0.0), 1.4)); }";
    let scene = sdfc::load("point.sdf", src).expect("load");
    let tape = sdfc::eval::Tape::new(&scene);
    let grad = tape.program64().grad_tape();
    let mut region = GradRegion::new();
    for p in [[-1.25, 0.25, -0.25], [1.3, 0.4, 0.2], [0.1, 0.9, 0.3]] {
        let d = grad.eval_grad(&mut region, p.map(|x| [x, x]));
        let exact = sdfc::eval::eval_f64(&scene, &p).expect("eval");
        assert!(
            !d.nan && d.value.contains(exact),
            "{p:?}: {:?} {exact}",
            d.value
        );
        assert!(d.value.hi - d.value.lo < 1e-9, "{p:?}: {:?}", d.value);
    }
}

/// The scene's gradient tape without and with the blends the analysis knows (rule D10),
/// and those blends.
fn blend_tapes(
    scene: &sdfc::Scene,
) -> (
    sdfc::eval::tape::grad::GradTape,
    sdfc::eval::tape::grad::GradTape,
    Vec<sdfc::eval::tape::grad::Blend>,
) {
    let facts = analysis::analyze(
        scene,
        &analysis::Options {
            prove: None,
            ..analysis::Options::default()
        },
    );
    let tape = sdfc::eval::Tape::new(scene);
    let prog = tape.program64();
    let nf = analysis::node_facts(&facts.facts);
    let blends = sdfc::analysis::prove::tape_blends(&nf, prog.field_vals());
    let mut with = prog.grad_tape();
    with.set_blends(&blends);
    (prog.grad_tape(), with, blends)
}

/// Whether `d`'s gradient box is less than half as wide as `loose`'s in x or y.
fn halves_a_width(d: &sdfc::eval::tape::grad::Dual, loose: &sdfc::eval::tape::grad::Dual) -> bool {
    let width = |g: &sdfc::eval::tape::grad::Iv| g.hi - g.lo;
    (0..2).any(|k| width(&d.grad[k]) < 0.5 * width(&loose.grad[k]))
}

/// The mean value theorem for a Lipschitz field over a box, checked on every pair of
/// sampled points with finite values: the difference lies in the gradient box dotted with
/// their offset, and within the length bound times their distance. Returns how many pairs
/// it checked; `what` names the case in a failure.
fn mean_value_holds(
    d: &sdfc::eval::tape::grad::Dual,
    pts: &[[f64; 3]],
    vals: &[f64],
    dim: usize,
    what: impl Fn() -> String,
) -> usize {
    let tol = |x: f64| 1e-9 * (1.0 + x.abs());
    let mut pairs = 0;
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            let (a, b) = (pts[i], pts[j]);
            let (fa, fb) = (vals[i], vals[j]);
            let dist = (0..dim).map(|k| (b[k] - a[k]).powi(2)).sum::<f64>().sqrt();
            if !(fa.is_finite() && fb.is_finite()) || dist < 1e-12 {
                continue;
            }
            pairs += 1;
            let (mut slo, mut shi) = (0.0, 0.0);
            for k in 0..dim {
                let s = b[k] - a[k];
                let (x, y) = (d.grad[k].lo * s, d.grad[k].hi * s);
                slo += x.min(y);
                shi += x.max(y);
            }
            let diff = fb - fa;
            let slack = 1e-7 * dist + tol(fa) + tol(fb);
            assert!(
                slo - slack <= diff && diff <= shi + slack,
                "{}: f({b:?}) - f({a:?}) = {diff} outside [{slo}, {shi}] from the gradient box {:?}",
                what(),
                d.grad
            );
            assert!(
                diff.abs() <= d.norm * dist + slack,
                "{}: slope {} above the length bound {}",
                what(),
                diff.abs() / dist,
                d.norm
            );
        }
    }
    pairs
}

/// The gradient evaluator's enclosures, checked on sampled points: over random boxes of
/// every example and prover scene, every point's value lies in the box's interval, and
/// where the box may not jump, every pair's difference quotient lies in the gradient box
/// dotted with its direction and within the length bound (the mean value theorem for
/// Lipschitz functions). Where the rules prove the field Lipschitz, again with rule D0 on,
/// which splits a box at steps that take two values (repetition seams). And once more with
/// the rules' per-node Lipschitz bounds (rule D0 per node: a node's jump flag cleared and
/// its gradient capped), half the boxes on a tape simplified over a box twice as wide that
/// holds them (a node a decided choice passes on lends its bound to the value it passes).
/// This is what the identities the evaluator uses (`max(x, c) + min(x, c)`, `|x| sign(x)`,
/// `x - x`, `x (k x) >= 0`), the node bounds and the split must not break.
#[test]
fn gradient_enclosures_hold_between_sampled_points() {
    use sdfc::eval::tape::grad::GradRegion;
    let mut rnd = uniform(0x5eed_1234_u64);
    let mut files = sdf_files(&crate::support::examples_dir());
    files.extend(sdf_files(&data_dir().join("prove")));
    let (mut smooth_boxes, mut pairs, mut narrower) = (0usize, 0usize, 0usize);
    for path in files {
        let name = display_name(&path);
        let scene = load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let facts = analysis::analyze(
            &scene,
            &analysis::Options {
                prove: None,
                ..analysis::Options::default()
            },
        );
        let lipschitz = facts.scene().lipschitz().is_some();
        let tape = sdfc::eval::Tape::new(&scene);
        let prog = tape.program64();
        let plain = prog.grad_tape();
        let mut with_nodes = prog.grad_tape();
        let nf = analysis::node_facts(&facts.facts);
        let node_lip: Vec<(u32, f64)> = nf
            .iter()
            .zip(prog.field_vals())
            .filter_map(|(f, &v)| Some((v, f.lipschitz?)).filter(|_| v != u32::MAX))
            .collect();
        with_nodes.set_node_lipschitz(&node_lip);
        with_nodes.set_blends(&sdfc::analysis::prove::tape_blends(&nf, prog.field_vals()));
        let dim = scene.dim;
        let (lo, hi) = match scene.bounds {
            Some(b) => (b.min, b.max),
            None => ([-2.0; 3], [2.0; 3]),
        };
        for (continuous, nodes) in [(false, false), (true, false), (false, true)] {
            if continuous && !lipschitz || nodes && node_lip.is_empty() {
                continue;
            }
            let grad = if nodes { &with_nodes } else { &plain };
            let mut region = GradRegion::new();
            region.continuous = continuous;
            region.node_facts = nodes;
            for i in 0..300 {
                let size = 10f64.powf(-4.0 + 3.5 * rnd());
                let mut parent = [[0.0; 2]; 3];
                let mut bx = [[0.0; 2]; 3];
                for k in 0..dim {
                    let w = (hi[k] - lo[k]) * size;
                    let a = lo[k] + (hi[k] - lo[k] - w) * rnd();
                    parent[k] = [a, a + w];
                    let b = a + 0.5 * w * rnd();
                    bx[k] = [b, b + 0.5 * w];
                }
                let d = if nodes && i % 2 == 1 {
                    grad.eval_grad(&mut region, parent);
                    grad.simplify(&region).eval_grad(&mut region, bx)
                } else {
                    grad.eval_grad(&mut region, bx)
                };
                let pts: Vec<[f64; 3]> = (0..6)
                    .map(|_| {
                        let mut p = [0.0; 3];
                        for k in 0..dim {
                            p[k] = bx[k][0] + (bx[k][1] - bx[k][0]) * rnd();
                        }
                        p
                    })
                    .collect();
                let vals: Vec<f64> = pts
                    .iter()
                    .map(|p| sdfc::eval::eval_f64(&scene, &p[..dim]).expect("eval"))
                    .collect();
                let tol = |x: f64| 1e-9 * (1.0 + x.abs());
                for (p, &v) in pts.iter().zip(&vals) {
                    if v.is_finite() && !d.nan {
                        assert!(
                            d.value.lo - tol(v) <= v && v <= d.value.hi + tol(v),
                            "{name} (D0 {continuous}, nodes {nodes}): f({p:?}) = {v} outside {:?} over {bx:?}",
                            d.value
                        );
                    }
                }
                if !d.is_smooth() {
                    continue;
                }
                smooth_boxes += 1;
                // The centred form (rule D7) from the value at the box's middle.
                let m = [0, 1, 2].map(|k| 0.5 * bx[k][0] + 0.5 * bx[k][1]);
                let at = grad.eval_grad(&mut region, m.map(|x| [x, x]));
                if !at.nan {
                    let c = d.centred(bx, m, at.value, dim);
                    assert!(
                        c.lo >= d.value.lo && c.hi <= d.value.hi,
                        "{name}: {c:?} wider than {:?}",
                        d.value
                    );
                    narrower += usize::from(c.hi - c.lo < 0.5 * (d.value.hi - d.value.lo));
                    for (p, &v) in pts.iter().zip(&vals) {
                        assert!(
                            !v.is_finite() || c.lo - tol(v) <= v && v <= c.hi + tol(v),
                            "{name} (D0 {continuous}, nodes {nodes}): f({p:?}) = {v} outside the centred \
                             form {c:?} over {bx:?} (f at the middle in {:?})",
                            at.value
                        );
                    }
                }
                pairs += mean_value_holds(&d, &pts, &vals, dim, || {
                    format!("{name} (D0 {continuous}, nodes {nodes}) over {bx:?}")
                });
            }
        }
    }
    assert!(
        smooth_boxes > 2000 && pairs > 20_000,
        "{smooth_boxes} boxes, {pairs} pairs"
    );
    // The centred form pays: it halves the range on a share of the boxes (small ones, in
    // fields whose values are used many times).
    assert!(
        narrower * 50 > smooth_boxes,
        "{narrower} of {smooth_boxes} narrower"
    );
}

/// Rule D10 attacked: random nested smooth and chamfered unions, intersections and
/// subtractions of random discs, boxes, hexagons and thick segments, with radii constant, a ranged param
/// (reaching 0 in some scenes: the weights are then bounded only where the operands keep
/// apart), or a multiple of it.
/// Over boxes placed near the surface, where the blends are active, every pair of sampled
/// points' difference quotient must lie in the gradient box the rule narrows (the mean
/// value theorem), on the full tape and on one simplified over a wider box; and the rule
/// must narrow the box on a share of them (it is not idle). Each scene is then proven at a
/// small budget and every claim hunted against the reference distance.
#[test]
fn blend_gradients_hold_between_sampled_points() {
    use sdfc::eval::tape::grad::GradRegion;
    fn next(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }
    fn num(seed: &mut u64, lo: f64, hi: f64) -> String {
        format!("{:.3}", lo + (hi - lo) * next(seed))
    }
    fn shape(seed: &mut u64) -> String {
        let c = format!("vec2({}, {})", num(seed, -0.8, 0.8), num(seed, -0.8, 0.8));
        match (next(seed) * 4.0) as u32 {
            0 => format!("sd_circle(p - {c}, {})", num(seed, 0.2, 0.7)),
            1 => format!(
                "sd_box(p - {c}, vec2({}, {}))",
                num(seed, 0.1, 0.6),
                num(seed, 0.1, 0.6)
            ),
            2 => format!("sd_hexagon(p - {c}, {})", num(seed, 0.15, 0.5)),
            _ => format!(
                "sd_segment(p, {c}, vec2({}, {})) - {}",
                num(seed, -0.8, 0.8),
                num(seed, -0.8, 0.8),
                num(seed, 0.05, 0.3)
            ),
        }
    }
    let mut seed = 0xb1e_0d5_u64;
    let hunt_opts = analysis::Options {
        prove: Some(Budget {
            evals: 8_000,
            max_depth: 26,
            work: 2_000_000,
        }),
        ..analysis::Options::default()
    };
    let (mut boxes, mut pairs, mut narrowed, mut blends_seen) = (0usize, 0usize, 0usize, 0usize);
    for n in 0..24 {
        let pick = |x: f64, n: usize| ((x * n as f64) as usize).min(n - 1);
        let ops = [
            "op_smooth_union",
            "op_smooth_intersect",
            "op_smooth_subtract",
            "op_chamfer_union",
            "op_chamfer_intersect",
            "op_chamfer_subtract",
        ];
        let radius = |x: f64, c: String| match pick(x, 3) {
            0 => c,
            1 => "k".to_string(),
            _ => "0.5 * k".to_string(),
        };
        let k_lo = if n % 3 == 0 { 0.0 } else { 0.1 };
        let (r1, r2) = (next(&mut seed), next(&mut seed));
        let (s1, s2, s3) = (shape(&mut seed), shape(&mut seed), shape(&mut seed));
        let (k1, k2) = (num(&mut seed, 0.05, 0.6), num(&mut seed, 0.05, 0.6));
        let inner = format!(
            "{}({s2}, {s3}, {})",
            ops[pick(next(&mut seed), ops.len())],
            radius(r2, k2)
        );
        let body = format!(
            "{}({s1}, {inner}, {})",
            ops[pick(next(&mut seed), ops.len())],
            radius(r1, k1)
        );
        let src = format!(
            "bounds box(vec2(-2.0), vec2(2.0));\nparam k: f32 = 0.3 in [{k_lo:.1}, 0.6];\n\
             scene(p: vec2) -> f32 {{ return {body}; }}\n"
        );
        let name = format!("blend{n}.sdf");
        let scene =
            crate::support::load_text(&name, &src).unwrap_or_else(|e| panic!("{name}: {e}\n{src}"));
        let (plain, with, blends) = blend_tapes(&scene);
        blends_seen += blends.len();
        let mut region = GradRegion::new();
        region.node_facts = true;
        let mut tries = 0;
        let mut placed = 0;
        while placed < 150 && tries < 5000 {
            tries += 1;
            let c = [-2.0 + 4.0 * next(&mut seed), -2.0 + 4.0 * next(&mut seed)];
            let fc = sdfc::eval::eval_f64(&scene, &c).expect("eval");
            if fc.abs() > 0.2 {
                continue;
            }
            placed += 1;
            let w = 10f64.powf(-4.0 + 3.0 * next(&mut seed));
            let bx = [[c[0] - w, c[0] + w], [c[1] - w, c[1] + w], [0.0, 0.0]];
            let d = if placed % 2 == 1 {
                let wide = [
                    [c[0] - 2.0 * w, c[0] + 3.0 * w],
                    [c[1] - 3.0 * w, c[1] + 2.0 * w],
                    [0.0, 0.0],
                ];
                with.eval_grad(&mut region, wide);
                with.simplify(&region).eval_grad(&mut region, bx)
            } else {
                with.eval_grad(&mut region, bx)
            };
            let loose = plain.eval_grad(&mut region, bx);
            if !d.is_smooth() {
                continue;
            }
            boxes += 1;
            if halves_a_width(&d, &loose) {
                narrowed += 1;
            }
            let pts: Vec<[f64; 2]> = (0..6)
                .map(|_| {
                    [
                        bx[0][0] + 2.0 * w * next(&mut seed),
                        bx[1][0] + 2.0 * w * next(&mut seed),
                    ]
                })
                .collect();
            let vals: Vec<f64> = pts
                .iter()
                .map(|p| sdfc::eval::eval_f64(&scene, p).expect("eval"))
                .collect();
            let pts3: Vec<[f64; 3]> = pts.iter().map(|p| [p[0], p[1], 0.0]).collect();
            pairs += mean_value_holds(&d, &pts3, &vals, 2, || {
                format!("{name}: the blend gradient box over {bx:?}\n{src}")
            });
        }
        if let Err(r) = crate::hunt::hunt_with(&name, &src, 0xb1e ^ n as u64, true, &hunt_opts) {
            panic!("{name}: {}\n{src}", r.what);
        }
    }
    eprintln!("blends: {blends_seen} blends, {boxes} boxes, {pairs} pairs, {narrowed} narrowed");
    assert!(blends_seen >= 16, "only {blends_seen} blends recognised");
    assert!(
        boxes > 1500 && pairs > 20_000,
        "{boxes} boxes, {pairs} pairs"
    );
    assert!(
        narrowed * 20 > boxes,
        "the rule narrowed only {narrowed} of {boxes} boxes"
    );
}

/// Rule D10 where the blend radius's range reaches 0: on a box where `a - b'` keeps a sign,
/// the weight of a is bounded away from one end for every k in the range (the quotient
/// `(a - b') / 2k` runs off to one side's infinity as k goes to 0, and at k = 0 the blend
/// is `min` or `max`), so the gradient box lies within the combinations that bound gives,
/// not only their hull over [0, 1]. The narrowed box must hold every sampled pair's
/// difference quotient with k at 0, near 0, inside and at the top of its range, and the
/// value enclosure must stay within a quarter of k's top of the operands' `min` or `max`
/// (the formula's own enclosure divides by `max(k, eps)` over k's range and blows up).
#[test]
fn a_blend_whose_radius_reaches_zero_bounds_its_weights_where_the_operands_keep_apart() {
    use sdfc::eval::tape::grad::GradRegion;
    let mut next = uniform(0x000b_1ed0_u64);
    let (mut boxes, mut narrowed, mut pairs, mut separated) = (0usize, 0usize, 0usize, 0usize);
    for op in [
        "op_smooth_union",
        "op_smooth_intersect",
        "op_smooth_subtract",
    ] {
        let body = format!(
            "{op}(sd_circle(p - vec2(-0.5, 0.1), 0.45), sd_box(p - vec2(0.45, -0.1), vec2(0.35, 0.3)), k)"
        );
        let src = |k: f64| {
            format!(
                "bounds box(vec2(-2.0), vec2(2.0));\nparam k: f32 = {k} in [0.0, 0.6];\n\
                 scene(p: vec2) -> f32 {{ return {body}; }}\n"
            )
        };
        let at = [0.0, 1e-4, 0.05, 0.3, 0.6];
        let scenes: Vec<sdfc::Scene> = at
            .iter()
            .map(|&k| crate::support::load_text("blend0.sdf", &src(k)).expect("scene"))
            .collect();
        let (plain, with, blends) = blend_tapes(&scenes[3]);
        assert_eq!(blends.len(), 1, "{op}: the blend is not recognised");
        let [k_lo, k_hi] = blends[0].k;
        assert!(
            k_lo == 0.0 && (0.6..0.6001).contains(&k_hi),
            "{op}: k's range"
        );
        let mut region = GradRegion::new();
        region.node_facts = true;
        region.set_param_range(0, k_lo, k_hi);
        let mut placed = 0;
        let mut tries = 0;
        while placed < 200 && tries < 20_000 {
            tries += 1;
            let c = [-1.2 + 2.4 * next(), -0.8 + 1.6 * next()];
            let near = scenes
                .iter()
                .any(|s| sdfc::eval::eval_f64(s, &c).expect("eval").abs() < 0.15);
            if !near {
                continue;
            }
            placed += 1;
            let w = 10f64.powf(-4.0 + 2.5 * next());
            let bx = [[c[0] - w, c[0] + w], [c[1] - w, c[1] + w], [0.0, 0.0]];
            let d = with.eval_grad(&mut region, bx);
            let loose = plain.eval_grad(&mut region, bx);
            if !d.is_smooth() {
                continue;
            }
            boxes += 1;
            if halves_a_width(&d, &loose) {
                narrowed += 1;
            }
            // Where the operands are apart on all of the box, the weight of a in the
            // blend's gradient lies between 0 or 1 and `1/2 -+ gap / 2 k_hi` for every k
            // in the range (0 included), so the gradient box is within those
            // combinations of the operands' (which [0, 1] alone does not give).
            let (a, b) = (
                with.dual_of(&region, blends[0].a).expect("a"),
                with.dual_of(&region, blends[0].b).expect("b"),
            );
            let sub = op.ends_with("subtract");
            let gb = if sub { b.grad.map(|x| -x) } else { b.grad };
            let gap = a.value - if sub { -b.value } else { b.value };
            if a.is_smooth() && b.is_smooth() && (gap.lo > 0.0 || gap.hi < 0.0) {
                let sign = if op.ends_with("union") { -1.0 } else { 1.0 };
                let edge = |x: f64| (0.5 + sign * x / (2.0 * k_hi)).clamp(0.0, 1.0);
                let (w_lo, w_hi) = match (gap.lo > 0.0, sign < 0.0) {
                    (true, true) => (0.0, edge(gap.lo)),
                    (false, true) => (edge(gap.hi), 1.0),
                    (true, false) => (edge(gap.lo), 1.0),
                    (false, false) => (0.0, edge(gap.hi)),
                };
                separated += 1;
                for (k, gb) in gb.iter().enumerate().take(2) {
                    let mut lo = f64::INFINITY;
                    let mut hi = f64::NEG_INFINITY;
                    for w in [w_lo, w_hi] {
                        for (x, y) in [(a.grad[k].lo, gb.lo), (a.grad[k].hi, gb.hi)] {
                            let v = w * x + (1.0 - w) * y;
                            lo = lo.min(v);
                            hi = hi.max(v);
                        }
                    }
                    let slack = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                    assert!(
                        lo - slack <= d.grad[k].lo && d.grad[k].hi <= hi + slack,
                        "{op}: over {bx:?}, with the operands apart by {gap:?}, the gradient {:?} is wider than w in [{w_lo}, {w_hi}] gives: [{lo}, {hi}]",
                        d.grad[k]
                    );
                }
            }
            // The value: within k/4 of min or max of the operands (here, of the plain
            // enclosure's ends less the blend's largest dent).
            assert!(
                d.value.hi - d.value.lo < 0.3 + 8.0 * w,
                "{op}: the value enclosure {:?} over {bx:?} is wider than the blend allows",
                d.value
            );
            let pts: Vec<[f64; 3]> = (0..6)
                .map(|_| {
                    [
                        bx[0][0] + 2.0 * w * next(),
                        bx[1][0] + 2.0 * w * next(),
                        0.0,
                    ]
                })
                .collect();
            for (s, k) in scenes.iter().zip(at) {
                let vals: Vec<f64> = pts
                    .iter()
                    .map(|p| sdfc::eval::eval_f64(s, &p[..2]).expect("eval"))
                    .collect();
                assert!(
                    vals.iter()
                        .all(|v| d.value.lo - 1e-9 <= *v && *v <= d.value.hi + 1e-9),
                    "{op}: a value at k = {k} outside {:?} over {bx:?}",
                    d.value
                );
                pairs += mean_value_holds(&d, &pts, &vals, 2, || {
                    format!("{op}, k = {k}: the blend gradient box over {bx:?}")
                });
            }
        }
    }
    eprintln!("k from 0: {boxes} boxes, {narrowed} narrowed, {separated} apart, {pairs} pairs");
    assert!(
        boxes > 400 && pairs > 30_000,
        "{boxes} boxes, {pairs} pairs"
    );
    assert!(
        separated * 4 > boxes,
        "only {separated} of {boxes} boxes had the operands apart"
    );
    assert!(
        narrowed * 10 > boxes,
        "the rule narrowed only {narrowed} of {boxes} boxes"
    );
}

/// Rule D8's turn: a param that enters a field symmetric about the y axis only as the
/// angle of a turn about it changes nothing, so the proof holds it at its default instead
/// of splitting it; a param used anywhere else (a shift, a radius, a field off the axis)
/// is still split. The snowman (its `time` turns it) is then proven outside at the default
/// budget, and its claims hold against the 3D reference with `time` at both range ends.
#[test]
fn a_param_that_only_turns_a_symmetric_field_is_held_at_one_value() {
    use sdfc::analysis::axial::turn_only_params;
    let b = "bounds box(vec3(-2.0), vec3(2.0));\nparam t: f32 = 0.0 in [0.0, 6.0];\n\
             param s: f32 = 0.5 in [0.2, 0.8];\n";
    let cases: [(&str, &[usize]); 8] = [
        (
            "return sd_sphere(rotate_y(p, t) - vec3(0.0, 1.0, 0.0), 0.5);",
            &[0],
        ),
        ("return sd_sphere(rotate_y(p, 2.0 * t + 1.0), s);", &[0]),
        (
            "return min(sd_torus(rotate_y(rotate_y(p, t), s), vec2(1.0, 0.2)), p.y + 1.0);",
            &[0, 1],
        ),
        (
            "return sd_torus(rotate_y(p, t) - vec3(0.0, t, 0.0), vec2(1.0, 0.2));",
            &[],
        ),
        ("return sd_sphere(rotate_y(p, t), 0.5 + 0.1 * t);", &[]),
        ("return sd_sphere(rotate_y(p, t), 1.0) + 0.0 * t;", &[]),
        (
            "return sd_sphere(rotate_y(p, t) - vec3(0.3, 0.0, 0.0), 1.0);",
            &[],
        ),
        ("return sd_box(rotate_y(p, t), vec3(1.0));", &[]),
    ];
    for (body, want) in cases {
        let src = format!("{b}scene(p: vec3) -> f32 {{ {body} }}");
        let scene = sdfc::load("turn", &src).unwrap_or_else(|e| panic!("{body}: {e:?}"));
        assert_eq!(turn_only_params(&scene), want.to_vec(), "{body}");
    }
    let path = crate::support::examples_dir().join("snowman.sdf");
    let src = std::fs::read_to_string(&path).expect("snowman");
    let scene = load_file(&path).expect("snowman");
    let full = analysis::Options {
        prove: Some(Budget::for_dim(3)),
        ..analysis::Options::default()
    };
    let a = analysis::analyze(&scene, &full);
    let p = a.proof.as_ref().expect("proof");
    assert!(
        p.slice.is_some() && p.turned_by == ["time"] && p.outside.value().is_some(),
        "{}",
        proof_line(p)
    );
    match crate::hunt::hunt_with("snowman.sdf", &src, 0x5e0a, true, &full) {
        Ok(h) => assert!(
            h.precision_checked,
            "snowman.sdf: no precision claim was checked"
        ),
        Err(r) => panic!("snowman.sdf: {}", r.what),
    }
}

/// Rule D11: a field whose point enters only through `rep(p, c)` with one exact c
/// repeats, so its precision is proven on one cell `[-c/2, c/2]`; anything else (the point
/// used outside the repetition, two periods, a param's period, `rep_limited`, a cell wider
/// than the bounds) keeps the bounds. The tiles example is then proven outside at the
/// default budget and hunted against the reference over all of its bounds; a disc off
/// the middle of its cell (the field jumps on the cell's faces) gets no claim.
#[test]
fn a_field_that_repeats_is_proven_on_one_cell() {
    use sdfc::analysis::periodic::cell;
    let b = "bounds box(vec2(-2.0), vec2(2.0));\nparam s: f32 = 1.0 in [0.5, 1.5];\n";
    let cases: [(&str, Option<[f64; 4]>); 7] = [
        (
            "return sd_circle(rep(p, vec2(1.0)), 0.3);",
            Some([-0.5, -0.5, 0.5, 0.5]),
        ),
        (
            "return sd_box(rep(p, vec2(1.0, 0.0)), vec2(0.2));",
            Some([-0.5, -2.0, 0.5, 2.0]),
        ),
        (
            "return sd_circle(rep(p, vec2(1.0)), 0.3) + 0.01 * p.x;",
            None,
        ),
        (
            "return min(sd_circle(rep(p, vec2(1.0)), 0.3), sd_circle(rep(p, vec2(2.0)), 0.3));",
            None,
        ),
        ("return sd_circle(rep(p, vec2(s)), 0.3);", None),
        (
            "return sd_circle(rep_limited(p, 1.0, vec2(1.0)), 0.3);",
            None,
        ),
        ("return sd_circle(rep(p, vec2(8.0)), 0.3);", None),
    ];
    for (body, want) in cases {
        let src = format!("{b}scene(p: vec2) -> f32 {{ {body} }}");
        let scene = sdfc::load("rep", &src).unwrap_or_else(|e| panic!("{body}: {e:?}"));
        let domain = scene.bounds.expect("bounds");
        let got = cell(&scene, &domain).map(|c| [c.min[0], c.min[1], c.max[0], c.max[1]]);
        match (got, want) {
            (None, None) => {}
            (Some(g), Some(w)) => assert!(
                g.iter()
                    .zip(w)
                    .all(|(a, b)| (a - b).abs() < 1e-12 && a.abs() >= b.abs()),
                "{body}: {g:?}"
            ),
            _ => panic!("{body}: {got:?}, expected {want:?}"),
        }
    }
    let full = analysis::Options {
        prove: Some(Budget::for_dim(2)),
        ..analysis::Options::default()
    };
    let path = crate::support::examples_dir().join("tiles.sdf");
    let src = std::fs::read_to_string(&path).expect("tiles");
    let scene = load_file(&path).expect("tiles");
    let a = analysis::analyze(&scene, &full);
    let p = a.proof.as_ref().expect("proof");
    assert!(
        p.cell.is_some() && p.outside.value().is_some(),
        "{}",
        proof_line(p)
    );
    match crate::hunt::hunt_with("tiles.sdf", &src, 0x711e5, true, &full) {
        Ok(h) => assert!(
            h.precision_checked,
            "tiles.sdf: no precision claim was checked"
        ),
        Err(r) => panic!("tiles.sdf: {}", r.what),
    }
    let (_, a) = analyse("repeated_jump.sdf");
    let p = a.proof.as_ref().expect("proof");
    assert!(
        p.cell.is_some() && p.outside.value().is_none() && p.inside.value().is_none(),
        "repeated_jump.sdf: {}",
        proof_line(p)
    );
}

/// Rule D8's hypothesis is read off the expression: shapes around the y axis, turns about
/// it and shifts along it keep the symmetry; anything off the axis loses it.
#[test]
fn symmetry_about_the_y_axis_is_recognised_and_nothing_else() {
    use sdfc::analysis::axial::is_axisymmetric;
    let b = "bounds box(vec3(-2.0), vec3(2.0));\nparam t: f32 = 0.0 in [0.0, 6.0];\n";
    let cases = [
        ("return sd_sphere(p, 1.0);", true),
        ("return sd_torus(rotate_y(p, t) - vec3(0.0, t, 0.0), vec2(1.0, 0.2));", true),
        ("return min(sd_box(revolve(p, 0.8), vec2(0.2, 0.3)), sd_plane(p, vec3(0.0, 1.0, 0.0), 1.0));", true),
        ("return op_subtract(sd_capped_cylinder(-p, 0.5, 0.7), sd_infinite_cylinder(p, vec2(0.0), 0.2));", true),
        ("return sd_sphere(2.0 * p, 1.0) + p.y;", true),
        ("return sd_sphere(p - vec3(0.3, 0.0, 0.0), 1.0);", false),
        ("return sd_infinite_cylinder(p, vec2(0.1, 0.0), 0.2);", false),
        ("return sd_plane(p, vec3(0.0, 0.8, 0.6), 1.0);", false),
        ("return sd_box(p, vec3(1.0));", false),
        ("return sd_sphere(rotate_x(p, 0.3) - vec3(0.0, 0.5, 0.0), 1.0);", false),
        ("return sd_sphere(p * vec3(1.0, 1.0, 2.0), 1.0);", false),
        ("return length(p.xy) - 1.0;", false),
        ("return sd_torus(mirror_x(p), vec2(1.0, 0.2));", false),
    ];
    for (body, want) in cases {
        let src = format!("{b}scene(p: vec3) -> f32 {{ {body} }}");
        let scene = sdfc::load("axial", &src).unwrap_or_else(|e| panic!("{body}: {e:?}"));
        assert_eq!(is_axisymmetric(&scene), want, "{body}");
    }
    let wheel = load_file(&crate::support::examples_dir().join("wheel.sdf")).expect("wheel");
    assert!(is_axisymmetric(&wheel));
    // At the default budget the half-plane's proof succeeds, and every claim holds at the
    // 3D points of the bounds against the reference.
    let path = data_dir().join("prove/revolved.sdf");
    let src = std::fs::read_to_string(&path).expect("revolved");
    let scene = load_file(&path).expect("revolved");
    let full = analysis::Options {
        prove: Some(Budget::for_dim(3)),
        ..analysis::Options::default()
    };
    let a = analysis::analyze(&scene, &full);
    let p = a.proof.as_ref().expect("proof");
    assert!(
        p.slice.is_some() && p.outside.value().is_some() && p.inside.value().is_some(),
        "{}",
        proof_line(p)
    );
    match crate::hunt::hunt_with("revolved.sdf", &src, 0xa71a1, true, &full) {
        Ok(h) => assert!(
            h.precision_checked,
            "revolved.sdf: no precision claim was checked"
        ),
        Err(r) => panic!("revolved.sdf: {}", r.what),
    }
}

/// The derivative of `length(w)` where every lane keeps one sign (or is `max(x, 0)`) is at
/// least the least lane's: across a rounded edge, where `max(q.y, 0)` reaches 0 on part of
/// the box, the slope along the edge's bisector holds at 0.7, where the lanes' boxes
/// multiplied gave 0.1. Every pair of points along u keeps to the bound.
#[test]
fn a_length_of_one_signed_lanes_keeps_the_least_lane_slope() {
    use sdfc::eval::tape::grad::GradRegion;
    let src = "scene(p: vec3) -> f32 { return sd_round_box(p, vec3(1.0, 0.5, 0.5), 0.1); }";
    let scene = crate::support::load_text("edge", src).expect("loads");
    let tape = sdfc::eval::Tape::new(&scene);
    let grad = tape.program64().grad_tape();
    let mut region = GradRegion::new();
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let u = [0.0, s, s];
    let mut rnd = uniform(0x1e46_7e5d_u64);
    let mut pairs = 0;
    for i in 0..40 {
        // Boxes over the edge at (y, z) = (0.4, 0.4): y from below it, z above it.
        let y0 = 0.36 + 0.001 * i as f64;
        let bx = [[0.0, 0.02], [y0, 0.5], [0.42, 0.5]];
        let d = grad.eval_directional(&mut region, bx, u);
        assert!(d.is_smooth(), "{bx:?}");
        let lo = d.grad[0].lo;
        assert!(lo >= 0.7, "slope along the bisector {lo} over {bx:?}");
        for _ in 0..200 {
            let a: [f64; 3] = std::array::from_fn(|k| bx[k][0] + (bx[k][1] - bx[k][0]) * rnd());
            let t = 0.05 * rnd();
            let b = [a[0], a[1] + t * u[1], a[2] + t * u[2]];
            if (1..3).any(|k| b[k] > bx[k][1]) || t < 1e-6 {
                continue;
            }
            let f = |p: [f64; 3]| sdfc::eval::eval_f64(&scene, &p).expect("eval");
            let slope = (f(b) - f(a)) / t;
            assert!(slope >= lo - 1e-9, "{slope} below {lo} from {a:?} to {b:?}");
            pairs += 1;
        }
    }
    assert!(pairs > 2000, "{pairs} pairs");
}

/// Rule D12: Figure 2's lens `max(right, lower)`, which the rules leave without a precision
/// outside (its operands share coordinates, so M12 does not apply), is proven on its own;
/// `min` then takes the least of its and the disc's (rule M1). The reference checks both
/// claims in `proofs_over_the_bounds_hold_against_the_reference`.
#[test]
fn a_node_proven_on_its_own_lends_its_precision_to_the_rules_d12() {
    let (scene, a) = analyse("figure2.sdf");
    let rules_only = analysis::analyze(&scene, &analysis::Options::default());
    let g = &scene.field.graph;
    let max_node = g
        .nodes()
        .find(|(_, n)| matches!(n.op, sdfc::ir::Op::Math(sdfc::ir::MathFn::Max, _)))
        .map(|(id, _)| id)
        .expect("the lens");
    assert!(rules_only.node(max_node).q_out.is_none());
    let (q, rule) = a.node(max_node).q_out.expect("proven on its own");
    assert!(q > 0.1 && rule == Rule::D2D4, "{q} {rule}");
    // Without the node's figure, the rules do not prove the scene's.
    assert!(rules_only.scene().q_out.is_none());
    let (qs, rs) = a.scene().q_out.expect("the scene's precision outside");
    assert!(qs >= q - 1e-12, "{qs} {rs}");
    assert!(matches!(rs, Rule::M1 | Rule::D2D4), "{rs}");
}
