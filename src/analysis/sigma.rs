//! The set-contact smoothness σ(δ) of the paper (its equation for σ_{F,G}), certified from
//! below for zero sets known in closed form (rule S3): circles, spheres, points, lines and
//! planes, in any pairing, and in the plane boxes (parallelograms: `sd_box` through an
//! invertible affine map) against any of these or another box.
//!
//! σ(δ) = min(δ, d(F', G')) with F' = F minus the open δ/2-neighbourhood of F ∩ G, and G'
//! likewise. Two pairs of these sets are symmetric about an axis (or, for planes, invariant
//! along their common line), and the distance between points is least in a common cross
//! section, so every 3D pair reduces to a 2D pair of circles and lines with the same σ.
//! There F ∩ G is solved exactly; the part of one set within δ of the other is an interval
//! of its parameter, sampled at spacing Δ = δ/128; at each sample the distance to G' is
//! exact (the nearest point of G, or the end of the gap that hides it); and since that
//! distance is 1-Lipschitz along the set, the minimum over the samples less Δ/2 is a lower
//! bound on d(F', G'). Configurations within rounding of a tangency are refused.
//!
//! Boxes in the plane are four segments ([`sigma_pieces`]): F ∩ G is solved per pair of
//! pieces; on each piece of G the part outside the δ/2-balls is a union of closed parameter
//! intervals, so the distance from a point to G' is exact; the box's edges are sampled at
//! spacing Δ = δ/128 over the parts within δ of G (a superset), keeping every sample within
//! δ/2 - Δ/2 of no point of F ∩ G (a superset of the samples within Δ/2 of F'), and the
//! minimum less Δ/2 is again a lower bound. A corner within rounding of the other set, or
//! two edges along one line, is refused. A box in 3D is not reduced to a cross-section (the
//! contact curve turns at the box's edges, where no section is known to bound σ from below):
//! it has its exact diameter here, and its σ is left to the sampled rule S2.

use super::facts::Form;

/// Relative tolerance within which a contact counts as tangential (refused).
const TANGENT_TOL: f64 = 1e-9;

#[derive(Clone, Copy, Debug)]
enum Set2 {
    Circle { c: [f64; 2], r: f64 },
    Line { p: [f64; 2], u: [f64; 2] },
}

/// What is known of a zero set from a closed form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum ZeroGeom {
    Empty,
    Point([f64; 3]),
    Sphere {
        c: [f64; 3],
        r: f64,
    },
    Plane {
        n: [f64; 3],
        d: f64,
    },
    /// The boundary of `o + Σ t_i a_i`, t_i in [0, 1] (a parallelogram when `a[2]` is 0).
    Box {
        o: [f64; 3],
        a: [[f64; 3]; 3],
    },
}

pub(crate) fn zero_geom(f: Form) -> ZeroGeom {
    match f {
        Form::Ball { c, r, .. } if r > 0.0 => ZeroGeom::Sphere { c, r },
        Form::Ball { c, r: 0.0, .. } => ZeroGeom::Point(c),
        Form::Ball { .. } => ZeroGeom::Empty,
        Form::Plane { n, d, .. } => ZeroGeom::Plane { n, d },
        Form::Box { o, a, .. } => ZeroGeom::Box { o, a },
    }
}

/// The diameter of a zero set known in closed form (`None`: unbounded).
pub(crate) fn diameter(f: Form) -> Option<f64> {
    match zero_geom(f) {
        ZeroGeom::Empty | ZeroGeom::Point(_) => Some(0.0),
        ZeroGeom::Sphere { r, .. } => Some(2.0 * r),
        ZeroGeom::Plane { .. } => None,
        // The longest diagonal: corners differ by Σ k_i a_i with k_i in {-1, 0, 1}, and the
        // length is largest at a vertex of that cube of choices.
        ZeroGeom::Box { a, .. } => {
            let mut best: f64 = 0.0;
            for k in 0..8 {
                let sg = |i: usize| if k >> i & 1 == 1 { 1.0 } else { -1.0 };
                let v: [f64; 3] =
                    std::array::from_fn(|j| (0..3).map(|i| sg(i) * a[i][j]).sum::<f64>());
                best = best.max(norm3(v));
            }
            Some(best)
        }
    }
}

/// rule F0 for `sd_box(w, e)`: with `w = M p + b` exactly affine (b known to rounding), M
/// invertible and well conditioned and every half-extent a positive constant, the zero set
/// is the preimage of the box's boundary: the parallelogram or parallelepiped with corner
/// `M⁻¹ (-e - b)` and edges `2 e_i M⁻¹ ê_i`.
pub(crate) fn box_form(w: &super::Facts, e: &super::Facts, dim: usize) -> Option<Form> {
    let aff = w.affine?;
    if !(2..=3).contains(&dim) || !e.is_constant() {
        return None;
    }
    let mut half = [0.0; 3];
    let mut b = [0.0; 3];
    for k in 0..dim {
        let r = e.range[k];
        if !(r.is_point() && r.lo() > 0.0 && r.lo().is_finite()) {
            return None;
        }
        half[k] = r.lo();
        let (lo, hi) = (aff.b[k].lo(), aff.b[k].hi());
        let m = 0.5 * (lo + hi);
        if !(hi - lo <= 1e-12 * (1.0 + m.abs()) && m.is_finite()) {
            return None;
        }
        b[k] = m;
    }
    let inv = invert(&aff.m, dim)?;
    let apply = |v: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| (0..dim).map(|j| inv[i][j] * v[j]).sum::<f64>())
    };
    let o = apply(std::array::from_fn(|k| -half[k] - b[k]));
    let mut a = [[0.0; 3]; 3];
    for (i, ai) in a.iter_mut().enumerate().take(dim) {
        let mut unit = [0.0; 3];
        unit[i] = 2.0 * half[i];
        *ai = apply(unit);
    }
    let finite = o.iter().chain(a.iter().flatten()).all(|x| x.is_finite());
    finite.then_some(Form::Box { o, a, s: 1.0 })
}

/// The inverse of the leading `dim` x `dim` block of `m`, refused when it is singular or
/// badly conditioned (|det| below 1e-9 of the product of its rows' lengths).
fn invert(m: &[[f64; 3]; 4], dim: usize) -> Option<[[f64; 3]; 3]> {
    let row = |i: usize| (0..dim).map(|j| m[i][j] * m[i][j]).sum::<f64>().sqrt();
    let scale: f64 = (0..dim).map(row).product();
    let mut inv = [[0.0; 3]; 3];
    if dim == 2 {
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        if det.is_nan() || !scale.is_finite() || det.abs() <= 1e-9 * scale {
            return None;
        }
        inv[0] = [m[1][1] / det, -m[0][1] / det, 0.0];
        inv[1] = [-m[1][0] / det, m[0][0] / det, 0.0];
    } else {
        let c = |i: usize, j: usize| {
            let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
        };
        let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
        if det.is_nan() || !scale.is_finite() || det.abs() <= 1e-9 * scale {
            return None;
        }
        for (i, r) in inv.iter_mut().enumerate() {
            for (j, x) in r.iter_mut().enumerate() {
                *x = c(j, i) / det;
            }
        }
    }
    Some(inv)
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm3(a: [f64; 3]) -> f64 {
    dot3(a, a).sqrt()
}

/// A certified lower bound on σ(δ) for the zero sets of `a` and `b`, or `None` when the
/// configuration is degenerate (coincident sets, a tangency within rounding, an empty set).
pub fn sigma_lower(a: Form, b: Form, delta: f64) -> Option<f64> {
    if !(delta > 0.0 && delta.is_finite()) {
        return None;
    }
    use ZeroGeom::*;
    let (ga, gb) = (zero_geom(a), zero_geom(b));
    let pair = match (ga, gb) {
        (Empty, _) | (_, Empty) => return None,
        (Point(c), other) | (other, Point(c)) => {
            // F = {c}: F ∩ G is {c} or empty; a point on G leaves F' empty (σ = δ), which
            // is too close to call within rounding, so only a clear gap is certified.
            let d = match other {
                Point(e) => norm3(sub3(c, e)),
                Sphere { c: e, r } => (norm3(sub3(c, e)) - r).abs(),
                Plane { n, d } => (dot3(n, c) + d).abs(),
                Box { o, a } => {
                    let edges = box_edges(o, a)?;
                    let x = [c[0], c[1]];
                    edges
                        .iter()
                        .map(|e| dist_piece(*e, &[(0.0, e.len())], x))
                        .fold(f64::INFINITY, f64::min)
                }
                Empty => return None,
            };
            let scale = 1.0 + norm3(c);
            return (d > TANGENT_TOL * scale).then(|| delta.min(d * (1.0 - 1e-12)));
        }
        (Box { o, a }, other) | (other, Box { o, a }) => {
            let f = box_edges(o, a)?;
            let g: Vec<Piece> = match other {
                Box { o, a } => box_edges(o, a)?.to_vec(),
                Sphere { c, r } => vec![Piece::Circle { c: [c[0], c[1]], r }],
                Plane { n, d } => {
                    // n · p + d = 0 in the plane: through -d n, along n rotated by 90°.
                    let l = (n[0] * n[0] + n[1] * n[1]).sqrt();
                    if (l - 1.0).abs() > 1e-6 {
                        return None;
                    }
                    let (nx, ny) = (n[0] / l, n[1] / l);
                    vec![Piece::Line {
                        p: [-d / l * nx, -d / l * ny],
                        u: [-ny, nx],
                    }]
                }
                Point(_) | Empty => return None,
            };
            return sigma_pieces(&f, &g, delta);
        }
        (Sphere { c: c1, r: r1 }, Sphere { c: c2, r: r2 }) => {
            let dd = norm3(sub3(c2, c1));
            if dd <= TANGENT_TOL * (r1 + r2) {
                // Concentric: no contact; the gap is |r1 - r2|.
                let gap = (r1 - r2).abs();
                return (gap > TANGENT_TOL * (r1 + r2)).then(|| delta.min(gap * (1.0 - 1e-12)));
            }
            (
                Set2::Circle {
                    c: [0.0, 0.0],
                    r: r1,
                },
                Set2::Circle {
                    c: [dd, 0.0],
                    r: r2,
                },
            )
        }
        (Sphere { c, r }, Plane { n, d }) | (Plane { n, d }, Sphere { c, r }) => {
            let s = dot3(n, c) + d;
            (
                Set2::Circle { c: [0.0, 0.0], r },
                Set2::Line {
                    p: [0.0, -s],
                    u: [1.0, 0.0],
                },
            )
        }
        (Plane { n: n1, d: d1 }, Plane { n: n2, d: d2 }) => {
            let cos = dot3(n1, n2).clamp(-1.0, 1.0);
            if cos.abs() >= 1.0 - TANGENT_TOL {
                let gap = (d1 - d2 * cos.signum()).abs();
                let scale = 1.0 + d1.abs() + d2.abs();
                return (gap > TANGENT_TOL * scale).then(|| delta.min(gap * (1.0 - 1e-12)));
            }
            let sin = (1.0 - cos * cos).sqrt();
            (
                Set2::Line {
                    p: [0.0, 0.0],
                    u: [0.0, 1.0],
                },
                Set2::Line {
                    p: [0.0, 0.0],
                    u: [-sin, cos],
                },
            )
        }
    };
    sigma2(pair.0, pair.1, delta)
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn norm(a: [f64; 2]) -> f64 {
    dot(a, a).sqrt()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    norm(sub(a, b))
}

/// F ∩ G, or `None` near a tangency (or for coincident sets).
fn meet(f: Set2, g: Set2) -> Option<Vec<[f64; 2]>> {
    match (f, g) {
        (Set2::Circle { c: c1, r: r1 }, Set2::Circle { c: c2, r: r2 }) => {
            let d = dist(c1, c2);
            let scale = r1 + r2 + d;
            if d > r1 + r2 || d < (r1 - r2).abs() {
                let gap = (d - r1 - r2).max((r1 - r2).abs() - d);
                return (gap > TANGENT_TOL * scale).then(Vec::new);
            }
            if (d - r1 - r2).abs() <= TANGENT_TOL * scale
                || (d - (r1 - r2).abs()).abs() <= TANGENT_TOL * scale
            {
                return None;
            }
            let a = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
            let h = (r1 * r1 - a * a).max(0.0).sqrt();
            let e = [(c2[0] - c1[0]) / d, (c2[1] - c1[1]) / d];
            let m = [c1[0] + a * e[0], c1[1] + a * e[1]];
            Some(vec![
                [m[0] - h * e[1], m[1] + h * e[0]],
                [m[0] + h * e[1], m[1] - h * e[0]],
            ])
        }
        (Set2::Circle { c, r }, Set2::Line { p, u })
        | (Set2::Line { p, u }, Set2::Circle { c, r }) => {
            let t0 = dot(u, sub(c, p));
            let foot = [p[0] + t0 * u[0], p[1] + t0 * u[1]];
            let s = dist(c, foot);
            if (s - r).abs() <= TANGENT_TOL * (r + s) {
                return None;
            }
            if s > r {
                return Some(Vec::new());
            }
            let h = (r * r - s * s).sqrt();
            Some(vec![
                [foot[0] - h * u[0], foot[1] - h * u[1]],
                [foot[0] + h * u[0], foot[1] + h * u[1]],
            ])
        }
        (Set2::Line { p: p1, u: u1 }, Set2::Line { p: p2, u: u2 }) => {
            let cross = u1[0] * u2[1] - u1[1] * u2[0];
            if cross.abs() <= TANGENT_TOL {
                return None;
            }
            let w = sub(p2, p1);
            let t = (w[0] * u2[1] - w[1] * u2[0]) / cross;
            Some(vec![[p1[0] + t * u1[0], p1[1] + t * u1[1]]])
        }
    }
}

/// The parameter of a point of `s` (an angle, or a position along the line).
fn param(s: Set2, x: [f64; 2]) -> f64 {
    match s {
        Set2::Circle { c, .. } => (x[1] - c[1]).atan2(x[0] - c[0]),
        Set2::Line { p, u } => dot(u, sub(x, p)),
    }
}

fn at(s: Set2, t: f64) -> [f64; 2] {
    match s {
        Set2::Circle { c, r } => [c[0] + r * t.cos(), c[1] + r * t.sin()],
        Set2::Line { p, u } => [p[0] + t * u[0], p[1] + t * u[1]],
    }
}

/// Parameter distance, modulo 2π on a circle.
fn pdist(s: Set2, a: f64, b: f64) -> f64 {
    match s {
        Set2::Circle { .. } => {
            let x = (a - b).rem_euclid(std::f64::consts::TAU);
            x.min(std::f64::consts::TAU - x)
        }
        Set2::Line { .. } => (a - b).abs(),
    }
}

/// The gaps of `s` that F ∩ G's δ/2-balls cut out: (centre parameter, half-width).
fn gaps(s: Set2, meet: &[[f64; 2]], delta: f64) -> Vec<(f64, f64)> {
    let half = match s {
        // A chord of length δ/2 subtends 2 asin(δ / (4 r)).
        Set2::Circle { r, .. } => {
            let x = delta / (4.0 * r);
            if x >= 1.0 {
                std::f64::consts::PI
            } else {
                2.0 * x.asin()
            }
        }
        Set2::Line { .. } => delta / 2.0,
    };
    meet.iter().map(|&x| (param(s, x), half)).collect()
}

/// Whether parameter `t` lies in a gap. A gap's own ends (and points within rounding of
/// them) count as visible: taking slightly more of a set visible only lowers the distances
/// computed from it, so the bound stays a lower bound.
fn hidden(s: Set2, gaps: &[(f64, f64)], t: f64) -> bool {
    gaps.iter().any(|&(c, h)| pdist(s, t, c) < h * (1.0 - 1e-9))
}

/// The exact distance from `x` to `s` less its gaps (infinite when nothing is left).
fn dist_to(s: Set2, gaps: &[(f64, f64)], x: [f64; 2]) -> f64 {
    let t = param(s, x);
    if !hidden(s, gaps, t) {
        return match s {
            Set2::Circle { c, r } => (dist(x, c) - r).abs(),
            Set2::Line { p, u } => {
                let w = sub(x, p);
                (w[0] * u[1] - w[1] * u[0]).abs()
            }
        };
    }
    // The distance grows with the parameter distance from the nearest point, so the nearest
    // visible point is the end of a gap.
    gaps.iter()
        .flat_map(|&(c, h)| [c - h, c + h])
        .filter(|&e| !hidden(s, gaps, e))
        .map(|e| dist(x, at(s, e)))
        .fold(f64::INFINITY, f64::min)
}

/// The parameter intervals of `s` within δ of all of `other` (a superset).
fn near(s: Set2, other: Set2, delta: f64) -> Vec<(f64, f64)> {
    let arcs = |phi0: f64, lo: f64, hi: f64| -> Vec<(f64, f64)> {
        // cos(φ - φ0) in [lo, hi].
        let (lo, hi) = (lo.clamp(-1.0, 1.0), hi.clamp(-1.0, 1.0));
        if lo > hi {
            return Vec::new();
        }
        let (a, b) = (hi.acos(), lo.acos());
        vec![(phi0 + a, phi0 + b), (phi0 - b, phi0 - a)]
    };
    match (s, other) {
        (Set2::Circle { c, r }, Set2::Circle { c: c2, r: r2 }) => {
            let w = sub(c2, c);
            let d = norm(w);
            let phi0 = w[1].atan2(w[0]);
            let inner = (r2 - delta).max(0.0);
            let k = 2.0 * d * r;
            arcs(
                phi0,
                (d * d + r * r - (r2 + delta).powi(2)) / k,
                (d * d + r * r - inner * inner) / k,
            )
        }
        (Set2::Circle { c, r }, Set2::Line { p, u }) => {
            // Signed distance to the line: n · x + e with n ⟂ u.
            let n = [u[1], -u[0]];
            let s0 = dot(n, sub(c, p));
            let phin = n[1].atan2(n[0]);
            arcs(phin, (-delta - s0) / r, (delta - s0) / r)
        }
        (Set2::Line { p, u }, Set2::Circle { c, r }) => {
            let t = dot(u, sub(c, p));
            vec![(t - r - delta, t + r + delta)]
        }
        (Set2::Line { u, .. }, Set2::Line { u: u2, .. }) => {
            let sin = (u[0] * u2[1] - u[1] * u2[0]).abs();
            match meet(s, other).as_deref() {
                Some([x]) => {
                    let t = param(s, *x);
                    let w = delta / sin + delta;
                    vec![(t - w, t + w)]
                }
                _ => Vec::new(),
            }
        }
    }
}

/// A piece of a zero set in the plane: a segment `p + t u`, t in [0, len] (|u| = 1), a
/// whole line, or a circle parametrised by angle in [-π, π].
#[derive(Clone, Copy, Debug)]
enum Piece {
    Seg { p: [f64; 2], u: [f64; 2], len: f64 },
    Line { p: [f64; 2], u: [f64; 2] },
    Circle { c: [f64; 2], r: f64 },
}

impl Piece {
    fn len(self) -> f64 {
        match self {
            Piece::Seg { len, .. } => len,
            Piece::Line { .. } => f64::INFINITY,
            Piece::Circle { .. } => std::f64::consts::TAU,
        }
    }

    fn domain(self) -> (f64, f64) {
        match self {
            Piece::Seg { len, .. } => (0.0, len),
            Piece::Line { .. } => (f64::NEG_INFINITY, f64::INFINITY),
            Piece::Circle { .. } => (-std::f64::consts::PI, std::f64::consts::PI),
        }
    }

    fn at(self, t: f64) -> [f64; 2] {
        match self {
            Piece::Seg { p, u, .. } | Piece::Line { p, u } => [p[0] + t * u[0], p[1] + t * u[1]],
            Piece::Circle { c, r } => [c[0] + r * t.cos(), c[1] + r * t.sin()],
        }
    }

    /// The size of the coordinates involved, for tolerances.
    fn scale(self) -> f64 {
        match self {
            Piece::Seg { p, len, .. } => 1.0 + norm(p) + len,
            Piece::Line { p, .. } => 1.0 + norm(p),
            Piece::Circle { c, r } => 1.0 + norm(c) + r,
        }
    }
}

/// The four edges of the parallelogram `o + s a0 + t a1` (`None` in 3D or when flat).
fn box_edges(o: [f64; 3], a: [[f64; 3]; 3]) -> Option<[Piece; 4]> {
    if a[2] != [0.0; 3] || o[2] != 0.0 || a[0][2] != 0.0 || a[1][2] != 0.0 {
        return None;
    }
    let (a0, a1) = ([a[0][0], a[0][1]], [a[1][0], a[1][1]]);
    let o = [o[0], o[1]];
    let c = [
        o,
        [o[0] + a0[0], o[1] + a0[1]],
        [o[0] + a0[0] + a1[0], o[1] + a0[1] + a1[1]],
        [o[0] + a1[0], o[1] + a1[1]],
    ];
    let mut out = [Piece::Line {
        p: [0.0; 2],
        u: [1.0, 0.0],
    }; 4];
    for (i, e) in out.iter_mut().enumerate() {
        let (p, q) = (c[i], c[(i + 1) % 4]);
        let len = dist(p, q);
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        *e = Piece::Seg {
            p,
            u: [(q[0] - p[0]) / len, (q[1] - p[1]) / len],
            len,
        };
    }
    let cross = a0[0] * a1[1] - a0[1] * a1[0];
    (cross.abs() > 1e-9 * norm(a0) * norm(a1)).then_some(out)
}

/// The points where two pieces meet (`Err` for a contact too close to call: tangency, a
/// segment's end within rounding of the other piece, overlapping pieces). Only segments
/// meet other pieces here (one set is always a box).
fn meet_pieces(f: Piece, g: Piece) -> Result<Vec<[f64; 2]>, ()> {
    let (seg, other) = match (f, g) {
        (Piece::Seg { .. }, _) => (f, g),
        (_, Piece::Seg { .. }) => (g, f),
        _ => return Err(()),
    };
    let Piece::Seg { p, u, len } = seg else {
        return Err(());
    };
    let tol = TANGENT_TOL * (seg.scale() + other.scale());
    let ends = [p, seg.at(len)];
    match other {
        Piece::Line { p: q, u: v } | Piece::Seg { p: q, u: v, .. } => {
            let n = [v[1], -v[0]];
            let s0 = dot(n, sub(p, q));
            let s1 = dot(n, sub(ends[1], q));
            let span = match other {
                Piece::Seg { len, .. } => (0.0, len),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            // Where along the other piece a point of the segment's line lies.
            let along = |x: [f64; 2]| dot(v, sub(x, q));
            let within = |t: f64, pad: f64| t >= span.0 - pad && t <= span.1 + pad;
            if s0.abs() <= tol || s1.abs() <= tol {
                // An end on (or within rounding of) the other piece's line.
                let touching = [(s0, ends[0]), (s1, ends[1])]
                    .iter()
                    .any(|&(s, x)| s.abs() <= tol && within(along(x), tol));
                if touching || (s0.abs() <= tol && s1.abs() <= tol) {
                    return Err(());
                }
            }
            if s0.signum() == s1.signum() {
                return Ok(Vec::new());
            }
            let t = s0 / (s0 - s1) * len;
            let x = seg.at(t);
            // The other piece's own ends: refused within rounding of the segment.
            let a = along(x);
            if (a - span.0).abs() <= tol || (a - span.1).abs() <= tol {
                return Err(());
            }
            Ok(if within(a, 0.0) { vec![x] } else { Vec::new() })
        }
        Piece::Circle { c, r } => {
            for x in ends {
                if (dist(x, c) - r).abs() <= tol {
                    return Err(());
                }
            }
            let w = sub(p, c);
            let b = dot(u, w);
            let foot = dist(seg.at(-b), c);
            if (foot - r).abs() <= tol {
                return Err(());
            }
            if foot > r {
                return Ok(Vec::new());
            }
            let h = (r * r - foot * foot).sqrt();
            Ok([-b - h, -b + h]
                .into_iter()
                .filter(|t| *t > 0.0 && *t < len)
                .map(|t| seg.at(t))
                .collect())
        }
    }
}

/// The open parameter interval(s) of `s` inside the open ball B(x, ρ).
fn hidden_by(s: Piece, x: [f64; 2], rho: f64) -> Vec<(f64, f64)> {
    match s {
        Piece::Seg { p, u, .. } | Piece::Line { p, u } => {
            let t0 = dot(u, sub(x, p));
            let d2 = dot(sub(x, p), sub(x, p)) - t0 * t0;
            if d2 >= rho * rho {
                return Vec::new();
            }
            let h = (rho * rho - d2.max(0.0)).sqrt();
            vec![(t0 - h, t0 + h)]
        }
        Piece::Circle { c, r } => {
            let m = dist(x, c);
            let pi = std::f64::consts::PI;
            if m == 0.0 {
                return if r < rho { vec![(-pi, pi)] } else { Vec::new() };
            }
            let k = (r * r + m * m - rho * rho) / (2.0 * r * m);
            if k >= 1.0 {
                return Vec::new();
            }
            if k <= -1.0 {
                return vec![(-pi, pi)];
            }
            let w = k.acos();
            let phi = (x[1] - c[1]).atan2(x[0] - c[0]);
            let (lo, hi) = (phi - w, phi + w);
            let mut out = vec![(lo.max(-pi), hi.min(pi))];
            if lo < -pi {
                out.push((lo + std::f64::consts::TAU, pi));
            }
            if hi > pi {
                out.push((-pi, hi - std::f64::consts::TAU));
            }
            out
        }
    }
}

/// The closed parameter intervals of `s` outside every open ball B(x, ρ), x in `meet`.
fn visible(s: Piece, meet: &[[f64; 2]], rho: f64) -> Vec<(f64, f64)> {
    let mut cut: Vec<(f64, f64)> = meet.iter().flat_map(|x| hidden_by(s, *x, rho)).collect();
    cut.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (lo, hi) = s.domain();
    let mut out = Vec::new();
    let mut cur = lo;
    for (a, b) in cut {
        if a >= cur {
            out.push((cur, a.min(hi)));
        }
        cur = cur.max(b);
    }
    if cur <= hi {
        out.push((cur, hi));
    }
    out.retain(|(a, b)| a <= b);
    out
}

/// The exact distance from `x` to the part of `s` over the closed intervals `vis`.
fn dist_piece(s: Piece, vis: &[(f64, f64)], x: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    for &(a, b) in vis {
        let d = match s {
            Piece::Seg { p, u, .. } | Piece::Line { p, u } => {
                let t = dot(u, sub(x, p)).clamp(a, b);
                dist(x, s.at(t))
            }
            Piece::Circle { c, r } => {
                let m = dist(x, c);
                let phi = (x[1] - c[1]).atan2(x[0] - c[0]);
                if m == 0.0 || (a..=b).contains(&phi) {
                    (m - r).abs()
                } else {
                    // Off the arc, the distance grows with the angle from φ: an end is
                    // nearest.
                    dist(x, s.at(a)).min(dist(x, s.at(b)))
                }
            }
        };
        best = best.min(d);
    }
    best
}

/// The parameter intervals of the segment `s` within δ of `g` (a superset).
fn near_seg(s: Piece, g: Piece, delta: f64) -> Vec<(f64, f64)> {
    let Piece::Seg { p, u, len } = s else {
        return Vec::new();
    };
    // t with |k t + s0| <= w, as an interval (all of R or nothing when k is 0).
    let band = |k: f64, s0: f64, lo: f64, hi: f64| -> Option<(f64, f64)> {
        if k.abs() < 1e-300 {
            return (s0 >= lo && s0 <= hi).then_some((f64::NEG_INFINITY, f64::INFINITY));
        }
        let (a, b) = ((lo - s0) / k, (hi - s0) / k);
        Some((a.min(b), a.max(b)))
    };
    let clip = |(a, b): (f64, f64)| -> Option<(f64, f64)> {
        let (a, b) = (a.max(0.0), b.min(len));
        (a <= b).then_some((a, b))
    };
    let out: Vec<(f64, f64)> = match g {
        Piece::Line { p: q, u: v } | Piece::Seg { p: q, u: v, .. } => {
            let n = [v[1], -v[0]];
            let Some(across) = band(dot(n, u), dot(n, sub(p, q)), -delta, delta) else {
                return Vec::new();
            };
            let along = match g {
                Piece::Seg { len: l2, .. } => {
                    match band(dot(v, u), dot(v, sub(p, q)), -delta, l2 + delta) {
                        Some(x) => x,
                        None => return Vec::new(),
                    }
                }
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            vec![(across.0.max(along.0), across.1.min(along.1))]
        }
        Piece::Circle { c, r } => {
            // |p + t u - c| in [r - δ, r + δ]: within the outer disc, outside the inner one.
            let w = sub(p, c);
            let b = dot(u, w);
            let ww = dot(w, w);
            let roots = |rad: f64| -> Option<(f64, f64)> {
                let disc = b * b - ww + rad * rad;
                (disc > 0.0).then(|| (-b - disc.sqrt(), -b + disc.sqrt()))
            };
            let Some((a1, b1)) = roots(r + delta) else {
                return Vec::new();
            };
            match roots(r - delta).filter(|_| r > delta) {
                // Shrunk by a hair so no point of the band is dropped by rounding.
                Some((a2, b2)) => {
                    let pad = 1e-9 * (delta + len);
                    vec![(a1, a2 + pad), (b2 - pad, b1)]
                }
                None => vec![(a1, b1)],
            }
        }
    };
    out.into_iter().filter_map(clip).collect()
}

/// rule S3 for sets made of pieces, `f` all segments (a box): see the module's comment.
fn sigma_pieces(f: &[Piece], g: &[Piece], delta: f64) -> Option<f64> {
    let mut meet = Vec::new();
    for a in f {
        for b in g {
            meet.extend(meet_pieces(*a, *b).ok()?);
        }
    }
    let scale = f.iter().chain(g).map(|p| p.scale()).fold(0.0, f64::max);
    // F ∩ G is computed to rounding η: balls shrunk by η lie inside the true ones, so G'
    // is taken a little larger (which only lowers its distances), and samples are dropped
    // only well inside the balls.
    let eta = 1e-12 * scale;
    let rho = delta / 2.0;
    let vis: Vec<Vec<(f64, f64)>> = g.iter().map(|p| visible(*p, &meet, rho - eta)).collect();
    let step = delta / 128.0;
    let mut best = f64::INFINITY;
    let mut count = 0usize;
    for s in f {
        for piece in g {
            for (a, b) in near_seg(*s, *piece, delta) {
                let n = (((b - a) / step).ceil() as usize).max(1);
                count += n;
                if count > 4_000_000 {
                    return None;
                }
                for i in 0..=n {
                    let x = s.at(a + (b - a) * i as f64 / n as f64);
                    if meet.iter().any(|m| dist(x, *m) < rho - step / 2.0 - eta) {
                        continue;
                    }
                    for (q, v) in g.iter().zip(&vis) {
                        best = best.min(dist_piece(*q, v, x));
                    }
                }
            }
        }
    }
    // Every point of F' within δ of G lies within Δ/2 of a sample kept above, and the
    // distance to G' is 1-Lipschitz.
    let lower = best - step / 2.0 - 1e-12 * (scale + delta);
    Some(delta.min(lower.max(0.0)))
}

/// The 2D bound: the sampled set is a circle when there is one.
fn sigma2(f: Set2, g: Set2, delta: f64) -> Option<f64> {
    let (s, t) = match (f, g) {
        (Set2::Line { .. }, Set2::Circle { .. }) => (g, f),
        _ => (f, g),
    };
    let x = meet(s, t)?;
    let (gs, gt) = (gaps(s, &x, delta), gaps(t, &x, delta));
    let step = delta / 128.0;
    let dt = match s {
        Set2::Circle { r, .. } => step / r,
        Set2::Line { .. } => step,
    };
    let mut best = f64::INFINITY;
    for (a, b) in near(s, t, delta) {
        let n = (((b - a) / dt).ceil() as usize).max(1);
        if n > 4_000_000 {
            return None;
        }
        let ends = gs.iter().flat_map(|&(c, h)| [c - h, c + h]);
        let inside = |e: f64| {
            (a..=b).contains(&e)
                || matches!(s, Set2::Circle { .. }) && {
                    let m = (a + b) / 2.0;
                    pdist(s, e, m) <= (b - a) / 2.0
                }
        };
        let extra: Vec<f64> = ends.filter(|&e| inside(e)).collect();
        for tt in (0..=n)
            .map(|i| a + (b - a) * i as f64 / n as f64)
            .chain(extra)
        {
            if hidden(s, &gs, tt) {
                continue;
            }
            best = best.min(dist_to(t, &gt, at(s, tt)));
        }
    }
    // Between samples the distance falls by at most half a step (it is 1-Lipschitz along
    // the set, whose points move by r dφ or dt); rounding of the closed forms is far below.
    let spacing = match s {
        Set2::Circle { r, .. } => r * dt,
        Set2::Line { .. } => dt,
    };
    let lower = best - spacing / 2.0 - 1e-12 * (1.0 + delta);
    Some(delta.min(lower.max(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane2(n: [f64; 2], d: f64) -> Form {
        let l = (n[0] * n[0] + n[1] * n[1]).sqrt();
        Form::Plane {
            n: [n[0] / l, n[1] / l, 0.0],
            d: d / l,
            s: 1.0,
        }
    }

    fn ball2(c: [f64; 2], r: f64) -> Form {
        Form::Ball {
            c: [c[0], c[1], 0.0],
            r,
            s: 1.0,
        }
    }

    #[test]
    fn perpendicular_lines_give_delta_sin_45() {
        for delta in [1e-3, 0.2828, 1.0] {
            let s = sigma_lower(plane2([1.0, 0.0], 0.0), plane2([0.0, 1.0], 0.3), delta).unwrap();
            let exact = delta * std::f64::consts::FRAC_1_SQRT_2;
            assert!(s <= exact && s >= exact - delta / 100.0, "{s} vs {exact}");
        }
    }

    #[test]
    fn lines_at_any_angle_give_delta_sin_half_angle() {
        for deg in [5.0f64, 30.0, 60.0, 89.0, 120.0] {
            let th = deg.to_radians();
            let s = sigma_lower(
                plane2([1.0, 0.0], 0.0),
                plane2([th.cos(), th.sin()], 0.0),
                0.1,
            )
            .unwrap();
            let acute = th.min(std::f64::consts::PI - th);
            let exact = 0.1 * (acute / 2.0).sin();
            assert!(
                s <= exact && s >= exact - 0.1 / 100.0,
                "{deg}: {s} vs {exact}"
            );
        }
    }

    /// σ by brute force: both sets sampled densely near each other, the δ/2-balls around
    /// F ∩ G removed, the nearest pair (an over-estimate by at most the spacing).
    fn brute(f: Set2, g: Set2, delta: f64) -> f64 {
        let x = meet(f, g).unwrap();
        let d_to = |s: Set2, p: [f64; 2]| match s {
            Set2::Circle { c, r } => (dist(p, c) - r).abs(),
            Set2::Line { p: o, u } => {
                let w = sub(p, o);
                (w[0] * u[1] - w[1] * u[0]).abs()
            }
        };
        let pts = |s: Set2, other: Set2| -> Vec<[f64; 2]> {
            let (lo, hi) = match s {
                Set2::Circle { .. } => (-std::f64::consts::PI, std::f64::consts::PI),
                Set2::Line { .. } => (-3.0, 3.0),
            };
            let n = 100_000;
            (0..n)
                .map(|i| at(s, lo + (hi - lo) * i as f64 / n as f64))
                .filter(|p| x.iter().all(|q| dist(*p, *q) >= delta / 2.0))
                .filter(|p| d_to(other, *p) < delta)
                .collect()
        };
        let (pf, pg) = (pts(f, g), pts(g, f));
        let mut best = delta;
        for p in &pf {
            for q in &pg {
                best = best.min(dist(*p, *q));
            }
        }
        best
    }

    #[test]
    fn circles_and_lines_agree_with_brute_force() {
        let cases = [
            (
                "circle and line",
                ball2([0.6, 0.3], 0.9),
                plane2([0.0, 1.0], 0.0),
                Set2::Circle {
                    c: [0.6, 0.3],
                    r: 0.9,
                },
                Set2::Line {
                    p: [0.0, 0.0],
                    u: [1.0, 0.0],
                },
            ),
            (
                "two circles",
                ball2([0.0, 0.0], 1.0),
                ball2([1.2, 0.5], 0.7),
                Set2::Circle {
                    c: [0.0, 0.0],
                    r: 1.0,
                },
                Set2::Circle {
                    c: [1.2, 0.5],
                    r: 0.7,
                },
            ),
        ];
        for (name, a, b, fa, fb) in cases {
            for delta in [0.02, 0.3] {
                let s = sigma_lower(a, b, delta).unwrap();
                let exact = brute(fa, fb, delta);
                // Never above the truth (the brute force over-estimates by its spacing,
                // at most 6.3e-5 here), and within 1% of δ below it.
                assert!(s <= exact + 7e-5, "{name} at δ = {delta}: {s} > {exact}");
                assert!(
                    s >= exact - delta / 100.0,
                    "{name} at δ = {delta}: {s} << {exact}"
                );
            }
        }
    }

    #[test]
    fn disjoint_and_tangent_sets() {
        // Two discs 0.5 apart: σ = min(δ, 0.5).
        let s = sigma_lower(ball2([0.0, 0.0], 1.0), ball2([2.5, 0.0], 1.0), 0.2).unwrap();
        assert!((s - 0.2).abs() < 1e-9);
        let s = sigma_lower(ball2([0.0, 0.0], 1.0), ball2([2.5, 0.0], 1.0), 1.0).unwrap();
        assert!(s <= 0.5 && s > 0.49);
        // Exactly tangent: refused, never a guess.
        assert!(sigma_lower(ball2([0.0, 0.0], 1.0), ball2([2.0, 0.0], 1.0), 0.1).is_none());
        assert!(sigma_lower(ball2([0.0, 0.0], 1.0), plane2([0.0, 1.0], -1.0), 0.1).is_none());
        // Coincident planes.
        assert!(sigma_lower(plane2([0.0, 1.0], 0.0), plane2([0.0, 1.0], 0.0), 0.1).is_none());
    }

    fn box2(c: [f64; 2], e: [f64; 2], angle: f64) -> Form {
        // The rectangle of half-extents e turned by `angle` about its centre c.
        let (co, si) = (angle.cos(), angle.sin());
        let rot = |v: [f64; 2]| [co * v[0] - si * v[1], si * v[0] + co * v[1]];
        let o = rot([-e[0], -e[1]]);
        let a0 = rot([2.0 * e[0], 0.0]);
        let a1 = rot([0.0, 2.0 * e[1]]);
        Form::Box {
            o: [c[0] + o[0], c[1] + o[1], 0.0],
            a: [[a0[0], a0[1], 0.0], [a1[0], a1[1], 0.0], [0.0; 3]],
            s: 1.0,
        }
    }

    /// The pieces of a closed form in the plane, for the brute force.
    fn pieces(f: Form) -> Vec<Piece> {
        match zero_geom(f) {
            ZeroGeom::Box { o, a } => box_edges(o, a).unwrap().to_vec(),
            ZeroGeom::Sphere { c, r } => vec![Piece::Circle { c: [c[0], c[1]], r }],
            ZeroGeom::Plane { n, d } => vec![Piece::Line {
                p: [-d * n[0], -d * n[1]],
                u: [-n[1], n[0]],
            }],
            _ => unreachable!(),
        }
    }

    /// σ by brute force over pieces: every piece sampled at spacing h (lines over
    /// [-3, 3]), the samples within δ/2 of F ∩ G (found by bisection of the pieces'
    /// distance, independently of `meet_pieces`) dropped, the nearest remaining pair among
    /// samples within δ of the other set. It over-estimates by at most h.
    fn brute_pieces(f: &[Piece], g: &[Piece], meet: &[[f64; 2]], delta: f64, h: f64) -> f64 {
        let d_to = |set: &[Piece], x: [f64; 2]| {
            set.iter()
                .map(|q| dist_piece(*q, &[q.domain()], x))
                .fold(f64::INFINITY, f64::min)
        };
        let pts = |set: &[Piece], other: &[Piece]| -> Vec<[f64; 2]> {
            let mut out = Vec::new();
            for s in set {
                let (lo, hi) = match s {
                    Piece::Line { .. } => (-3.0, 3.0),
                    _ => s.domain(),
                };
                let length = match s {
                    Piece::Circle { r, .. } => (hi - lo) * r,
                    _ => hi - lo,
                };
                let n = (length / h).ceil() as usize;
                for i in 0..=n {
                    let x = s.at(lo + (hi - lo) * i as f64 / n as f64);
                    if meet.iter().all(|m| dist(x, *m) >= delta / 2.0) && d_to(other, x) < delta {
                        out.push(x);
                    }
                }
            }
            out
        };
        let (pf, pg) = (pts(f, g), pts(g, f));
        let mut best = delta;
        for p in &pf {
            for q in &pg {
                best = best.min(dist(*p, *q));
            }
        }
        best
    }

    /// F ∩ G by sign changes of g's signed distance along f's samples, refined by
    /// bisection: independent of the closed-form solve.
    fn meet_by_search(f: &[Piece], g: &[Piece]) -> Vec<[f64; 2]> {
        let sd = |x: [f64; 2]| -> f64 {
            match g[0] {
                Piece::Line { p, u } => (x[0] - p[0]) * u[1] - (x[1] - p[1]) * u[0],
                Piece::Circle { c, r } => dist(x, c) - r,
                Piece::Seg { .. } => {
                    // A convex polygon: inside where x is on one side of every edge.
                    let side = |q: &Piece| match q {
                        Piece::Seg { p, u, .. } => u[0] * (x[1] - p[1]) - u[1] * (x[0] - p[0]),
                        _ => unreachable!(),
                    };
                    let inside = g.iter().all(|q| side(q) > 0.0) || g.iter().all(|q| side(q) < 0.0);
                    let d = g
                        .iter()
                        .map(|q| dist_piece(*q, &[q.domain()], x))
                        .fold(f64::INFINITY, f64::min);
                    if inside {
                        -d
                    } else {
                        d
                    }
                }
            }
        };
        let mut out = Vec::new();
        for s in f {
            let n = 20_000;
            let (lo, hi) = s.domain();
            let t = |i: usize| lo + (hi - lo) * i as f64 / n as f64;
            for i in 0..n {
                let (mut a, mut b) = (t(i), t(i + 1));
                let fa = sd(s.at(a));
                if fa.signum() != sd(s.at(b)).signum() {
                    for _ in 0..80 {
                        let m = 0.5 * (a + b);
                        if sd(s.at(m)).signum() == fa.signum() {
                            a = m;
                        } else {
                            b = m;
                        }
                    }
                    out.push(s.at(a));
                }
            }
        }
        out
    }

    #[test]
    fn boxes_agree_with_brute_force() {
        let cases = [
            (
                "box cut by a line",
                box2([0.1, 0.2], [0.5, 0.3], 0.0),
                plane2([0.3, 1.0], -0.25),
            ),
            (
                "turned box and a line",
                box2([-0.2, 0.1], [0.6, 0.25], 0.5),
                plane2([1.0, -0.2], 0.1),
            ),
            (
                "box and a circle",
                box2([0.0, 0.0], [0.5, 0.4], 0.2),
                ball2([0.6, 0.5], 0.45),
            ),
            (
                "two boxes",
                box2([0.0, 0.0], [0.5, 0.4], 0.0),
                box2([0.55, 0.35], [0.3, 0.2], 0.7),
            ),
        ];
        for (name, a, b) in cases {
            let (fa, fb) = (pieces(a), pieces(b));
            let meet = meet_by_search(&fa, &fb);
            assert!(!meet.is_empty(), "{name}: the sets cross");
            for delta in [0.02, 0.3] {
                let s = sigma_lower(a, b, delta).unwrap();
                let t = sigma_lower(b, a, delta).unwrap();
                let h = delta / 300.0;
                let exact = brute_pieces(&fa, &fb, &meet, delta, h);
                // Never above the truth (the brute force is at most h above it), and within
                // 1% of δ below it.
                for v in [s, t] {
                    assert!(v <= exact + h, "{name} at δ = {delta}: {v} > {exact}");
                    assert!(
                        v >= exact - delta / 100.0,
                        "{name} at δ = {delta}: {v} << {exact}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_box_and_a_perpendicular_line_give_delta_sin_45() {
        // A line crossing two parallel edges at right angles, far from the corners: two
        // right-angle contacts, σ = δ sin 45° as for two lines.
        let b = box2([0.0, 0.0], [1.0, 0.5], 0.0);
        for delta in [1e-3, 0.05] {
            let s = sigma_lower(b, plane2([1.0, 0.0], -0.2), delta).unwrap();
            let exact = delta * std::f64::consts::FRAC_1_SQRT_2;
            assert!(s <= exact && s >= exact - delta / 100.0, "{s} vs {exact}");
        }
    }

    #[test]
    fn boxes_touching_at_a_corner_or_along_an_edge_are_refused() {
        let b = box2([0.0, 0.0], [0.5, 0.5], 0.0);
        // Through a corner.
        assert!(sigma_lower(b, plane2([1.0, 1.0], -1.0), 0.1).is_none());
        // Along an edge.
        assert!(sigma_lower(b, plane2([0.0, 1.0], -0.5), 0.1).is_none());
        // A circle through a corner.
        assert!(sigma_lower(b, ball2([1.0, 1.0], 0.5f64.sqrt()), 0.1).is_none());
        // Two boxes sharing an edge's line.
        let c = box2([0.8, 0.2], [0.4, 0.3], 0.0);
        assert!(sigma_lower(b, c, 0.1).is_none());
        // A box in 3D has no certified σ (rule S2 samples it).
        let b3 = Form::Box {
            o: [-0.5; 3],
            a: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            s: 1.0,
        };
        let p3 = Form::Plane {
            n: [0.0, 1.0, 0.0],
            d: 0.1,
            s: 1.0,
        };
        assert!(sigma_lower(b3, p3, 0.1).is_none());
        assert_eq!(diameter(b3), Some(3f64.sqrt()));
    }

    #[test]
    fn a_box_apart_from_the_other_set_gives_min_delta_gap() {
        let b = box2([0.0, 0.0], [0.5, 0.5], 0.3);
        let s = sigma_lower(b, plane2([0.0, 1.0], -2.0), 0.1).unwrap();
        assert!(s <= 0.1 && s > 0.099, "{s}");
        // A point 0.2 from the nearest edge.
        let p = ball2([0.0, 0.7], 0.0);
        let b = box2([0.0, 0.0], [0.5, 0.5], 0.0);
        let s = sigma_lower(b, p, 1.0).unwrap();
        assert!(s <= 0.2 && s > 0.2 - 1e-9, "{s}");
    }
}
