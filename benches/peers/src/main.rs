//! sdfc against fidget 0.5, on the CPU, in f32 (fidget computes in f32), in one run.
//!
//! 1. Points: sdfc's tape against fidget's VM and JIT float-slice evaluators, on the same
//!    scenes (the 100-sphere union and the generated 300-primitive CSG of `cargo bench
//!    --bench eval`) and the same points, one thread.
//! 2. 2D renders ([`render2d`]): one 1024x1024 frame of the same square region (sdfc's
//!    `view_2d` of the scene), fidget's 2D rasteriser (VM and JIT) against sdfc's tiled
//!    2D render (sign and distance views), on one and two threads, best of five, for a
//!    100-circle union and a generated page of lettering; the sign images of the two are
//!    compared pixel by pixel.
//!
//! Both feed fidget the sdfc f32 tape itself, instruction by instruction ([`tree_of`]).
//!
//! Run from the repository root (its own crate, lock file and target directory, so fidget
//! never enters sdfc's build; the first build fetches and compiles fidget):
//!
//! ```text
//! CARGO_TARGET_DIR=target/peers cargo run --release --manifest-path benches/peers/Cargo.toml
//! ... -- points     # only the point race
//! ... -- render     # only the 2D render race (the whole run takes about 25 s on two cores)
//! ```

#[path = "../../common/mod.rs"]
mod common;
mod render2d;

use std::collections::BTreeSet;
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
/// operations on the same constants. An instruction fidget 0.5 has no one op for is
/// written with the ops it has, to the same value in f32 (comparisons and the logic ops
/// through `compare`, `not`, `and` and `or`, `select` as `and(c, a) + and(not(c), b)`,
/// `sign` as `compare(x, 0)`, `trunc` and `step` from those); where the counterpart is
/// only near (ties of `round`, `exp2`, `log2`) its name goes into `approx`. `Err` names
/// the first instruction with no counterpart.
fn tree_of(prog: &Program<f32>, approx: &mut BTreeSet<&'static str>) -> Result<Tree, String> {
    let imm = |k: u32| Tree::constant(prog.imms()[k as usize]);
    let one = || Tree::constant(1.0);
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
                    // -1, 0 or 1, NaN for NaN: as sdfc's (which keeps the zero's sign).
                    Unary::Sign => x.compare(Tree::constant(0.0)),
                    Unary::Floor => x.floor(),
                    Unary::Ceil => x.ceil(),
                    Unary::Round => {
                        // fidget rounds ties away from zero, sdfc to even.
                        approx.insert("round (ties)");
                        x.round()
                    }
                    Unary::Trunc => x.compare(Tree::constant(0.0)) * x.abs().floor(),
                    Unary::Sqrt => x.sqrt(),
                    Unary::Exp => x.exp(),
                    Unary::Exp2 => {
                        approx.insert("exp2 (as exp(x ln 2))");
                        (x * Tree::constant(std::f32::consts::LN_2)).exp()
                    }
                    Unary::Ln => x.ln(),
                    Unary::Log2 => {
                        approx.insert("log2 (as ln(x) / ln 2)");
                        x.ln() * Tree::constant(std::f32::consts::LOG2_E)
                    }
                    Unary::Sin => x.sin(),
                    Unary::Cos => x.cos(),
                    Unary::Tan => x.tan(),
                    Unary::Asin => x.asin(),
                    Unary::Acos => x.acos(),
                    Unary::Atan => x.atan(),
                    // 1 for 0, else 0 (NaN is true), in both.
                    Unary::Not => x.not(),
                }
            }
            Opcode::Binary(op, mode) => {
                let (a, b) = match mode {
                    Mode::RegReg => (reg(ins.a), reg(ins.b)),
                    Mode::RegImm => (reg(ins.a), imm(ins.b)),
                    Mode::ImmReg => (imm(ins.a), reg(ins.b)),
                };
                // compare(a, b): -1, 0 or 1, NaN where unordered; not(NaN) is 0, so each
                // comparison below is false on NaN, as sdfc's are (`!=` true).
                let lt = |a: &Tree, b: &Tree| (a.compare(b.clone()) + one()).not();
                let eq = |a: &Tree, b: &Tree| a.compare(b.clone()).not();
                match op {
                    Binary::Add => a + b,
                    Binary::Sub => a - b,
                    Binary::Mul => a * b,
                    Binary::Div => a / b,
                    Binary::Min => a.min(b),
                    Binary::Max => a.max(b),
                    Binary::Pow => match mode {
                        Mode::RegImm
                            if prog.imms()[ins.b as usize].fract() == 0.0
                                && prog.imms()[ins.b as usize].abs() < 64.0 =>
                        {
                            approx.insert("pow (integer exponent, by squaring)");
                            a.pow(prog.imms()[ins.b as usize] as i64)
                        }
                        _ => return Err("pow with a non-integer or non-constant exponent".into()),
                    },
                    Binary::Atan2 => a.atan2(b),
                    // step(edge, x): 0 where x < edge, else 1 (NaN gives 1).
                    Binary::Step => lt(&b, &a).not(),
                    Binary::Lt => lt(&a, &b),
                    Binary::Gt => lt(&b, &a),
                    Binary::Le => lt(&a, &b) + eq(&a, &b),
                    Binary::Ge => lt(&b, &a) + eq(&a, &b),
                    Binary::Eq => eq(&a, &b),
                    Binary::Ne => eq(&a, &b).not(),
                    // and/or pass an operand through; two nots make it 1 or 0.
                    Binary::And => a.and(b).not().not(),
                    Binary::Or => a.or(b).not().not(),
                }
            }
            Opcode::Splat => imm(ins.a),
            // and(c, x) is 0 where c is 0, else x; exactly one term is live (NaN is true).
            Opcode::Select => {
                let c = reg(ins.a);
                c.and(reg(ins.b)) + c.not().and(reg(ins.c))
            }
        };
        regs[ins.out as usize] = value;
    }
    Ok(match prog.output() {
        Output::Reg(r) => regs[r as usize].clone(),
        Output::Imm(k) => imm(k),
    })
}

fn main() {
    let which = std::env::args().nth(1).unwrap_or_default();
    if which != "render" {
        points();
    }
    if which != "points" {
        render2d::main();
    }
}

/// The point race: one batch of points through each evaluator.
fn points() {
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
    let tree = tree_of(tape.program32(), &mut BTreeSet::new())
        .expect("the scene uses only operations fidget has");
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
