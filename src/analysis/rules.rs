//! The rules of the precision calculus, applied node by node.
//!
//! [`body_facts`] walks a body in index order (arguments first), so every node's facts are
//! built from its arguments' facts. Library calls are analysed through their bodies with the
//! caller's argument facts, then refined by what their [`crate::stdlib::Entry`] declares.
//! Every claim cites its rule (`// rule L2`); a node without an applicable rule keeps the
//! honest answer: unknown, unbounded.

use super::facts::{Affine, BoxFact, Facts, Form, Hazard, Precision, SumSq, Twist, Warp};
use super::interval::Interval;
use super::rule::Rule;
use super::{boxes, t1, Ctx};
use crate::eval::tape::grad::BlendKind;
use crate::ir::{Aabb, BinaryOp, Body, MathFn, NodeId, Op, Ty};
use crate::stdlib::{EntryFacts, OpRule, WarpRule};

/// Relative tolerance for "this matrix is a similarity".
const SIM_TOL: f64 = 1e-9;

/// Facts for every node of `body`, given its arguments' facts. `top` is true for the
/// scene's field graph, where sampled rules (T1 witnesses, S2) may evaluate nodes.
pub(crate) fn body_facts(cx: &Ctx, body: &Body, args: &[Facts], top: bool) -> Vec<Facts> {
    let g = &body.graph;
    let mut out: Vec<Facts> = Vec::with_capacity(g.len());
    for (id, node) in g.nodes() {
        let mut f = fit(
            node_facts(cx, &out, id, &node.op, node.ty, args, top),
            node.ty,
        );
        finish(cx, &mut f);
        if !matches!(node.op, Op::Call(..) | Op::Arg(_)) {
            // rules M10, M11: folds and their translations, lane by lane.
            f.cells = super::cells::of_node(&node.op, &out, cx.dim);
        }
        if !matches!(node.op, Op::Call(..)) {
            // Facts copied from an argument (an `Arg`, `-a`) must not repeat its findings.
            if f.hazard != Some((Hazard::NonFinite, None)) {
                f.hazard = hazard(&out, &node.op);
            }
            f.crosses_cell = None;
            if !matches!(node.op, Op::Math(..)) {
                f.t1_unmet = None;
            }
            // An operation with a hazard may give NaN, and a NaN reaching a node leaves
            // nothing true of it: no interval holds NaN (and `min`, `max`, `clamp` drop it
            // in favour of the other operand, so no narrower range is sound downstream),
            // and it has no bound, precision or box (NaN is on neither side of a surface).
            if f.hazard.is_some() || node.op.args().iter().any(|a| out[a.index()].may_nan) {
                f = may_be_nan(f, node.ty);
            }
        }
        if f.is_constant()
            && (f.hazard.is_some() || !finite_in_f32(&f) || squares_overflow(&out, &node.op))
        {
            f = not_finite(f.ty, f.hazard);
        }
        if top && !f.may_nan {
            // rule D12: what the prover proved of this node on its own.
            if let Some(&(_, q)) = cx.proven.iter().find(|x| x.0 == id) {
                if f.q_out.is_none_or(|(o, _)| q > o) {
                    f.q_out = Some((q, Rule::D2D4));
                }
            }
        }
        form_facts(&mut f, cx.dim);
        out.push(f);
    }
    out
}

/// An undefined operation the node may perform, judged from its arguments' ranges.
fn hazard(fs: &[Facts], op: &Op) -> Option<(Hazard, Option<&'static str>)> {
    let at = |n: &NodeId| &fs[n.index()];
    let used = |f: &Facts| f.range[..f.ty.width()].to_vec();
    let h = match op {
        Op::Binary(BinaryOp::Div, _, b) if used(at(b)).iter().any(|r| r.contains_zero()) => {
            Hazard::Division
        }
        Op::Math(MathFn::Sqrt, a) if used(at(&a[0])).iter().any(|r| r.lo() < 0.0) => Hazard::Sqrt,
        Op::Math(MathFn::InverseSqrt, a) if used(at(&a[0])).iter().any(|r| r.lo() <= 0.0) => {
            Hazard::InverseSqrt
        }
        Op::Math(MathFn::Log | MathFn::Log2, a)
            if used(at(&a[0])).iter().any(|r| r.lo() <= 0.0) =>
        {
            Hazard::Log
        }
        Op::Math(MathFn::Normalize, a) if length_range(at(&a[0])).lo() <= 0.0 => Hazard::Normalize,
        _ => return None,
    };
    Some((h, None))
}

/// The facts of a value that may be NaN: its dependencies and hazard, nothing more.
fn may_be_nan(f: Facts, ty: Ty) -> Facts {
    let mut g = fit(Facts::unknown(ty), ty);
    g.deps = f.deps;
    g.hazard = f.hazard;
    g.may_nan = true;
    g
}

/// Whether `length`, `distance` or `normalize` may overflow in f32 inside, squaring lanes
/// whose sum of squares exceeds the largest f32 though the result itself would not.
fn squares_overflow(fs: &[Facts], op: &Op) -> bool {
    let sq = |f: &Facts| -> f64 {
        f.range[..f.ty.width()]
            .iter()
            .map(|r| r.mag().powi(2))
            .sum()
    };
    let v = match op {
        Op::Math(MathFn::Length | MathFn::Normalize, a) => sq(&fs[a[0].index()]),
        Op::Math(MathFn::Distance, a) => {
            let (x, y) = (&fs[a[0].index()], &fs[a[1].index()]);
            (0..x.ty.width())
                .map(|k| x.range[k].sub(y.range[k]).mag().powi(2))
                .sum()
        }
        _ => return false,
    };
    v.is_nan() || v > f32::MAX as f64
}

/// Whether every used lane of a value's range is a finite f32 range.
fn finite_in_f32(f: &Facts) -> bool {
    let max = f32::MAX as f64;
    f.range[..f.ty.width()]
        .iter()
        .all(|r| r.lo() >= -max && r.hi() <= max)
}

/// rule L0b: a value constant in the point that is not finite in f32, or may not be
/// (`exp(1000.0)`, `sqrt(-1.0)`, `1.0 / r` with r's range holding 0), is no constant a
/// rule may rely on: nothing is known about it, and the lint says why.
fn not_finite(ty: Ty, hazard: Option<(Hazard, Option<&'static str>)>) -> Facts {
    let mut f = Facts::unknown(ty);
    f.hazard = Some(hazard.unwrap_or((Hazard::NonFinite, None)));
    // NaN, or an infinity that makes NaN downstream (`inf - inf`, `0 * inf`): what uses
    // it may be NaN, which `min`, `max` and `clamp` pass over in favour of the other
    // operand, so no range of a number holds there.
    f.may_nan = true;
    f
}

/// rule F0: a field known in closed form, `s (|p - c| - r)` with r >= 0 or `s (n · p + d)`,
/// is |s| times the exact distance to a sphere, a point or a plane: L = |s| and precision
/// |s| on both sides, with the sphere's boxes. Only ever refines what the other rules found.
fn form_facts(f: &mut Facts, dim: usize) {
    let Some(form) = f.form else { return };
    let (s, ball) = match form {
        Form::Ball { c, r, s } if r >= 0.0 => (s, Some((c, r))),
        Form::Ball { .. } => return,
        Form::Plane { s, .. } => (s, None),
        // A box's metric facts are rule P0's; its closed form adds its exact diameter.
        Form::Box { .. } => {
            if let Some(d) = super::sigma::diameter(form) {
                f.diam_lo = f.diam_lo.max(d * (1.0 - 1e-12));
            }
            return;
        }
    };
    let q = s.abs();
    if !(q > 0.0 && q.is_finite()) {
        return;
    }
    refine_lip(f, Some(q), Rule::F0);
    for side in [&mut f.q_out, &mut f.q_in] {
        if side.is_none_or(|(old, _)| old < q) {
            *side = Some((q, Rule::F0));
        }
    }
    if let Some((c, r)) = ball {
        let pad = |x: f64| x.abs() * 1e-9 + 1e-12;
        let mut bx = Aabb {
            min: c.map(|x| x - r - pad(x - r)),
            max: c.map(|x| x + r + pad(x + r)),
        };
        for k in dim..3 {
            bx.min[k] = 0.0;
            bx.max[k] = 0.0;
        }
        let fact = BoxFact {
            aabb: Some(bx),
            rule: Some(Rule::F0),
        };
        if s > 0.0 && f.inside.aabb.is_none() {
            f.inside = fact;
        }
        if s < 0.0 && f.outside.aabb.is_none() {
            f.outside = fact;
        }
        if f.surface.aabb.is_none() {
            f.surface = fact;
        }
        f.diam_lo = f.diam_lo.max(2.0 * r * (1.0 - 1e-12));
    }
}

/// Zeroes unused lanes and splats scalars, as the interpreter does.
fn fit(mut f: Facts, ty: Ty) -> Facts {
    f.ty = ty;
    let w = ty.width();
    if w == 1 {
        f.range = [f.range[0]; 4];
        f.deps = [f.deps[0]; 4];
        if let Some(a) = &mut f.affine {
            a.m = [a.m[0]; 4];
            a.b = [a.b[0]; 4];
        }
    } else {
        for i in w..4 {
            f.range[i] = Interval::point(0.0);
            f.deps[i] = 0;
            if let Some(a) = &mut f.affine {
                a.m[i] = [0.0; 3];
                a.b[i] = Interval::point(0.0);
            }
        }
    }
    f
}

fn constant(ty: Ty, range: [Interval; 4]) -> Facts {
    let mut f = Facts::unknown(ty);
    f.range = range;
    f.deps = [0; 4];
    f.lipschitz = Some(0.0); // rule L0
    f.lipschitz_rule = Some(Rule::L0);
    f.affine = Some(Affine {
        m: [[0.0; 3]; 4],
        b: range,
    });
    f
}

/// The facts of the scene point `p` over `domain`.
pub(crate) fn point_facts(dim: usize, domain: Option<&Aabb>) -> Facts {
    let ty = if dim == 2 { Ty::Vec2 } else { Ty::Vec3 };
    let mut f = Facts::unknown(ty);
    let mut m = [[0.0; 3]; 4];
    for (k, row) in m.iter_mut().enumerate().take(dim) {
        row[k] = 1.0;
        f.deps[k] = 1 << k;
        f.range[k] = match domain {
            Some(d) => Interval::new(d.min[k], d.max[k]).unwrap_or(Interval::ENTIRE),
            None => Interval::ENTIRE,
        };
    }
    f.affine = Some(Affine {
        m,
        b: [Interval::point(0.0); 4],
    });
    f.lipschitz = Some(1.0); // rule L1
    f.lipschitz_rule = Some(Rule::L1);
    f.warp = Some(Warp {
        lower: 1.0,
        bijective: true,
        projection: false,
        rule: Rule::P1,
    });
    f
}

fn lanes(ty: Ty) -> usize {
    ty.width()
}

/// Sup of the Euclidean norm of a value from its lane ranges.
fn norm_sup(f: &Facts) -> f64 {
    let w = lanes(f.ty);
    if w == 1 {
        return f.range[0].mag();
    }
    f.range[..w]
        .iter()
        .map(|r| r.mag().powi(2))
        .sum::<f64>()
        .sqrt()
}

fn zero_if_nan(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x
    }
}

/// `a * b` with 0 * inf = 0 (a Lipschitz bound of 0 times an infinite sup is 0).
fn mul0(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 {
        0.0
    } else {
        a * b
    }
}

fn finite(l: f64) -> Option<f64> {
    (l.is_finite() && l >= 0.0).then_some(l)
}

fn lip(f: &Facts) -> Option<f64> {
    if f.is_constant() {
        Some(0.0)
    } else {
        f.lipschitz
    }
}

fn union_deps(a: &[u8; 4], b: &[u8; 4]) -> [u8; 4] {
    [a[0] | b[0], a[1] | b[1], a[2] | b[2], a[3] | b[3]]
}

fn all_deps(f: &Facts) -> u8 {
    f.deps[..lanes(f.ty)].iter().fold(0, |a, b| a | b)
}

fn map_range(f: &Facts, op: impl Fn(Interval) -> Interval) -> [Interval; 4] {
    [
        op(f.range[0]),
        op(f.range[1]),
        op(f.range[2]),
        op(f.range[3]),
    ]
}

fn map_range2(a: &Facts, b: &Facts, op: impl Fn(Interval, Interval) -> Interval) -> [Interval; 4] {
    [
        op(a.range[0], b.range[0]),
        op(a.range[1], b.range[1]),
        op(a.range[2], b.range[2]),
        op(a.range[3], b.range[3]),
    ]
}

/// A scalar node's exact constant value, when it has one.
fn point_value(f: &Facts) -> Option<f64> {
    (f.is_constant() && f.range[0].is_point() && lanes(f.ty) == 1).then(|| f.range[0].lo())
}

/// The Lipschitz bound of `x` as an operand of an operation whose result is `ty`: a scalar
/// broadcast across n lanes moves every lane at once, so its stretch is sqrt(n) times its
/// own (rule L8b: `length(p + p.x)` has L = 2.29, more than `1 + 1`).
fn lip_in(x: &Facts, ty: Ty) -> Option<f64> {
    let n = lanes(ty);
    let l = lip(x)?;
    Some(if lanes(x.ty) == 1 && n > 1 {
        l * (n as f64).sqrt() * (1.0 + 1e-12)
    } else {
        l
    })
}

/// Lipschitz of a lane-wise combination of two operands whose per-lane differences are
/// each bounded by max(|Δa_i|, |Δb_i|) (min, max): scalars and constants give max(La, Lb);
/// two varying vectors give sqrt(La² + Lb²), a broadcast scalar counted in every lane
/// (rule L8b).
fn lanewise_max_lip(a: &Facts, b: &Facts, ty: Ty) -> Option<f64> {
    let (la, lb) = (lip_in(a, ty)?, lip_in(b, ty)?);
    if lanes(ty) == 1 || la == 0.0 || lb == 0.0 {
        Some(la.max(lb))
    } else {
        Some((la * la + lb * lb).sqrt())
    }
}

fn set_lip(f: &mut Facts, l: Option<f64>, rule: Rule) {
    f.lipschitz = l.and_then(finite);
    f.lipschitz_rule = f.lipschitz.is_some().then_some(rule);
}

/// Keeps the smaller of two sound Lipschitz bounds.
fn refine_lip(f: &mut Facts, l: Option<f64>, rule: Rule) {
    if let Some(l) = l.and_then(finite) {
        if f.lipschitz.is_none_or(|old| l < old) {
            f.lipschitz = Some(l);
            f.lipschitz_rule = Some(rule);
        }
    }
}

fn affine_lip(a: &Affine, w: usize) -> f64 {
    // The Frobenius norm bounds the spectral norm.
    a.m[..w]
        .iter()
        .flat_map(|r| r.iter())
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt()
}

/// The scale s when the first `rows` lanes are `s R p + b` with R's rows orthonormal in
/// the `dim` coordinates of the point.
fn similarity(a: &Affine, rows: usize, dim: usize) -> Option<f64> {
    let mut s2 = None;
    for i in 0..rows {
        for j in 0..rows {
            let dotp: f64 = (0..dim).map(|k| a.m[i][k] * a.m[j][k]).sum();
            if i == j {
                match s2 {
                    None => s2 = Some(dotp),
                    Some(s) => {
                        if (dotp - s).abs() > SIM_TOL * s.max(1e-300) {
                            return None;
                        }
                    }
                }
            } else if dotp.abs() > SIM_TOL * s2.unwrap_or(1.0).max(1e-300) {
                return None;
            }
        }
    }
    let s = s2?.sqrt();
    // An isometry computed in floating point (cos and sin of an angle) is snapped to 1: the
    // claim is about the map the program means, within rounding the tests' slack covers.
    let s = if (s - 1.0).abs() <= SIM_TOL { 1.0 } else { s };
    (s > 0.0 && s.is_finite()).then_some(s)
}

#[allow(clippy::too_many_arguments)]
fn node_facts(
    cx: &Ctx,
    fs: &[Facts],
    id: NodeId,
    op: &Op,
    ty: Ty,
    args: &[Facts],
    top: bool,
) -> Facts {
    let at = |n: &NodeId| &fs[n.index()];
    if let Some(f) = fold_constant(cx, fs, op, ty) {
        return f;
    }
    match op {
        Op::Const(x) => constant(ty, [Interval::point(x.0); 4]),
        Op::Bool(b) => constant(ty, [Interval::point(if *b { 1.0 } else { 0.0 }); 4]),
        Op::Param(i) => {
            let p = cx.scene.params.get(*i as usize);
            let mut r = [Interval::point(0.0); 4];
            if let Some(p) = p {
                for (k, slot) in r.iter_mut().enumerate().take(p.ty.width()) {
                    *slot = match p.range {
                        Some((lo, hi)) => Interval::new(lo, hi).unwrap_or(Interval::ENTIRE),
                        None => Interval::point(p.default[k]),
                    };
                }
            }
            let mut f = constant(ty, r);
            // A param is constant in the point, but its value is only known up to its range.
            f.affine = Some(Affine {
                m: [[0.0; 3]; 4],
                b: r,
            });
            f
        }
        Op::Arg(i) => args
            .get(*i as usize)
            .cloned()
            .unwrap_or_else(|| Facts::unknown(ty)),
        Op::Neg(a) => neg(at(a)),
        Op::Not(a) => {
            let mut f = Facts::unknown(ty);
            f.range = [Interval::new(0.0, 1.0).unwrap_or(Interval::ENTIRE); 4];
            f.deps = at(a).deps;
            f
        }
        Op::Binary(bop, a, b) => {
            let mut f = binary(*bop, at(a), at(b), ty);
            if *bop == BinaryOp::Mul && a == b {
                f.range = map_range(at(a), Interval::sqr);
                if ty == Ty::F32 {
                    f.sumsq = affine_rows(at(a));
                }
            }
            if *bop == BinaryOp::Add {
                if let (Some(x), Some(y)) = (at(a).sumsq, at(b).sumsq) {
                    f.sumsq = x.join(y);
                }
            }
            f
        }
        Op::Math(m, a) => {
            let ops: Vec<&Facts> = a.iter().map(at).collect();
            let same = a.len() == 2 && a[0] == a[1];
            let mut f = math(*m, &ops, ty, same);
            match m {
                MathFn::Dot if same => f.sumsq = affine_rows(ops[0]),
                MathFn::Sqrt => f.form = ops[0].sumsq.and_then(|q| sqrt_form(cx, q)),
                MathFn::Length => f.form = ball_form(cx, ops[0]),
                MathFn::Distance => {
                    f.form = ball_form(cx, &binary(BinaryOp::Sub, ops[0], ops[1], ops[0].ty))
                }
                _ => {}
            }
            if top && matches!(m, MathFn::Min | MathFn::Max) && ty == Ty::F32 && a.len() == 2 {
                let kind = if *m == MathFn::Min {
                    t1::Kind::Union
                } else {
                    t1::Kind::Intersect
                };
                t1::apply(cx, &mut f, kind, (a[0], ops[0]), (a[1], ops[1]));
            }
            f
        }
        Op::Compose(parts) => compose(parts.iter().map(at).collect(), ty),
        Op::Swizzle(a, s) => {
            let a = at(a);
            let mut f = Facts::unknown(ty);
            for (k, &l) in s.lanes().iter().enumerate() {
                let l = (l & 3) as usize;
                f.range[k] = a.range[l];
                f.deps[k] = a.deps[l];
            }
            if let Some(aa) = &a.affine {
                let mut m = [[0.0; 3]; 4];
                let mut bb = [Interval::point(0.0); 4];
                for (k, &l) in s.lanes().iter().enumerate() {
                    m[k] = aa.m[(l & 3) as usize];
                    bb[k] = aa.b[(l & 3) as usize];
                }
                f.affine = Some(Affine { m, b: bb });
            }
            // rule L8: a component or sub-vector; a lane picked m times scales by sqrt(m).
            let lanes_picked = s.lanes();
            let most = (0..4u8)
                .map(|l| lanes_picked.iter().filter(|&&x| x & 3 == l).count())
                .max()
                .unwrap_or(1)
                .max(1);
            set_lip(&mut f, lip(a).map(|l| l * (most as f64).sqrt()), Rule::L8);
            f
        }
        Op::Select(c, a, b) => {
            let (c, a, b) = (at(c), at(a), at(b));
            let mut f = Facts::unknown(ty);
            f.range = map_range2(a, b, Interval::hull);
            f.deps = union_deps(&union_deps(&a.deps, &b.deps), &[all_deps(c); 4]);
            // A choice constant in the point picks one branch everywhere: the larger bound
            // holds (rule L4). A choice that depends on the point may jump: unknown.
            if all_deps(c) == 0 {
                if let (Some(la), Some(lb)) = (lip(a), lip(b)) {
                    set_lip(&mut f, Some(la.max(lb)), Rule::L4);
                }
            }
            f
        }
        Op::Call(func, a) => {
            let ops: Vec<Facts> = a.iter().map(|n| at(n).clone()).collect();
            let function = cx.scene.function(*func);
            let inner = body_facts(cx, &function.body, &ops, false);
            let mut f = inner
                .get(function.body.result.index())
                .cloned()
                .unwrap_or_else(|| Facts::unknown(ty));
            f.hazard = inner
                .iter()
                .find_map(|x| x.hazard)
                .map(|(h, inside)| (h, inside.or(Some(function.name))));
            f.t1_unmet = None;
            f.crosses_cell = inner.iter().find_map(|x| x.crosses_cell);
            // The inner facts' boxes and precision came from inner rules; keep them.
            let entry = crate::stdlib::entry(function.entry);
            if let Some(entry) = entry {
                call_rules(cx, &mut f, entry.facts, &ops, a, top, id);
            }
            f
        }
    }
}

/// An operation on exactly known constants: its value in the interpreter's f64 semantics,
/// so that affine coefficients (`cos(a)` of a constant angle) stay exact.
fn fold_constant(_cx: &Ctx, fs: &[Facts], op: &Op, ty: Ty) -> Option<Facts> {
    use crate::ir::value::lanes64;
    use glam::DVec4;
    let args = match op {
        Op::Neg(_) | Op::Binary(..) | Op::Math(..) | Op::Compose(_) | Op::Swizzle(..) => op.args(),
        _ => return None,
    };
    let mut vals = Vec::with_capacity(args.len());
    for a in &args {
        let f = &fs[a.index()];
        if !f.is_constant() || !f.range[..f.ty.width()].iter().all(|r| r.is_point()) {
            return None;
        }
        let r = f.range;
        vals.push((DVec4::new(r[0].lo(), r[1].lo(), r[2].lo(), r[3].lo()), f.ty));
    }
    let v = lanes64::apply(op, &vals, ty)?;
    // The program computes in f32: a value finite in f64 only is not finite (rule L0b).
    let vals32: Vec<(glam::Vec4, Ty)> = vals.iter().map(|(v, t)| (v.as_vec4(), *t)).collect();
    let v32 = crate::ir::value::lanes32::apply(op, &vals32, ty)?;
    let w = ty.width();
    let lanes = v.to_array();
    if lanes[..w].iter().any(|x| !x.is_finite())
        || v32.to_array()[..w].iter().any(|x| !x.is_finite())
    {
        return Some(not_finite(ty, None));
    }
    Some(constant(ty, lanes.map(Interval::point)))
}

fn neg(a: &Facts) -> Facts {
    let mut f = a.clone();
    f.revolve = None;
    f.twist = None;
    f.elongated = None;
    f.blend = None;
    f.range = map_range(a, Interval::neg);
    if let Some(aa) = &mut f.affine {
        for k in 0..4 {
            for x in aa.m[k].iter_mut() {
                *x = -*x;
            }
            aa.b[k] = aa.b[k].neg();
        }
    }
    f.lipschitz_rule = f.lipschitz.is_some().then_some(Rule::L4);
    f.warp = a.warp; // -p is an isometry composed with a
                     // rule P5: the complement swaps the sides and the boxes.
    f.q_out = a.q_in.map(|(q, _)| (q, Rule::P5));
    f.q_in = a.q_out.map(|(q, _)| (q, Rule::P5));
    f.inside = a.outside;
    f.outside = a.inside;
    f.regional = a.regional;
    f.normalized_by = None;
    f.form = a.form.and_then(|x| x.scaled(-1.0));
    f.sumsq = None;
    f
}

fn binary(op: BinaryOp, a: &Facts, b: &Facts, ty: Ty) -> Facts {
    let mut f = Facts::unknown(ty);
    f.deps = union_deps(&a.deps, &b.deps);
    match op {
        BinaryOp::Add | BinaryOp::Sub => {
            let sub = op == BinaryOp::Sub;
            f.range = map_range2(a, b, |x, y| if sub { x.sub(y) } else { x.add(y) });
            // rule L2, a broadcast scalar counted in every lane (rule L8b).
            if let (Some(la), Some(lb)) = (lip_in(a, ty), lip_in(b, ty)) {
                set_lip(
                    &mut f,
                    Some(la + lb),
                    if a.ty == b.ty { Rule::L2 } else { Rule::L8b },
                );
            }
            if let (Some(aa), Some(bb)) = (&a.affine, &b.affine) {
                let mut m = [[0.0; 3]; 4];
                let mut c = [Interval::point(0.0); 4];
                for k in 0..4 {
                    for j in 0..3 {
                        m[k][j] = if sub {
                            aa.m[k][j] - bb.m[k][j]
                        } else {
                            aa.m[k][j] + bb.m[k][j]
                        };
                    }
                    c[k] = if sub {
                        aa.b[k].sub(bb.b[k])
                    } else {
                        aa.b[k].add(bb.b[k])
                    };
                }
                f.affine = Some(Affine { m, b: c });
            }
            if ty.is_vector() && a.ty == b.ty {
                // rule P1: a warp moved by an offset constant in the point (`q - c` for a
                // rotation q whose angle is a param) is the same warp followed by a
                // translation, or for `c - q` by a point reflection: isometries, so the
                // stretch bounds, bijectivity and projection form all carry.
                let moved = |w: &Facts, c: &Facts| {
                    (c.is_constant() && finite_in_f32(c))
                        .then_some(w.warp)
                        .flatten()
                        .map(|w| Warp {
                            rule: Rule::P1,
                            ..w
                        })
                };
                f.warp = moved(a, b).or_else(|| moved(b, a));
                f.twist = moved_twist(a, b, sub);
            }
            if ty == Ty::F32 {
                offset_rules(&mut f, a, b, sub);
            }
        }
        BinaryOp::Mul => {
            f.range = map_range2(a, b, Interval::mul);
            if let (Some(la), Some(lb)) = (lip(a), lip(b)) {
                // rule L5 (L3 when one factor is constant in the point).
                let l = mul0(norm_sup(a), lb) + mul0(norm_sup(b), la);
                let rule = if la == 0.0 || lb == 0.0 {
                    Rule::L3
                } else {
                    Rule::L5
                };
                set_lip(&mut f, Some(zero_if_nan(l)), rule);
            }
            f.affine = scale_affine(a, b)
                .or_else(|| scale_affine(b, a))
                .or_else(|| splat_affine(a, b, ty))
                .or_else(|| splat_affine(b, a, ty));
            if ty == Ty::F32 {
                scale_rules(&mut f, a, b)
                    .or_else(|| scale_rules(&mut f, b, a))
                    .or_else(|| positive_factor(&mut f, a, b))
                    .or_else(|| positive_factor(&mut f, b, a));
            }
        }
        BinaryOp::Div => {
            f.range = map_range2(a, b, Interval::div);
            let inf_b = if lanes(b.ty) == 1 {
                b.range[0].mig()
            } else {
                b.range[..lanes(b.ty)]
                    .iter()
                    .map(|r| r.mig())
                    .fold(f64::INFINITY, f64::min)
            };
            if let (Some(la), Some(lb)) = (lip_in(a, ty), lip_in(b, ty)) {
                if inf_b > 0.0 {
                    // The quotient rule over a convex domain: |d(a/b)| <= (La sup|b| +
                    // Lb sup|a|) / inf|b|², which is La / inf|b| for constant b (rule L3/L6).
                    let l = if lb == 0.0 {
                        la / inf_b
                    } else {
                        (mul0(la, norm_sup(b)) + mul0(lb, norm_sup(a))) / (inf_b * inf_b)
                    };
                    set_lip(
                        &mut f,
                        Some(zero_if_nan(l)),
                        if lb == 0.0 { Rule::L3 } else { Rule::L6 },
                    );
                }
            }
            if let Some(c) = point_value(b).filter(|c| *c != 0.0) {
                if let Some(aa) = &a.affine {
                    let mut m = aa.m;
                    let mut bb = aa.b;
                    for k in 0..4 {
                        for x in m[k].iter_mut() {
                            *x /= c;
                        }
                        bb[k] = bb[k].div(Interval::point(c));
                    }
                    f.affine = Some(Affine { m, b: bb });
                }
            }
            if ty == Ty::F32 && b.is_constant() && b.range[0].lo() > 0.0 {
                // rule P4 with k = 1/b: precision scales by 1/sup b, boxes and signs stay.
                let k = 1.0 / b.range[0].hi();
                scale_field(&mut f, a, k, Rule::P4);
            }
        }
        _ => {
            // Comparisons and logic give booleans: no metric facts.
            f.range = [Interval::new(0.0, 1.0).unwrap_or(Interval::ENTIRE); 4];
            f.deps = [all_deps(a) | all_deps(b); 4];
        }
    }
    if ty == Ty::F32 {
        f.form = binary_form(op, a, b);
        f.closer = closer_of(op, a, b);
    }
    f
}

/// rule C2: a field times (or over) a scalar that never vanishes keeps its zero set, so a
/// closer factor scales by the factor's largest magnitude (over, its smallest): no bound
/// on the field's own range is needed, as L5 needs one.
fn closer_of(op: BinaryOp, a: &Facts, b: &Facts) -> Option<(f64, Rule)> {
    let away =
        |g: &Facts| lanes(g.ty) == 1 && g.range[0].mig() > 0.0 && g.range[0].mag().is_finite();
    let q = match op {
        BinaryOp::Mul => [(a, b), (b, a)]
            .iter()
            .filter(|(x, g)| lanes(x.ty) == 1 && away(g))
            .filter_map(|(x, g)| Some(x.closer_factor()?.0 * g.range[0].mag()))
            .fold(None, |m: Option<f64>, q| Some(m.map_or(q, |m| m.min(q)))),
        BinaryOp::Div if away(b) => a.closer_factor().map(|(q, _)| q / b.range[0].mig()),
        _ => None,
    }?;
    finite(q).map(|q| (q, Rule::C2))
}

/// The closed form of `a op b` when one side has one and the other is a known constant.
fn binary_form(op: BinaryOp, a: &Facts, b: &Facts) -> Option<Form> {
    let (va, vb) = (point_value(a), point_value(b));
    match (op, a.form, b.form) {
        (BinaryOp::Sub, Some(x), _) => x.offset(vb?),
        (BinaryOp::Sub, _, Some(x)) => x.scaled(-1.0)?.offset(-va?),
        (BinaryOp::Add, Some(x), _) => x.offset(-vb?),
        (BinaryOp::Add, _, Some(x)) => x.offset(-va?),
        (BinaryOp::Mul, Some(x), _) => x.scaled(vb?),
        (BinaryOp::Mul, _, Some(x)) => x.scaled(va?),
        (BinaryOp::Div, Some(x), _) => x.scaled(1.0 / vb.filter(|k| *k != 0.0)?),
        _ => None,
    }
}

/// Rule M13 through `a ± b` where one side is a twist and the other a constant in the
/// point: the twist with the constant's range as its offset (negated for `twist - c`).
fn moved_twist(a: &Facts, b: &Facts, sub: bool) -> Option<Twist> {
    let constant = |c: &Facts| c.is_constant() && finite_in_f32(c) && lanes(c.ty) == 3;
    let (t, c, negate) = match (a.twist, b.twist) {
        (Some(t), None) if constant(b) => (t, b, sub),
        (None, Some(t)) if constant(a) => (t, a, false),
        _ => return None,
    };
    if t.moved {
        return None;
    }
    let lane = |k: usize| {
        let r = c.range[k];
        if negate {
            [-r.hi(), -r.lo()]
        } else {
            [r.lo(), r.hi()]
        }
    };
    Some(Twist {
        offset: [lane(0), lane(2)],
        moved: true,
        ..t
    })
}

/// The value of an interval known up to the outward rounding of exact arithmetic on
/// constants (a few ulps), as its midpoint.
fn nearly_point(x: Interval) -> Option<f64> {
    let m = 0.5 * (x.lo() + x.hi());
    (x.hi() - x.lo() <= 1e-12 * (1.0 + m.abs()) && m.is_finite()).then_some(m)
}

/// The lanes of an exact affine value as rows `[m, b]` (a sum of their squares is `v · v`).
fn affine_rows(v: &Facts) -> Option<SumSq> {
    let a = v.affine?;
    let w = lanes(v.ty);
    let mut rows = [[0.0; 4]; 3];
    for i in 0..w.min(3) {
        let b = nearly_point(a.b[i])?;
        rows[i] = [a.m[i][0], a.m[i][1], a.m[i][2], b];
    }
    (w <= 3).then_some(SumSq { rows, n: w })
}

/// `sqrt(Σ (m_i · p + b_i)²)` is `length(M p + b)`: a ball form when M is a similarity.
fn sqrt_form(cx: &Ctx, q: SumSq) -> Option<Form> {
    if q.n != cx.dim {
        return None;
    }
    let mut m = [[0.0; 3]; 4];
    let mut b = [Interval::point(0.0); 4];
    for i in 0..q.n {
        m[i] = [q.rows[i][0], q.rows[i][1], q.rows[i][2]];
        b[i] = Interval::point(q.rows[i][3]);
    }
    let mut v = Facts::unknown(if cx.dim == 2 { Ty::Vec2 } else { Ty::Vec3 });
    v.affine = Some(Affine { m, b });
    ball_form(cx, &v)
}

/// `length(v)` for `v = M p + b` with M a similarity of the scene's space (scale σ) and b
/// known exactly: `σ |p - c|` with `c = -Mᵀ b / σ²`.
fn ball_form(cx: &Ctx, v: &Facts) -> Option<Form> {
    let a = v.affine?;
    let w = lanes(v.ty);
    if w != cx.dim || !v.ty.is_vector() {
        return None;
    }
    let sigma = similarity(&a, w, cx.dim)?;
    let mut c = [0.0; 3];
    for i in 0..w {
        let bi = nearly_point(a.b[i])?;
        for k in 0..cx.dim {
            c[k] -= a.m[i][k] * bi / (sigma * sigma);
        }
    }
    c.iter().all(|x| x.is_finite()).then_some(Form::Ball {
        c,
        r: 0.0,
        s: sigma,
    })
}

/// `a * b` stays affine when `b` is an exactly known scalar constant.
fn scale_affine(a: &Facts, b: &Facts) -> Option<Affine> {
    let c = point_value(b)?;
    let aa = a.affine?;
    let mut m = aa.m;
    let mut bb = aa.b;
    for k in 0..4 {
        for x in m[k].iter_mut() {
            *x *= c;
        }
        bb[k] = bb[k].mul(Interval::point(c));
    }
    Some(Affine { m, b: bb })
}

/// `c * s` for an exactly known constant vector c and an affine scalar s: lane k is
/// `c_k (m · p + b)` (the last term of `rotate_axis`).
fn splat_affine(c: &Facts, s: &Facts, ty: Ty) -> Option<Affine> {
    let w = lanes(ty);
    if lanes(s.ty) != 1 || lanes(c.ty) != w || w == 1 || !c.is_constant() {
        return None;
    }
    let sa = s.affine?;
    let mut m = [[0.0; 3]; 4];
    let mut b = [Interval::point(0.0); 4];
    for k in 0..w {
        let ck = point_lane(c, k)?;
        for j in 0..3 {
            m[k][j] = ck * sa.m[0][j];
        }
        b[k] = sa.b[0].mul(Interval::point(ck));
    }
    Some(Affine { m, b })
}

/// Lane `k` of an exactly known constant.
fn point_lane(c: &Facts, k: usize) -> Option<f64> {
    (c.is_constant() && c.range[k].is_point()).then(|| c.range[k].lo())
}

/// `cross(c, v)` for an exactly known constant c and an affine v: affine, lane by lane.
fn cross_affine(c: &Facts, v: &Facts, sign: f64) -> Option<Affine> {
    let va = v.affine?;
    let cv = [point_lane(c, 0)?, point_lane(c, 1)?, point_lane(c, 2)?];
    let mut m = [[0.0; 3]; 4];
    let mut b = [Interval::point(0.0); 4];
    for k in 0..3 {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        // (c × v)_k = c_i v_j - c_j v_i
        for t in 0..3 {
            m[k][t] = sign * (cv[i] * va.m[j][t] - cv[j] * va.m[i][t]);
        }
        b[k] = va.b[j]
            .mul(Interval::point(sign * cv[i]))
            .sub(va.b[i].mul(Interval::point(sign * cv[j])));
    }
    Some(Affine { m, b })
}

/// rule P4: `k f` with k > 0 constant in the point keeps the zero set and the sides, and
/// scales the precision by k (by its infimum when k is only known in a range).
fn scale_rules(f: &mut Facts, a: &Facts, k: &Facts) -> Option<()> {
    if !k.is_constant() || lanes(k.ty) != 1 || k.range[0].lo() <= 0.0 {
        return None;
    }
    scale_field(f, a, k.range[0].lo(), Rule::P4);
    Some(())
}

/// rule P4b: `f g` with g >= c > 0 over the domain (varying or not) keeps f's zero set and
/// sides, and |f g| >= c |f| >= c q d: the precision scales by c, the boxes stay.
fn positive_factor(f: &mut Facts, a: &Facts, g: &Facts) -> Option<()> {
    if lanes(g.ty) != 1 || lanes(a.ty) != 1 || g.range[0].lo() <= 0.0 {
        return None;
    }
    scale_field(f, a, g.range[0].lo(), Rule::P4b);
    Some(())
}

/// `k f` (k > 0, or k the least value of a positive factor): the precision scales by k,
/// the zero set, sides and boxes stay.
fn scale_field(f: &mut Facts, a: &Facts, k: f64, rule: Rule) {
    f.q_out = a.q_out.map(|(q, _)| (q * k, rule));
    f.q_in = a.q_in.map(|(q, _)| (q * k, rule));
    f.regional = a.regional.map(|p| Precision {
        value: p.value * k,
        ..p
    });
    f.inside = a.inside;
    f.outside = a.outside;
    f.surface = a.surface;
    f.diam_lo = a.diam_lo;
}

/// rule B2: `f - r` (or `f + c`) with r constant in the point.
fn offset_rules(f: &mut Facts, a: &Facts, b: &Facts, sub: bool) {
    let (fld, r) = if b.is_constant() {
        (a, if sub { b.range[0] } else { b.range[0].neg() })
    } else if a.is_constant() && !sub {
        (b, a.range[0].neg())
    } else {
        return;
    };
    let bound = fld.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9);
    let exact = |q: Option<(f64, Rule)>| q.is_some_and(|(q, _)| q >= 1.0 - 1e-9);
    if r.lo() >= 0.0 {
        // Growing: {f - r >= 0} lies in {f >= 0}; the inside grows by r / q_out.
        f.outside = fld.outside;
        if let (Some(bx), Some((q, _))) = (fld.inside.aabb, fld.q_out) {
            f.inside = BoxFact {
                aabb: Some(boxes::inflate(&bx, r.hi() / q)),
                rule: Some(Rule::B2),
            };
        }
        // An exact-outside field offset outward is the exact distance to the offset set.
        if bound && exact(fld.q_out) {
            f.q_out = Some((1.0, Rule::B2));
        }
    } else if r.hi() <= 0.0 {
        f.inside = fld.inside;
        if let (Some(bx), Some((q, _))) = (fld.outside.aabb, fld.q_in) {
            f.outside = BoxFact {
                aabb: Some(boxes::inflate(&bx, r.mag() / q)),
                rule: Some(Rule::B2),
            };
        }
        if bound && exact(fld.q_in) {
            f.q_in = Some((1.0, Rule::B2));
        }
    }
    f.surface = boxes::surface_from(f.inside, f.outside, BoxFact::UNBOUNDED);
}

fn math(m: MathFn, ops: &[&Facts], ty: Ty, same: bool) -> Facts {
    let mut f = Facts::unknown(ty);
    let a = ops[0];
    let deps = ops
        .iter()
        .fold([0u8; 4], |acc, o| union_deps(&acc, &o.deps));
    // rule L8c: a builtin that mixes lanes makes every output lane depend on every input
    // lane; merging lane by lane would make `normalize(vec2(1, p.y)).x` constant in p.
    f.deps = if m.mixes_lanes() {
        [ops.iter().fold(0, |acc, o| acc | all_deps(o)); 4]
    } else {
        deps
    };
    let la = lip(a);
    let all_const = ops.iter().all(|o| o.is_constant());
    use MathFn::*;
    match m {
        Abs => {
            f.range = map_range(a, Interval::abs);
            set_lip(&mut f, la, Rule::L4);
            // |f| has f's zero set and magnitude: the same closer factor.
            f.closer = if ty == Ty::F32 { a.closer } else { None };
            if ty == Ty::F32 {
                // |f| has the zero set of f and |f| = |f|: its precision is f's global
                // precision; its solid is the zero set (rule B2's first step).
                if let Some(q) = a.global_precision() {
                    f.q_out = Some((q, Rule::B2));
                    f.q_in = Some((1.0, Rule::B2));
                }
                f.inside = a.surface;
                f.surface = a.surface;
            }
        }
        Min | Max => {
            let b = ops[1];
            f.range = map_range2(
                a,
                b,
                if m == Min {
                    Interval::min
                } else {
                    Interval::max
                },
            );
            set_lip(&mut f, lanewise_max_lip(a, b, ty), Rule::L4);
            if ty == Ty::F32 {
                super::csg::min_max(&mut f, a, b, m == Min);
            }
        }
        Clamp => {
            let (lo, hi) = (ops[1], ops[2]);
            f.range = [0, 1, 2, 3].map(|k| a.range[k].clamp(lo.range[k], hi.range[k]));
            if lo.is_constant() && hi.is_constant() {
                set_lip(&mut f, la, Rule::L4);
            } else if let (Some(x), Some(y), Some(z)) = (la, lip_in(lo, ty), lip_in(hi, ty)) {
                set_lip(&mut f, Some((x * x + y * y + z * z).sqrt()), Rule::L4);
            }
        }
        Length => {
            f.range = [length_range(a); 4];
            f.deps = [all_deps(a); 4];
            set_lip(&mut f, la, Rule::L8);
        }
        Distance => {
            let b = ops[1];
            let d = binary(BinaryOp::Sub, a, b, a.ty);
            f.range = [length_range(&d); 4];
            f.deps = [all_deps(&d); 4];
            set_lip(&mut f, lip(&d), Rule::L8);
        }
        Cross => {
            let b = ops[1];
            let (x, y) = (a.range, b.range);
            f.range = [0, 1, 2, 3].map(|k| {
                if k == 3 {
                    return Interval::point(0.0);
                }
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                x[i].mul(y[j]).sub(x[j].mul(y[i]))
            });
            if let (Some(la), Some(lb)) = (la, lip(b)) {
                // rule L5 for the bilinear cross product: |a × b| <= |a| |b|, so
                // |Δ(a × b)| <= sup|a| Lb + sup|b| La (L8 when one side is constant).
                let l = mul0(norm_sup(a), lb) + mul0(norm_sup(b), la);
                set_lip(
                    &mut f,
                    Some(zero_if_nan(l)),
                    if la == 0.0 || lb == 0.0 {
                        Rule::L8
                    } else {
                        Rule::L5
                    },
                );
            }
            f.affine = cross_affine(a, b, 1.0).or_else(|| cross_affine(b, a, -1.0));
        }
        Dot => {
            let b = ops[1];
            let w = lanes(a.ty);
            let mut r = Interval::point(0.0);
            for k in 0..w {
                // dot(v, v) is a sum of squares.
                r = r.add(if same {
                    a.range[k].sqr()
                } else {
                    a.range[k].mul(b.range[k])
                });
            }
            f.range = [r; 4];
            f.deps = [all_deps(a) | all_deps(b); 4];
            if let (Some(x), Some(y)) = (la, lip(b)) {
                // rule L5 for the inner product (L8 when one side is constant).
                let l = mul0(norm_sup(a), y) + mul0(norm_sup(b), x);
                set_lip(
                    &mut f,
                    Some(zero_if_nan(l)),
                    if x == 0.0 || y == 0.0 {
                        Rule::L8
                    } else {
                        Rule::L5
                    },
                );
            }
            for (v, c) in [(a, b), (b, a)] {
                if let (Some(va), true) = (
                    &v.affine,
                    c.is_constant() && c.range[..w].iter().all(|r| r.is_point()),
                ) {
                    let mut row = [0.0; 3];
                    let mut off = Interval::point(0.0);
                    for k in 0..w {
                        let ck = c.range[k].lo();
                        for j in 0..3 {
                            row[j] += va.m[k][j] * ck;
                        }
                        off = off.add(va.b[k].mul(Interval::point(ck)));
                    }
                    f.affine = Some(Affine {
                        m: [row; 4],
                        b: [off; 4],
                    });
                    break;
                }
            }
        }
        Sqrt => {
            f.range = map_range(a, Interval::sqrt);
            let lo = lane_min(a);
            if la == Some(0.0) {
                set_lip(&mut f, Some(0.0), Rule::L0);
            } else if lo > 0.0 {
                set_lip(&mut f, la.map(|l| l / (2.0 * lo.sqrt())), Rule::L6); // rule L6
            }
        }
        InverseSqrt => {
            f.range = map_range(a, |x| Interval::point(1.0).div(x.sqrt()));
            let lo = lane_min(a);
            if la == Some(0.0) {
                set_lip(&mut f, Some(0.0), Rule::L0);
            } else if lo > 0.0 {
                set_lip(&mut f, la.map(|l| l / (2.0 * lo.powf(1.5))), Rule::L6);
            }
        }
        Exp => {
            f.range = map_range(a, Interval::exp);
            let hi = a.range[..lanes(a.ty)]
                .iter()
                .map(|r| r.hi())
                .fold(f64::NEG_INFINITY, f64::max);
            set_lip(&mut f, la.map(|l| mul0(l, hi.exp())), Rule::L6);
        }
        Log => {
            f.range = map_range(a, Interval::ln);
            let lo = lane_min(a);
            if la == Some(0.0) {
                set_lip(&mut f, Some(0.0), Rule::L0);
            } else if lo > 0.0 {
                set_lip(&mut f, la.map(|l| l / lo), Rule::L6);
            }
        }
        Sin | Cos => {
            f.range = map_range(
                a,
                if m == Sin {
                    Interval::sin
                } else {
                    Interval::cos
                },
            );
            set_lip(&mut f, la, Rule::L6); // |sin'| <= 1
        }
        Atan => {
            f.range = [Interval::new(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2)
                .unwrap_or(Interval::ENTIRE); 4];
            set_lip(&mut f, la, Rule::L6);
        }
        Radians | Degrees => {
            let k = if m == Radians {
                std::f64::consts::PI / 180.0
            } else {
                180.0 / std::f64::consts::PI
            };
            f.range = map_range(a, |x| x.mul(Interval::point(k)));
            set_lip(&mut f, la.map(|l| l * k * (1.0 + 1e-12)), Rule::L3);
            if let Some(aa) = &a.affine {
                let mut m2 = aa.m;
                let mut b2 = aa.b;
                for kk in 0..4 {
                    for x in m2[kk].iter_mut() {
                        *x *= k;
                    }
                    b2[kk] = b2[kk].mul(Interval::point(k));
                }
                f.affine = Some(Affine { m: m2, b: b2 });
            }
        }
        Floor | Ceil => {
            f.range = map_range(
                a,
                if m == Floor {
                    Interval::floor
                } else {
                    Interval::ceil
                },
            );
        }
        Sign | Step => {
            f.range = [Interval::new(-1.0, 1.0).unwrap_or(Interval::ENTIRE); 4];
        }
        Mix => {
            let (b, t) = (ops[1], ops[2]);
            let one = Interval::point(1.0);
            f.range = [0, 1, 2, 3].map(|k| {
                a.range[k]
                    .mul(one.sub(t.range[k]))
                    .add(b.range[k].mul(t.range[k]))
            });
            if t.is_constant() {
                if let (Some(x), Some(y)) = (la, lip(b)) {
                    let tm = t.range[..lanes(t.ty)]
                        .iter()
                        .map(|r| r.mag())
                        .fold(0.0, f64::max);
                    let om = t.range[..lanes(t.ty)]
                        .iter()
                        .map(|r| one.sub(*r).mag())
                        .fold(0.0, f64::max);
                    set_lip(&mut f, Some(mul0(om, x) + mul0(tm, y)), Rule::L3);
                }
            }
        }
        _ => {}
    }
    if all_const {
        f.lipschitz = Some(0.0);
        f.lipschitz_rule = Some(Rule::L0);
    }
    f
}

fn lane_min(a: &Facts) -> f64 {
    a.range[..lanes(a.ty)]
        .iter()
        .map(|r| r.lo())
        .fold(f64::INFINITY, f64::min)
}

fn length_range(a: &Facts) -> Interval {
    let w = lanes(a.ty);
    if w == 1 {
        return a.range[0].abs();
    }
    let mut s = Interval::point(0.0);
    for r in &a.range[..w] {
        s = s.add(r.sqr());
    }
    s.sqrt()
}

fn compose(parts: Vec<&Facts>, ty: Ty) -> Facts {
    let mut f = Facts::unknown(ty);
    if let [one] = parts.as_slice() {
        if lanes(one.ty) == 1 {
            let mut g = (*one).clone();
            g.ty = ty;
            g.q_out = None;
            g.q_in = None;
            g.regional = None;
            g.inside = BoxFact::UNBOUNDED;
            g.outside = BoxFact::UNBOUNDED;
            g.surface = BoxFact::UNBOUNDED;
            g.warp = None;
            g.revolve = None;
            g.twist = None;
            g.elongated = None;
            g.blend = None;
            g.form = None;
            g.sumsq = None;
            if lanes(ty) > 1 {
                // A splat repeats one scalar: its stretch is sqrt(width) times the scalar's.
                g.lipschitz = one.lipschitz.map(|l| l * (lanes(ty) as f64).sqrt());
            }
            return g;
        }
    }
    let mut k = 0;
    let mut m = [[0.0; 3]; 4];
    let mut b = [Interval::point(0.0); 4];
    let mut affine = true;
    for p in &parts {
        for l in 0..lanes(p.ty) {
            if k < 4 {
                f.range[k] = p.range[l];
                f.deps[k] = p.deps[l];
                match &p.affine {
                    Some(a) => {
                        m[k] = a.m[l];
                        b[k] = a.b[l];
                    }
                    None => affine = false,
                }
            }
            k += 1;
        }
    }
    if affine {
        f.affine = Some(Affine { m, b });
    }
    // rule M4: sqrt of the sum of squares, or the max when the parts depend on disjoint
    // coordinates of the point.
    let ls: Option<Vec<f64>> = parts.iter().map(|p| lip(p)).collect();
    if let Some(ls) = ls {
        let masks: Vec<u8> = parts.iter().map(|p| all_deps(p)).collect();
        let mut disjoint = true;
        for i in 0..masks.len() {
            for j in i + 1..masks.len() {
                if masks[i] & masks[j] != 0 {
                    disjoint = false;
                }
            }
        }
        let l = if disjoint {
            ls.iter().copied().fold(0.0, f64::max)
        } else {
            ls.iter().map(|x| x * x).sum::<f64>().sqrt()
        };
        set_lip(&mut f, Some(l), Rule::M4);
    }
    f
}

/// What a library entry declares, applied to a call whose generic facts are in `f`.
fn call_rules(
    cx: &Ctx,
    f: &mut Facts,
    decl: EntryFacts,
    ops: &[Facts],
    ids: &[NodeId],
    top: bool,
    _id: NodeId,
) {
    // Operator and transform rules reason about numbers: a body that may give NaN keeps the
    // facts of a value that may be NaN (a primitive's declared closed form may still hold).
    if (f.may_nan || ops.iter().any(|o| o.may_nan)) && !matches!(decl, EntryFacts::Primitive(_)) {
        *f = may_be_nan(f.clone(), f.ty);
        return;
    }
    match decl {
        EntryFacts::Generic => {}
        EntryFacts::Primitive(shape) => {
            // The declared closed form is the proof: a hazard its body's loose ranges show
            // is not a NaN the formula can produce where its conditions hold.
            if super::prims::apply(cx, f, shape, ops) {
                f.may_nan = false;
            }
        }
        EntryFacts::Operator(rule) => operator(cx, f, rule, ops, ids, top),
        EntryFacts::Transform(rule) => transform(f, rule, ops, cx.dim),
    }
}

/// Also gives warps to non-call nodes: called once per node by [`finish`].
pub(crate) fn finish(cx: &Ctx, f: &mut Facts) {
    if let (Some(a), Ty::F32, None) = (f.affine, f.ty, f.form) {
        // A scalar affine in p with an exact offset: s (n · p + d), a line or plane.
        let norm = a.m[0].iter().map(|x| x * x).sum::<f64>().sqrt();
        if let (true, Some(b)) = (norm > 0.0 && norm.is_finite(), nearly_point(a.b[0])) {
            f.form = Some(Form::Plane {
                n: a.m[0].map(|x| x / norm),
                d: b / norm,
                s: norm,
            });
        }
    }
    if let Some(a) = f.affine {
        let w = f.ty.width();
        let sim = if f.ty.is_vector() && w <= cx.dim {
            similarity(&a, w, cx.dim)
        } else {
            None
        };
        let l = match sim {
            Some(1.0) => 1.0,
            Some(s) => s * (1.0 + 1e-12),
            None => affine_lip(&a, w) * (1.0 + 1e-12),
        };
        refine_lip(f, Some(l), Rule::L3);
        if f.warp.is_none() {
            if let Some(s) = sim {
                f.warp = Some(Warp {
                    lower: if s == 1.0 { 1.0 } else { s * (1.0 - 1e-12) },
                    bijective: w == cx.dim,
                    projection: w < cx.dim,
                    rule: if (s - 1.0).abs() < SIM_TOL {
                        Rule::P1
                    } else {
                        Rule::M3
                    },
                });
            }
        }
    }
}

fn operator(cx: &Ctx, f: &mut Facts, rule: OpRule, ops: &[Facts], ids: &[NodeId], top: bool) {
    match rule {
        OpRule::Union | OpRule::Intersect | OpRule::Subtract => {
            // The body (min / max / max with -b) already carries U1, U2, M1, M2. Theorem 1
            // needs sampling of the operands, which only the scene's own graph allows.
            if top && ops.len() == 2 {
                let kind = match rule {
                    OpRule::Union => t1::Kind::Union,
                    OpRule::Intersect => t1::Kind::Intersect,
                    _ => t1::Kind::Subtract,
                };
                let b = if rule == OpRule::Subtract {
                    neg(&ops[1])
                } else {
                    ops[1].clone()
                };
                t1::apply(cx, f, kind, (ids[0], &ops[0]), (ids[1], &b));
            }
        }
        OpRule::SmoothUnion | OpRule::SmoothIntersect | OpRule::SmoothSubtract => {
            let (a, b, k) = (&ops[0], &ops[1], &ops[2]);
            if k.is_constant() && k.range[0].lo() >= 0.0 {
                set_blend(f, ids, k, rule);
                // rule L9: the partials in a and b are >= 0 and sum to 1 (k = 0 is min/max).
                if let (Some(la), Some(lb)) = (lip(a), lip(b)) {
                    f.lipschitz = Some(la.max(lb));
                    f.lipschitz_rule = Some(Rule::L9);
                }
                // rule B1: precision unknown statically.
                f.q_out = None;
                f.q_in = None;
                f.regional = None;
                let r = k.range[0].hi() * 0.25;
                let b = if rule == OpRule::SmoothSubtract {
                    neg(b)
                } else {
                    b.clone()
                };
                let inflate = |x: &Facts, q: Option<(f64, Rule)>, bx: BoxFact| -> Option<Aabb> {
                    let _ = x;
                    Some(boxes::inflate(&bx.aabb?, r / q?.0))
                };
                if rule == OpRule::SmoothUnion {
                    // The smooth min lies below min by at most k/4: the solid grows by at
                    // most k/4 over each operand's outside precision.
                    let ia = inflate(a, a.q_out, a.inside);
                    let ib = inflate(&b, b.q_out, b.inside);
                    f.inside = BoxFact {
                        aabb: match (ia, ib) {
                            (Some(x), Some(y)) => Some(boxes::hull(&x, &y)),
                            _ => None,
                        },
                        rule: Some(Rule::B1),
                    };
                    f.outside = boxes::meet_facts(a.outside, b.outside, Rule::B1);
                } else {
                    f.inside = boxes::meet_facts(a.inside, b.inside, Rule::B1);
                    let oa = inflate(a, a.q_in, a.outside);
                    let ob = inflate(&b, b.q_in, b.outside);
                    f.outside = BoxFact {
                        aabb: match (oa, ob) {
                            (Some(x), Some(y)) => Some(boxes::hull(&x, &y)),
                            _ => None,
                        },
                        rule: Some(Rule::B1),
                    };
                }
                f.surface = boxes::surface_from(f.inside, f.outside, BoxFact::UNBOUNDED);
            }
        }
        OpRule::ChamferUnion | OpRule::ChamferIntersect | OpRule::ChamferSubtract => {
            // The body (min and max of a, b and their mean) carries the rules' facts; rule
            // D10 takes the chamfer's shape for the prover where k is constant and >= 0.
            let k = &ops[2];
            if k.is_constant() && k.range[0].lo() >= 0.0 {
                set_blend(f, ids, k, rule);
            }
        }
        OpRule::Extrude => super::prims::extrude(cx, f, ops),
    }
}

/// Records for the prover (rule D10) that the node is the blend or chamfer `rule` of its
/// first two operands with radius `k` (constant in the point, >= 0: the caller checks).
fn set_blend(f: &mut Facts, ids: &[NodeId], k: &Facts, rule: OpRule) {
    let kind = match rule {
        OpRule::SmoothUnion => BlendKind::Union,
        OpRule::SmoothIntersect => BlendKind::Intersect,
        OpRule::SmoothSubtract => BlendKind::Subtract,
        OpRule::ChamferUnion => BlendKind::ChamferUnion,
        OpRule::ChamferIntersect => BlendKind::ChamferIntersect,
        OpRule::ChamferSubtract => BlendKind::ChamferSubtract,
        _ => return,
    };
    if let [ia, ib, ..] = ids {
        let kr = k.range[0];
        f.blend = Some((*ia, *ib, kind, [kr.lo(), kr.hi()]));
    }
}

fn transform(f: &mut Facts, rule: WarpRule, ops: &[Facts], dim: usize) {
    let p = &ops[0];
    let lp = lip(p);
    match rule {
        WarpRule::Rotation => {
            let angle = &ops[ops.len() - 1];
            if angle.is_constant() {
                // rule P1: a rotation is an isometry; composed with p it keeps p's stretch.
                refine_lip(f, lp, Rule::P1);
                f.warp = p.warp.map(|w| Warp {
                    rule: Rule::P1,
                    ..w
                });
            }
        }
        WarpRule::UniformScale => {
            let s = &ops[1];
            if s.is_constant() && s.range[0].lo() > 0.0 {
                // rule P2 / M3: p / s stretches by 1/s.
                refine_lip(f, lp.map(|l| l / s.range[0].lo()), Rule::P2);
                if f.warp.is_none() {
                    f.warp = p.warp.map(|w| Warp {
                        lower: w.lower / s.range[0].hi(),
                        bijective: w.bijective,
                        projection: w.projection,
                        rule: Rule::M3,
                    });
                }
            }
        }
        WarpRule::Elongate => {
            // rule M7: stretch 1 (a projection onto a box is 1-Lipschitz, and p minus it is
            // the residual of a projection onto a convex set, also 1-Lipschitz); not
            // injective, so no warp facts.
            let h = &ops[1];
            if h.is_constant() {
                refine_lip(f, lp, Rule::M7);
                // rule M14's hypothesis: h >= 0, constant in the point, of a bijective warp.
                let w = lanes(h.ty).min(3);
                if h.range[..w].iter().all(|r| r.lo() >= 0.0) && !h.may_nan {
                    let mask = (0..w)
                        .filter(|&k| h.range[k].hi() > 0.0)
                        .fold(0u8, |m, k| m | 1 << k);
                    f.elongated = p
                        .warp
                        .filter(|x| x.bijective && x.lower > 0.0)
                        .map(|x| (mask, x.lower));
                }
            }
            f.warp = None;
            f.affine = None;
        }
        WarpRule::Twist | WarpRule::Bend => {
            let k = &ops[1];
            if k.is_constant() {
                let kk = k.range[0].mag();
                // rule M8 / M8b: R bounds the radius about the axis over the domain.
                let (a, b) = if rule == WarpRule::Twist {
                    (0, 2)
                } else {
                    (0, 1)
                };
                let r = (p.range[a].mag().powi(2) + p.range[b].mag().powi(2)).sqrt();
                let c = if rule == WarpRule::Twist {
                    Twist::stretch(kk, r)
                } else {
                    1.0 + kk * r
                };
                if c.is_finite() {
                    refine_lip(
                        f,
                        lp.map(|l| l * c),
                        if rule == WarpRule::Twist {
                            Rule::M8
                        } else {
                            Rule::M8b
                        },
                    );
                }
                // rule M13's hypothesis: a bijective warp twisted by a k constant in the point.
                if rule == WarpRule::Twist && dim == 3 && c.is_finite() {
                    f.twist = p
                        .warp
                        .filter(|w| w.bijective && w.lower > 0.0)
                        .map(|w| Twist {
                            k: kk,
                            radius: r,
                            lower: w.lower,
                            offset: [[0.0; 2]; 2],
                            moved: false,
                        });
                }
            }
            f.warp = None;
        }
        WarpRule::Revolve => {
            // The map is 1-Lipschitz: |(|a.xz| - |b.xz|, a.y - b.y)| <= |a - b| (rule M5;
            // rule M4 on its body gives sqrt 2 once p is rotated).
            let o = &ops[1];
            if o.is_constant() {
                refine_lip(f, lp, Rule::M5);
            }
            // rule M5's hypothesis on the point: the scene point moved by an isometry, and a
            // constant offset.
            let iso = p
                .warp
                .is_some_and(|w| w.bijective && w.lower >= 1.0 - 1e-12)
                && lp.is_some_and(|l| l <= 1.0 + 1e-9);
            if dim == 3 && iso && o.is_constant() && o.range[0].lo() == o.range[0].hi() {
                f.revolve = Some(o.range[0].lo());
            }
        }
        WarpRule::Repeat => {
            // rule L10: not proven for the discontinuous cell map.
            f.lipschitz = None;
            f.lipschitz_rule = Some(Rule::L10);
            f.warp = None;
            f.affine = None;
            f.repeat = Some(ops[1].range);
            // rule M10's cell map, when the point and the cells are exactly known.
            f.cells = super::cells::repeat(ops, dim);
        }
    }
}
