//! Rule D13's hypothesis: whether the scene's field is even in a coordinate, `f(.., -x_k,
//! ..) = f(.., x_k, ..)` for every point (in exact arithmetic, at every param value), read
//! off the expression.
//!
//! Each lane of each node gets a parity under the flip `x_k -> -x_k` of the point, bottom
//! up: **zero** (exactly 0, so both even and odd), **even** (unchanged), **odd** (negated)
//! or **other**. The point's lane k is odd and its others even; constants and params are
//! even, an exact 0 zero. Negation keeps parities; a sum or difference of two even lanes is
//! even and of two odd lanes odd, and adding 0 changes nothing; a product or quotient is
//! even where both factors are even or both odd, odd where one is, 0 times a lane that is
//! even or odd is 0, and a division by 0 is other (an infinity of the dividend's sign);
//! `abs` and `length` make an odd lane even, `cos` any lane even (it is 1 at 0); `sin`,
//! `tan`, `asin`, `atan`, `sign`, `trunc`, `round`, `radians` and `degrees` keep a lane odd
//! (and 0 at 0); a dot product sums products lane by lane; `normalize` keeps its lanes'
//! parities; a select of odd values on an even condition is odd; a library call is read
//! through its body with its arguments' parities. Anything else is even where all its
//! operands are even (a function of values the flip leaves alone is left alone) and other
//! otherwise, so a miss only forgoes the rule. A NaN taken for a 0 is harmless: it is NaN
//! at both points. The random hunts sample every claim of evenness
//! (`tests/it/hunt.rs`, `check_mirrors`).

use crate::ir::{BinaryOp, Body, MathFn, Op, Scene};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Par {
    /// Exactly 0 (even and odd at once): a constant lane that shifts nothing.
    Zero,
    Even,
    Odd,
    Other,
}

use Par::*;

/// The axes (bit k: coordinate k) in which the scene's field is even.
pub fn even_axes(scene: &Scene) -> u8 {
    let mut mask = 0;
    for k in 0..scene.dim {
        let point: Vec<Par> = (0..scene.dim)
            .map(|j| if j == k { Odd } else { Even })
            .collect();
        if matches!(
            body_parity(scene, &scene.field, &[point], 0)[..],
            [Even | Zero]
        ) {
            mask |= 1 << k;
        }
    }
    mask
}

/// How deep library calls may nest before a call is "other".
const DEPTH: u32 = 16;

fn body_parity(scene: &Scene, body: &Body, args: &[Vec<Par>], depth: u32) -> Vec<Par> {
    let g = &body.graph;
    let mut par: Vec<Vec<Par>> = Vec::new();
    for (id, node) in g.nodes() {
        let i = id.index();
        if par.len() <= i {
            par.resize(i + 1, Vec::new());
        }
        let w = node.ty.width();
        let p = node_parity(scene, &par, &node.op, w, args, depth);
        // A malformed width is "other" rather than a wrong lane.
        par[i] = if p.len() == w { p } else { vec![Other; w] };
    }
    par.get(body.result.index())
        .cloned()
        .unwrap_or_else(|| vec![Other])
}

/// A lane of a sum or difference.
fn sum(x: Par, y: Par) -> Par {
    match (x, y) {
        (Zero, y) => y,
        (x, Zero) => x,
        (Even, Even) => Even,
        (Odd, Odd) => Odd,
        _ => Other,
    }
}

/// A lane of a product.
fn product(x: Par, y: Par) -> Par {
    match (x, y) {
        (Zero, Other) | (Other, Zero) => Other,
        (Zero, _) | (_, Zero) => Zero,
        (Even, Even) | (Odd, Odd) => Even,
        (Even, Odd) | (Odd, Even) => Odd,
        _ => Other,
    }
}

/// A lane of a quotient: a division by an exact 0 is an infinity of the dividend's sign.
fn quotient(x: Par, y: Par) -> Par {
    if y == Zero {
        Other
    } else {
        product(x, y)
    }
}

fn node_parity(
    scene: &Scene,
    par: &[Vec<Par>],
    op: &Op,
    w: usize,
    args: &[Vec<Par>],
    depth: u32,
) -> Vec<Par> {
    let get = |id: &crate::ir::NodeId| par.get(id.index()).cloned().unwrap_or_default();
    // An operand widened to w lanes (a scalar broadcasts).
    let lanes = |id: &crate::ir::NodeId| -> Vec<Par> {
        let p = get(id);
        if p.len() == 1 && w > 1 {
            vec![p[0]; w]
        } else {
            p
        }
    };
    let even = |p: Par| matches!(p, Even | Zero);
    let all_even = || op.args().iter().all(|a| get(a).iter().all(|&p| even(p)));
    let each = |a: &[Par], b: &[Par], f: fn(Par, Par) -> Par| -> Vec<Par> {
        if a.len() != b.len() {
            return vec![Other; w];
        }
        a.iter().zip(b).map(|(&x, &y)| f(x, y)).collect()
    };
    // `|x|` of a lane: 0 stays 0.
    let evened = |x: Par| match x {
        Other => Other,
        Zero => Zero,
        _ => Even,
    };
    // An even function that is not 0 at 0 (`cos`).
    let even_fn = |x: Par| if x == Other { Other } else { Even };
    match op {
        Op::Const(x) if x.0 == 0.0 => vec![Zero; w],
        Op::Const(_) | Op::Bool(_) | Op::Param(_) => vec![Even; w],
        Op::Arg(i) => args
            .get(*i as usize)
            .cloned()
            .unwrap_or_else(|| vec![Other; w]),
        Op::Neg(a) => get(a),
        Op::Binary(BinaryOp::Add | BinaryOp::Sub, a, b) => each(&lanes(a), &lanes(b), sum),
        Op::Binary(BinaryOp::Mul, a, b) => each(&lanes(a), &lanes(b), product),
        Op::Binary(BinaryOp::Div, a, b) => each(&lanes(a), &lanes(b), quotient),
        Op::Compose(parts) => {
            let mut out: Vec<Par> = parts.iter().flat_map(get).collect();
            if out.len() == 1 && w > 1 {
                out = vec![out[0]; w];
            }
            out
        }
        Op::Swizzle(a, sw) => {
            let p = get(a);
            sw.lanes()
                .iter()
                .map(|&k| p.get(k as usize).copied().unwrap_or(Other))
                .collect()
        }
        Op::Select(c, a, b) if get(c).iter().all(|&p| even(p)) => {
            each(&lanes(a), &lanes(b), |x, y| if x == y { x } else { Other })
        }
        Op::Math(f, xs) => {
            let one = xs.first().map(&lanes).unwrap_or_default();
            match (f, xs.len()) {
                (MathFn::Abs, 1) => one.into_iter().map(evened).collect(),
                (MathFn::Cos, 1) => one.into_iter().map(even_fn).collect(),
                (
                    MathFn::Sin
                    | MathFn::Tan
                    | MathFn::Asin
                    | MathFn::Atan
                    | MathFn::Sign
                    | MathFn::Trunc
                    | MathFn::Round
                    | MathFn::Radians
                    | MathFn::Degrees,
                    1,
                ) => one,
                (MathFn::Length, 1) => {
                    let all = get(&xs[0]).iter().all(|&p| p != Other);
                    vec![if all { Even } else { Other }]
                }
                (MathFn::Normalize, 1) => {
                    let p = get(&xs[0]);
                    if p.iter().all(|&p| p != Other) {
                        // A lane of 0 is 0 only where the vector is not (else NaN).
                        p.into_iter()
                            .map(|x| if x == Zero { Even } else { x })
                            .collect()
                    } else {
                        vec![Other; w]
                    }
                }
                (MathFn::Dot, 2) => {
                    let terms = {
                        let (a, b) = (get(&xs[0]), get(&xs[1]));
                        if a.len() == b.len() {
                            a.iter().zip(&b).map(|(&x, &y)| product(x, y)).collect()
                        } else {
                            vec![Other]
                        }
                    };
                    let first = terms.first().copied().unwrap_or(Other);
                    vec![terms.iter().fold(first, |acc, &t| sum(acc, t))]
                }
                _ if all_even() => vec![Even; w],
                _ => vec![Other; w],
            }
        }
        Op::Call(f, xs) if depth < DEPTH => {
            let callee = &scene.function(*f).body;
            let given: Vec<Vec<Par>> = xs.iter().map(get).collect();
            body_parity(scene, callee, &given, depth + 1)
        }
        _ if all_even() => vec![Even; w],
        _ => vec![Other; w],
    }
}
