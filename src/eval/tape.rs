//! The tape: a scene's field compiled to a flat list of scalar instructions, evaluated over
//! batches of points.
//!
//! [`Tape::new`] walks the field's graph once per precision, inlining every library call,
//! splitting each value into the four lanes [`super::value`] gives it (scalars splatted,
//! unused vector lanes zero) and emitting one scalar instruction per live lane operation.
//! On the way it folds constants (operations on constants become constants, kept as
//! immediates: an instruction may read one operand from the immediate table instead of a
//! register), drops lanes nobody reads and shares equal instructions. Finally it orders the
//! instructions depth-first from the result and allocates registers by liveness, so a
//! register is reused once its value is dead and a CSG tree needs registers for one path.
//!
//! What the evaluator runs is the tape's fused form ([`Program::steps`], `tape/fuse.rs`):
//! before registers are allocated, chains that `length`, `p - c`, rotations and unions
//! lower to (`min(d, sqrt((x - a)² + (y - b)² + (z - c)²) - r)` is eleven instructions)
//! become one [`Step`] each, a single pass over the batch that keeps the intermediates in
//! the CPU's registers; the rest stay single instructions. [`Tape::eval_unfused`] runs
//! the instructions one by one instead, with the same results.
//!
//! The tape is split by job: `isa.rs` (the instruction set and its meaning), `compile.rs`
//! (the scene to SSA instructions), `fuse.rs` (fused steps and register allocation),
//! `kernels.rs` (the loops over a batch), `region.rs` (evaluation over boxes and the
//! tape simplified for a box); this file holds [`Program`], [`Tape`] and the run loop.
//!
//! Evaluation is structure-of-arrays: a register holds one value for each of up to
//! [`BATCH`] points, and each step is one plain loop over those slices, which the
//! compiler vectorises. Params are immediates that [`Tape::set_param`] overwrites.
//!
//! The tape, fused or not, follows the reference evaluator's floating-point operations
//! exactly, in order: in f64 its results are bit-for-bit those of [`super::Evaluator64`]. In f32 the reference
//! uses glam's SIMD `Vec4`, whose `dot` adds lanes pairwise and whose `floor`, `ceil` and
//! `trunc` return `+0.0` for `-0.0`; on x86 with SSE2 the f32 tape copies both, and is then
//! bit-for-bit equal to [`super::Evaluator32`] as well.

use rayon::prelude::*;

use super::EvalError;
use crate::ir::Scene;

mod compile;
mod fuse;
pub mod grad;
mod isa;
mod kernels;
pub mod region;

pub use fuse::{Comb, Step};
pub use isa::{binary, unary, Binary, Instr, Mode, Opcode, Output, Real, Unary, BATCH};
use isa::{boolean, truth};
use kernels::{exec, exec_fused, has_avx2};
#[cfg(target_arch = "x86_64")]
use kernels::{exec_avx2, exec_fused_avx2};
/// A compiled field in one precision.
#[derive(Clone, Debug)]
pub struct Program<R> {
    instrs: Vec<Instr>,
    imms: Vec<R>,
    n_regs: usize,
    /// For each param, the immediates holding its components (`None`: no such component).
    params: Vec<[Option<u32>; 4]>,
    /// The registers `instrs` need (its `steps` are empty: `instrs` are they).
    plain: fuse::Allocated,
    /// What the evaluator runs: the same computation with common chains fused, and its
    /// own registers.
    fused: fuse::Allocated,
    /// The instructions before register allocation: SSA values (`0..3` the point's
    /// coordinates, then one per instruction), in schedule order. What region evaluation
    /// reads and simplification rewrites.
    ssa: Vec<Instr>,
    /// The number of SSA values `ssa` may name.
    n_vals: usize,
    /// Where `ssa` leaves the field's value (an SSA value or an immediate).
    ssa_output: Output,
    /// The immediates params overwrite (fusing may not fold them).
    param_imms: Vec<u32>,
    /// Per node of the scene's field of type `f32`, the SSA value that holds it
    /// (`u32::MAX`: none, or a constant): what lets the prover use the facts of a node.
    /// Empty for a simplified program.
    field_vals: Vec<u32>,
}

impl<R: Real> Program<R> {
    /// The program of an SSA schedule: register allocation once as it is and once fused.
    fn assemble(
        ssa: Vec<Instr>,
        n_vals: usize,
        output: Output,
        imms: Vec<R>,
        params: Vec<[Option<u32>; 4]>,
        param_imms: Vec<u32>,
    ) -> Program<R> {
        let (ssa, n_vals, output) = renumber(ssa, n_vals, output);
        let mut plain = fuse::allocate(ssa.iter().map(|&i| Step::Op(i)).collect(), n_vals, output);
        let mut prog = Self::assemble_fused(ssa, n_vals, output, imms, params, param_imms);
        // The unfused steps are all single instructions: kept once, as `instrs`.
        prog.instrs = std::mem::take(&mut plain.steps)
            .into_iter()
            .filter_map(|s| match s {
                Step::Op(i) => Some(i),
                _ => None,
            })
            .collect();
        prog.n_regs = plain.n_regs;
        prog.plain = plain;
        prog
    }

    /// As [`Self::assemble`], the fused form only: what a simplified program runs. Its
    /// [`Self::instrs`] are empty and its unfused form is the fused one.
    fn assemble_fused(
        ssa: Vec<Instr>,
        n_vals: usize,
        output: Output,
        mut imms: Vec<R>,
        params: Vec<[Option<u32>; 4]>,
        param_imms: Vec<u32>,
    ) -> Program<R> {
        let steps = fuse::fuse(&ssa, output, n_vals, &mut imms, &param_imms);
        let fused = fuse::allocate(steps, n_vals, output);
        // Nothing runs the unfused form of a fused-only program (its `instrs` are empty):
        // only its registers, inputs and output are read, so its steps are not copied (a
        // pruned render holds one such program per leaf of its tree).
        let plain = fuse::Allocated {
            steps: Vec::new(),
            n_regs: fused.n_regs,
            inputs: fused.inputs,
            output: fused.output,
        };
        Program {
            instrs: Vec::new(),
            n_regs: fused.n_regs,
            plain,
            imms,
            params,
            fused,
            ssa,
            n_vals,
            ssa_output: output,
            param_imms,
            field_vals: Vec::new(),
        }
    }

    pub fn instrs(&self) -> &[Instr] {
        &self.instrs
    }

    pub fn n_regs(&self) -> usize {
        self.n_regs
    }

    /// The immediates [`Self::instrs`] and [`Self::steps`] read: constants and params.
    pub fn imms(&self) -> &[R] {
        &self.imms
    }

    /// The registers [`Self::instrs`] find the point's x, y and z in (`None`: not read).
    pub fn inputs(&self) -> [Option<u32>; 3] {
        self.plain.inputs
    }

    /// Where [`Self::instrs`] leave the field's value.
    pub fn output(&self) -> Output {
        self.plain.output
    }

    /// The fused form the evaluator runs: as many steps as passes over a batch.
    pub fn steps(&self) -> &[Step] {
        &self.fused.steps
    }

    /// The registers the fused form needs.
    pub fn steps_n_regs(&self) -> usize {
        self.fused.n_regs
    }

    /// Evaluates at most [`BATCH`] points, fused or not.
    fn run_batch(&self, fused: bool, ws: &mut Workspace<R>, inputs: [&[R]; 3], out: &mut [R]) {
        let n = out.len();
        let f = if fused { &self.fused } else { &self.plain };
        ws.ensure(f.n_regs);
        let avx2 = !ws.portable && has_avx2();
        let regs = &mut ws.regs;
        for (reg, xs) in f.inputs.iter().zip(inputs) {
            if let Some(r) = reg {
                regs[*r as usize][..n].copy_from_slice(&xs[..n]);
            }
        }
        let imms = &self.imms;
        if fused {
            for step in &f.steps {
                let out = fuse::step_out(step) as usize;
                let mut o = std::mem::take(&mut regs[out]);
                let o_n = &mut o[..n];
                match (step, avx2) {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `avx2` only where the CPU has it.
                    (Step::Op(ins), true) => unsafe { exec_avx2(ins, imms, regs, o_n, n) },
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: as above.
                    (_, true) => unsafe { exec_fused_avx2(step, imms, regs, o_n, n) },
                    (Step::Op(ins), _) => exec(ins, imms, regs, o_n, n),
                    _ => exec_fused(step, imms, regs, o_n, n),
                }
                regs[out] = o;
            }
        } else {
            for ins in &self.instrs {
                let out = ins.out as usize;
                let mut o = std::mem::take(&mut regs[out]);
                let o_n = &mut o[..n];
                match avx2 {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `avx2` only where the CPU has it.
                    true => unsafe { exec_avx2(ins, imms, regs, o_n, n) },
                    _ => exec(ins, imms, regs, o_n, n),
                }
                regs[out] = o;
            }
        }
        match f.output {
            Output::Reg(r) => out.copy_from_slice(&regs[r as usize][..n]),
            Output::Imm(k) => out.fill(self.imms[k as usize]),
        }
    }
}

/// Scratch registers for one thread's evaluation; reusable across calls and tapes.
///
/// Where the CPU has AVX2 (x86-64, detected at run time), the evaluator runs copies of its
/// loops compiled for it, with the same results; a [`Workspace::portable`] one keeps to
/// the instruction set the crate was compiled for.
#[derive(Clone, Debug, Default)]
pub struct Workspace<R> {
    regs: Vec<Vec<R>>,
    portable: bool,
}

pub type Workspace64 = Workspace<f64>;
pub type Workspace32 = Workspace<f32>;

impl<R: Real> Workspace<R> {
    pub fn new() -> Self {
        Workspace {
            regs: Vec::new(),
            portable: false,
        }
    }

    /// A workspace whose evaluations use only the instruction set the crate was compiled
    /// for (SSE2 on x86-64 by default), even where the CPU has wider vectors: to measure
    /// or test that path.
    pub fn portable() -> Self {
        Workspace {
            regs: Vec::new(),
            portable: true,
        }
    }

    fn ensure(&mut self, n_regs: usize) {
        while self.regs.len() < n_regs {
            self.regs.push(vec![R::ZERO; BATCH]);
        }
    }
}

/// A scene's field compiled for batched evaluation in f64 and f32.
#[derive(Clone, Debug)]
pub struct Tape {
    dim: usize,
    prog64: Program<f64>,
    prog32: Program<f32>,
}

impl Tape {
    /// Compiles `scene`'s field, with the params at their defaults. The scene must verify
    /// (`crate::ir::verify`: every scene the front end makes does); a malformed one gives
    /// unspecified values. [`Self::try_new`] checks first.
    pub fn new(scene: &Scene) -> Tape {
        // The two precisions compile independently: on two workers where there are two.
        let (prog64, prog32) = rayon::join(|| compile::compile(scene), || compile::compile(scene));
        Tape {
            dim: scene.dim,
            prog64,
            prog32,
        }
    }

    /// [`Self::new`] for a scene that verifies; a malformed one is an error.
    pub fn try_new(scene: &Scene) -> Result<Tape, EvalError> {
        super::verified(scene)?;
        Ok(Tape::new(scene))
    }

    /// The scene's dimension (2 or 3).
    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn program64(&self) -> &Program<f64> {
        &self.prog64
    }

    pub fn program32(&self) -> &Program<f32> {
        &self.prog32
    }

    /// Sets param `index` (its unused components are ignored), as
    /// [`super::Evaluator64::set_param`] does.
    pub fn set_param(&mut self, index: usize, value: [f64; 4]) {
        set_param(&mut self.prog64, index, value);
        set_param(&mut self.prog32, index, value);
    }

    /// The field at `out.len()` points in f64, on this thread. For a 2D scene `zs` is
    /// ignored.
    pub fn eval_f64(
        &self,
        ws: &mut Workspace64,
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalError> {
        self.eval(ws, xs, ys, zs, out)
    }

    /// The field at `out.len()` points in f32, on this thread.
    pub fn eval_f32(
        &self,
        ws: &mut Workspace32,
        xs: &[f32],
        ys: &[f32],
        zs: &[f32],
        out: &mut [f32],
    ) -> Result<(), EvalError> {
        self.eval(ws, xs, ys, zs, out)
    }

    /// The field at many points, batches spread over rayon's threads.
    pub fn eval_many<R: Real>(
        &self,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        let zs = self.check_lengths(xs, ys, zs, out.len())?;
        let prog = R::program(self);
        out.par_chunks_mut(BATCH)
            .enumerate()
            .for_each_init(Workspace::new, |ws, (i, chunk)| {
                let r = i * BATCH..i * BATCH + chunk.len();
                let z = zs.map_or(&xs[r.clone()], |z| &z[r.clone()]);
                prog.run_batch(true, ws, [&xs[r.clone()], &ys[r.clone()], z], chunk);
            });
        Ok(())
    }

    /// The field at `out.len()` points, on this thread, in either precision.
    pub fn eval<R: Real>(
        &self,
        ws: &mut Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        self.eval_with(true, ws, xs, ys, zs, out)
    }

    /// As [`Self::eval`], running the tape's instructions one by one instead of its fused
    /// steps (the same results): what fusing gains, measured.
    pub fn eval_unfused<R: Real>(
        &self,
        ws: &mut Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        self.eval_with(false, ws, xs, ys, zs, out)
    }

    fn eval_with<R: Real>(
        &self,
        fused: bool,
        ws: &mut Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        let zs = self.check_lengths(xs, ys, zs, out.len())?;
        let prog = R::program(self);
        for (i, chunk) in out.chunks_mut(BATCH).enumerate() {
            let r = i * BATCH..i * BATCH + chunk.len();
            let z = zs.map_or(&xs[r.clone()], |z| &z[r.clone()]);
            prog.run_batch(fused, ws, [&xs[r.clone()], &ys[r.clone()], z], chunk);
        }
        Ok(())
    }

    /// `zs` if the scene reads it.
    fn check_lengths<'a, R>(
        &self,
        xs: &[R],
        ys: &[R],
        zs: &'a [R],
        n: usize,
    ) -> Result<Option<&'a [R]>, EvalError> {
        let z_len = if self.dim == 3 { zs.len() } else { n };
        for got in [xs.len(), ys.len(), z_len] {
            if got != n {
                return Err(EvalError::Length { expected: n, got });
            }
        }
        Ok((self.dim == 3).then_some(zs))
    }
}

/// The SSA values renumbered densely in schedule order (the point's coordinates stay
/// `0..3`), so that region evaluation and simplification touch as many values as there
/// are instructions, not as many as the compiler ever made.
fn renumber(mut ssa: Vec<Instr>, n_vals: usize, output: Output) -> (Vec<Instr>, usize, Output) {
    const N_IN: u32 = 3;
    let mut id = vec![u32::MAX; n_vals.max(N_IN as usize)];
    for (i, v) in id.iter_mut().enumerate().take(N_IN as usize) {
        *v = i as u32;
    }
    let map = |id: &[u32], v: u32| id.get(v as usize).copied().unwrap_or(v);
    for (k, ins) in ssa.iter_mut().enumerate() {
        match ins.op {
            Opcode::Unary(_) => ins.a = map(&id, ins.a),
            Opcode::Binary(_, Mode::RegReg) => {
                ins.a = map(&id, ins.a);
                ins.b = map(&id, ins.b);
            }
            Opcode::Binary(_, Mode::RegImm) => ins.a = map(&id, ins.a),
            Opcode::Binary(_, Mode::ImmReg) => ins.b = map(&id, ins.b),
            Opcode::Splat => {}
            Opcode::Select => {
                ins.a = map(&id, ins.a);
                ins.b = map(&id, ins.b);
                ins.c = map(&id, ins.c);
            }
        }
        let new = N_IN + k as u32;
        if let Some(slot) = id.get_mut(ins.out as usize) {
            *slot = new;
        }
        ins.out = new;
    }
    let output = match output {
        Output::Reg(v) => Output::Reg(map(&id, v)),
        imm => imm,
    };
    let n = N_IN as usize + ssa.len();
    (ssa, n, output)
}

fn set_param<R: Real>(prog: &mut Program<R>, index: usize, value: [f64; 4]) {
    if let Some(slots) = prog.params.get(index) {
        for (slot, v) in slots.iter().zip(value) {
            if let Some(k) = slot {
                prog.imms[*k as usize] = R::from_f64(v);
            }
        }
    }
}
