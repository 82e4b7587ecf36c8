//! The tape evaluator against the reference evaluator, on every scene the tests know:
//! `examples/`, `tests/data/ok/` and `tests/data/eval/`. In f64 the two must agree bit for
//! bit (any NaN equals any NaN). In f32 they agree bit for bit too on x86 with SSE2, where
//! the tape copies glam's SIMD `dot` and rounding; elsewhere within a tight tolerance.

use std::path::PathBuf;

use sdfc::eval::tape::{Instr, Step, Tape, BATCH};
use sdfc::eval::{EvalError, Evaluator32, Evaluator64, Workspace32, Workspace64};

use crate::support::*;

/// Points per scene: a few thousand, several batches and a partial one.
const N_POINTS: usize = 3 * BATCH * 4 + 37;

/// splitmix64: a fixed-seed generator, so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Points in and around the scene's bounds (or `[-3, 3]`), with the origin, signed zeros,
/// huge, tiny and non-finite coordinates, points on the axes and on the planes between
/// them, integers and half-integers.
fn points(scene: &sdfc::Scene, seed: u64) -> [Vec<f64>; 3] {
    let (lo, hi) = match scene.bounds {
        Some(b) => (b.min, b.max),
        None => ([-3.0; 3], [3.0; 3]),
    };
    let mut rng = Rng(seed);
    let mut pts: Vec<[f64; 3]> = Vec::new();
    let mut push = |p: [f64; 3]| pts.push(p);
    push([0.0; 3]);
    push([-0.0; 3]);
    push([0.5, -0.5, 1.5]);
    push([1.0, 2.0, -3.0]);
    // Extreme scales and non-finite coordinates: what overflows, underflows or turns NaN
    // must do so in the fused steps exactly as in the reference.
    for p in [
        [1e30, -1e30, 3e29],
        [1e300, 2.0, -1e300],
        [1e-30, -1e-30, 1e-38],
        [5e-324, -5e-324, 0.0],
        [f64::INFINITY, 0.5, 0.0],
        [f64::NEG_INFINITY, f64::INFINITY, 1.0],
        [f64::NAN, 0.0, 0.0],
    ] {
        push(p);
    }
    let axis_values = [-2.0, -1.0, -0.5, -0.0, 0.0, 0.25, 0.5, 1.0, 2.0];
    for axis in 0..3 {
        for &v in &axis_values {
            let mut p = [0.0; 3];
            p[axis] = v;
            push(p);
        }
    }
    for _ in 0..N_POINTS - 38 {
        let mut p = [0.0; 3];
        for (i, x) in p.iter_mut().enumerate() {
            let (a, b) = (lo[i], hi[i]);
            let pad = 0.5 * (b - a).abs().max(1.0);
            *x = rng.range(a - pad, b + pad);
        }
        match rng.next() % 8 {
            // On an axis or a coordinate plane.
            0 => p[(rng.next() % 3) as usize] = 0.0,
            1 => {
                let keep = (rng.next() % 3) as usize;
                for (i, x) in p.iter_mut().enumerate() {
                    if i != keep {
                        *x = 0.0;
                    }
                }
            }
            // On the integer or half-integer lattice (where floor and fract switch).
            2 => p = p.map(|x| (x * 2.0).round() / 2.0),
            _ => {}
        }
        push(p);
    }
    [0, 1, 2].map(|i| pts.iter().map(|p| p[i]).collect())
}

fn same64(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn close32(tape: f32, reference: f32) -> bool {
    if tape.to_bits() == reference.to_bits() || (tape.is_nan() && reference.is_nan()) {
        return true;
    }
    if cfg!(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    )) {
        return false;
    }
    (tape - reference).abs() <= 1e-5 * (1.0 + reference.abs())
}

fn all_scenes() -> Vec<PathBuf> {
    let mut files = sdf_files(&examples_dir());
    files.extend(sdf_files(&data_dir().join("ok")));
    files.extend(sdf_files(&data_dir().join("eval")));
    files.extend(sdf_files(&data_dir().join("tape")));
    files
}

/// Compares the tape with the reference at every point, with the params as given.
fn compare(name: &str, scene: &sdfc::Scene, params: &[[f64; 4]], failures: &mut Vec<String>) {
    let mut tape = Tape::new(scene);
    let mut ev64 = Evaluator64::new(scene);
    let mut ev32 = Evaluator32::new(scene);
    for (i, v) in params.iter().enumerate() {
        tape.set_param(i, *v);
        ev64.set_param(i, *v);
        ev32.set_param(i, *v);
    }
    let [xs, ys, zs] = points(scene, 0x5eed ^ name.len() as u64);
    let n = xs.len();
    let dim = scene.dim;

    let mut out = vec![0.0; n];
    tape.eval_f64(&mut Workspace64::new(), &xs, &ys, &zs, &mut out)
        .expect("lengths match");
    let mut many = vec![0.0; n];
    tape.eval_many(&xs, &ys, &zs, &mut many)
        .expect("lengths match");
    let mut unfused = vec![0.0; n];
    tape.eval_unfused(&mut Workspace64::new(), &xs, &ys, &zs, &mut unfused)
        .expect("lengths match");
    // The loops compiled for the crate's own instruction set, where the default ones are
    // the AVX2 copies.
    let mut portable = vec![0.0; n];
    tape.eval_f64(&mut Workspace64::portable(), &xs, &ys, &zs, &mut portable)
        .expect("lengths match");
    let mut bad = 0;
    for i in 0..n {
        let p = [xs[i], ys[i], zs[i]];
        let want = ev64.field(&p[..dim]);
        if ![out[i], many[i], unfused[i], portable[i]]
            .iter()
            .all(|&v| same64(v, want))
        {
            if bad < 3 {
                failures.push(format!(
                    "{name}: f64 at {:?}: tape {:e} (parallel {:e}, unfused {:e}, portable \
                     {:e}), reference {want:e}",
                    &p[..dim],
                    out[i],
                    many[i],
                    unfused[i],
                    portable[i]
                ));
            }
            bad += 1;
        }
    }

    let [xs, ys, zs] = [xs, ys, zs].map(|v| v.iter().map(|&x| x as f32).collect::<Vec<_>>());
    let mut out = vec![0.0f32; n];
    tape.eval_f32(&mut Workspace32::new(), &xs, &ys, &zs, &mut out)
        .expect("lengths match");
    let mut portable = vec![0.0f32; n];
    tape.eval_f32(&mut Workspace32::portable(), &xs, &ys, &zs, &mut portable)
        .expect("lengths match");
    for i in 0..n {
        let p = [xs[i], ys[i], zs[i]];
        let want = ev32.field(&p[..dim]);
        let same =
            out[i].to_bits() == portable[i].to_bits() || (out[i].is_nan() && portable[i].is_nan());
        if !close32(out[i], want) || !same {
            if bad < 6 {
                failures.push(format!(
                    "{name}: f32 at {:?}: tape {:e} (portable {:e}), reference {want:e}",
                    &p[..dim],
                    out[i],
                    portable[i]
                ));
            }
            bad += 1;
        }
    }
}

#[test]
fn tape_matches_reference_on_every_scene() {
    let files = all_scenes();
    assert!(files.len() > 50, "too few scenes: {}", files.len());
    let mut failures = Vec::new();
    for path in &files {
        let name = display_name(path);
        let scene = match load_file(path) {
            Ok(s) => s,
            Err(e) => panic!("{name} does not load:\n{e}"),
        };
        compare(&name, &scene, &scene.default_params(), &mut failures);
        // Params are inputs: the same tape must follow them.
        if !scene.params.is_empty() {
            let moved: Vec<[f64; 4]> = scene
                .params
                .iter()
                .map(|p| {
                    let (lo, hi) = p.range.unwrap_or((-1.0, 2.0));
                    p.default.map(|d| (d + 0.3 * (hi - lo)).clamp(lo, hi))
                })
                .collect();
            compare(
                &format!("{name} (moved params)"),
                &scene,
                &moved,
                &mut failures,
            );
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn tape_folds_constant_fields_and_constant_lanes() {
    let scene = load_text(
        "t.sdf",
        "scene(p: vec3) -> f32 { return length(vec3(3.0, 4.0, 0.0)); }",
    )
    .expect("loads");
    let tape = Tape::new(&scene);
    assert_eq!(tape.program64().instrs().len(), 0);
    let mut out = [0.0; 5];
    tape.eval_f64(
        &mut Workspace64::new(),
        &[1.0; 5],
        &[2.0; 5],
        &[3.0; 5],
        &mut out,
    )
    .expect("lengths match");
    assert_eq!(out, [5.0; 5]);

    // A sphere: three subtractions, three squares, two additions (the fourth lane's zero
    // is folded away), a square root and the radius.
    let scene = load_text(
        "s.sdf",
        "scene(p: vec3) -> f32 { return sd_sphere(p - vec3(1.0, 2.0, 3.0), 0.5); }",
    )
    .expect("loads");
    let tape = Tape::new(&scene);
    assert_eq!(
        tape.program64().instrs().len(),
        10,
        "{:#?}",
        tape.program64()
    );
    assert_eq!(
        tape.program32().instrs().len(),
        10,
        "{:#?}",
        tape.program32()
    );
}

#[test]
fn tape_reuses_dead_registers() {
    let mut src = String::from("scene(p: vec3) -> f32 {\n    let d0 = sd_sphere(p, 1.0);\n");
    for i in 1..100 {
        src.push_str(&format!(
            "    let d{i} = min(d{}, sd_sphere(p - vec3({i}.0, {i}.5, -{i}.25), 0.5));\n",
            i - 1
        ));
    }
    src.push_str("    return d99;\n}\n");
    let scene = load_text("u.sdf", &src).expect("loads");
    let tape = Tape::new(&scene);
    let prog = tape.program64();
    assert!(prog.instrs().len() > 1000, "{}", prog.instrs().len());
    assert!(prog.n_regs() <= 8, "{} registers", prog.n_regs());

    // All 64 primitives first, then a balanced tree of unions: scheduled depth-first,
    // the tape needs registers for one path of the tree, not for every primitive.
    let mut src = String::from("scene(p: vec3) -> f32 {\n");
    for i in 0..64 {
        src.push_str(&format!(
            "    let a{i}_0 = sd_sphere(p - vec3({i}.0, {i}.5, -{i}.25), 0.5);\n"
        ));
    }
    let mut n = 64;
    let mut level = 0;
    while n > 1 {
        for j in 0..n / 2 {
            src.push_str(&format!(
                "    let a{j}_{} = min(a{}_{level}, a{}_{level});\n",
                level + 1,
                2 * j,
                2 * j + 1
            ));
        }
        n /= 2;
        level += 1;
    }
    src.push_str(&format!("    return a0_{level};\n}}\n"));
    let scene = load_text("tree.sdf", &src).expect("loads");
    let tape = Tape::new(&scene);
    let prog = tape.program64();
    assert!(prog.n_regs() <= 16, "{} registers", prog.n_regs());
}

#[test]
fn tape_fuses_distances_and_unions() {
    // Each sphere of a union, `min(d, length(p - c) - r)`, is eleven instructions and one
    // fused step; the first `min` (with a constant) stays apart.
    let mut src = String::from("scene(p: vec3) -> f32 {\n    let d0 = 1e30;\n");
    for i in 0..20 {
        src.push_str(&format!(
            "    let d{} = min(d{i}, sd_sphere(p - vec3({i}.0, {i}.5, -{i}.25), 0.5));\n",
            i + 1
        ));
    }
    src.push_str("    return d20;\n}\n");
    let scene = load_text("u.sdf", &src).expect("loads");
    let tape = Tape::new(&scene);
    for (instrs, steps) in [
        (
            tape.program64().instrs().len(),
            tape.program64().steps().len(),
        ),
        (
            tape.program32().instrs().len(),
            tape.program32().steps().len(),
        ),
    ] {
        assert!(instrs >= 20 * 10, "{instrs} instructions");
        assert!(steps <= 22, "{steps} steps for {instrs} instructions");
    }
}

#[test]
fn tape_reports_mismatched_lengths() {
    let scene = load_text(
        "c.sdf",
        "scene(p: vec2) -> f32 { return sd_circle(p, 1.0); }",
    )
    .expect("loads");
    let tape = Tape::new(&scene);
    let mut out = [0.0; 3];
    let mut ws = Workspace64::new();
    // A 2D scene ignores `zs`.
    assert_eq!(
        tape.eval_f64(&mut ws, &[0.0; 3], &[0.0; 3], &[], &mut out),
        Ok(())
    );
    assert_eq!(out, [-1.0; 3]);
    assert_eq!(
        tape.eval_f64(&mut ws, &[0.0; 2], &[0.0; 3], &[], &mut out),
        Err(EvalError::Length {
            expected: 3,
            got: 2
        })
    );
}

#[test]
fn instr_size() {
    // The hot type of the evaluator's loop: an opcode and four 32-bit operands.
    assert_eq!(std::mem::size_of::<Instr>(), 20);
}

/// How many steps of each fused kind a program runs.
fn step_kinds(steps: &[Step]) -> [usize; 4] {
    let mut n = [0; 4];
    for s in steps {
        match s {
            Step::Box { .. } => n[0] += 1,
            Step::Capsule { .. } => n[1] += 1,
            Step::Smooth { max: false, .. } => n[2] += 1,
            Step::Smooth { max: true, .. } => n[3] += 1,
            _ => {}
        }
    }
    n
}

#[test]
fn tape_fuses_library_primitives() {
    // Boxes (moved, rotated, 2D), capsules and smooth unions and intersections are one
    // step each in both precisions (f32 adds `dot` pairwise, f64 in order). The values
    // are checked bit for bit by `tape_matches_reference_on_every_scene`.
    let src = "scene(p: vec3) -> f32 {
        let a = sd_box(rotate_y(p - vec3(0.5, 0.2, 0.1), 0.7), vec3(0.3, 0.2, 0.4));
        let b = sd_box(p - vec3(-0.5, 0.3, 0.2), vec3(0.1, 0.2, 0.3));
        let c = sd_capsule(p - vec3(0.1, -0.2, 0.3), vec3(0.0), vec3(0.2, -0.3, 0.4), 0.1);
        let d = sd_capsule(p, vec3(0.2, 0.1, -0.1), vec3(-0.2, 0.4, 0.3), 0.2);
        let e = sd_box(p.xy - vec2(0.7, -0.1), vec2(0.2, 0.3)) + abs(p.z) - 0.1;
        return op_smooth_intersect(op_smooth_union(a, b, 0.2), op_smooth_union(c, d, 0.1), 0.3) + 0.0 * e;
    }";
    let scene = load_text("prims.sdf", src).expect("loads");
    let tape = Tape::new(&scene);
    assert_eq!(step_kinds(tape.program64().steps()), [3, 2, 2, 1]);
    assert_eq!(step_kinds(tape.program32().steps()), [3, 2, 2, 1]);
    // A box whose lanes another box reads too (the same `abs(p.y - 0.2) - 0.2`) is left
    // to the smaller patterns.
    let shared = "scene(p: vec3) -> f32 {
        let a = sd_box(p - vec3(0.5, 0.2, 0.1), vec3(0.3, 0.2, 0.4));
        let b = sd_box(p - vec3(0.1, 0.2, 0.5), vec3(0.1, 0.2, 0.3));
        return min(a, b);
    }";
    let scene = load_text("shared.sdf", shared).expect("loads");
    let tape = Tape::new(&scene);
    assert_eq!(step_kinds(tape.program64().steps()), [0, 0, 0, 0]);
}
