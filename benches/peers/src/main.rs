//! sdfc's tape against fidget 0.5's VM and JIT float-slice evaluators, on the same
//! 100-sphere union and the same points, in f32 (fidget evaluates in f32), one thread.
//!
//! `cargo run --release --manifest-path benches/peers/Cargo.toml`

#[path = "../../common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use fidget::context::Tree;
use fidget::jit::JitShape;
use fidget::shape::EzShape;
use fidget::vm::VmShape;
use sdfc::interp::tape::{Tape, Workspace32};

const N_POINTS: usize = 4096;

/// The best of several timed runs of `f`, in ns per point.
fn ns_per_point(mut f: impl FnMut()) -> f64 {
    f();
    let mut best = f64::INFINITY;
    for _ in 0..7 {
        let start = Instant::now();
        let mut reps = 0u32;
        while start.elapsed() < Duration::from_millis(100) {
            f();
            reps += 1;
        }
        best = best.min(start.elapsed().as_nanos() as f64 / f64::from(reps) / N_POINTS as f64);
    }
    best
}

fn main() {
    let spheres = common::spheres(100, 1);
    let scene = sdfc::load("union.sdf", &common::sphere_union_source(&spheres)).expect("loads");
    let tape = Tape::new(&scene);

    // The same field as a fidget tree: min over (|p - c| - r), from the same constants.
    let mut tree = Tree::constant(1e30);
    for (c, r) in &spheres {
        let dx = Tree::x() - c[0] as f32;
        let dy = Tree::y() - c[1] as f32;
        let dz = Tree::z() - c[2] as f32;
        let d = (dx.square() + dy.square() + dz.square()).sqrt() - *r as f32;
        tree = tree.min(d);
    }
    let vm = VmShape::from(tree.clone());
    let jit = JitShape::from(tree);
    let vm_tape = vm.ez_float_slice_tape();
    let jit_tape = jit.ez_float_slice_tape();
    let mut vm_eval = VmShape::new_float_slice_eval();
    let mut jit_eval = JitShape::new_float_slice_eval();

    let [xs, ys, zs] =
        common::points(N_POINTS, 7).map(|v| v.into_iter().map(|x| x as f32).collect::<Vec<_>>());
    let mut out = vec![0.0f32; N_POINTS];
    let mut ws = Workspace32::new();

    // The three agree (to rounding: fidget's tree adds and orders as written here).
    tape.eval_f32(&mut ws, &xs, &ys, &zs, &mut out)
        .expect("lengths");
    let vm_out = vm_eval.eval(&vm_tape, &xs, &ys, &zs).expect("vm").to_vec();
    let jit_out = jit_eval
        .eval(&jit_tape, &xs, &ys, &zs)
        .expect("jit")
        .to_vec();
    let max_diff = |o: &[f32]| {
        out.iter()
            .zip(o)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max)
    };
    println!(
        "max |sdfc - fidget|: VM {:e}, JIT {:e}",
        max_diff(&vm_out),
        max_diff(&jit_out)
    );

    let t_sdfc = ns_per_point(|| {
        tape.eval_f32(&mut ws, &xs, &ys, &zs, &mut out)
            .expect("lengths")
    });
    let t_unfused = ns_per_point(|| {
        tape.eval_unfused(&mut ws, &xs, &ys, &zs, &mut out)
            .expect("lengths")
    });
    let t_vm = ns_per_point(|| {
        std::hint::black_box(vm_eval.eval(&vm_tape, &xs, &ys, &zs).expect("vm"));
    });
    let t_jit = ns_per_point(|| {
        std::hint::black_box(jit_eval.eval(&jit_tape, &xs, &ys, &zs).expect("jit"));
    });
    let ops_sdfc = tape.program32().instrs().len() as f64;
    let ops_fidget = vm.size() as f64;
    println!(
        "100-sphere union, f32, {N_POINTS} points, one thread; sdfc runs {} fused steps",
        tape.program32().steps().len()
    );
    println!(
        "{:<12} {:>6} {:>10} {:>12} {:>14}",
        "evaluator", "ops", "ns/point", "ns/op/point", "vs sdfc tape"
    );
    for (name, ops, t) in [
        ("sdfc tape", ops_sdfc, t_sdfc),
        ("sdfc unfused", ops_sdfc, t_unfused),
        ("fidget VM", ops_fidget, t_vm),
        ("fidget JIT", ops_fidget, t_jit),
    ] {
        println!(
            "{:<12} {:>6} {:>10.2} {:>12.4} {:>13.2}x",
            name,
            ops,
            t,
            t / ops,
            t / t_sdfc
        );
    }
}
