//! The loops that run one instruction or one fused step over a batch of points, compiled
//! once for the build's instruction set and once for AVX2 (chosen at run time).

use super::fuse::{Comb, Step};
use super::isa::{binary, truth, unary, Binary, Instr, Mode, Opcode, Real, Unary, BATCH};

#[inline(always)]
fn map1<R: Real>(o: &mut [R], a: &[R], f: impl Fn(R) -> R) {
    for (o, &a) in o.iter_mut().zip(a) {
        *o = f(a);
    }
}

#[inline(always)]
fn map2<R: Real>(o: &mut [R], a: &[R], b: &[R], f: impl Fn(R, R) -> R) {
    for ((o, &a), &b) in o.iter_mut().zip(a).zip(b) {
        *o = f(a, b);
    }
}

macro_rules! unary_arms {
    ($op:expr, $o:expr, $a:expr; $($v:ident),*) => {
        match $op {
            $(Unary::$v => map1($o, $a, |x| unary(Unary::$v, x)),)*
        }
    };
}

macro_rules! binary_arms {
    ($op:expr, $o:expr, $a:expr, $b:expr; $($v:ident),*) => {
        match $op {
            $(Binary::$v => map2($o, $a, $b, |x, y| binary(Binary::$v, x, y)),)*
        }
    };
}

macro_rules! binary_imm_arms {
    ($op:expr, $o:expr, $a:expr, $k:expr, $imm_first:expr; $($v:ident),*) => {
        match ($op, $imm_first) {
            $(
                (Binary::$v, false) => map1($o, $a, |x| binary(Binary::$v, x, $k)),
                (Binary::$v, true) => map1($o, $a, |y| binary(Binary::$v, $k, y)),
            )*
        }
    };
}

/// One instruction over `n` points; `o` is the output register (taken out of `regs`).
#[inline(never)]
pub(super) fn exec<R: Real>(ins: &Instr, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    exec_body(ins, imms, regs, o, n)
}

/// One fused step over `o.len()` points; `o` is the output register (taken out of `regs`).
#[inline(never)]
pub(super) fn exec_fused<R: Real>(step: &Step, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    exec_fused_body(step, imms, regs, o, n)
}

/// [`exec`] compiled for AVX2: twice the lanes per vector, the same operations (the
/// compiler never contracts a multiply and an add, and every other operation is exactly
/// rounded in either instruction set), so the same bits.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn exec_avx2<R: Real>(
    ins: &Instr,
    imms: &[R],
    regs: &[Vec<R>],
    o: &mut [R],
    n: usize,
) {
    exec_body(ins, imms, regs, o, n)
}

/// [`exec_fused`] compiled for AVX2, as [`exec_avx2`].
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn exec_fused_avx2<R: Real>(
    step: &Step,
    imms: &[R],
    regs: &[Vec<R>],
    o: &mut [R],
    n: usize,
) {
    exec_fused_body(step, imms, regs, o, n)
}

/// Whether this CPU runs the AVX2 copies of the loops (checked once, then cached by std).
#[inline]
pub(super) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[inline(always)]
fn exec_body<R: Real>(ins: &Instr, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    let reg = |r: u32| &regs[r as usize][..n];
    match ins.op {
        Opcode::Unary(op) => unary_arms!(op, o, reg(ins.a);
            Neg, Square, Abs, Sign, Floor, Ceil, Round, Trunc, Sqrt, Exp, Exp2, Ln, Log2, Sin, Cos, Tan,
            Asin, Acos, Atan, Not),
        Opcode::Binary(op, Mode::RegReg) => binary_arms!(op, o, reg(ins.a), reg(ins.b);
            Add, Sub, Mul, Div, Min, Max, Pow, Atan2, Step, Lt, Le, Gt, Ge, Eq, Ne, And, Or),
        Opcode::Binary(op, mode) => {
            let imm_first = mode == Mode::ImmReg;
            let (r, k) = if imm_first {
                (ins.b, imms[ins.a as usize])
            } else {
                (ins.a, imms[ins.b as usize])
            };
            binary_imm_arms!(op, o, reg(r), k, imm_first;
                Add, Sub, Mul, Div, Min, Max, Pow, Atan2, Step, Lt, Le, Gt, Ge, Eq, Ne, And, Or)
        }
        Opcode::Splat => o.fill(imms[ins.a as usize]),
        Opcode::Select => {
            let (c, a, b) = (reg(ins.a), reg(ins.b), reg(ins.c));
            for (((o, &c), &a), &b) in o.iter_mut().zip(c).zip(a).zip(b) {
                *o = if truth(c) { a } else { b };
            }
        }
    }
}

/// `o[i] = comb(v(i))` for every point.
#[inline(always)]
fn with_comb<R: Real>(comb: Comb, regs: &[Vec<R>], o: &mut [R], v: impl Fn(usize) -> R) {
    let n = o.len();
    match comb {
        Comb::None => {
            for (i, o) in o.iter_mut().enumerate() {
                *o = v(i);
            }
        }
        Comb::MaxNeg { reg, reg_first } => {
            let c = &regs[reg as usize][..n];
            if reg_first {
                for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                    *o = binary(Binary::Max, c, -v(i));
                }
            } else {
                for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                    *o = binary(Binary::Max, -v(i), c);
                }
            }
        }
        Comb::Min { reg, reg_first } | Comb::Max { reg, reg_first } => {
            let c = &regs[reg as usize][..n];
            let op = match comb {
                Comb::Min { .. } => Binary::Min,
                _ => Binary::Max,
            };
            // Four loops, so that each has its operation and operand order fixed.
            match (op, reg_first) {
                (Binary::Min, true) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Min, c, v(i));
                    }
                }
                (Binary::Min, false) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Min, v(i), c);
                    }
                }
                (_, true) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Max, c, v(i));
                    }
                }
                (_, false) => {
                    for (i, (o, &c)) in o.iter_mut().zip(c).enumerate() {
                        *o = binary(Binary::Max, v(i), c);
                    }
                }
            }
        }
    }
}

#[inline(always)]
fn exec_fused_body<R: Real>(step: &Step, imms: &[R], regs: &[Vec<R>], o: &mut [R], n: usize) {
    let reg = |r: u32| &regs[r as usize][..n];
    match *step {
        // Not reached from `run_batch`, which gives instructions to `exec` (inlining it
        // here too would make this function too large for its loops' closures to be
        // inlined, and so vectorised).
        Step::Op(ins) => exec(&ins, imms, regs, o, n),
        Step::SubSq { a, k, .. } => {
            let (a, k) = (reg(a), imms[k as usize]);
            map1(o, a, |x| {
                let t = x - k;
                t * t
            });
        }
        Step::Dist {
            n: lanes,
            x,
            k,
            lo,
            post,
            comb,
            ..
        } => {
            let k = k.map(|k| imms[k as usize]);
            let lo = lo.map(|k| imms[k as usize]);
            let post = imms[post as usize];
            let max = |t: R, lo: R| binary(Binary::Max, t, lo);
            let (x0, x1) = (reg(x[0]), reg(x[1]));
            if lanes == 2 {
                with_comb(comb, regs, o, |i| {
                    let a = max(x0[i] - k[0], lo[0]);
                    let b = max(x1[i] - k[1], lo[1]);
                    (a * a + b * b).sqrt() - post
                });
            } else {
                let x2 = reg(x[2]);
                with_comb(comb, regs, o, |i| {
                    let a = max(x0[i] - k[0], lo[0]);
                    let b = max(x1[i] - k[1], lo[1]);
                    let c = max(x2[i] - k[2], lo[2]);
                    (a * a + b * b + c * c).sqrt() - post
                });
            }
        }
        Step::Lin2 {
            a,
            oa,
            ka,
            b,
            ob,
            kb,
            sub,
            comb,
            ..
        } => {
            let (a, b) = (reg(a), reg(b));
            let [oa, ka, ob, kb] = [oa, ka, ob, kb].map(|k| imms[k as usize]);
            if sub {
                with_comb(comb, regs, o, |i| (a[i] - oa) * ka - (b[i] - ob) * kb);
            } else {
                with_comb(comb, regs, o, |i| (a[i] - oa) * ka + (b[i] - ob) * kb);
            }
        }
        Step::Box {
            n: lanes,
            last,
            x,
            a,
            b,
            lo,
            c,
            comb,
            ..
        } => {
            let k = BoxK {
                a: a.map(|k| imms[k as usize]),
                b: b.map(|k| imms[k as usize]),
                lo: lo.map(|k| imms[k as usize]),
                c: imms[c as usize],
            };
            let (x0, x1) = (reg(x[0]), reg(x[1]));
            let x2 = if lanes == 3 { reg(x[2]) } else { x0 };
            into_comb!(comb, regs, o, |t| match (lanes, last) {
                (2, _) => {
                    for ((t, &p), &q) in t.iter_mut().zip(x0).zip(x1) {
                        *t = box2(p, q, &k);
                    }
                }
                (_, 2) => box3_loop::<R, 2>(t, [x0, x1, x2], &k),
                (_, 1) => box3_loop::<R, 1>(t, [x0, x1, x2], &k),
                _ => box3_loop::<R, 0>(t, [x0, x1, x2], &k),
            });
        }
        Step::Capsule {
            x,
            c,
            b,
            m,
            w,
            dd,
            lo,
            hi,
            post,
            pairwise,
            comb,
            ..
        } => {
            let [c, b, m] = [c, b, m].map(|ks| ks.map(|k| imms[k as usize]));
            let [w, dd, lo, hi, post] = [w, dd, lo, hi, post].map(|k| imms[k as usize]);
            let k = CapsuleK {
                c,
                b,
                m,
                w,
                dd,
                lo,
                hi,
                post,
            };
            let xs = [reg(x[0]), reg(x[1]), reg(x[2])];
            into_comb!(comb, regs, o, |t| if pairwise {
                capsule_loop::<R, true>(t, xs, &k)
            } else {
                capsule_loop::<R, false>(t, xs, &k)
            });
        }
        Step::Smooth {
            a,
            b,
            max: is_max,
            k,
            lo,
            kd,
            k2,
            q,
            comb,
            ..
        } => {
            let (a, b) = (reg(a), reg(b));
            let k = [k, lo, kd, k2, q].map(|k| imms[k as usize]);
            into_comb!(comb, regs, o, |t| if is_max {
                for ((t, &x), &y) in t.iter_mut().zip(a).zip(b) {
                    *t = smooth::<R, true>(x, y, k);
                }
            } else {
                for ((t, &x), &y) in t.iter_mut().zip(a).zip(b) {
                    *t = smooth::<R, false>(x, y, k);
                }
            });
        }
    }
}

// The larger steps' values at one point, as functions (always inlined) rather than
// closures: a closure this large is not always inlined into its loop, which then calls it
// at every point instead of being vectorised (and, in the AVX2 copy, is not compiled for
// AVX2).

/// `body` writes the step's value into `t`, which is `o` itself, or a scratch buffer
/// whose values are then combined (`min`/`max`) into `o`.
macro_rules! into_comb {
    ($comb:expr, $regs:expr, $o:expr, |$t:ident| $body:expr) => {{
        let mut tmp = [R::ZERO; BATCH];
        let n = $o.len();
        {
            let $t: &mut [R] = if $comb == Comb::None {
                &mut *$o
            } else {
                &mut tmp[..n]
            };
            $body;
        }
        if $comb != Comb::None {
            with_comb($comb, $regs, $o, |i| tmp[i]);
        }
    }};
}
use into_comb;

/// The constants of a [`Step::Box`].
struct BoxK<R> {
    a: [R; 3],
    b: [R; 3],
    lo: [R; 3],
    c: R,
}

/// `abs(x - a) - b` for lane `l` of a box.
#[inline(always)]
fn box_t<R: Real>(x: R, l: usize, k: &BoxK<R>) -> R {
    unary(Unary::Abs, x - k.a[l]) - k.b[l]
}

#[inline(always)]
fn box2<R: Real>(x0: R, x1: R, k: &BoxK<R>) -> R {
    let (t0, t1) = (box_t(x0, 0, k), box_t(x1, 1, k));
    let (m0, m1) = (
        binary(Binary::Max, t0, k.lo[0]),
        binary(Binary::Max, t1, k.lo[1]),
    );
    (m0 * m0 + m1 * m1).sqrt() + binary(Binary::Min, binary(Binary::Max, t0, t1), k.c)
}

/// A three-lane box whose sum of squares adds lane `LAST` last.
#[inline(always)]
fn box3<R: Real, const LAST: usize>(x: [R; 3], k: &BoxK<R>) -> R {
    let (t0, t1, t2) = (box_t(x[0], 0, k), box_t(x[1], 1, k), box_t(x[2], 2, k));
    let max = |x: R, y: R| binary(Binary::Max, x, y);
    let [s0, s1, s2] = [(t0, 0), (t1, 1), (t2, 2)].map(|(t, l)| {
        let m = max(t, k.lo[l]);
        m * m
    });
    let sum = match LAST {
        2 => s0 + s1 + s2,
        1 => s0 + s2 + s1,
        _ => s1 + s2 + s0,
    };
    sum.sqrt() + binary(Binary::Min, max(t0, max(t1, t2)), k.c)
}

#[inline(always)]
fn box3_loop<R: Real, const LAST: usize>(t: &mut [R], [x0, x1, x2]: [&[R]; 3], k: &BoxK<R>) {
    for (((t, &p), &q), &r) in t.iter_mut().zip(x0).zip(x1).zip(x2) {
        *t = box3::<R, LAST>([p, q, r], k);
    }
}

/// The constants of a [`Step::Capsule`].
struct CapsuleK<R> {
    c: [R; 3],
    b: [R; 3],
    m: [R; 3],
    w: R,
    dd: R,
    lo: R,
    hi: R,
    post: R,
}

#[inline(always)]
fn capsule<R: Real, const PAIRWISE: bool>(p: [R; 3], k: &CapsuleK<R>) -> R {
    let p = [p[0] - k.c[0], p[1] - k.c[1], p[2] - k.c[2]];
    let q = [p[0] * k.b[0], p[1] * k.b[1], p[2] * k.b[2]];
    let d = if PAIRWISE {
        (q[0] + q[1]) + (q[2] + k.w)
    } else {
        ((q[0] + q[1]) + q[2]) + k.w
    };
    let h = binary(Binary::Min, binary(Binary::Max, d / k.dd, k.lo), k.hi);
    let v = [p[0] - h * k.m[0], p[1] - h * k.m[1], p[2] - h * k.m[2]];
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - k.post
}

#[inline(always)]
fn capsule_loop<R: Real, const PAIRWISE: bool>(
    t: &mut [R],
    [x0, x1, x2]: [&[R]; 3],
    k: &CapsuleK<R>,
) {
    for (((t, &p), &q), &r) in t.iter_mut().zip(x0).zip(x1).zip(x2) {
        *t = capsule::<R, PAIRWISE>([p, q, r], k);
    }
}

/// The polynomial smooth minimum (or maximum) of `x` and `y`, `k` = `[k, lo, kd, k2, q]`.
#[inline(always)]
fn smooth<R: Real, const MAX: bool>(x: R, y: R, [k, lo, kd, k2, q]: [R; 5]) -> R {
    let h = binary(Binary::Max, k - unary(Unary::Abs, x - y), lo) / kd;
    let s = h * h * k2 * q;
    if MAX {
        binary(Binary::Max, x, y) + s
    } else {
        binary(Binary::Min, x, y) - s
    }
}
