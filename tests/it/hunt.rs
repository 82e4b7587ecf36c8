//! Hunting the facts with random *expressions*, not only trees of primitives: every
//! builtin and operator, scalars broadcast across vector lanes, swizzles, lane-mixing calls
//! (`normalize`, `cross`, `dot`), selects, params, library calls with warped arguments, and
//! constants that overflow f32.
//!
//! For each generated scene:
//! - every claimed Lipschitz bound is attacked by a search for the steepest pair of points
//!   (hill climbing on the slope `|v(a) - v(b)| / |a - b|` from random starts at random
//!   separations, as well as random pairs), with the params at both ends of their ranges
//!   and at their defaults;
//! - a node with a Lipschitz bound must evaluate to a finite value in f64;
//! - a node the analysis calls constant must be finite in f32 and lie in its range there;
//! - scenes where some node claims a proven precision are checked near the surface by the
//!   soundness suite's reference-distance check (`analysis::check`; the first 40 such
//!   scenes of each run, times `SDFC_HUNT_SCALE`, as it costs a fine grid per node).
//!
//! `claims_the_issue_found_false_are_refuted` runs the same hunt on the four classes of
//! false claims it was written to catch (before the fixes, rules L8b, L8c, L0b and folding
//! in f32, each of them failed here), and on what longer hunts by hand found since
//! (`SDFC_HUNT_SCALE=3 SDFC_HUNT_SEED=S cargo test --release --test it hunt`).

#![allow(clippy::needless_range_loop)]

use sdfc::analysis::{self, Status};
use sdfc::eval::nodes::{NodeEval, NodeEval32};
use sdfc::ir::{Aabb, NodeId, Ty};

use crate::analysis::Rng;
use crate::support::load_text;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum T {
    S,
    V2,
    V3,
}

impl T {
    fn name(self) -> &'static str {
        match self {
            T::S => "f32",
            T::V2 => "vec2",
            T::V3 => "vec3",
        }
    }
    fn width(self) -> usize {
        match self {
            T::S => 1,
            T::V2 => 2,
            T::V3 => 3,
        }
    }
}

/// A random expression generator for scenes of dimension `dim` with a param `k` in [0, 1].
struct Gen<'r> {
    rng: &'r mut Rng,
    dim: usize,
}

impl Gen<'_> {
    fn konst(&mut self) -> String {
        match self.rng.pick(12) {
            0 => "0.0".into(),
            _ => format!("{:.2}", self.rng.range(-2.0, 2.0)),
        }
    }

    fn pos(&mut self) -> String {
        format!("{:.2}", self.rng.range(0.2, 1.5))
    }

    fn vconst(&mut self, t: T) -> String {
        let parts: Vec<String> = (0..t.width()).map(|_| self.konst()).collect();
        format!("{}({})", t.name(), parts.join(", "))
    }

    fn point_as(&mut self, t: T) -> String {
        let lanes = ["x", "y", "z"];
        let pick = |g: &mut Self| lanes[g.rng.pick(g.dim)];
        match (t, self.dim) {
            (T::S, _) => format!("p.{}", pick(self)),
            (T::V2, 2) if self.rng.pick(2) == 0 => "p".into(),
            (T::V3, 3) if self.rng.pick(2) == 0 => "p".into(),
            _ => {
                let s: String = (0..t.width()).map(|_| pick(self)).collect();
                format!("p.{s}")
            }
        }
    }

    fn leaf(&mut self, t: T) -> String {
        match self.rng.pick(6) {
            0..=2 => self.point_as(t),
            3 => match t {
                T::S => "k".into(),
                _ => format!("{}(k)", t.name()),
            },
            _ => match t {
                T::S => self.konst(),
                _ => self.vconst(t),
            },
        }
    }

    fn other_vec(&mut self) -> T {
        if self.rng.pick(2) == 0 {
            T::V2
        } else {
            T::V3
        }
    }

    fn expr(&mut self, t: T, depth: usize) -> String {
        if depth == 0 || self.rng.pick(8) == 0 {
            return self.leaf(t);
        }
        let d = depth - 1;
        match t {
            T::S => self.scalar(d),
            _ => self.vector(t, d),
        }
    }

    fn scalar(&mut self, d: usize) -> String {
        let s = T::S;
        match self.rng.pick(34) {
            0 => format!("({} + {})", self.expr(s, d), self.expr(s, d)),
            1 => format!("({} - {})", self.expr(s, d), self.expr(s, d)),
            2 => format!("({} * {})", self.expr(s, d), self.expr(s, d)),
            3 => format!("({} / (abs({}) + 0.5))", self.expr(s, d), self.expr(s, d)),
            4 => format!("({} * {})", self.konst(), self.expr(s, d)),
            5 => {
                let f =
                    ["sin", "cos", "abs", "atan", "-", "floor", "fract", "sign"][self.rng.pick(8)];
                format!("{f}({})", self.expr(s, d))
            }
            6 => format!("exp(0.3 * {})", self.expr(s, d)),
            7 => format!("sqrt(abs({}) + 0.1)", self.expr(s, d)),
            8 => format!("sqrt({})", self.expr(s, d)),
            9 => {
                let f = ["min", "max"][self.rng.pick(2)];
                format!("{f}({}, {})", self.expr(s, d), self.expr(s, d))
            }
            10 => format!("clamp({}, -1.0, 1.0)", self.expr(s, d)),
            11 => format!(
                "clamp({}, {}, {})",
                self.expr(s, d),
                self.expr(s, d),
                self.expr(s, d)
            ),
            12 => format!("mix({}, {}, k)", self.expr(s, d), self.expr(s, d)),
            13 | 14 => {
                let v = self.other_vec();
                let lane = ["x", "y", "z"][self.rng.pick(v.width())];
                format!("{}.{lane}", self.expr(v, d))
            }
            15 => {
                let v = self.other_vec();
                format!("length({})", self.expr(v, d))
            }
            16 => {
                let v = self.other_vec();
                format!("dot({}, {})", self.expr(v, d), self.expr(v, d))
            }
            17 => {
                let v = self.other_vec();
                format!("distance({}, {})", self.expr(v, d), self.expr(v, d))
            }
            18 => format!(
                "select({} > {}, {}, {})",
                self.expr(s, d),
                self.expr(s, d),
                self.expr(s, d),
                self.expr(s, d)
            ),
            19 => {
                let f = ["atan2", "mod", "step", "pow"][self.rng.pick(4)];
                format!("{f}({}, {})", self.expr(s, d), self.expr(s, d))
            }
            20 => format!("smoothstep(0.0, 1.0, {})", self.expr(s, d)),
            21 | 22 => format!("sd_circle({}, {})", self.expr(T::V2, d), self.pos()),
            23 => format!(
                "sd_box({}, vec2({}, {}))",
                self.expr(T::V2, d),
                self.pos(),
                self.pos()
            ),
            24 => format!("sd_sphere({}, {})", self.expr(T::V3, d), self.pos()),
            25 => {
                let f = ["op_union", "op_intersect", "op_subtract"][self.rng.pick(3)];
                format!("{f}({}, {})", self.expr(s, d), self.expr(s, d))
            }
            26 => format!(
                "op_smooth_union({}, {}, {})",
                self.expr(s, d),
                self.expr(s, d),
                self.pos()
            ),
            // Constants that may not be finite in f32 over the param's range.
            27 => {
                let c = ["exp(k * 200.0)", "1.0 / k", "sqrt(k - 0.5)", "log(k)"][self.rng.pick(4)];
                format!("({} + {c})", self.expr(s, d))
            }
            // Folding happens in f32: these overflow there (and are refused), or not.
            28 => [
                "1e20 * 1e20",
                "1e19 * 1e19 * 1e-20",
                "(1e8 + 1.0) - 1e8",
                "3.4028235e38 * 0.5",
            ][self.rng.pick(4)]
            .into(),
            // Rule P6, with a radius that moves with the param.
            29 => format!(
                "sd_ellipsoid({}, vec3({}, {} + 0.4 * k, {}))",
                self.expr(T::V3, d),
                self.pos(),
                self.pos(),
                self.pos()
            ),
            // Rule M12: fields of disjoint coordinates (slabs, and cylinders over the others).
            30 => {
                let f = ["min", "max"][self.rng.pick(2)];
                let a = self.rng.pick(self.dim);
                let lanes = ["x", "y", "z"];
                let rest: String = (0..self.dim)
                    .filter(|&l| l != a)
                    .map(|l| lanes[l])
                    .collect();
                let slab = format!("(abs(p.{} - {}) - {})", lanes[a], self.konst(), self.pos());
                let other = if rest.len() == 1 {
                    format!("(abs(p.{rest} - {}) - {})", self.konst(), self.pos())
                } else {
                    format!(
                        "(length(p.{rest} - {}) - {})",
                        self.vconst(T::V2),
                        self.pos()
                    )
                };
                format!("{f}({slab}, {other})")
            }
            // Rule M13: a shape through a twist of a moved and turned point, by a rate
            // that moves with the param.
            31 if self.dim == 3 => {
                let turn = ["rotate_x", "rotate_z", "rotate_y"][self.rng.pick(3)];
                let w = format!("{turn}(p, {}) - {}", self.konst(), self.vconst(T::V3));
                let k = format!("{} + {} * k", self.konst(), self.konst());
                match self.rng.pick(3) {
                    0 => format!(
                        "sd_box(twist({w}, {k}), vec3({}, {}, {}))",
                        self.pos(),
                        self.pos(),
                        self.pos()
                    ),
                    1 => format!(
                        "sd_sphere(twist({w}, {k}) - {}, {})",
                        self.vconst(T::V3),
                        self.pos()
                    ),
                    _ => format!("sd_torus(twist({w}, {k}), vec2({}, 0.2))", self.pos()),
                }
            }
            // Rule M14: convex shapes (and a torus, which it leaves alone) through an
            // elongation of a moved and turned point, h in some lanes, moved by the param.
            32 => {
                let h = |g: &mut Self| match g.rng.pick(4) {
                    0 => "0.0".to_string(),
                    1 => "0.5 * k".to_string(),
                    _ => g.pos(),
                };
                if self.dim == 3 {
                    let w = format!("rotate_y(p, {}) - {}", self.konst(), self.vconst(T::V3));
                    let e = format!("elongate({w}, vec3({}, {}, {}))", h(self), h(self), h(self));
                    match self.rng.pick(3) {
                        0 => format!(
                            "sd_box({e}, vec3({}, {}, {}))",
                            self.pos(),
                            self.pos(),
                            self.pos()
                        ),
                        1 => format!("sd_capped_cylinder({e}, {}, {})", self.pos(), self.pos()),
                        _ => format!("sd_torus({e}, vec2({}, 0.2))", self.pos()),
                    }
                } else {
                    let w = format!("rotate(p, {}) - {}", self.konst(), self.vconst(T::V2));
                    let e = format!("elongate({w}, vec2({}, {}))", h(self), h(self));
                    match self.rng.pick(2) {
                        0 => format!("sd_hexagon({e}, {})", self.pos()),
                        _ => format!("sd_equilateral_triangle({e}, {})", self.pos()),
                    }
                }
            }
            _ => format!("(-{})", self.expr(s, d)),
        }
    }

    fn vector(&mut self, t: T, d: usize) -> String {
        let s = T::S;
        match self.rng.pick(26) {
            0 => format!("({} + {})", self.expr(t, d), self.expr(t, d)),
            1 => format!("({} - {})", self.expr(t, d), self.expr(t, d)),
            2 => format!("({} * {})", self.expr(t, d), self.expr(t, d)),
            // Broadcasts (rule L8b).
            3 | 4 => {
                let op = ["+", "-", "*"][self.rng.pick(3)];
                format!("({} {op} {})", self.expr(t, d), self.expr(s, d))
            }
            5 => format!("({} * {})", self.expr(s, d), self.expr(t, d)),
            6 => format!("({} / (abs({}) + 0.5))", self.expr(t, d), self.expr(s, d)),
            7 => format!(
                "({} / (abs({}) + {}(0.5)))",
                self.expr(s, d),
                self.expr(t, d),
                t.name()
            ),
            8 => {
                let f = ["min", "max"][self.rng.pick(2)];
                format!("{f}({}, {})", self.expr(t, d), self.expr(s, d))
            }
            9 => {
                let f = ["min", "max"][self.rng.pick(2)];
                format!("{f}({}, {})", self.expr(t, d), self.expr(t, d))
            }
            10 => format!(
                "clamp({}, {}, {})",
                self.expr(t, d),
                self.expr(s, d),
                self.expr(s, d)
            ),
            11 => format!("clamp({}, -1.0, 1.0)", self.expr(t, d)),
            12 => format!(
                "mix({}, {}, {})",
                self.expr(t, d),
                self.expr(t, d),
                self.expr(s, d)
            ),
            13 => format!("mix({}, {}, k)", self.expr(t, d), self.expr(t, d)),
            // Lane mixing (rule L8c).
            14 | 15 => format!("normalize({})", self.expr(t, d)),
            16 if t == T::V3 => format!("cross({}, {})", self.expr(t, d), self.expr(t, d)),
            17 => {
                let f = ["sin", "abs", "floor", "fract", "-", "cos"][self.rng.pick(6)];
                format!("{f}({})", self.expr(t, d))
            }
            18 => match t {
                T::V2 => format!("vec2({}, {})", self.expr(s, d), self.expr(s, d)),
                _ => format!("vec3({}, {})", self.expr(T::V2, d), self.expr(s, d)),
            },
            19 => match t {
                T::V2 => format!("{}.yx", self.expr(T::V3, d)),
                _ => format!("{}.xyx", self.expr(T::V2, d)),
            },
            20 => format!("{}({})", t.name(), self.expr(s, d)),
            21 if t == T::V2 => format!("rotate({}, {})", self.expr(t, d), self.expr(s, d)),
            21 => format!("rotate_y({}, {})", self.expr(t, d), self.expr(s, d)),
            22 => format!(
                "select({} > {}, {}, {})",
                self.expr(s, d),
                self.expr(s, d),
                self.expr(t, d),
                self.expr(t, d)
            ),
            23 => format!("translate({}, {})", self.expr(t, d), self.vconst(t)),
            _ => self.leaf(t),
        }
    }
}

pub fn scene_text(dim: usize, body: &str) -> String {
    format!(
        "bounds box(vec{dim}(-2.0), vec{dim}(2.0));\nparam k: f32 = 0.5 in [0.0, 1.0];\n\
         scene(p: vec{dim}) -> f32 {{ return {body}; }}\n"
    )
}

/// A claimed bound that a pair of points refutes.
#[derive(Debug)]
pub struct Refuted {
    pub what: String,
}

fn norm(v: &glam::DVec4, w: usize) -> f64 {
    v.to_array()[..w].iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dist(x: &[f64], y: &[f64]) -> f64 {
    x.iter()
        .zip(y)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The f64 rounding a difference of values may carry: relative to the value itself, and to
/// the largest intermediate of the evaluation (`(f + 1e8) - 1e8` cancels to within an ulp
/// of 1e8, not of f), which no claim about the real-valued field can be blamed for.
fn rounding(mag: f64, vx: &[glam::DVec4], vy: &[glam::DVec4]) -> f64 {
    let big = vx
        .iter()
        .chain(vy)
        .flat_map(|v| v.to_array())
        .filter(|c| c.is_finite())
        .fold(0.0f64, |m, c| m.max(c.abs()));
    1e-9 * (1.0 + mag) + 1e-13 * big
}

/// What the hunt of one scene looked at.
#[derive(Default, Debug)]
pub struct Hunted {
    pub claims: usize,
    pub climbs: usize,
    pub evaluations: usize,
    pub precision_checked: bool,
}

/// Hunts every claim of the analysis of `src`; the first refuted claim, if any.
pub fn hunt(name: &str, src: &str, seed: u64, precision: bool) -> Result<Hunted, Refuted> {
    hunt_with(name, src, seed, precision, &analysis::Options::default())
}

/// [`hunt`] with the given analysis options (the prover's claims, with `prove` set).
pub fn hunt_with(
    name: &str,
    src: &str,
    seed: u64,
    precision: bool,
    opts: &analysis::Options,
) -> Result<Hunted, Refuted> {
    let scene = load_text(name, src).unwrap_or_else(|e| panic!("{name}: {e}"));
    let a = analysis::analyze(&scene, opts);
    let dom: Aabb = scene.bounds.expect("hunted scenes have bounds");
    let dim = scene.dim;
    let g = &scene.field.graph;
    let mut rng = Rng::new(seed);
    let mut out = Hunted::default();
    let diag = (0..dim)
        .map(|k| (dom.max[k] - dom.min[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let clamp = |x: Vec<f64>| -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(k, c)| c.clamp(dom.min[k], dom.max[k]))
            .collect()
    };
    let random_point = |rng: &mut Rng| -> Vec<f64> {
        (0..dim)
            .map(|k| rng.range(dom.min[k], dom.max[k]))
            .collect()
    };
    let claimed: Vec<(NodeId, f64, usize)> = g
        .nodes()
        .filter(|(_, n)| n.ty != Ty::Bool)
        .filter_map(|(id, n)| a.node(id).lipschitz().map(|l| (id, l, n.ty.width())))
        .collect();
    out.claims = claimed.len();
    let describe = |id: NodeId| {
        let f = a.node(id);
        format!(
            "{:?} (rule {})",
            g.node(id).op,
            sdfc::analysis::rule_text(f.lipschitz_rule)
        )
    };

    // Params at their defaults and at both ends of their declared ranges.
    let settings: Vec<Vec<[f64; 4]>> = {
        let ends = |pick: usize| -> Vec<[f64; 4]> {
            scene
                .params
                .iter()
                .map(|p| match (pick, p.range) {
                    (1, Some((lo, _))) => [lo; 4],
                    (2, Some((_, hi))) => [hi; 4],
                    _ => p.default,
                })
                .collect()
        };
        (0..3).map(ends).collect()
    };

    for values in &settings {
        let mut ev = NodeEval::new(&scene);
        let mut ev32 = NodeEval32::new(&scene);
        for (i, v) in values.iter().enumerate() {
            ev.set_param(i, *v);
            ev32.set_param(i, *v);
        }
        let nodes = |x: &[f64]| ev.field_nodes(x);
        // Constants: finite in f32 and inside their ranges there; values with a bound:
        // finite in f64.
        for _ in 0..20 {
            let x = random_point(&mut rng);
            let x32: Vec<f32> = x.iter().map(|&c| c as f32).collect();
            let v = nodes(&x);
            let v32 = ev32.field_nodes(&x32);
            let big32 = v32
                .iter()
                .flat_map(|v| v.to_array())
                .filter(|c| c.is_finite())
                .fold(0.0f64, |m, c| m.max(c.abs() as f64));
            for (id, node) in g.nodes() {
                let f = a.node(id);
                if node.ty == Ty::Bool {
                    continue;
                }
                let w = node.ty.width();
                let lanes = v[id.index()].to_array();
                if f.lipschitz().is_some() && lanes[..w].iter().any(|c| !c.is_finite()) {
                    return Err(Refuted {
                        what: format!(
                            "{} claims L = {:?} but is {:?} at {x:?}",
                            describe(id),
                            f.lipschitz(),
                            &lanes[..w]
                        ),
                    });
                }
                if f.is_constant() {
                    let l32 = v32[id.index()].to_array();
                    for k in 0..w {
                        let c = l32[k] as f64;
                        let r = f.range[k];
                        // f32 rounding, relative to the value and to the evaluation's
                        // largest intermediate (`(k + 1e8) - 1e8` is 0 in f32): the facts
                        // are about exact arithmetic on the f32 constants.
                        let s = 1e-5 * (1.0 + c.abs()) + 4.0 * f32::EPSILON as f64 * big32;
                        if !c.is_finite() || c < r.lo() - s || c > r.hi() + s {
                            return Err(Refuted {
                                what: format!(
                                    "{:?} is constant in the point with range {r}, but is {c} in f32",
                                    node.op
                                ),
                            });
                        }
                    }
                }
            }
        }
        // Random pairs over all claimed nodes, then steepest-pair climbs on a few of them.
        let check_pair = |x: &[f64], y: &[f64], vx: &[glam::DVec4], vy: &[glam::DVec4]| {
            let dxy = dist(x, y);
            for &(id, l, w) in &claimed {
                let d = norm(&(vx[id.index()] - vy[id.index()]), w);
                let mag = norm(&vx[id.index()], w).max(norm(&vy[id.index()], w));
                if d > l * dxy + rounding(mag, vx, vy) {
                    return Err(Refuted {
                        what: format!(
                            "{} claims L = {l} but |Δv| = {d} over |Δx| = {dxy} (slope {}) at {x:?} / {y:?}",
                            describe(id),
                            d / dxy
                        ),
                    });
                }
            }
            Ok(())
        };
        for i in 0..60 {
            let x = random_point(&mut rng);
            let y = if i % 2 == 0 {
                random_point(&mut rng)
            } else {
                let h = diag * 10f64.powf(-rng.range(0.5, 4.0));
                clamp(x.iter().map(|c| c + rng.range(-h, h)).collect())
            };
            if dist(&x, &y) < 1e-9 {
                continue;
            }
            check_pair(&x, &y, &nodes(&x), &nodes(&y))?;
            out.evaluations += 2;
        }
        // The result first, then up to three other claimed nodes.
        let mut targets: Vec<(NodeId, f64, usize)> = claimed
            .iter()
            .copied()
            .filter(|(id, _, _)| *id == scene.field.result)
            .collect();
        let others: Vec<_> = claimed
            .iter()
            .copied()
            .filter(|(id, l, _)| *id != scene.field.result && *l > 0.0)
            .collect();
        for _ in 0..3.min(others.len()) {
            targets.push(others[rng.pick(others.len())]);
        }
        for (id, l, w) in targets {
            out.climbs += 1;
            let slope = |x: &[f64], y: &[f64]| -> (f64, f64) {
                let (vx, vy) = (nodes(x), nodes(y));
                let d = norm(&(vx[id.index()] - vy[id.index()]), w);
                let mag = norm(&vx[id.index()], w).max(norm(&vy[id.index()], w));
                let dxy = dist(x, y);
                (d / dxy, (d - rounding(mag, &vx, &vy)) / dxy)
            };
            for _start in 0..6 {
                let mut x = random_point(&mut rng);
                let mut step = diag * 10f64.powf(-rng.range(0.5, 3.5));
                let mut y = clamp(x.iter().map(|c| c + rng.range(-step, step)).collect());
                if dist(&x, &y) < 1e-9 * diag {
                    continue;
                }
                let (mut best, _) = slope(&x, &y);
                for _it in 0..40 {
                    let nx = clamp(x.iter().map(|c| c + rng.range(-step, step)).collect());
                    let ny = clamp(y.iter().map(|c| c + rng.range(-step, step)).collect());
                    out.evaluations += 2;
                    if dist(&nx, &ny) < 1e-7 * diag {
                        step *= 0.7;
                        continue;
                    }
                    let (s, strict) = slope(&nx, &ny);
                    if strict > l {
                        return Err(Refuted {
                            what: format!(
                                "{} claims L = {l} but the steepest-pair search found slope {s} at {nx:?} / {ny:?} (params {values:?})",
                                describe(id)
                            ),
                        });
                    }
                    if s > best {
                        best = s;
                        x = nx;
                        y = ny;
                    } else {
                        step *= 0.85;
                    }
                }
            }
        }
    }

    // Proven precision: against the reference distance near the surface.
    let proven = g.nodes().any(|(id, n)| {
        n.ty == Ty::F32
            && a.node(id)
                .precision()
                .is_some_and(|p| p.status == Status::Proven)
    });
    if proven && precision {
        let checked = std::panic::catch_unwind(|| {
            // The params at their defaults and at both ends of their ranges.
            for values in &settings {
                crate::analysis::check_with(name, src, opts, values);
            }
        });
        if let Err(e) = checked {
            let what = e
                .downcast_ref::<String>()
                .cloned()
                .unwrap_or_else(|| "the reference-distance check failed".into());
            return Err(Refuted { what });
        }
        out.precision_checked = true;
    }
    Ok(out)
}

/// Generates `count` random scenes of dimension `dim` that load, and hunts each.
/// `SDFC_HUNT_SCALE=N` hunts N times as many scenes and `SDFC_HUNT_SEED=S` varies the seed,
/// for a longer hunt by hand (`cargo test --release --test it hunt`).
fn hunt_random(dim: usize, count: usize, seed: u64) {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let scale = env("SDFC_HUNT_SCALE").unwrap_or(1).max(1) as usize;
    let count = count * scale;
    let seed = seed
        ^ env("SDFC_HUNT_SEED")
            .unwrap_or(0)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut rng = Rng::new(seed);
    let (mut loaded, mut refused, mut claims, mut climbs, mut evals, mut precise) =
        (0, 0, 0, 0, 0, 0);
    let mut mirrors = 0;
    let mut tries = 0;
    while loaded < count {
        tries += 1;
        assert!(tries < count * 4, "too many generated scenes fail to load");
        let body = Gen { rng: &mut rng, dim }.expr(T::S, 4);
        let src = scene_text(dim, &body);
        let name = format!("hunt{dim}d_{tries}.sdf");
        if load_text(&name, &src).is_err() {
            // Constants that overflow f32 are refused by the checker (E0406).
            refused += 1;
            continue;
        }
        loaded += 1;
        mirrors += check_mirrors(&name, &src, &mut rng);
        // The reference-distance check costs a fine grid per node: the first 40 scenes that
        // claim a precision get it, every scene gets the Lipschitz hunt.
        match hunt(&name, &src, seed ^ tries as u64, precise < 40 * scale) {
            Ok(h) => {
                claims += h.claims;
                climbs += h.climbs;
                evals += h.evaluations;
                precise += h.precision_checked as usize;
            }
            Err(r) => panic!("{name}: {}\nscene:\n{src}", r.what),
        }
    }
    eprintln!(
        "hunt {dim}D: {loaded} scenes ({refused} refused), {claims} Lipschitz claims, {climbs} steepest-pair climbs, {evals} evaluations, {precise} precision checks, {mirrors} mirror symmetries sampled"
    );
    assert!(
        mirrors > 0,
        "the generator must produce scenes even in a coordinate"
    );
    assert!(claims > count, "the generator must produce claims to hunt");
    assert!(climbs > count / 2);
}

/// Rule D13's hypothesis on a scene: for each coordinate the scene is said to be even in,
/// `f(.., -x_k, ..) = f(.., x_k, ..)` at sampled points of its bounds, at random param
/// values of their ranges (up to rounding, NaN matching NaN). The number of axes sampled.
pub fn check_mirrors(name: &str, src: &str, rng: &mut Rng) -> usize {
    let mut scene = load_text(name, src).unwrap_or_else(|e| panic!("{name}: {e}"));
    let even = sdfc::analysis::mirror::even_axes(&scene);
    let dim = scene.dim;
    let dom = scene.bounds.expect("hunted scenes have bounds");
    let mut sampled = 0;
    for k in (0..dim).filter(|&k| even & (1 << k) != 0) {
        sampled += 1;
        for _ in 0..4 {
            for p in scene.params.iter_mut() {
                if let Some((lo, hi)) = p.range {
                    p.default[0] = rng.range(lo, hi);
                }
            }
            let ev = NodeEval::new(&scene);
            let f = |x: &[f64]| ev.field_nodes(x)[scene.field.result.index()].x;
            for _ in 0..32 {
                let a: Vec<f64> = (0..dim)
                    .map(|j| rng.range(dom.min[j], dom.max[j]))
                    .collect();
                let mut b = a.clone();
                b[k] = -b[k];
                let (fa, fb) = (f(&a), f(&b));
                let same = (fa.is_nan() && fb.is_nan())
                    || fa == fb
                    || (fa - fb).abs() <= 1e-9 * (1.0 + fa.abs().max(fb.abs()));
                assert!(
                    same,
                    "{name}: said to be even in coordinate {k}, but f({a:?}) = {fa} and f({b:?}) = {fb}\nscene:\n{src}"
                );
            }
        }
    }
    sampled
}

#[test]
fn random_2d_expressions_claim_nothing_false() {
    hunt_random(2, 400, 0x2d_5eed);
}

#[test]
fn random_3d_expressions_claim_nothing_false() {
    hunt_random(3, 250, 0x3d_5eed);
}

/// The review's examples of each class of false claim, hunted the same way.
#[test]
fn claims_the_issue_found_false_are_refuted() {
    let cases = [
        // Lane-mixing builtins (rule L8c).
        (
            2,
            "sd_box(rotate(p, 3.0 * normalize(vec2(1.0, p.y)).x), vec2(1.0, 0.25))",
        ),
        (
            2,
            "select(normalize(vec2(1.0, p.y)).x > 0.8, p.x, p.x + 0.63)",
        ),
        (3, "p.x + cross(vec3(1.0, 0.0, 0.0), vec3(0.0, 0.0, p.z)).y"),
        // Broadcast scalars (rule L8b).
        (3, "length(p + p.x)"),
        (3, "sd_sphere(p + 0.3 * sin(4.0 * p.x), 1.0)"),
        (2, "length(min(vec2(0.5, -0.5), p.x))"),
        (2, "length(p.x / vec2(1.0, 2.0))"),
        // Constants that are not finite in f32 (rule L0b).
        (2, "sd_box(rotate(p, exp(k * 200.0)), vec2(1.0, 0.25))"),
        (2, "sd_circle(p, 1.0) + sqrt(k - 0.5)"),
        // Found by longer hunts: a sqrt of a negative value that the point cancels out of,
        // and a length whose squares overflow f32 though the length itself would not.
        (3, "sqrt(1.86 * sd_sphere(p.xyz - p, 1.45))"),
        (2, "sd_circle(3.4028235e38 * 0.5 * vec2(k), 1.12)"),
        // A smooth union with an operand that is NaN over part of the domain: it had the
        // other operand's boxes.
        (
            2,
            "op_smooth_union(-sd_box(p, vec2(0.98, 0.99)), sqrt(select(p.y > -0.97, p.x, 1.55)), 0.36)",
        ),
        // |dot(c, p)| never changes sign: its precision is checked by pairs, not the grid.
        (2, "abs(dot(vec2(-1.02, -0.64), p))"),
        // Found by a longer hunt: with k at 0, `sqrt(k - 0.5)` is a constant NaN, whose
        // facts did not say it may be NaN, so `min(NaN, c)`'s range was c's, and the clamp
        // that NaN upper bound passes over was claimed below it.
        (
            2,
            "clamp(smoothstep(0.0, 1.0, sin(clamp(0.64, -1.0, 1.0))), 1e19 * 1e19 * 1e-20, op_union(((p.x - k) + sqrt(k - 0.5)), length(vec3(-0.68, -0.89, 0.23))))",
        ),
        (
            3,
            "clamp(min(max(select(k > p.y, p.z, k), (-p.y)), (0.0 * (0.29 + sqrt(k - 0.5)))), (p.z - dot((p.zz * vec2(0.96, -0.73)), p.xx)), sqrt(((0.74 * p.x) / (abs(length(vec2(k))) + 0.5))))",
        ),
    ];
    let mut refuted = Vec::new();
    for (i, (dim, body)) in cases.iter().enumerate() {
        let src = scene_text(*dim, body);
        let name = format!("case{i}.sdf");
        if let Err(r) = hunt(&name, &src, 7 + i as u64, true) {
            refuted.push(format!("{name} `{body}`: {}", r.what));
        }
    }
    assert!(
        refuted.is_empty(),
        "{} of {} claims refuted:\n{}",
        refuted.len(),
        cases.len(),
        refuted.join("\n")
    );
}

/// The region evaluator attacked with the same random expressions over every builtin:
/// each generated scene's interval over random boxes (f64 and f32, params over their
/// ranges) must hold every value the tape returns there, and the tape simplified for the
/// box must give the same bits.
#[test]
fn random_expressions_stay_inside_their_region_intervals() {
    use sdfc::eval::Tape;
    let mut rng = Rng::new(0x1e7_5eed);
    let (mut loaded, mut tries, mut decided) = (0, 0, 0);
    let mut failures = Vec::new();
    while loaded < 120 {
        tries += 1;
        assert!(tries < 1000, "too many generated scenes fail to load");
        let dim = 2 + (tries % 2);
        let body = Gen { rng: &mut rng, dim }.expr(T::S, 4);
        let src = scene_text(dim, &body);
        let name = format!("region{dim}d_{tries}.sdf");
        let Ok(scene) = load_text(&name, &src) else {
            continue;
        };
        loaded += 1;
        let tape = Tape::new(&scene);
        for ranges in [false, true] {
            let (f, d, ..) =
                crate::region::check_scene(&name, &scene, tape.program64(), ranges, tries as u64);
            failures.extend(f.into_iter().map(|e| format!("{e}\nscene:\n{src}")));
            decided += d;
            let (f, d, ..) =
                crate::region::check_scene(&name, &scene, tape.program32(), ranges, tries as u64);
            failures.extend(f.into_iter().map(|e| format!("{e}\nscene:\n{src}")));
            decided += d;
        }
    }
    assert!(
        failures.is_empty(),
        "{}",
        failures[..failures.len().min(5)].join("\n")
    );
    assert!(decided > 100, "only {decided} choices decided");
}

/// The prover (rules D0-D13) attacked with the same random expressions: every claim it
/// adds to a scene's facts is hunted by pairs and steepest-pair climbs (Lipschitz) and
/// checked against the reference distance with the params at their defaults and at both
/// ends of their ranges (precision).
#[test]
fn random_expressions_proven_by_subdivision_claim_nothing_false() {
    use sdfc::analysis::prove::Budget;
    let opts = analysis::Options {
        prove: Some(Budget {
            evals: 4_000,
            max_depth: 22,
            work: 1_000_000,
        }),
        ..analysis::Options::default()
    };
    let mut rng = Rng::new(0xd1_5eed);
    let (mut loaded, mut tries, mut proofs, mut proven) = (0, 0, 0, 0);
    while loaded < 60 {
        tries += 1;
        assert!(tries < 600, "too many generated scenes fail to load");
        let dim = if tries % 3 == 0 { 3 } else { 2 };
        let body = Gen { rng: &mut rng, dim }.expr(T::S, 3);
        let src = scene_text(dim, &body);
        let name = format!("prove{dim}d_{tries}.sdf");
        let Ok(scene) = load_text(&name, &src) else {
            continue;
        };
        loaded += 1;
        let a = analysis::analyze(&scene, &opts);
        if let Some(p) = &a.proof {
            proofs += 1;
            proven += [p.lipschitz, p.outside, p.inside]
                .iter()
                .filter(|c| c.value().is_some())
                .count();
        }
        if let Err(r) = hunt_with(&name, &src, 0xd1 ^ tries as u64, true, &opts) {
            panic!("{name}: {}\nscene:\n{src}", r.what);
        }
    }
    eprintln!("prover hunt: {loaded} scenes, {proofs} proofs, {proven} proven claims");
    assert!(proofs > 20, "only {proofs} proofs ran");
    assert!(
        proven > 10,
        "only {proven} claims proven: the hunt must have claims to hunt"
    );
}

/// Rules D8 (symmetry about the y axis) and D9 (outside a union) attacked: random scenes of
/// shapes around the y axis, turned about it by a ranged param, shifted along it, some
/// resting on one another (a ball on a plane: a tangent contact), combined by unions,
/// subtractions and blends. Every claim the prover adds is hunted by steepest-pair climbs
/// and checked against the 3D reference distance with the param at both ends of its range.
#[test]
fn random_scenes_symmetric_about_the_y_axis_claim_nothing_false() {
    use sdfc::analysis::prove::Budget;
    let opts = analysis::Options {
        prove: Some(Budget {
            evals: 20_000,
            max_depth: 30,
            work: 4_000_000,
        }),
        ..analysis::Options::default()
    };
    let mut rng = Rng::new(0xa710_5eed);
    let num = |rng: &mut Rng, lo: f64, hi: f64| format!("{:.3}", rng.range(lo, hi));
    let (mut sliced, mut proven) = (0, 0);
    for n in 0..8 {
        let mut parts: Vec<String> = Vec::new();
        for _ in 0..2 + rng.pick(2) {
            // The point, or turned about y by the param; shifted by a constant or the param.
            let pt = if rng.pick(3) == 0 { "q" } else { "p" };
            let c = num(&mut rng, -0.8, 0.8);
            let shifted = if rng.pick(3) == 0 {
                format!("{pt} - vec3(0.0, {c} + t, 0.0)")
            } else {
                format!("{pt} - vec3(0.0, {c}, 0.0)")
            };
            parts.push(match rng.pick(5) {
                0 => format!("sd_sphere({shifted}, {})", num(&mut rng, 0.2, 0.8)),
                1 => format!(
                    "sd_torus({shifted}, vec2({}, {}))",
                    num(&mut rng, 0.5, 1.0),
                    num(&mut rng, 0.1, 0.3)
                ),
                2 => format!(
                    "sd_capped_cylinder({shifted}, {}, {})",
                    num(&mut rng, 0.1, 0.6),
                    num(&mut rng, 0.2, 0.9)
                ),
                3 => format!(
                    "sd_box(revolve({shifted}, {}), vec2({}, {}))",
                    num(&mut rng, 0.0, 1.0),
                    num(&mut rng, 0.1, 0.4),
                    num(&mut rng, 0.1, 0.4)
                ),
                _ => {
                    // A ball sunk 0.005 into a ground plane: nearly a tangent contact, where
                    // the two gradients nearly oppose. (At an exact contact the 3D reference
                    // misses the plane beside the contact point: see the closing note of stop 25.)
                    let r: f64 = rng.range(0.3, 0.7);
                    let y: f64 = rng.range(-0.5, 0.5);
                    format!(
                        "min(sd_sphere({pt} - vec3(0.0, {y:.3}, 0.0), {r:.3}), sd_plane({pt}, vec3(0.0, 1.0, 0.0), {:.3}))",
                        r - y - 0.005
                    )
                }
            });
        }
        let mut body = parts[0].clone();
        for part in &parts[1..] {
            body = match rng.pick(4) {
                0 | 1 => format!("min({body}, {part})"),
                2 => format!(
                    "op_smooth_union({body}, {part}, {})",
                    num(&mut rng, 0.05, 0.3)
                ),
                _ => format!("op_subtract({body}, {part})"),
            };
        }
        let src = format!(
            "param t: f32 = 0.0 in [-0.2, 0.2];\nbounds box(vec3(-1.5), vec3(1.5));\nscene(p: vec3) -> f32 {{\n    let q = rotate_y(p, 3.0 * t);\n    return {body};\n}}\n"
        );
        let name = format!("axial_{n}.sdf");
        let scene = load_text(&name, &src).unwrap_or_else(|e| panic!("{name}: {e}\n{src}"));
        assert!(
            analysis::axial::is_axisymmetric(&scene),
            "{name}: not recognised\n{src}"
        );
        let a = analysis::analyze(&scene, &opts);
        if let Some(p) = &a.proof {
            sliced += usize::from(p.slice.is_some());
            proven += [p.outside, p.inside]
                .iter()
                .filter(|c| c.value().is_some())
                .count();
        }
        if let Err(r) = hunt_with(&name, &src, 0xa7 ^ n as u64, true, &opts) {
            panic!("{name}: {}\nscene:\n{src}", r.what);
        }
    }
    eprintln!("axial hunt: 8 scenes, {sliced} proofs on the half-plane, {proven} sides proven");
    // Every proof ran on the half-plane. (At this budget the random scenes' proofs mostly
    // run out before deciding a side, so the claims hunted are the rules' and whichever the
    // prover decides; `prove::symmetry_about_the_y_axis_is_recognised_and_nothing_else`
    // checks a decided D8 proof against the reference.)
    assert_eq!(
        sliced, 8,
        "only {sliced} proofs used rule D8 ({proven} sides proven)"
    );
}

/// Rule D11 (a field that repeats, proven on one cell) attacked: random 2D scenes of shapes
/// in every cell of `rep(p, c)`, centred (the field continuous on the cell faces) or off the
/// middle (it jumps there), fitting their cell or reaching across its faces, joined by
/// unions, smooth unions and subtractions, the cell's sides drawn at random. Every proof
/// must run on the cell, and every claim is hunted by steepest-pair climbs and checked
/// against the reference distance over the whole bounds.
#[test]
fn random_repeated_scenes_claim_nothing_false() {
    use sdfc::analysis::prove::{Budget, Claim};
    let opts = analysis::Options {
        prove: Some(Budget {
            evals: 20_000,
            max_depth: 28,
            work: 4_000_000,
        }),
        ..analysis::Options::default()
    };
    let mut rng = Rng::new(0xce11_5eed);
    let num = |rng: &mut Rng, lo: f64, hi: f64| format!("{:.3}", rng.range(lo, hi));
    let (mut asked, mut on_cell, mut proven) = (0, 0, 0);
    for n in 0..10 {
        let (cx, cy) = (num(&mut rng, 0.8, 1.6), num(&mut rng, 0.8, 1.6));
        let mut parts: Vec<String> = Vec::new();
        for _ in 0..2 {
            // Centred mostly; off the middle now and then (a field that jumps on the faces).
            let at = if rng.pick(4) == 0 {
                format!("q - vec2({}, 0.0)", num(&mut rng, 0.1, 0.3))
            } else {
                "q".to_string()
            };
            parts.push(match rng.pick(3) {
                0 => format!("sd_circle({at}, {})", num(&mut rng, 0.15, 0.7)),
                1 => format!(
                    "sd_box({at}, vec2({}, {}))",
                    num(&mut rng, 0.1, 0.9),
                    num(&mut rng, 0.05, 0.4)
                ),
                _ => format!("sd_hexagon({at}, {})", num(&mut rng, 0.1, 0.4)),
            });
        }
        let body = match rng.pick(3) {
            0 => format!("min({}, {})", parts[0], parts[1]),
            1 => format!(
                "op_smooth_union({}, {}, {})",
                parts[0],
                parts[1],
                num(&mut rng, 0.05, 0.3)
            ),
            _ => format!("op_subtract({}, {})", parts[0], parts[1]),
        };
        let src = format!(
            "bounds box(vec2(-2.5), vec2(2.5));\nscene(p: vec2) -> f32 {{\n    let q = rep(p, vec2({cx}, {cy}));\n    return {body};\n}}\n"
        );
        let name = format!("repeated_{n}.sdf");
        let scene = load_text(&name, &src).unwrap_or_else(|e| panic!("{name}: {e}\n{src}"));
        let a = analysis::analyze(&scene, &opts);
        if let Some(p) = a
            .proof
            .as_ref()
            .filter(|p| p.outside != Claim::NotAsked || p.inside != Claim::NotAsked)
        {
            asked += 1;
            on_cell += usize::from(p.cell.is_some());
            proven += [p.outside, p.inside]
                .iter()
                .filter(|c| c.value().is_some())
                .count();
        }
        if let Err(r) = hunt_with(&name, &src, 0xce ^ n as u64, true, &opts) {
            panic!("{name}: {}\nscene:\n{src}", r.what);
        }
    }
    eprintln!("repeated hunt: 10 scenes, {asked} precision proofs, {on_cell} on the cell, {proven} sides proven");
    assert_eq!(on_cell, asked, "a precision proof did not use rule D11");
    assert!(
        asked >= 5 && proven >= 3,
        "{asked} proofs, {proven} sides proven: too little to hunt"
    );
}
