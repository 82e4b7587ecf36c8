//! Fusing common patterns of a register-allocated tape into superinstructions ([`Step`]s).
//!
//! The tape ([`super::Program::instrs`]) keeps one scalar operation per instruction; the
//! evaluator runs its fused form, where a chain of instructions whose intermediate values
//! are each read once becomes one pass over the batch: the intermediates stay in the CPU's
//! registers instead of being stored and reloaded. Every fused step performs the same
//! floating-point operations, in the same order, as the instructions it replaces, so the
//! results are bit for bit those of the tape (sums of squares may add their two operands
//! the other way round, which changes no bit but a NaN's payload).
//!
//! The patterns are what `length`, `distance`, `p - c` and rotations lower to:
//!
//! - `sqrt(x² + y² [+ z²]) [- r]`: [`Step::Dist`], where each of `x`, `y`, `z` may be
//!   `u - a`, `max(u, a)` or `max(u - a, b)` for a register `u` and immediates `a`, `b`
//!   (when parts are missing, subtracting `+0`, taking the `max` with `-inf` and
//!   subtracting `r = +0` change nothing);
//! - `(x - a)²`: [`Step::SubSq`];
//! - `x * a ± y * b`, either product possibly missing (multiplying by `1` changes
//!   nothing), `x` and `y` possibly `u - c`: [`Step::Lin2`];
//! - the bodies of the library's most used primitives and blends, each one step when
//!   nothing outside reads their intermediates: `sd_box` in 2D and 3D ([`Step::Box`]),
//!   `sd_capsule` ([`Step::Capsule`]), and the polynomial smooth union and intersection
//!   ([`Step::Smooth`]); what `dot` and `length` lower to differs by precision (in order
//!   in f64, pairwise in f32 on SSE2), and the patterns take both;
//! - a `min` or `max` reading the result of one of the above, whose other operand is a
//!   register, or a `max` reading it negated (`op_subtract`): the step's `comb`.
//!
//! Fusing works on the tape in SSA form, before registers are allocated (each value is
//! written once, and the allocator then keeps every input of a step live up to it), and a
//! step may recompute a value that others read too, from that value's operands, which then
//! stay.

use super::{Binary, Instr, Mode, Opcode, Output, Real, Unary};

/// "No instruction" in the fuser's tables.
const NONE: u32 = u32::MAX;

/// A `min` or `max` applied to a fused step's value `v` and register `reg`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Comb {
    None,
    /// `min(reg, v)` (`reg_first`) or `min(v, reg)`.
    Min {
        reg: u32,
        reg_first: bool,
    },
    Max {
        reg: u32,
        reg_first: bool,
    },
    /// `max(reg, -v)` (`reg_first`) or `max(-v, reg)`: a subtraction of shapes.
    MaxNeg {
        reg: u32,
        reg_first: bool,
    },
}

/// One step of the fused form.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// One tape instruction.
    Op(Instr),
    /// `out = (a - imm[k])²`.
    SubSq { out: u32, a: u32, k: u32 },
    /// `out = comb(sqrt((t0² + t1²) [+ t2²]) - imm[post])` over the first `n` (2 or 3)
    /// lanes, added left to right, where `ti = max(xi - imm[ki], imm[loi])`.
    Dist {
        out: u32,
        n: u8,
        x: [u32; 3],
        k: [u32; 3],
        lo: [u32; 3],
        post: u32,
        comb: Comb,
    },
    /// `out = comb((a - imm[oa]) * imm[ka] + (b - imm[ob]) * imm[kb])`, or `-` if `sub`.
    Lin2 {
        out: u32,
        a: u32,
        oa: u32,
        ka: u32,
        b: u32,
        ob: u32,
        kb: u32,
        sub: bool,
        comb: Comb,
    },
    /// `sd_box`: `out = comb(sqrt(mi² + mj² [+ m_last²]) + min(max(t0, [max(]t1[, t2)]),
    /// imm[c]))` over the first `n` (2 or 3) lanes, where `ti = abs(xi - imm[ai]) -
    /// imm[bi]` and `mi = max(ti, imm[loi])`; with three lanes, lane `last` is added to
    /// the sum of the other two (in order), as `dot` adds them in order or pairwise.
    Box {
        out: u32,
        n: u8,
        last: u8,
        x: [u32; 3],
        a: [u32; 3],
        b: [u32; 3],
        lo: [u32; 3],
        c: u32,
        comb: Comb,
    },
    /// `sd_capsule`: with `pi = xi - imm[ci]` and `qi = pi * imm[bi]`,
    /// `d = ((q0 + q1) + q2) + imm[w]`, or `(q0 + q1) + (q2 + imm[w])` if `pairwise` (as
    /// `dot` adds), `h = min(max(d / imm[dd], imm[lo]), imm[hi])`, `vi = pi - h * imm[mi]`:
    /// `out = comb(sqrt((v0² + v1²) + v2²) - imm[post])`.
    Capsule {
        out: u32,
        x: [u32; 3],
        c: [u32; 3],
        b: [u32; 3],
        m: [u32; 3],
        w: u32,
        dd: u32,
        lo: u32,
        hi: u32,
        post: u32,
        pairwise: bool,
        comb: Comb,
    },
    /// The polynomial smooth minimum (or maximum, if `max`) of `a` and `b`:
    /// `h = max(imm[k] - abs(a - b), imm[lo]) / imm[kd]`, `s = h * h * imm[k2] * imm[q]`
    /// (multiplied left to right), `out = comb(min(a, b) - s)` or `comb(max(a, b) + s)`.
    Smooth {
        out: u32,
        a: u32,
        b: u32,
        max: bool,
        k: u32,
        lo: u32,
        kd: u32,
        k2: u32,
        q: u32,
        comb: Comb,
    },
}

/// The value a step writes.
pub(super) fn step_out(step: &Step) -> u32 {
    match *step {
        Step::Op(ins) => ins.out,
        Step::SubSq { out, .. }
        | Step::Dist { out, .. }
        | Step::Lin2 { out, .. }
        | Step::Box { out, .. }
        | Step::Capsule { out, .. }
        | Step::Smooth { out, .. } => out,
    }
}

fn comb_reg(comb: Comb) -> Option<u32> {
    match comb {
        Comb::None => None,
        Comb::Min { reg, .. } | Comb::Max { reg, .. } | Comb::MaxNeg { reg, .. } => Some(reg),
    }
}

/// The output and `comb` of a step that has one (each fused step but [`Step::SubSq`]).
fn out_and_comb(step: &mut Step) -> Option<(&mut u32, &mut Comb)> {
    match step {
        Step::Dist { out, comb, .. }
        | Step::Lin2 { out, comb, .. }
        | Step::Box { out, comb, .. }
        | Step::Capsule { out, comb, .. }
        | Step::Smooth { out, comb, .. } => Some((out, comb)),
        Step::Op(_) | Step::SubSq { .. } => None,
    }
}

/// The registers a step reads.
fn step_reads(step: &Step) -> ([u32; 4], usize) {
    let with_comb = |mut regs: [u32; 4], mut n: usize, comb: Comb| {
        if let Some(r) = comb_reg(comb) {
            regs[n] = r;
            n += 1;
        }
        (regs, n)
    };
    match *step {
        Step::Op(ins) => {
            let (r, n) = reads(&ins);
            ([r[0], r[1], r[2], 0], n)
        }
        Step::SubSq { a, .. } => ([a, 0, 0, 0], 1),
        Step::Dist { n, x, comb, .. } => with_comb([x[0], x[1], x[2], 0], n as usize, comb),
        Step::Lin2 { a, b, comb, .. } | Step::Smooth { a, b, comb, .. } => {
            with_comb([a, b, 0, 0], 2, comb)
        }
        Step::Box { n, x, comb, .. } => with_comb([x[0], x[1], x[2], 0], n as usize, comb),
        Step::Capsule { x, comb, .. } => with_comb([x[0], x[1], x[2], 0], 3, comb),
    }
}

/// `step` with every register it reads replaced by `f` of it, writing `out`.
fn rename(step: Step, f: impl Fn(u32) -> u32, out: u32) -> Step {
    let comb = |c: Comb| match c {
        Comb::None => Comb::None,
        Comb::Min { reg, reg_first } => Comb::Min {
            reg: f(reg),
            reg_first,
        },
        Comb::Max { reg, reg_first } => Comb::Max {
            reg: f(reg),
            reg_first,
        },
        Comb::MaxNeg { reg, reg_first } => Comb::MaxNeg {
            reg: f(reg),
            reg_first,
        },
    };
    match step {
        Step::Op(ins) => {
            let (a, b, c) = match ins.op {
                Opcode::Unary(_) => (f(ins.a), ins.b, ins.c),
                Opcode::Binary(_, Mode::RegReg) => (f(ins.a), f(ins.b), ins.c),
                Opcode::Binary(_, Mode::RegImm) => (f(ins.a), ins.b, ins.c),
                Opcode::Binary(_, Mode::ImmReg) => (ins.a, f(ins.b), ins.c),
                Opcode::Splat => (ins.a, ins.b, ins.c),
                Opcode::Select => (f(ins.a), f(ins.b), f(ins.c)),
            };
            Step::Op(Instr {
                op: ins.op,
                out,
                a,
                b,
                c,
            })
        }
        Step::SubSq { a, k, .. } => Step::SubSq { out, a: f(a), k },
        mut s @ Step::Dist { .. } => {
            if let Step::Dist {
                out: o,
                n,
                x,
                comb: c,
                ..
            } = &mut s
            {
                *o = out;
                for r in &mut x[..*n as usize] {
                    *r = f(*r);
                }
                *c = comb(*c);
            }
            s
        }
        mut s @ (Step::Lin2 { .. } | Step::Smooth { .. }) => {
            if let Step::Lin2 {
                out: o,
                a,
                b,
                comb: c,
                ..
            }
            | Step::Smooth {
                out: o,
                a,
                b,
                comb: c,
                ..
            } = &mut s
            {
                *o = out;
                *a = f(*a);
                *b = f(*b);
                *c = comb(*c);
            }
            s
        }
        mut s @ Step::Box { .. } => {
            if let Step::Box {
                out: o,
                n,
                x,
                comb: c,
                ..
            } = &mut s
            {
                *o = out;
                for r in &mut x[..*n as usize] {
                    *r = f(*r);
                }
                *c = comb(*c);
            }
            s
        }
        mut s @ Step::Capsule { .. } => {
            if let Step::Capsule {
                out: o, x, comb: c, ..
            } = &mut s
            {
                *o = out;
                *x = x.map(&f);
                *c = comb(*c);
            }
            s
        }
    }
}

/// Steps with registers allocated: what the evaluator runs.
#[derive(Clone, Debug)]
pub(super) struct Allocated {
    pub steps: Vec<Step>,
    pub n_regs: usize,
    /// The registers the point's coordinates are copied into (`None`: unused).
    pub inputs: [Option<u32>; 3],
    pub output: Output,
}

/// Allocates registers to `steps`, whose operands are SSA values (`0..3` the point's
/// coordinates, each other written by one step), by liveness: a register is reused once
/// its value is dead. Steps the result does not depend on are dropped. A step's output
/// register is never one of its inputs.
pub(super) fn allocate(steps: Vec<Step>, n_vals: usize, result: Output) -> Allocated {
    let mut live = vec![false; n_vals];
    if let Output::Reg(v) = result {
        if let Some(l) = live.get_mut(v as usize) {
            *l = true;
        }
    }
    let mut keep = vec![false; steps.len()];
    for (i, s) in steps.iter().enumerate().rev() {
        if live.get(step_out(s) as usize) == Some(&true) {
            keep[i] = true;
            let (r, n) = step_reads(s);
            for &v in &r[..n] {
                if let Some(l) = live.get_mut(v as usize) {
                    *l = true;
                }
            }
        }
    }
    let steps: Vec<Step> = steps
        .into_iter()
        .zip(keep)
        .filter_map(|(s, k)| k.then_some(s))
        .collect();
    // The position of the last step reading each value.
    let mut last_use = vec![usize::MAX; n_vals];
    for (pos, s) in steps.iter().enumerate() {
        let (r, n) = step_reads(s);
        for &v in &r[..n] {
            last_use[v as usize] = pos;
        }
    }
    if let Output::Reg(v) = result {
        last_use[v as usize] = usize::MAX;
    }
    let mut reg_of = vec![u32::MAX; n_vals];
    let mut free: Vec<u32> = Vec::new();
    let mut n_regs = 0u32;
    let mut alloc = |free: &mut Vec<u32>| {
        free.pop().unwrap_or_else(|| {
            n_regs += 1;
            n_regs - 1
        })
    };
    let mut inputs = [None; 3];
    for (i, input) in inputs.iter_mut().enumerate() {
        if live.get(i) == Some(&true) {
            let r = alloc(&mut free);
            reg_of[i] = r;
            *input = Some(r);
        }
    }
    let mut out_steps = Vec::with_capacity(steps.len());
    for (pos, s) in steps.iter().enumerate() {
        let out = alloc(&mut free);
        reg_of[step_out(s) as usize] = out;
        out_steps.push(rename(*s, |v| reg_of[v as usize], out));
        let (r, n) = step_reads(s);
        for (j, &v) in r[..n].iter().enumerate() {
            if last_use[v as usize] == pos && !r[..j].contains(&v) {
                free.push(reg_of[v as usize]);
            }
        }
    }
    let output = match result {
        Output::Reg(v) => Output::Reg(reg_of[v as usize]),
        Output::Imm(k) => Output::Imm(k),
    };
    Allocated {
        steps: out_steps,
        n_regs: n_regs as usize,
        inputs,
        output,
    }
}

/// The registers `ins` reads, in operand order.
fn reads(ins: &Instr) -> ([u32; 3], usize) {
    match ins.op {
        Opcode::Unary(_) => ([ins.a, 0, 0], 1),
        Opcode::Binary(_, Mode::RegReg) => ([ins.a, ins.b, 0], 2),
        Opcode::Binary(_, Mode::RegImm) => ([ins.a, 0, 0], 1),
        Opcode::Binary(_, Mode::ImmReg) => ([ins.b, 0, 0], 1),
        Opcode::Splat => ([0; 3], 0),
        Opcode::Select => ([ins.a, ins.b, ins.c], 3),
    }
}

/// A leaf of a sum of squares: `max(reg - imm[k], imm[lo])²`, `reg` read at `reader` in
/// the tape.
#[derive(Clone, Copy)]
struct Leaf {
    reg: u32,
    k: u32,
    lo: u32,
    reader: usize,
}

struct Fuser<'a> {
    instrs: &'a [Instr],
    /// Per instruction and read operand: the instruction whose value it reads ([`NONE`]:
    /// an input, or a register never written). Read through [`Fuser::def`].
    defs: Vec<[u32; 3]>,
    /// Per instruction: how many times its value is read (the result counts once).
    uses: Vec<u32>,
    /// Per instruction: replaced by a fused step.
    consumed: Vec<bool>,
    /// Per instruction: its value is read by a fused step (so it must stay).
    pinned: Vec<bool>,
    /// Per register: the instruction writing it last (in SSA form, the only one), or
    /// [`NONE`].
    pos_of: Vec<u32>,
    zero: u32,
    one: u32,
    neg_inf: u32,
}

impl Fuser<'_> {
    /// The instruction defining operand `slot` of instruction `j` if it has opcode `op`
    /// and is not fused yet, and whether `j` is its only reader (then fusing it into `j`
    /// removes it; otherwise `j` computes it again).
    /// The instruction whose value operand `slot` of instruction `j` reads (`None`: an
    /// input, or a register never written).
    fn def(&self, j: usize, slot: usize) -> Option<usize> {
        let d = self.defs[j][slot];
        (d != NONE).then_some(d as usize)
    }

    fn operand(&self, j: usize, slot: usize, op: Opcode) -> Option<(usize, bool)> {
        let d = self.def(j, slot)?;
        (!self.consumed[d] && self.instrs[d].op == op).then_some((d, self.uses[d] == 1))
    }

    /// Takes a pattern, unless it reads a value an earlier choice removed or removes one
    /// an earlier choice reads (a step recomputing a shared value reads that value's
    /// operands, which must then stay).
    fn accept(&mut self, step: &Step, inner: &[usize]) -> bool {
        let (r, n) = step_reads(step);
        let pos = |v: u32| {
            let p = self.pos_of.get(v as usize).copied().unwrap_or(NONE);
            (p != NONE).then_some(p as usize)
        };
        if r[..n]
            .iter()
            .any(|&v| pos(v).is_some_and(|p| self.consumed[p]))
            || inner.iter().any(|&i| self.pinned[i])
        {
            return false;
        }
        for &v in &r[..n] {
            if let Some(p) = pos(v) {
                self.pinned[p] = true;
            }
        }
        for &i in inner {
            self.consumed[i] = true;
        }
        true
    }

    /// The leaf a square `sq` gives: its operand, or the operands of a `max` with an
    /// immediate and a subtraction of one producing it (`x - k` stands for `x`, with
    /// `k = +0`, and `max(x, -inf)` for `x`: the same bits). `own`: the pattern holds the
    /// only path to `sq`, which it removes.
    fn leaf(&self, sq: usize, own: bool, inner: &mut Vec<usize>) -> Leaf {
        if own {
            inner.push(sq);
        }
        let mut leaf = Leaf {
            reg: self.instrs[sq].a,
            k: self.zero,
            lo: self.neg_inf,
            reader: sq,
        };
        let mut own = own;
        let mut at = sq;
        if let Some((d, single)) = self.operand(at, 0, Opcode::Binary(Binary::Max, Mode::RegImm)) {
            own = own && single;
            if own {
                inner.push(d);
            }
            let m = &self.instrs[d];
            leaf.reg = m.a;
            leaf.lo = m.b;
            leaf.reader = d;
            at = d;
        }
        if let Some((d, single)) = self.operand(at, 0, Opcode::Binary(Binary::Sub, Mode::RegImm)) {
            if own && single {
                inner.push(d);
            }
            let s = &self.instrs[d];
            leaf.reg = s.a;
            leaf.k = s.b;
            leaf.reader = d;
        }
        leaf
    }

    /// The leaves of the sum of squares `add` computes, in the order they are added.
    fn sum(&self, add: usize, own: bool, leaves: &mut Vec<Leaf>, inner: &mut Vec<usize>) -> bool {
        const SQUARE: Opcode = Opcode::Unary(Unary::Square);
        const ADD: Opcode = Opcode::Binary(Binary::Add, Mode::RegReg);
        if own {
            inner.push(add);
        }
        let (p_sq, q_sq) = (self.operand(add, 0, SQUARE), self.operand(add, 1, SQUARE));
        let (p_add, q_add) = (self.operand(add, 0, ADD), self.operand(add, 1, ADD));
        match (p_sq, q_sq, p_add, q_add) {
            (Some((p, p1)), Some((q, q1)), _, _) => {
                let l = self.leaf(p, own && p1, inner);
                leaves.push(l);
                let l = self.leaf(q, own && q1, inner);
                leaves.push(l);
                true
            }
            // `(s + t) + q²`, or `q² + (s + t)`: the same bits (but a NaN's payload).
            (None, Some((q, q1)), Some((p, p1)), _)
            | (Some((q, q1)), None, None, Some((p, p1))) => {
                if !self.sum(p, own && p1, leaves, inner) || leaves.len() >= 3 {
                    return false;
                }
                let l = self.leaf(q, own && q1, inner);
                leaves.push(l);
                true
            }
            _ => false,
        }
    }

    /// Whether a step writing `out` may read each of `regs` (read at the positions given
    /// in the tape). In SSA form every value keeps its register until it is dead, so only
    /// a step overwriting its own input is ruled out.
    fn readable(&self, out: u32, regs: &[(u32, usize)]) -> bool {
        regs.iter().all(|&(r, _)| r != out)
    }

    /// A `sqrt(sum of squares) [- imm]` whose last instruction is `j`.
    fn dist(&self, j: usize) -> Option<(Step, Vec<usize>)> {
        let ins = self.instrs[j];
        let (sqrt, own, post, mut inner) = match ins.op {
            Opcode::Binary(Binary::Sub, Mode::RegImm) => {
                let (s, single) = self.operand(j, 0, Opcode::Unary(Unary::Sqrt))?;
                (s, single, ins.b, if single { vec![s] } else { Vec::new() })
            }
            Opcode::Unary(Unary::Sqrt) => (j, true, self.zero, Vec::new()),
            _ => return None,
        };
        let (add, single) = self.operand(sqrt, 0, Opcode::Binary(Binary::Add, Mode::RegReg))?;
        let mut leaves = Vec::new();
        if !self.sum(add, own && single, &mut leaves, &mut inner)
            || !(2..=3).contains(&leaves.len())
        {
            return None;
        }
        let regs: Vec<(u32, usize)> = leaves.iter().map(|l| (l.reg, l.reader)).collect();
        if !self.readable(ins.out, &regs) {
            return None;
        }
        let mut x = [0; 3];
        let mut k = [self.zero; 3];
        let mut lo = [self.neg_inf; 3];
        for (i, l) in leaves.iter().enumerate() {
            x[i] = l.reg;
            k[i] = l.k;
            lo[i] = l.lo;
        }
        let step = Step::Dist {
            out: ins.out,
            n: leaves.len() as u8,
            x,
            k,
            lo,
            post,
            comb: Comb::None,
        };
        Some((step, inner))
    }

    /// `(a - k)²` ending at `j`.
    fn sub_sq(&self, j: usize) -> Option<(Step, Vec<usize>)> {
        let ins = self.instrs[j];
        if ins.op != Opcode::Unary(Unary::Square) {
            return None;
        }
        let (d, single) = self.operand(j, 0, Opcode::Binary(Binary::Sub, Mode::RegImm))?;
        let s = self.instrs[d];
        if !self.readable(ins.out, &[(s.a, d)]) {
            return None;
        }
        let step = Step::SubSq {
            out: ins.out,
            a: s.a,
            k: s.b,
        };
        Some((step, if single { vec![d] } else { Vec::new() }))
    }

    /// `(a - oa) * ka ± (b - ob) * kb` ending at `j`, at least one product fused.
    fn lin2(&self, j: usize) -> Option<(Step, Vec<usize>)> {
        let ins = self.instrs[j];
        let sub = match ins.op {
            Opcode::Binary(Binary::Add, Mode::RegReg) => false,
            Opcode::Binary(Binary::Sub, Mode::RegReg) => true,
            _ => return None,
        };
        const MUL: Opcode = Opcode::Binary(Binary::Mul, Mode::RegImm);
        let mut inner = Vec::new();
        let mut fused_any = false;
        let mut side = |slot: usize, reg: u32| match self.operand(j, slot, MUL) {
            Some((d, single)) => {
                fused_any = true;
                if single {
                    inner.push(d);
                }
                let m = self.instrs[d];
                match self.operand(d, 0, Opcode::Binary(Binary::Sub, Mode::RegImm)) {
                    Some((e, single_e)) => {
                        if single && single_e {
                            inner.push(e);
                        }
                        let s = self.instrs[e];
                        (s.a, s.b, m.b, e)
                    }
                    None => (m.a, self.zero, m.b, d),
                }
            }
            None => (reg, self.zero, self.one, j),
        };
        let (a, oa, ka, at_a) = side(0, ins.a);
        let (b, ob, kb, at_b) = side(1, ins.b);
        if !fused_any || !self.readable(ins.out, &[(a, at_a), (b, at_b)]) {
            return None;
        }
        let step = Step::Lin2 {
            out: ins.out,
            a,
            oa,
            ka,
            b,
            ob,
            kb,
            sub,
            comb: Comb::None,
        };
        Some((step, inner))
    }

    /// The instruction defining operand `slot` of `j` if it has opcode `op`, is not fused
    /// yet and is read only by `j` (the patterns below take it whole, or not at all).
    fn only(&self, j: usize, slot: usize, op: Opcode) -> Option<usize> {
        self.operand(j, slot, op)
            .and_then(|(d, single)| single.then_some(d))
    }

    /// `sd_box`'s `length(max(q, lo)) + min(max(q.x, max(q.y, q.z)), c)` ending at `j`,
    /// with `q = abs(x - a) - b` (two or three lanes). Every intermediate must be read
    /// only inside the pattern (each `q` lane exactly twice), so it all goes.
    fn box_(&self, j: usize) -> Option<(Step, Vec<usize>)> {
        const SQRT: Opcode = Opcode::Unary(Unary::Sqrt);
        const ADD: Opcode = Opcode::Binary(Binary::Add, Mode::RegReg);
        const MIN_IMM: Opcode = Opcode::Binary(Binary::Min, Mode::RegImm);
        const MAX: Opcode = Opcode::Binary(Binary::Max, Mode::RegReg);
        const SUB_IMM: Opcode = Opcode::Binary(Binary::Sub, Mode::RegImm);
        const ABS: Opcode = Opcode::Unary(Unary::Abs);
        let ins = self.instrs[j];
        if ins.op != ADD {
            return None;
        }
        let (sqrt, min) = [(0, 1), (1, 0)]
            .into_iter()
            .find_map(|(s, m)| Some((self.only(j, s, SQRT)?, self.only(j, m, MIN_IMM)?)))?;
        let add = self.only(sqrt, 0, ADD)?;
        let mut leaves = Vec::new();
        let mut inner = vec![sqrt, min];
        if !self.sum(add, true, &mut leaves, &mut inner) {
            return None;
        }
        let n = leaves.len();
        // The sum, its inner sum for three lanes, and each lane's square and `max` taken.
        if !(2..=3).contains(&n) || inner.len() != 2 + 1 + (n - 2) + 2 * n {
            return None;
        }
        // The inside term: `max(q0, q1)` or `max(q0, max(q1, q2))`, in the sum's order.
        let outer = self.only(min, 0, MAX)?;
        let qs: Vec<Option<usize>> = if n == 2 {
            vec![self.def(outer, 0), self.def(outer, 1)]
        } else {
            let inner_max = self.only(outer, 1, MAX)?;
            inner.push(inner_max);
            vec![
                self.def(outer, 0),
                self.def(inner_max, 0),
                self.def(inner_max, 1),
            ]
        };
        inner.push(outer);
        // The lanes in the inside term's order; which of them the sum adds last (a sum of
        // two is the same whichever comes first).
        let mut order = [0usize; 3];
        for (i, q) in qs.iter().enumerate() {
            order[i] = leaves.iter().position(|l| Some(l.reader) == *q)?;
        }
        let last = order[..n].iter().position(|&l| l == n - 1)?;
        let mut step_x = [0; 3];
        let mut step_a = [self.zero; 3];
        let mut step_b = [self.zero; 3];
        let mut step_lo = [self.neg_inf; 3];
        for (i, q) in qs.iter().enumerate() {
            let (leaf, q) = (leaves[order[i]], (*q)?);
            if order[..i].contains(&order[i])
                || self.consumed[q]
                || self.instrs[q].op != SUB_IMM
                || self.uses[q] != 2
            {
                return None;
            }
            let abs = self.only(q, 0, ABS)?;
            inner.extend([q, abs]);
            step_b[i] = self.instrs[q].b;
            step_lo[i] = leaf.lo;
            match self.only(abs, 0, SUB_IMM) {
                Some(sub) => {
                    inner.push(sub);
                    step_x[i] = self.instrs[sub].a;
                    step_a[i] = self.instrs[sub].b;
                }
                None => step_x[i] = self.instrs[abs].a,
            }
        }
        let regs: Vec<(u32, usize)> = step_x[..n].iter().map(|&r| (r, j)).collect();
        if !self.readable(ins.out, &regs) {
            return None;
        }
        let step = Step::Box {
            out: ins.out,
            n: n as u8,
            last: last as u8,
            x: step_x,
            a: step_a,
            b: step_b,
            lo: step_lo,
            c: self.instrs[min].b,
            comb: Comb::None,
        };
        Some((step, inner))
    }

    /// `sd_capsule`'s `length(pa - ba * clamp(dot(pa, ba) / dd, lo, hi)) [- r]` ending at
    /// `j`, with `pa = x - c` (three lanes), `dot` added in order or pairwise. Every
    /// intermediate must be read only inside the pattern (each `pa` lane twice, the
    /// clamped `h` three times).
    fn capsule(&self, j: usize) -> Option<(Step, Vec<usize>)> {
        const ADD: Opcode = Opcode::Binary(Binary::Add, Mode::RegReg);
        const ADD_IMM: Opcode = Opcode::Binary(Binary::Add, Mode::RegImm);
        const MUL_IMM: Opcode = Opcode::Binary(Binary::Mul, Mode::RegImm);
        const SUB: Opcode = Opcode::Binary(Binary::Sub, Mode::RegReg);
        const SUB_IMM: Opcode = Opcode::Binary(Binary::Sub, Mode::RegImm);
        let ins = self.instrs[j];
        let (sqrt, post, mut inner) = match ins.op {
            SUB_IMM => {
                let s = self.only(j, 0, Opcode::Unary(Unary::Sqrt))?;
                (s, ins.b, vec![s])
            }
            Opcode::Unary(Unary::Sqrt) => (j, self.zero, Vec::new()),
            _ => return None,
        };
        let add = self.only(sqrt, 0, ADD)?;
        let mut leaves = Vec::new();
        let before = inner.len();
        if !self.sum(add, true, &mut leaves, &mut inner)
            || leaves.len() != 3
            || inner.len() != before + 2 + 3
            || leaves
                .iter()
                .any(|l| l.k != self.zero || l.lo != self.neg_inf)
        {
            return None;
        }
        // Each lane: `v = pa - h * m`.
        let mut pa = [0u32; 3];
        let mut pa_def = [None; 3];
        let mut m = [0u32; 3];
        let mut h = None;
        for (i, leaf) in leaves.iter().enumerate() {
            let v = self.only(leaf.reader, 0, SUB)?;
            let hm = self.only(v, 1, MUL_IMM)?;
            let this_h = self.def(hm, 0)?;
            if h.is_some_and(|h| h != this_h) {
                return None;
            }
            h = Some(this_h);
            inner.extend([v, hm]);
            pa[i] = self.instrs[v].a;
            pa_def[i] = self.def(v, 0);
            m[i] = self.instrs[hm].b;
        }
        if pa[0] == pa[1] || pa[0] == pa[2] || pa[1] == pa[2] {
            return None;
        }
        let h = h?;
        if self.consumed[h]
            || self.uses[h] != 3
            || self.instrs[h].op != Opcode::Binary(Binary::Min, Mode::RegImm)
        {
            return None;
        }
        let lo = self.only(h, 0, Opcode::Binary(Binary::Max, Mode::RegImm))?;
        let div = self.only(lo, 0, Opcode::Binary(Binary::Div, Mode::RegImm))?;
        inner.extend([h, lo, div]);
        // The dot product: its last addition is `+ w` (in order) or of two sums (pairwise).
        let top = self.def(div, 0)?;
        let product = |at: usize, slot: usize| self.only(at, slot, MUL_IMM);
        let (pairwise, w, first, last) = match self.instrs[top].op {
            ADD_IMM if self.uses[top] == 1 && !self.consumed[top] => {
                let s2 = self.only(top, 0, ADD)?;
                let (s1, p2) = [(0, 1), (1, 0)]
                    .into_iter()
                    .find_map(|(a, b)| Some((self.only(s2, a, ADD)?, product(s2, b)?)))?;
                inner.extend([top, s2, s1]);
                (false, self.instrs[top].b, s1, p2)
            }
            ADD if self.uses[top] == 1 && !self.consumed[top] => {
                let (s1, tail) = [(0, 1), (1, 0)].into_iter().find_map(|(a, b)| {
                    Some((self.only(top, a, ADD)?, self.only(top, b, ADD_IMM)?))
                })?;
                let p2 = product(tail, 0)?;
                inner.extend([top, s1, tail]);
                (true, self.instrs[tail].b, s1, p2)
            }
            _ => return None,
        };
        let (p0, p1) = (product(first, 0)?, product(first, 1)?);
        // The first two products are lanes 0 and 1 (either way round), the last lane 2.
        let reads = |p: usize| self.instrs[p].a;
        if reads(last) != pa[2] || ![pa[0], pa[1]].contains(&reads(p0)) {
            return None;
        }
        let (q0, q1) = if reads(p0) == pa[0] {
            (p0, p1)
        } else {
            (p1, p0)
        };
        if reads(q0) != pa[0] || reads(q1) != pa[1] {
            return None;
        }
        inner.extend([p0, p1, last]);
        let b = [q0, q1, last].map(|p| self.instrs[p].b);
        // Each `pa` is `x - c`, taken when only this pattern reads it.
        let mut x = pa;
        let mut c = [self.zero; 3];
        for i in 0..3 {
            if let Some(d) = pa_def[i] {
                if !self.consumed[d] && self.instrs[d].op == SUB_IMM && self.uses[d] == 2 {
                    inner.push(d);
                    x[i] = self.instrs[d].a;
                    c[i] = self.instrs[d].b;
                }
            }
        }
        let regs: Vec<(u32, usize)> = x.iter().map(|&r| (r, j)).collect();
        if !self.readable(ins.out, &regs) {
            return None;
        }
        let step = Step::Capsule {
            out: ins.out,
            x,
            c,
            b,
            m,
            w,
            dd: self.instrs[div].b,
            lo: self.instrs[lo].b,
            hi: self.instrs[h].b,
            post,
            pairwise,
            comb: Comb::None,
        };
        Some((step, inner))
    }

    /// The library's polynomial smooth minimum, `min(a, b) - h * h * k * q`, or maximum,
    /// `max(a, b) + h * h * k * q`, with `h = max(k - abs(a - b), lo) / kd`, ending at `j`;
    /// every intermediate read only inside the pattern.
    fn smooth(&self, j: usize) -> Option<(Step, Vec<usize>)> {
        const MUL_IMM: Opcode = Opcode::Binary(Binary::Mul, Mode::RegImm);
        let ins = self.instrs[j];
        let (max, m, u) = match ins.op {
            Opcode::Binary(Binary::Sub, Mode::RegReg) => (
                false,
                self.only(j, 0, Opcode::Binary(Binary::Min, Mode::RegReg))?,
                self.only(j, 1, MUL_IMM)?,
            ),
            Opcode::Binary(Binary::Add, Mode::RegReg) => {
                let max = Opcode::Binary(Binary::Max, Mode::RegReg);
                [(0, 1), (1, 0)].into_iter().find_map(|(ms, us)| {
                    Some((true, self.only(j, ms, max)?, self.only(j, us, MUL_IMM)?))
                })?
            }
            _ => return None,
        };
        let t = self.only(u, 0, MUL_IMM)?;
        let sq = self.only(t, 0, Opcode::Unary(Unary::Square))?;
        let h = self.only(sq, 0, Opcode::Binary(Binary::Div, Mode::RegImm))?;
        let g = self.only(h, 0, Opcode::Binary(Binary::Max, Mode::RegImm))?;
        let f = self.only(g, 0, Opcode::Binary(Binary::Sub, Mode::ImmReg))?;
        let e = self.only(f, 0, Opcode::Unary(Unary::Abs))?;
        let d = self.only(e, 0, Opcode::Binary(Binary::Sub, Mode::RegReg))?;
        let (mi, di) = (self.instrs[m], self.instrs[d]);
        if (mi.a, mi.b) != (di.a, di.b) || !self.readable(ins.out, &[(mi.a, j), (mi.b, j)]) {
            return None;
        }
        let step = Step::Smooth {
            out: ins.out,
            a: mi.a,
            b: mi.b,
            max,
            k: self.instrs[f].a,
            lo: self.instrs[g].b,
            kd: self.instrs[h].b,
            k2: self.instrs[t].b,
            q: self.instrs[u].b,
            comb: Comb::None,
        };
        Some((step, vec![m, u, t, sq, h, g, f, e, d]))
    }

    /// `min` or `max` at `j` of a register and a fused step's value (`steps[d]`).
    /// A `max` may read the step's value negated (`max(a, -b)`), taking the negation too
    /// (the second position returned).
    fn comb(&self, j: usize, fused: &[u32], pool: &[Step]) -> Option<(Step, usize, Option<usize>)> {
        let ins = self.instrs[j];
        let is_min = match ins.op {
            Opcode::Binary(Binary::Min, Mode::RegReg) => true,
            Opcode::Binary(Binary::Max, Mode::RegReg) => false,
            _ => return None,
        };
        for (slot, reg, other) in [(1, ins.a, 0), (0, ins.b, 1)] {
            let Some(d) = self.def(j, slot) else {
                continue;
            };
            if self.uses[d] != 1 || self.def(j, other) == Some(d) {
                continue;
            }
            let neg =
                (!is_min && !self.consumed[d] && self.instrs[d].op == Opcode::Unary(Unary::Neg))
                    .then_some(d);
            let d = match neg {
                Some(n) => match self.def(n, 0) {
                    Some(v) if self.uses[v] == 1 => v,
                    _ => continue,
                },
                None => d,
            };
            let Some(&step) = pool.get(fused[d] as usize) else {
                continue;
            };
            let comb = if is_min {
                Comb::Min {
                    reg,
                    reg_first: slot == 1,
                }
            } else if neg.is_some() {
                Comb::MaxNeg {
                    reg,
                    reg_first: slot == 1,
                }
            } else {
                Comb::Max {
                    reg,
                    reg_first: slot == 1,
                }
            };
            let mut fused = step;
            let Some((out, c @ Comb::None)) = out_and_comb(&mut fused) else {
                continue;
            };
            // The step moves from `d` to `j`: its inputs must still hold there.
            let (step_regs, n) = step_reads(&step);
            let mut regs: Vec<(u32, usize)> = step_regs[..n].iter().map(|&r| (r, d)).collect();
            regs.push((reg, j));
            if !self.readable(ins.out, &regs) {
                continue;
            }
            *out = ins.out;
            *c = comb;
            return Some((fused, d, neg));
        }
        None
    }
}

/// An immediate holding `x`, appended if no constant one does (`fixed`: the immediates
/// that hold constants, not params).
fn constant<R: Real>(imms: &mut Vec<R>, fixed: &[bool], x: R) -> u32 {
    let found = imms
        .iter()
        .zip(fixed)
        .position(|(v, &f)| f && v.bits() == x.bits());
    match found {
        Some(k) => k as u32,
        None => {
            imms.push(x);
            imms.len() as u32 - 1
        }
    }
}

/// The fused form of `instrs`, a tape in SSA form (each register written once; any other
/// tape is returned unfused). `params` lists the immediates that are params (which
/// [`super::Tape::set_param`] overwrites); constants the steps need are appended to `imms`.
pub(super) fn fuse<R: Real>(
    instrs: &[Instr],
    output: Output,
    n_regs: usize,
    imms: &mut Vec<R>,
    params: &[u32],
) -> Vec<Step> {
    let n = instrs.len();
    let mut fixed = vec![true; imms.len()];
    for &k in params {
        if let Some(f) = fixed.get_mut(k as usize) {
            *f = false;
        }
    }
    let zero = constant(imms, &fixed, R::ZERO);
    fixed.resize(imms.len(), true);
    let one = constant(imms, &fixed, R::ONE);
    fixed.resize(imms.len(), true);
    let neg_inf = constant(imms, &fixed, R::from_f64(f64::NEG_INFINITY));

    let mut last_def: Vec<u32> = vec![NONE; n_regs];
    let mut defs = vec![[NONE; 3]; n];
    let mut uses = vec![0u32; n];
    for (j, ins) in instrs.iter().enumerate() {
        let (regs, k) = reads(ins);
        for (slot, &r) in regs[..k].iter().enumerate() {
            let d = last_def.get(r as usize).copied().unwrap_or(NONE);
            defs[j][slot] = d;
            if d != NONE {
                uses[d as usize] += 1;
            }
        }
        match last_def.get_mut(ins.out as usize) {
            Some(l) if *l == NONE => *l = j as u32,
            // Not SSA: a fused step reading later could see another value. Run as it is.
            _ => return instrs.iter().map(|&i| Step::Op(i)).collect(),
        }
    }
    if let Output::Reg(r) = output {
        if let Some(&d) = last_def.get(r as usize).filter(|&&d| d != NONE) {
            uses[d as usize] += 1;
        }
    }
    let mut f = Fuser {
        instrs,
        defs,
        uses,
        consumed: vec![false; n],
        pinned: vec![false; n],
        pos_of: last_def,
        zero,
        one,
        neg_inf,
    };

    // Largest patterns first, from the end, so a chain is taken whole before its parts.
    // Per instruction: the fused step ending there, as an index into `pool` (or NONE).
    let mut fused: Vec<u32> = vec![NONE; n];
    let mut pool: Vec<Step> = Vec::new();
    for j in (0..n).rev() {
        if f.consumed[j] {
            continue;
        }
        for pattern in [
            Fuser::box_,
            Fuser::capsule,
            Fuser::smooth,
            Fuser::dist,
            Fuser::lin2,
            Fuser::sub_sq,
        ] {
            if let Some((step, inner)) = pattern(&f, j) {
                if f.accept(&step, &inner) {
                    fused[j] = pool.len() as u32;
                    pool.push(step);
                    break;
                }
            }
        }
    }
    // Then a `min` or `max` of a fused value and a register joins the step.
    for j in 0..n {
        if f.consumed[j] || fused[j] != NONE {
            continue;
        }
        if let Some((step, d, neg)) = f.comb(j, &fused, &pool) {
            let inner: &[usize] = match &neg {
                Some(n) => &[d, *n],
                None => &[d],
            };
            if f.accept(&step, inner) {
                pool[fused[d] as usize] = step;
                fused[j] = fused[d];
                fused[d] = NONE;
            }
        }
    }
    (0..n)
        .filter(|&j| !f.consumed[j])
        .map(|j| match fused[j] {
            NONE => Step::Op(instrs[j]),
            k => pool[k as usize],
        })
        .collect()
}
