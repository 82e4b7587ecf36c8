//! The set-contact smoothness σ(δ) of the paper (its equation for σ_{F,G}), certified from
//! below for zero sets known in closed form (rule S3): circles, spheres, points, lines and
//! planes, in any pairing.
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
    Sphere { c: [f64; 3], r: f64 },
    Plane { n: [f64; 3], d: f64 },
}

pub(crate) fn zero_geom(f: Form) -> ZeroGeom {
    match f {
        Form::Ball { c, r, .. } if r > 0.0 => ZeroGeom::Sphere { c, r },
        Form::Ball { c, r: 0.0, .. } => ZeroGeom::Point(c),
        Form::Ball { .. } => ZeroGeom::Empty,
        Form::Plane { n, d, .. } => ZeroGeom::Plane { n, d },
    }
}

/// The diameter of a zero set known in closed form (`None`: unbounded).
pub(crate) fn diameter(f: Form) -> Option<f64> {
    match zero_geom(f) {
        ZeroGeom::Empty | ZeroGeom::Point(_) => Some(0.0),
        ZeroGeom::Sphere { r, .. } => Some(2.0 * r),
        ZeroGeom::Plane { .. } => None,
    }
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
                Empty => return None,
            };
            let scale = 1.0 + norm3(c);
            return (d > TANGENT_TOL * scale).then(|| delta.min(d * (1.0 - 1e-12)));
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
}
