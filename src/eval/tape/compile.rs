//! Compiling a scene's field to a [`Program`]: the walk over the IR that inlines calls,
//! splits values into lanes and folds constants, then scheduling and register allocation.

use std::collections::hash_map::Entry;

use super::{
    binary, boolean, truth, unary, Binary, Instr, Mode, Opcode, Output, Program, Real, Unary,
};
use crate::ir::hash::FastMap;
use crate::ir::{BinaryOp, Body, MathFn, Op, Scene, Ty};

/// A scalar while compiling: an SSA value (the point's coordinates are 0, 1 and 2; the
/// result of instruction `k` is `3 + k`) or an immediate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum S {
    Val(u32),
    Imm(u32),
}

/// A value's four lanes.
type Lanes = [S; 4];

/// An `S` in 32 bits (the top bit marks an immediate), as the instruction list and the
/// table of common subexpressions hold it: half the memory of `S`, which matters once a
/// scene has hundreds of thousands of instructions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct Packed(u32);

const IMM_BIT: u32 = 1 << 31;

impl Packed {
    fn new(s: S) -> Packed {
        match s {
            S::Val(v) => Packed(v),
            S::Imm(k) => Packed(k | IMM_BIT),
        }
    }

    fn get(self) -> S {
        if self.0 & IMM_BIT != 0 {
            S::Imm(self.0 & !IMM_BIT)
        } else {
            S::Val(self.0)
        }
    }
}

/// An SSA instruction: its opcode and operands.
type Code = (Opcode, [Packed; 3]);

const N_INPUTS: u32 = 3;

struct Builder<'s, R> {
    scene: &'s Scene,
    /// SSA instructions (an unused operand is `S::Imm(0)`).
    code: Vec<Code>,
    /// Per SSA value: it is never `-0.0` (so adding `+0.0` to it changes nothing).
    no_neg_zero: Vec<bool>,
    imms: Vec<R>,
    /// Per immediate: a constant (not a param), so it may be folded.
    is_const: Vec<bool>,
    consts: FastMap<u64, u32>,
    /// The SSA value computed by each instruction in `code`.
    cse: FastMap<Code, u32>,
    params: Vec<Lanes>,
    param_slots: Vec<[Option<u32>; 4]>,
    /// Per node of the scene's field of type `f32`: the SSA value holding it.
    field_vals: Vec<Option<u32>>,
}

pub(super) fn compile<R: Real>(scene: &Scene) -> Program<R> {
    let mut b = Builder::<R> {
        scene,
        code: Vec::new(),
        no_neg_zero: vec![false; N_INPUTS as usize],
        imms: Vec::new(),
        is_const: Vec::new(),
        consts: FastMap::default(),
        cse: FastMap::default(),
        params: Vec::new(),
        param_slots: Vec::new(),
        field_vals: Vec::new(),
    };
    let zero = b.constant(R::ZERO);
    for p in &scene.params {
        let mut slots = [None; 4];
        let mut lanes = [zero; 4];
        for (j, (slot, lane)) in slots.iter_mut().zip(&mut lanes).enumerate() {
            if j < p.ty.width() {
                let k = b.imms.len() as u32;
                b.imms.push(R::from_f64(p.default[j]));
                b.is_const.push(false);
                *slot = Some(k);
                *lane = S::Imm(k);
            }
        }
        b.param_slots.push(slots);
        let lanes = b.fit(lanes, p.ty);
        b.params.push(lanes);
    }
    let z = if scene.dim == 3 { S::Val(2) } else { zero };
    let point = [S::Val(0), S::Val(1), z, zero];
    let result = b.body(&scene.field, &[point])[0];
    b.finish(result)
}

impl<R: Real> Builder<'_, R> {
    fn constant(&mut self, x: R) -> S {
        if let Some(&k) = self.consts.get(&x.bits()) {
            return S::Imm(k);
        }
        let k = self.imms.len() as u32;
        self.imms.push(x);
        self.is_const.push(true);
        self.consts.insert(x.bits(), k);
        S::Imm(k)
    }

    fn const_value(&self, s: S) -> Option<R> {
        match s {
            S::Imm(k) if self.is_const[k as usize] => Some(self.imms[k as usize]),
            _ => None,
        }
    }

    fn is_const_eq(&self, s: S, x: R) -> bool {
        self.const_value(s).is_some_and(|c| c.bits() == x.bits())
    }

    fn no_neg_zero(&self, s: S) -> bool {
        match s {
            S::Val(v) => self.no_neg_zero[v as usize],
            S::Imm(_) => self.const_value(s).is_some_and(|c| !c.is_neg_zero()),
        }
    }

    fn push(&mut self, op: Opcode, args: [S; 3], no_neg_zero: bool) -> S {
        let code = (op, args.map(Packed::new));
        let v = N_INPUTS + self.code.len() as u32;
        match self.cse.entry(code) {
            Entry::Occupied(e) => return S::Val(*e.get()),
            Entry::Vacant(e) => {
                e.insert(v);
            }
        }
        debug_assert!(v < IMM_BIT && (self.imms.len() as u32) < IMM_BIT);
        self.code.push(code);
        self.no_neg_zero.push(no_neg_zero);
        S::Val(v)
    }

    /// A register holding `s`.
    fn in_reg(&mut self, s: S) -> S {
        match s {
            S::Val(_) => s,
            S::Imm(_) => {
                let nz = self.no_neg_zero(s);
                self.push(Opcode::Splat, [s, S::Imm(0), S::Imm(0)], nz)
            }
        }
    }

    fn un(&mut self, op: Unary, a: S) -> S {
        if let Some(x) = self.const_value(a) {
            return self.constant(unary(op, x));
        }
        let a = self.in_reg(a);
        let nz = match op {
            Unary::Square | Unary::Abs | Unary::Exp | Unary::Exp2 | Unary::Not => true,
            Unary::Sqrt => self.no_neg_zero(a),
            _ => false,
        };
        self.push(Opcode::Unary(op), [a, S::Imm(0), S::Imm(0)], nz)
    }

    fn bin(&mut self, op: Binary, a: S, b: S) -> S {
        if let (Some(x), Some(y)) = (self.const_value(a), self.const_value(b)) {
            return self.constant(binary(op, x, y));
        }
        // Identities that hold for every value, in both precisions.
        let neg_zero = -R::ZERO;
        match op {
            Binary::Add if self.is_const_eq(b, neg_zero) => return a,
            Binary::Add if self.is_const_eq(a, neg_zero) => return b,
            Binary::Add if self.is_const_eq(b, R::ZERO) && self.no_neg_zero(a) => return a,
            Binary::Add if self.is_const_eq(a, R::ZERO) && self.no_neg_zero(b) => return b,
            Binary::Sub if self.is_const_eq(b, R::ZERO) => return a,
            Binary::Mul | Binary::Div if self.is_const_eq(b, R::ONE) => return a,
            Binary::Mul if self.is_const_eq(a, R::ONE) => return b,
            _ => {}
        }
        if op == Binary::Mul && a == b {
            if let S::Val(_) = a {
                return self.push(
                    Opcode::Unary(Unary::Square),
                    [a, S::Imm(0), S::Imm(0)],
                    true,
                );
            }
        }
        let nz = match op {
            Binary::Add => self.no_neg_zero(a) || self.no_neg_zero(b),
            Binary::Mul => a == b,
            Binary::Min | Binary::Max => self.no_neg_zero(a) && self.no_neg_zero(b),
            Binary::Step
            | Binary::Lt
            | Binary::Le
            | Binary::Gt
            | Binary::Ge
            | Binary::Eq
            | Binary::Ne
            | Binary::And
            | Binary::Or => true,
            _ => false,
        };
        let commutes = matches!(
            op,
            Binary::Add | Binary::Mul | Binary::Eq | Binary::Ne | Binary::And | Binary::Or
        );
        let mirrored = match op {
            Binary::Lt => Some(Binary::Gt),
            Binary::Gt => Some(Binary::Lt),
            Binary::Le => Some(Binary::Ge),
            Binary::Ge => Some(Binary::Le),
            _ => None,
        };
        let (op, a, b) = match (a, b) {
            (S::Imm(_), S::Imm(_)) => (op, self.in_reg(a), b),
            (S::Imm(_), S::Val(_)) if commutes => (op, b, a),
            (S::Imm(_), S::Val(_)) if mirrored.is_some() => (mirrored.unwrap_or(op), b, a),
            (S::Val(x), S::Val(y)) if commutes && y < x => (op, b, a),
            _ => (op, a, b),
        };
        let mode = match (a, b) {
            (S::Val(_), S::Val(_)) => Mode::RegReg,
            (S::Val(_), S::Imm(_)) => Mode::RegImm,
            _ => Mode::ImmReg,
        };
        self.push(Opcode::Binary(op, mode), [a, b, S::Imm(0)], nz)
    }

    fn select(&mut self, c: S, a: S, b: S) -> S {
        if let Some(x) = self.const_value(c) {
            return if truth(x) { a } else { b };
        }
        if a == b {
            return a;
        }
        let c = self.in_reg(c);
        let nz = self.no_neg_zero(a) && self.no_neg_zero(b);
        let (a, b) = (self.in_reg(a), self.in_reg(b));
        self.push(Opcode::Select, [c, a, b], nz)
    }

    fn zero(&mut self) -> S {
        self.constant(R::ZERO)
    }

    fn fit(&mut self, v: Lanes, ty: Ty) -> Lanes {
        let z = self.zero();
        match ty.width() {
            1 => [v[0]; 4],
            2 => [v[0], v[1], z, z],
            3 => [v[0], v[1], v[2], z],
            _ => v,
        }
    }

    fn lanes_un(&mut self, op: Unary, a: Lanes) -> Lanes {
        a.map(|x| self.un(op, x))
    }

    fn lanes_bin(&mut self, op: Binary, a: Lanes, b: Lanes) -> Lanes {
        [0, 1, 2, 3].map(|i| self.bin(op, a[i], b[i]))
    }

    fn splat(&mut self, x: R) -> Lanes {
        [self.constant(x); 4]
    }

    /// glam's `dot` on four lanes, in the reference evaluator's order.
    fn dot(&mut self, a: Lanes, b: Lanes) -> S {
        let p = self.lanes_bin(Binary::Mul, a, b);
        if R::DOT_PAIRWISE {
            let xz = self.bin(Binary::Add, p[0], p[2]);
            let yw = self.bin(Binary::Add, p[1], p[3]);
            self.bin(Binary::Add, xz, yw)
        } else {
            let xy = self.bin(Binary::Add, p[0], p[1]);
            let xyz = self.bin(Binary::Add, xy, p[2]);
            self.bin(Binary::Add, xyz, p[3])
        }
    }

    fn len(&mut self, v: Lanes, ty: Ty) -> S {
        if ty.is_vector() {
            let d = self.dot(v, v);
            self.un(Unary::Sqrt, d)
        } else {
            self.un(Unary::Abs, v[0])
        }
    }

    /// Inlines `body` with the given arguments; its result's lanes.
    fn body(&mut self, body: &Body, args: &[Lanes]) -> Lanes {
        let g = &body.graph;
        let mut vals: Vec<Lanes> = Vec::with_capacity(g.len());
        for (_, node) in g.nodes() {
            let ty = node.ty;
            let v = match &node.op {
                Op::Const(x) => self.splat(R::from_f64(x.0)),
                Op::Bool(x) => self.splat(boolean(*x)),
                Op::Arg(i) => match args.get(*i as usize) {
                    Some(a) => *a,
                    None => self.splat(R::ZERO),
                },
                Op::Param(i) => match self.params.get(*i as usize) {
                    Some(p) => *p,
                    None => self.splat(R::ZERO),
                },
                Op::Neg(a) => self.lanes_un(Unary::Neg, vals[a.index()]),
                Op::Not(a) => [self.un(Unary::Not, vals[a.index()][0]); 4],
                Op::Binary(op, a, b) => self.binary_op(*op, vals[a.index()], vals[b.index()], ty),
                Op::Math(f, a) => {
                    let z = self.splat(R::ZERO);
                    let arg = |i: usize| a.get(i).map_or(z, |id| vals[id.index()]);
                    let a_ty = a.first().map_or(Ty::F32, |id| g.node(*id).ty);
                    self.math(*f, [arg(0), arg(1), arg(2)], a_ty, ty)
                }
                Op::Compose(parts) => {
                    let z = self.zero();
                    let mut out = [z; 4];
                    if let [p] = &parts[..] {
                        if g.node(*p).ty == Ty::F32 {
                            let x = vals[p.index()][0];
                            if std::ptr::eq(body, &self.scene.field) {
                                let held = match x {
                                    S::Val(v) if ty == Ty::F32 => Some(v),
                                    _ => None,
                                };
                                self.field_vals.push(held);
                            }
                            vals.push(self.fit([x; 4], ty));
                            continue;
                        }
                    }
                    let mut k = 0;
                    for p in parts.iter().take(4) {
                        let lanes = vals[p.index()];
                        for &x in lanes.iter().take(g.node(*p).ty.width()) {
                            if k < 4 {
                                out[k] = x;
                            }
                            k += 1;
                        }
                    }
                    self.fit(out, ty)
                }
                Op::Swizzle(a, s) => {
                    let v = vals[a.index()];
                    let mut out = [self.zero(); 4];
                    for (o, &i) in out.iter_mut().zip(s.lanes()) {
                        *o = v[(i & 3) as usize];
                    }
                    self.fit(out, ty)
                }
                Op::Select(c, a, b) => {
                    let (c, a, b) = (vals[c.index()][0], vals[a.index()], vals[b.index()]);
                    [0, 1, 2, 3].map(|i| self.select(c, a[i], b[i]))
                }
                Op::Call(f, a) => {
                    let args: Vec<Lanes> = a.iter().take(8).map(|id| vals[id.index()]).collect();
                    let scene = self.scene;
                    self.body(&scene.function(*f).body, &args)
                }
            };
            if std::ptr::eq(body, &self.scene.field) {
                let held = match v[0] {
                    S::Val(x) if ty == Ty::F32 => Some(x),
                    _ => None,
                };
                self.field_vals.push(held);
            }
            vals.push(v);
        }
        match vals.get(body.result.index()) {
            Some(v) => *v,
            None => self.splat(R::ZERO),
        }
    }

    fn binary_op(&mut self, op: BinaryOp, a: Lanes, b: Lanes, ty: Ty) -> Lanes {
        let lanewise = |this: &mut Self, op: Binary| {
            let v = this.lanes_bin(op, a, b);
            this.fit(v, ty)
        };
        let first = |this: &mut Self, op: Binary| [this.bin(op, a[0], b[0]); 4];
        match op {
            BinaryOp::Add => lanewise(self, Binary::Add),
            BinaryOp::Sub => lanewise(self, Binary::Sub),
            BinaryOp::Mul => lanewise(self, Binary::Mul),
            BinaryOp::Div => lanewise(self, Binary::Div),
            BinaryOp::Lt => first(self, Binary::Lt),
            BinaryOp::Le => first(self, Binary::Le),
            BinaryOp::Gt => first(self, Binary::Gt),
            BinaryOp::Ge => first(self, Binary::Ge),
            BinaryOp::Eq => first(self, Binary::Eq),
            BinaryOp::Ne => first(self, Binary::Ne),
            BinaryOp::And => first(self, Binary::And),
            BinaryOp::Or => first(self, Binary::Or),
        }
    }

    /// A built-in function, following [`super::value`]'s `math` lane for lane.
    fn math(&mut self, f: MathFn, [a, b, c]: [Lanes; 3], a_ty: Ty, ty: Ty) -> Lanes {
        use Binary as B;
        use Unary as U;
        let r = match f {
            MathFn::Abs => self.lanes_un(U::Abs, a),
            MathFn::Sign => self.lanes_un(U::Sign, a),
            MathFn::Floor => self.lanes_un(U::Floor, a),
            MathFn::Ceil => self.lanes_un(U::Ceil, a),
            MathFn::Round => self.lanes_un(U::Round, a),
            MathFn::Trunc => self.lanes_un(U::Trunc, a),
            MathFn::Fract => {
                let fl = self.lanes_un(U::Floor, a);
                self.lanes_bin(B::Sub, a, fl)
            }
            MathFn::Sqrt => self.lanes_un(U::Sqrt, a),
            MathFn::InverseSqrt => {
                let s = self.lanes_un(U::Sqrt, a);
                let one = self.splat(R::ONE);
                self.lanes_bin(B::Div, one, s)
            }
            MathFn::Exp => self.lanes_un(U::Exp, a),
            MathFn::Exp2 => self.lanes_un(U::Exp2, a),
            MathFn::Log => self.lanes_un(U::Ln, a),
            MathFn::Log2 => self.lanes_un(U::Log2, a),
            MathFn::Sin => self.lanes_un(U::Sin, a),
            MathFn::Cos => self.lanes_un(U::Cos, a),
            MathFn::Tan => self.lanes_un(U::Tan, a),
            MathFn::Asin => self.lanes_un(U::Asin, a),
            MathFn::Acos => self.lanes_un(U::Acos, a),
            MathFn::Atan => self.lanes_un(U::Atan, a),
            MathFn::Radians => {
                let k = self.splat(R::radians_factor());
                self.lanes_bin(B::Mul, a, k)
            }
            MathFn::Degrees => {
                let k = self.splat(R::degrees_factor());
                self.lanes_bin(B::Mul, a, k)
            }
            MathFn::Normalize => {
                let l = self.len(a, a_ty);
                self.lanes_bin(B::Div, a, [l; 4])
            }
            MathFn::Length => [self.len(a, a_ty); 4],
            MathFn::Distance => {
                let d = self.lanes_bin(B::Sub, a, b);
                [self.len(d, a_ty); 4]
            }
            MathFn::Dot => [self.dot(a, b); 4],
            MathFn::Cross => {
                let mut lane = |i: usize, j: usize| {
                    let p = self.bin(B::Mul, a[i], b[j]);
                    let q = self.bin(B::Mul, a[j], b[i]);
                    self.bin(B::Sub, p, q)
                };
                let (x, y, z) = (lane(1, 2), lane(2, 0), lane(0, 1));
                [x, y, z, self.zero()]
            }
            MathFn::Min => self.lanes_bin(B::Min, a, b),
            MathFn::Max => self.lanes_bin(B::Max, a, b),
            MathFn::Mod => {
                let q = self.lanes_bin(B::Div, a, b);
                let fl = self.lanes_un(U::Floor, q);
                let m = self.lanes_bin(B::Mul, b, fl);
                self.lanes_bin(B::Sub, a, m)
            }
            MathFn::Pow => self.lanes_bin(B::Pow, a, b),
            MathFn::Step => self.lanes_bin(B::Step, a, b),
            MathFn::Atan2 => self.lanes_bin(B::Atan2, a, b),
            MathFn::Clamp => {
                let hi = self.lanes_bin(B::Max, a, b);
                self.lanes_bin(B::Min, hi, c)
            }
            MathFn::Mix => {
                let one = self.splat(R::ONE);
                let w = self.lanes_bin(B::Sub, one, c);
                let l = self.lanes_bin(B::Mul, a, w);
                let r = self.lanes_bin(B::Mul, b, c);
                self.lanes_bin(B::Add, l, r)
            }
            MathFn::Smoothstep => {
                let num = self.lanes_bin(B::Sub, c, a);
                let den = self.lanes_bin(B::Sub, b, a);
                let q = self.lanes_bin(B::Div, num, den);
                let zero = self.splat(R::ZERO);
                let one = self.splat(R::ONE);
                let lo = self.lanes_bin(B::Max, q, zero);
                let t = self.lanes_bin(B::Min, lo, one);
                let tt = self.lanes_bin(B::Mul, t, t);
                let two = self.splat(R::from_f64(2.0));
                let three = self.splat(R::from_f64(3.0));
                let t2 = self.lanes_bin(B::Mul, t, two);
                let w = self.lanes_bin(B::Sub, three, t2);
                self.lanes_bin(B::Mul, tt, w)
            }
        };
        self.fit(r, ty)
    }

    /// Drops dead instructions and allocates registers by liveness.
    fn finish(mut self, result: S) -> Program<R> {
        // The tables for sharing are done with; free them before the schedule's own.
        self.cse = FastMap::default();
        self.consts = FastMap::default();
        let n_vals = N_INPUTS as usize + self.code.len();
        let vals_of = |args: &[Packed; 3]| {
            let mut out = [None; 3];
            for (o, a) in out.iter_mut().zip(args) {
                if let S::Val(v) = a.get() {
                    *o = Some(v as usize);
                }
            }
            out
        };
        // Schedule depth-first from the result, operands in order, so that one subtree is
        // finished before the next begins and few values are live at once (source order
        // would compute every primitive of a CSG tree before combining any). Instructions
        // the result does not depend on are never reached.
        let n_in = N_INPUTS as usize;
        let mut done = vec![false; n_vals];
        let mut order: Vec<usize> = Vec::new();
        if let S::Val(root) = result {
            let mut stack: Vec<(usize, usize)> = vec![(root as usize, 0)];
            while let Some(top) = stack.last_mut() {
                let (v, i) = *top;
                if v < n_in {
                    done[v] = true;
                    stack.pop();
                } else if i < 3 {
                    top.1 += 1;
                    if let Some(a) = vals_of(&self.code[v - n_in].1)[i] {
                        if !done[a] {
                            stack.push((a, 0));
                        }
                    }
                } else {
                    done[v] = true;
                    order.push(v - n_in);
                    stack.pop();
                }
            }
        }
        // The schedule as a tape of SSA values, then register allocation by liveness, once
        // as it is and once fused.
        let ssa: Vec<Instr> = order
            .iter()
            .map(|&k| {
                let (op, args) = &self.code[k];
                let id = |s: S| match s {
                    S::Val(v) | S::Imm(v) => v,
                };
                Instr {
                    op: *op,
                    out: (n_in + k) as u32,
                    a: id(args[0].get()),
                    b: id(args[1].get()),
                    c: id(args[2].get()),
                }
            })
            .collect();
        let output = match result {
            S::Val(v) => Output::Reg(v),
            S::Imm(k) => Output::Imm(k),
        };
        let param_imms: Vec<u32> = self
            .param_slots
            .iter()
            .flatten()
            .flatten()
            .copied()
            .collect();
        // The field's nodes in the schedule's numbering (`renumber` names the k-th
        // scheduled instruction `n_in + k`).
        let mut pos = vec![u32::MAX; self.code.len()];
        for (k, &c) in order.iter().enumerate() {
            pos[c] = (n_in + k) as u32;
        }
        let field_vals = self
            .field_vals
            .iter()
            .map(|v| match *v {
                Some(x) if (x as usize) < n_in => x,
                Some(x) => pos.get(x as usize - n_in).copied().unwrap_or(u32::MAX),
                None => u32::MAX,
            })
            .collect();
        let mut prog =
            Program::assemble(ssa, n_vals, output, self.imms, self.param_slots, param_imms);
        prog.field_vals = field_vals;
        prog
    }
}
