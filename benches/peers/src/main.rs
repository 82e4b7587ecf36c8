//! sdfc's tape against fidget 0.5's VM and JIT float-slice evaluators, on the same scenes
//! (the 100-sphere union and the generated 300-primitive CSG of `cargo bench --bench
//! eval`) and the same points, in f32 (fidget evaluates in f32), one thread.
//!
//! `cargo run --release --manifest-path benches/peers/Cargo.toml`

#[path = "../../common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use fidget::context::Tree;
use fidget::jit::JitShape;
use fidget::shape::EzShape;
use fidget::vm::VmShape;
use sdfc::eval::tape::{Binary, Mode, Opcode, Output, Program, Tape, Unary, Workspace32};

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

/// The field `prog` computes, as a fidget tree: its instructions one by one, the same
/// operations on the same constants (`None` if it uses one fidget has no counterpart for).
fn tree_of(prog: &Program<f32>) -> Option<Tree> {
    let imm = |k: u32| Tree::constant(prog.imms()[k as usize]);
    let mut regs: Vec<Tree> = vec![Tree::constant(0.0); prog.n_regs()];
    for (r, axis) in prog.inputs().iter().zip([Tree::x(), Tree::y(), Tree::z()]) {
        if let Some(r) = r {
            regs[*r as usize] = axis;
        }
    }
    for ins in prog.instrs() {
        let reg = |r: u32| regs[r as usize].clone();
        let value = match ins.op {
            Opcode::Unary(op) => {
                let x = reg(ins.a);
                match op {
                    Unary::Neg => -x,
                    Unary::Square => x.square(),
                    Unary::Abs => x.abs(),
                    Unary::Sqrt => x.sqrt(),
                    Unary::Sin => x.sin(),
                    Unary::Cos => x.cos(),
                    _ => return None,
                }
            }
            Opcode::Binary(op, mode) => {
                let (a, b) = match mode {
                    Mode::RegReg => (reg(ins.a), reg(ins.b)),
                    Mode::RegImm => (reg(ins.a), imm(ins.b)),
                    Mode::ImmReg => (imm(ins.a), reg(ins.b)),
                };
                match op {
                    Binary::Add => a + b,
                    Binary::Sub => a - b,
                    Binary::Mul => a * b,
                    Binary::Div => a / b,
                    Binary::Min => a.min(b),
                    Binary::Max => a.max(b),
                    _ => return None,
                }
            }
            Opcode::Splat => imm(ins.a),
            Opcode::Select => return None,
        };
        regs[ins.out as usize] = value;
    }
    Some(match prog.output() {
        Output::Reg(r) => regs[r as usize].clone(),
        Output::Imm(k) => imm(k),
    })
}

fn main() {
    let spheres = common::spheres(100, 1);
    let union = sdfc::load("union.sdf", &common::sphere_union_source(&spheres)).expect("loads");
    let csg = sdfc::load("csg.sdf", &common::csg_source(300, 2)).expect("loads");
    let [xs, ys, zs] =
        common::points(N_POINTS, 7).map(|v| v.into_iter().map(|x| x as f32).collect::<Vec<_>>());
    println!("f32, {N_POINTS} points, one thread; ns per op per point, an op one tape instruction");
    println!(
        "{:<9} {:<12} {:>6} {:>10} {:>12} {:>14}",
        "scene", "evaluator", "ops", "ns/point", "ns/op/point", "vs sdfc tape"
    );
    for (name, scene) in [("union100", union), ("csg300", csg)] {
        compare(name, &scene, &xs, &ys, &zs);
    }
}

fn compare(name: &str, scene: &sdfc::Scene, xs: &[f32], ys: &[f32], zs: &[f32]) {
    let tape = Tape::new(scene);
    let tree = tree_of(tape.program32()).expect("the scene uses only operations fidget has");
    let vm = VmShape::from(tree.clone());
    let jit = JitShape::from(tree);
    let vm_tape = vm.ez_float_slice_tape();
    let jit_tape = jit.ez_float_slice_tape();
    let mut vm_eval = VmShape::new_float_slice_eval();
    let mut jit_eval = JitShape::new_float_slice_eval();
    let mut out = vec![0.0f32; N_POINTS];
    let mut ws = Workspace32::new();

    // The three agree (to rounding and the handling of NaN and signed zeros).
    tape.eval_f32(&mut ws, xs, ys, zs, &mut out)
        .expect("lengths");
    let vm_out = vm_eval.eval(&vm_tape, xs, ys, zs).expect("vm").to_vec();
    let jit_out = jit_eval.eval(&jit_tape, xs, ys, zs).expect("jit").to_vec();
    let max_diff = |o: &[f32]| {
        out.iter()
            .zip(o)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max)
    };
    let (d_vm, d_jit) = (max_diff(&vm_out), max_diff(&jit_out));
    assert!(
        d_vm < 1e-3 && d_jit < 1e-3,
        "{name}: fidget disagrees: {d_vm:e}, {d_jit:e}"
    );

    let t_sdfc = ns_per_point(|| {
        tape.eval_f32(&mut ws, xs, ys, zs, &mut out)
            .expect("lengths")
    });
    let t_unfused = ns_per_point(|| {
        tape.eval_unfused(&mut ws, xs, ys, zs, &mut out)
            .expect("lengths")
    });
    let t_vm = ns_per_point(|| {
        std::hint::black_box(vm_eval.eval(&vm_tape, xs, ys, zs).expect("vm"));
    });
    let t_jit = ns_per_point(|| {
        std::hint::black_box(jit_eval.eval(&jit_tape, xs, ys, zs).expect("jit"));
    });
    let ops_sdfc = tape.program32().instrs().len() as f64;
    let ops_fidget = vm.size() as f64;
    for (evaluator, ops, t) in [
        ("sdfc tape", ops_sdfc, t_sdfc),
        ("sdfc unfused", ops_sdfc, t_unfused),
        ("fidget VM", ops_fidget, t_vm),
        ("fidget JIT", ops_fidget, t_jit),
    ] {
        println!(
            "{:<9} {:<12} {:>6} {:>10.2} {:>12.4} {:>13.2}x",
            name,
            evaluator,
            ops,
            t,
            t / ops,
            t / t_sdfc
        );
    }
    println!(
        "{name}: sdfc runs {} fused steps; max |sdfc - fidget|: VM {d_vm:e}, JIT {d_jit:e}",
        tape.program32().steps().len()
    );
}
