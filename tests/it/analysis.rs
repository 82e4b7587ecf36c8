//! Soundness of the analysis by sampling: every claim the facts make is checked at sampled
//! points against the f64 interpreter and a brute-force reference distance.
//!
//! - Lipschitz: for every node with a bound L, 300 random pairs across the domain and 300
//!   pairs at most 1% of the domain's diagonal apart satisfy `|v(x) - v(y)| <= L |x - y|`
//!   plus float slack `1e-9 (1 + |v|)` (vectors: Euclidean norm).
//! - Ranges: every sampled lane value lies in the node's range (same slack).
//! - Boxes: sampled points with `v <= 0` lie in `inside`, with `v >= 0` in `outside`;
//!   reference zero points lie in `surface` (slack: the reference's resolution h).
//! - Precision and closer factor, for proven claims: against the reference distance d
//!   (`analysis::reference` over the domain grown by a quarter of its width on each side,
//!   2D: 192 cells per axis, 3D: 36; h = cell diagonal + bisection tolerance) at 600
//!   sampled points within the margin of the reference, `|v| <= L (d + h)` and `|v| >= q (d - h)` in the
//!   claim's region. Nodes whose zero set the grid cannot see (no sign change, or a range
//!   on one side of 0) are skipped for this check and counted.
//!
//! A failure here means a rule claims too much: fix or weaken the rule, never the slack.

#![allow(clippy::needless_range_loop)]

use sdfc::analysis::reference::ZeroSet;
use sdfc::analysis::{self, Facts, Region, Rule, Status};
use sdfc::eval::nodes::NodeEval;
use sdfc::ir::{Aabb, Ty};

use crate::support::load_text;

/// A fixed-seed generator (xorshift64*), so failures reproduce.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    pub fn pick(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn slack(v: f64) -> f64 {
    1e-9 * (1.0 + v.abs())
}

fn in_box(b: &Aabb, p: &[f64], dim: usize, pad: f64) -> bool {
    (0..dim).all(|k| p[k] >= b.min[k] - pad && p[k] <= b.max[k] + pad)
}

/// What one scene's check looked at.
#[derive(Default, Debug)]
pub struct Tally {
    pub pairs: usize,
    pub lipschitz_nodes: usize,
    pub precision_nodes: usize,
    pub invisible: usize,
    pub distance_points: usize,
}

/// Checks every claim of the analysis of `src`; panics with the first violation.
pub fn check(name: &str, src: &str) -> Tally {
    check_with(name, src, &analysis::Options::default(), &[])
}

/// [`check`] with the given analysis options, the params at `values` (their defaults where
/// it is empty or short).
pub fn check_with(name: &str, src: &str, opts: &analysis::Options, values: &[[f64; 4]]) -> Tally {
    let scene = load_text(name, src).unwrap_or_else(|e| panic!("{name}: {e}"));
    let a = analysis::analyze(&scene, opts);
    let dom = scene.bounds.expect("test scenes have bounds");
    let dim = scene.dim;
    let mut ev = NodeEval::new(&scene);
    for (i, v) in values.iter().enumerate() {
        ev.set_param(i, *v);
    }
    let ev = ev;
    let g = &scene.field.graph;
    let mut rng = Rng::new(0x5d_f0c0 ^ name.len() as u64);
    let mut tally = Tally::default();
    let diag: f64 = (0..dim)
        .map(|k| (dom.max[k] - dom.min[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let point = |rng: &mut Rng| -> Vec<f64> {
        (0..dim)
            .map(|k| rng.range(dom.min[k], dom.max[k]))
            .collect()
    };
    let width = |f: &Facts| f.ty.width();
    let norm_diff = |x: &glam::DVec4, y: &glam::DVec4, w: usize| -> f64 {
        let d = *x - *y;
        let a = d.to_array();
        a[..w].iter().map(|v| v * v).sum::<f64>().sqrt()
    };
    // Pairs: far and near.
    let mut samples: Vec<(Vec<f64>, Vec<glam::DVec4>)> = Vec::new();
    for i in 0..600 {
        let x = point(&mut rng);
        let y: Vec<f64> = if i < 300 {
            point(&mut rng)
        } else {
            // Near pairs stay in the domain: ranges and bounds hold over it.
            x.iter()
                .enumerate()
                .map(|(k, c)| (c + rng.range(-0.006, 0.006) * diag).clamp(dom.min[k], dom.max[k]))
                .collect()
        };
        let vx = ev.field_nodes(&x);
        let vy = ev.field_nodes(&y);
        let dxy = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        for (id, node) in g.nodes() {
            let f = a.node(id);
            if node.ty == Ty::Bool {
                continue;
            }
            let w = width(f);
            if let Some(l) = f.lipschitz() {
                let diff = norm_diff(&vx[id.index()], &vy[id.index()], w);
                let mag = vx[id.index()].abs().max_element();
                assert!(
                    diff <= l * dxy + slack(mag),
                    "{name}: node {id:?} ({:?}) claims L = {l} (rule {}) but |Δv| = {diff} over |Δx| = {dxy} at {x:?} / {y:?}",
                    node.op,
                    sdfc::analysis::rule_text(f.lipschitz_rule)
                );
            }
        }
        tally.pairs += 1;
        samples.push((x, vx));
        samples.push((y, vy));
    }
    for (id, node) in g.nodes() {
        if node.ty == Ty::Bool {
            continue;
        }
        let f = a.node(id);
        if f.lipschitz().is_some() {
            tally.lipschitz_nodes += 1;
        }
        let w = width(f);
        for (x, v) in &samples {
            let lanes = v[id.index()].to_array();
            for k in 0..w {
                let r = f.range[k];
                let s = slack(lanes[k]);
                // (Compared directly first: an infinite value's slack is infinite, and
                // `inf - inf` would put inf outside [inf, inf].)
                let inside = r.lo() <= lanes[k] && lanes[k] <= r.hi();
                assert!(
                    inside || lanes[k] >= r.lo() - s && lanes[k] <= r.hi() + s || lanes[k].is_nan(),
                    "{name}: node {id:?} ({:?}) lane {k} = {} outside its range {r} at {x:?}",
                    node.op,
                    lanes[k]
                );
            }
            if node.ty == Ty::F32 {
                let val = lanes[0];
                if let Some(b) = f.inside.aabb {
                    if val <= 0.0 {
                        assert!(
                            in_box(&b, x, dim, 1e-9),
                            "{name}: node {id:?} is {val} <= 0 at {x:?} outside its inside box {b:?} (rule {})",
                            sdfc::analysis::rule_text(f.inside.rule)
                        );
                    }
                }
                if let Some(b) = f.outside.aabb {
                    if val >= 0.0 {
                        assert!(
                            in_box(&b, x, dim, 1e-9),
                            "{name}: node {id:?} is {val} >= 0 at {x:?} outside its outside box {b:?}"
                        );
                    }
                }
            }
        }
    }
    // Precision and closer factor against the reference distance, for the result and up to
    // four more nodes with claims.
    let mut checked = 0;
    let result = scene.field.result;
    let mut order: Vec<_> = g.nodes().map(|(id, _)| id).collect();
    order.sort_by_key(|id| if *id == result { 0 } else { 1 });
    for id in order {
        let node = g.node(id);
        let f = a.node(id);
        if node.ty != Ty::F32 || f.is_constant() || checked >= 5 {
            continue;
        }
        let prec = f.precision().filter(|p| p.status == Status::Proven);
        let surface = f.surface.aabb;
        if prec.is_none() && f.lipschitz().is_none() && surface.is_none() {
            continue;
        }
        checked += 1;
        // The reference covers the domain grown by a margin on every side: zeros outside it
        // are at least `margin` from any domain point, so checks with d - h <= margin are
        // valid even where the zero set leaves the domain.
        let margin = 0.25 * (dom.max[0] - dom.min[0]);
        let mut big = dom;
        for k in 0..dim {
            big.min[k] -= margin;
            big.max[k] += margin;
        }
        let n = if dim == 2 { 192 } else { 36 };
        let field = |p: &[f64]| ev.field_nodes(p)[id.index()].x;
        let zs = ZeroSet::sample(&field, &big, dim, n);
        // A field that never changes sign (|d|, a squared distance) has a zero set the grid
        // sees only where a sample lands on it: its reference distance would be wrong.
        let unsigned = f.range[0].lo() >= 0.0 || f.range[0].hi() <= 0.0;
        if zs.is_empty() || unsigned {
            tally.invisible += 1;
            continue;
        }
        let h = zs.resolution();
        if let Some(b) = surface {
            for z in zs.points() {
                assert!(
                    in_box(&b, &z, dim, h),
                    "{name}: node {id:?}: zero point {z:?} outside its surface box {b:?} (rule {})",
                    sdfc::analysis::rule_text(f.surface.rule)
                );
            }
        }
        tally.precision_nodes += 1;
        // Points: random, and near the surface (within a few cells), where precision bites.
        let zpts = zs.points();
        let mut pts: Vec<Vec<f64>> = (0..300).map(|_| point(&mut rng)).collect();
        for _ in 0..300 {
            let z = zpts[rng.pick(zpts.len())];
            pts.push(
                (0..dim)
                    .map(|k| (z[k] + rng.range(-0.1, 0.1) * diag).clamp(dom.min[k], dom.max[k]))
                    .collect(),
            );
        }
        for x in &pts {
            let v = field(x);
            let d = zs.distance(x);
            if d - h > margin {
                continue;
            }
            if let Some((l, rule)) = f.closer_factor() {
                assert!(
                    v.abs() <= l * (d + h) + slack(v),
                    "{name}: node {id:?}: |f| = {} > Q (d + h) = {l} * ({d} + {h}) at {x:?} (rule {rule})",
                    v.abs()
                );
            }
            if let Some(p) = prec {
                let applies = match p.region {
                    Region::Everywhere => true,
                    Region::Outside => v > 0.0,
                    Region::Inside => v < 0.0,
                    Region::AwayFrom { delta } => d - h >= delta,
                };
                if applies {
                    assert!(
                        v.abs() >= p.value * (d - h) - slack(v),
                        "{name}: node {id:?}: |f| = {} < q (d - h) = {} * ({d} - {h}) at {x:?} (rule {}, {:?})",
                        v.abs(),
                        p.value,
                        p.rule,
                        p.region
                    );
                }
            }
            tally.distance_points += 1;
        }
    }
    tally
}

const B2: &str = "bounds box(vec2(-2.0), vec2(2.0));\n";
const B3: &str = "bounds box(vec3(-2.0), vec3(2.0));\n";

fn scene2(body: &str) -> String {
    format!("{B2}scene(p: vec2) -> f32 {{ {body} }}")
}

fn scene3(body: &str) -> String {
    format!("{B3}scene(p: vec3) -> f32 {{ {body} }}")
}

/// One small scene per library entry (the test below checks that every entry is used).
fn entry_scenes() -> Vec<(&'static str, String)> {
    vec![
        ("sd_sphere", scene3("return sd_sphere(p - vec3(0.2, 0.1, 0.0), 0.9);")),
        ("sd_box3", scene3("return sd_box(p, vec3(0.8, 0.5, 0.6));")),
        ("sd_round_box3", scene3("return sd_round_box(p, vec3(0.8, 0.5, 0.6), 0.2);")),
        ("sd_box_frame", scene3("return sd_box_frame(p, vec3(1.0, 0.8, 0.9), 0.1);")),
        ("sd_torus", scene3("return sd_torus(p, vec2(0.9, 0.3));")),
        ("sd_capped_torus", scene3("return sd_capped_torus(p, vec2(0.8660254037844386, 0.5), 0.9, 0.25);")),
        ("sd_link", scene3("return sd_link(p, 0.4, 0.6, 0.2);")),
        ("sd_infinite_cylinder", scene3("return sd_infinite_cylinder(p, vec2(0.3, 0.0), 0.7);")),
        ("sd_capped_cylinder", scene3("return sd_capped_cylinder(p, 0.8, 0.6);")),
        ("sd_cone", scene3("return sd_cone(p - vec3(0.0, 0.8, 0.0), vec2(0.6, 0.8), 1.4);")),
        ("sd_round_cone", scene3("return sd_round_cone(p, 0.6, 0.3, 1.0);")),
        ("sd_capsule", scene3("return sd_capsule(p, vec3(-0.8, 0.0, 0.0), vec3(0.7, 0.5, 0.2), 0.3);")),
        ("sd_vertical_capsule", scene3("return sd_vertical_capsule(p, 1.0, 0.4);")),
        ("sd_plane3", scene3("return sd_plane(p, vec3(0.0, 0.6, 0.8), 0.3);")),
        ("sd_hex_prism", scene3("return sd_hex_prism(p, vec2(0.7, 0.6));")),
        ("sd_tri_prism", scene3("return sd_tri_prism(p, vec2(0.9, 0.6));")),
        ("sd_octahedron", scene3("return sd_octahedron(p, 1.1);")),
        ("sd_pyramid", scene3("return sd_pyramid(p, 1.2);")),
        ("sd_ellipsoid", scene3("return sd_ellipsoid(p, vec3(1.0, 0.6, 0.8));")),
        ("sd_circle", scene2("return sd_circle(p - vec2(0.3, -0.2), 0.8);")),
        ("sd_box2", scene2("return sd_box(p, vec2(0.9, 0.4));")),
        ("sd_round_box2", scene2("return sd_round_box(p, vec2(0.9, 0.5), 0.2);")),
        ("sd_segment", scene2("return sd_segment(p, vec2(-0.8, -0.3), vec2(0.6, 0.7)) - 0.2;")),
        ("sd_triangle", scene2("return sd_triangle(p, vec2(-0.9, -0.6), vec2(0.8, -0.5), vec2(0.1, 0.9));")),
        ("sd_equilateral_triangle", scene2("return sd_equilateral_triangle(p, 0.9);")),
        ("sd_hexagon", scene2("return sd_hexagon(p, 0.8);")),
        ("sd_star5", scene2("return sd_star5(p, 1.0, 0.5);")),
        ("sd_arc", scene2("return sd_arc(p, vec2(0.8660254037844386, 0.5), 0.9, 0.15);")),
        ("sd_rhombus", scene2("return sd_rhombus(p, vec2(1.0, 0.6));")),
        ("sd_plane2", scene2("return sd_plane(p, vec2(0.6, 0.8), 0.2);")),
        ("dot2", scene2("return sqrt(dot2(p)) - 0.7;")),
        ("dot2_3", scene3("return sqrt(dot2(p)) - 0.7;")),
        ("ndot", scene2("return ndot(p, vec2(0.5, 0.5)) + 0.1;")),
        ("op_union", scene2("return op_union(sd_circle(p - vec2(-0.8, 0.0), 0.5), sd_circle(p - vec2(0.8, 0.0), 0.5));")),
        ("op_intersect", scene2("return op_intersect(sd_circle(p - vec2(-0.3, 0.0), 0.8), sd_box(p, vec2(0.6, 0.6)));")),
        ("op_subtract", scene2("return op_subtract(sd_box(p, vec2(1.0, 0.7)), sd_circle(p - vec2(0.5, 0.3), 0.5));")),
        ("op_smooth_union", scene2("return op_smooth_union(sd_circle(p - vec2(-0.5, 0.0), 0.5), sd_circle(p - vec2(0.5, 0.0), 0.5), 0.3);")),
        ("op_smooth_intersect", scene2("return op_smooth_intersect(sd_circle(p - vec2(-0.3, 0.0), 0.8), sd_circle(p - vec2(0.3, 0.0), 0.8), 0.3);")),
        ("op_smooth_subtract", scene2("return op_smooth_subtract(sd_box(p, vec2(1.0, 0.7)), sd_circle(p - vec2(0.5, 0.3), 0.5), 0.2);")),
        ("op_chamfer_union", scene2("return op_chamfer_union(sd_box(p - vec2(-0.4, 0.0), vec2(0.5, 0.3)), sd_box(p - vec2(0.3, 0.3), vec2(0.3, 0.6)), 0.2);")),
        ("op_chamfer_intersect", scene2("return op_chamfer_intersect(sd_box(p, vec2(0.8, 0.8)), sd_circle(p - vec2(0.5, 0.0), 0.9), 0.2);")),
        ("op_chamfer_subtract", scene2("return op_chamfer_subtract(sd_box(p, vec2(1.0, 0.8)), sd_circle(p - vec2(0.9, 0.5), 0.6), 0.2);")),
        ("op_round", scene2("return op_round(sd_box(p, vec2(0.7, 0.4)), 0.2);")),
        ("op_onion", scene2("return op_onion(sd_circle(p, 0.9), 0.1);")),
        ("op_extrude", scene3("return op_extrude(p, sd_circle(p.xy, 0.8), 0.5);")),
        ("translate", scene2("return sd_circle(translate(p, vec2(0.4, 0.2)), 0.6);")),
        ("translate3", scene3("return sd_box(translate(p, vec3(0.4, 0.2, -0.1)), vec3(0.5, 0.4, 0.3));")),
        ("rotate_x", scene3("return sd_box(rotate_x(p, 0.5), vec3(0.8, 0.4, 0.3));")),
        ("rotate_y", scene3("return sd_box(rotate_y(p - vec3(0.2, 0.0, 0.0), 0.7), vec3(0.8, 0.4, 0.3));")),
        ("rotate_z", scene3("return sd_box(rotate_z(p, -0.4), vec3(0.8, 0.4, 0.3));")),
        ("rotate", scene2("return sd_box(rotate(p - vec2(0.2, 0.1), 0.6), vec2(0.9, 0.3));")),
        ("rotate_axis", scene3("return sd_box(rotate_axis(p, vec3(0.0, 0.6, 0.8), 0.9), vec3(0.8, 0.4, 0.3));")),
        ("scale", scene2("return 0.5 * sd_box(scale(p, 0.5), vec2(1.2, 0.8));")),
        ("scale3", scene3("return 1.5 * sd_torus(scale(p, 1.5), vec2(0.6, 0.2));")),
        ("mirror_x", scene2("return sd_circle(mirror_x(p) - vec2(0.7, 0.0), 0.5);")),
        ("mirror_x3", scene3("return sd_sphere(mirror_x(p) - vec3(0.7, 0.0, 0.0), 0.5);")),
        ("mirror_y", scene2("return sd_circle(mirror_y(p) - vec2(0.0, 0.7), 0.5);")),
        ("mirror_y3", scene3("return sd_sphere(mirror_y(p) - vec3(0.0, 0.7, 0.0), 0.5);")),
        ("mirror_z", scene3("return sd_sphere(mirror_z(p) - vec3(0.0, 0.0, 0.7), 0.5);")),
        ("rep", scene2("return sd_circle(rep(p, vec2(1.0, 1.0)), 0.3);")),
        ("rep3", scene3("return sd_sphere(rep(p, vec3(1.0, 1.0, 1.0)), 0.3);")),
        ("rep_limited", scene2("return sd_circle(rep_limited(p, 0.8, vec2(1.0, 1.0)), 0.3);")),
        ("rep_limited3", scene3("return sd_sphere(rep_limited(p, 0.8, vec3(1.0, 1.0, 1.0)), 0.3);")),
        ("elongate", scene2("return sd_circle(elongate(p, vec2(0.5, 0.0)), 0.5);")),
        ("elongate3", scene3("return sd_sphere(elongate(p, vec3(0.5, 0.2, 0.0)), 0.5);")),
        ("revolve", scene3("return sd_circle(revolve(p, 0.8), 0.3);")),
        ("twist", scene3("return sd_box(twist(p, 0.8), vec3(0.6, 1.0, 0.3));")),
        ("swizzle_repeat", scene2("return length(p.xx) - 0.5 + 0.0 * length(vec3(p.y, p.y, p.x));")),
        ("bend", scene3("return sd_box(bend(p, 0.4), vec3(1.0, 0.2, 0.3));")),
    ]
}

#[test]
fn every_library_entry_is_sampled_and_sound() {
    let scenes = entry_scenes();
    for e in sdfc::stdlib::entries() {
        assert!(
            scenes
                .iter()
                .any(|(_, src)| src.contains(&format!("{}(", e.name))),
            "library entry `{}` has no soundness scene",
            e.name
        );
    }
    let mut total = Tally::default();
    for (name, src) in &scenes {
        let t = check(name, src);
        total.pairs += t.pairs;
        total.precision_nodes += t.precision_nodes;
        total.distance_points += t.distance_points;
        total.invisible += t.invisible;
    }
    eprintln!(
        "entries: {} scenes, {} point pairs, {} nodes against the reference at {} points, {} invisible",
        scenes.len(),
        total.pairs,
        total.precision_nodes,
        total.distance_points,
        total.invisible
    );
    assert!(total.precision_nodes >= scenes.len());
}

/// Random 2D CSG trees from a fixed seed.
fn random_tree(rng: &mut Rng, depth: usize) -> String {
    let num = |rng: &mut Rng, lo: f64, hi: f64| format!("{:.3}", rng.range(lo, hi));
    if depth == 0 || rng.pick(3) == 0 {
        let c = format!("vec2({}, {})", num(rng, -1.0, 1.0), num(rng, -1.0, 1.0));
        let point = match rng.pick(5) {
            0 => format!("p - {c}"),
            1 => format!("rotate(p - {c}, {})", num(rng, -3.0, 3.0)),
            2 => format!("translate(p, {c})"),
            3 => format!("mirror_x(p) - {c}"),
            _ => "p".to_string(),
        };
        return match rng.pick(6) {
            0 => format!("sd_circle({point}, {})", num(rng, 0.2, 0.9)),
            1 => format!(
                "sd_box({point}, vec2({}, {}))",
                num(rng, 0.2, 0.8),
                num(rng, 0.2, 0.8)
            ),
            2 => {
                let a: f64 = rng.range(0.0, std::f64::consts::TAU);
                format!(
                    "sd_plane({point}, vec2({}, {}), {})",
                    a.cos(),
                    a.sin(),
                    num(rng, -0.5, 0.5)
                )
            }
            3 => format!(
                "(sd_segment({point}, vec2({}, {}), vec2({}, {})) - {})",
                num(rng, -0.8, 0.0),
                num(rng, -0.8, 0.8),
                num(rng, 0.0, 0.8),
                num(rng, -0.8, 0.8),
                num(rng, 0.1, 0.3)
            ),
            4 => {
                let s = num(rng, 0.5, 1.5);
                format!(
                    "({s} * sd_circle(scale({point}, {s}), {}))",
                    num(rng, 0.2, 0.6)
                )
            }
            _ => format!(
                "sd_round_box({point}, vec2({}, {}), 0.1)",
                num(rng, 0.3, 0.8),
                num(rng, 0.3, 0.8)
            ),
        };
    }
    let a = random_tree(rng, depth - 1);
    let b = random_tree(rng, depth - 1);
    match rng.pick(11) {
        0 | 1 => format!("min({a}, {b})"),
        2 | 3 => format!("max({a}, {b})"),
        4 => format!("max({a}, -{b})"),
        5 => format!("op_smooth_union({a}, {b}, {})", num(rng, 0.0, 0.4)),
        6 => format!("op_chamfer_union({a}, {b}, {})", num(rng, 0.0, 0.3)),
        7 => format!("op_round({a}, {})", num(rng, 0.0, 0.2)),
        8 => format!("op_onion({a}, {})", num(rng, 0.05, 0.2)),
        9 => format!("(2.0 * {a})"),
        _ => format!("op_subtract({a}, {b})"),
    }
}

#[test]
fn random_csg_trees_are_sound() {
    let mut rng = Rng::new(20_240_601);
    let (mut proven, mut pairs, mut points) = (0, 0, 0);
    for i in 0..24 {
        let tree = random_tree(&mut rng, 3);
        let src = scene2(&format!("return {tree};"));
        let t = check(&format!("tree{i}"), &src);
        pairs += t.pairs;
        points += t.distance_points;
        let s = load_text("t", &src).unwrap();
        let a = analysis::analyze(&s, &analysis::Options::default());
        if a.scene()
            .precision()
            .is_some_and(|p| p.status == Status::Proven)
        {
            proven += 1;
        }
    }
    eprintln!("trees: 24, {pairs} point pairs, {points} reference points, {proven} with a proven precision");
    assert!(proven > 0);
}

#[test]
fn exact_primitives_are_certified() {
    for (name, src) in [
        (
            "circle",
            scene2("return sd_circle(p - vec2(0.3, 0.1), 0.8);"),
        ),
        (
            "box",
            scene3("return sd_box(rotate_y(p, 0.3), vec3(0.5, 0.6, 0.7));"),
        ),
        (
            "scaled",
            scene2("return 0.5 * sd_box(scale(p, 0.5), vec2(1.0, 1.0));"),
        ),
        (
            "extrude",
            scene3("return op_extrude(p, sd_circle(p.xy, 0.8), 0.5);"),
        ),
    ] {
        assert_eq!(
            exactness_of(name, &src),
            sdfc::stdlib::Exactness::Exact,
            "{name}"
        );
    }
}

fn exactness_of(name: &str, src: &str) -> sdfc::stdlib::Exactness {
    let scene = load_text(name, src).unwrap_or_else(|e| panic!("{name}: {e}"));
    analysis::analyze(&scene, &analysis::Options::default())
        .scene()
        .exactness()
}

#[test]
fn a_shape_turned_by_a_param_and_moved_stays_exact() {
    // rule P1 through an offset: `rotate_y(p, a) - c` for an angle param a is a rotation
    // and a translation for every allowed a; `c - rotate(p, a)` a point reflection after
    // it. Each claim is sampled against the reference distance at the ends of the range
    // and inside it.
    let dir = crate::support::data_dir().join("analysis");
    for (file, exact) in [
        ("turned_moved.sdf", true),
        ("turned_reflected.sdf", true),
        ("turned_moving_offset.sdf", false),
    ] {
        let src = std::fs::read_to_string(dir.join(file)).expect(file);
        let e = exactness_of(file, &src);
        assert_eq!(e == sdfc::stdlib::Exactness::Exact, exact, "{file}: {e:?}");
        let scene = load_text(file, &src).unwrap();
        let (lo, hi) = scene.params[0].range.expect("a ranged param");
        for v in [lo, hi, 0.37 * lo + 0.63 * hi] {
            let t = check_with(
                file,
                &src,
                &analysis::Options::default(),
                &[[v, 0.0, 0.0, 0.0]],
            );
            assert!(t.distance_points > 0, "{file}: {t:?}");
            assert!(!exact || t.precision_nodes > 0, "{file}: {t:?}");
        }
    }
}

#[test]
fn disjoint_union_is_exact_and_overlap_is_exact_outside() {
    let disjoint = scene2(
        "return min(sd_circle(p - vec2(-1.0, 0.0), 0.5), sd_circle(p - vec2(1.0, 0.0), 0.5));",
    );
    let overlap = scene2(
        "return min(sd_circle(p - vec2(-0.3, 0.0), 0.5), sd_circle(p - vec2(0.3, 0.0), 0.5));",
    );
    let e = |src: &str| exactness_of("u", src);
    assert_eq!(e(&disjoint), sdfc::stdlib::Exactness::Exact); // rule M2
    assert_eq!(e(&overlap), sdfc::stdlib::Exactness::ExactOutside); // rule U1
}

#[test]
fn theorem1_with_disjoint_surfaces_is_proven() {
    // The union of the complement of one square with another square: {f >= 0} is the first
    // square (bounded), the surface boxes are disjoint, so S1 gives σ = min(δ, γ) = δ, and
    // the diameter is the box diagonal √2.
    let src = scene2(
        "return min(-sd_box(p - vec2(-1.0, 0.0), vec2(0.5)), sd_box(p - vec2(1.0, 0.0), vec2(0.5)));",
    );
    let s = load_text("t1", &src).unwrap();
    let a = analysis::analyze(&s, &analysis::Options::default());
    let p = a.scene().precision().expect("a precision");
    assert_eq!(p.rule, Rule::T1S1);
    assert_eq!(p.status, Status::Proven);
    let paper = 0.25 * analysis::DEFAULT_DELTA / 2f64.sqrt();
    assert!(
        p.value <= paper && p.value >= paper * (1.0 - 1e-6),
        "{}",
        p.value
    );
    check("t1", &src);
    // The same with discs: both zero sets are circles, so σ is certified from them (rule
    // S3, here = δ as they are apart) and the diameter is the disc's, 1, not its box's √2.
    let src = scene2(
        "return min(-sd_circle(p - vec2(-1.0, 0.0), 0.5), sd_circle(p - vec2(1.0, 0.0), 0.5));",
    );
    let s = load_text("t1c", &src).unwrap();
    let a = analysis::analyze(&s, &analysis::Options::default());
    let p = a.scene().precision().expect("a precision");
    assert_eq!(p.rule, Rule::T1S3);
    let paper = 0.25 * analysis::DEFAULT_DELTA / 1.0;
    assert!(
        p.value <= paper && p.value >= paper * (1.0 - 1e-6),
        "{}",
        p.value
    );
    check("t1c", &src);
}

#[test]
fn normalisation_divides_by_the_lipschitz_bound() {
    let src = scene2("return 2.5 * sd_circle(p, 0.8);");
    let s = load_text("n", &src).unwrap();
    let plain = analysis::analyze(&s, &analysis::Options::default());
    assert!((plain.scene().lipschitz().unwrap() - 2.5).abs() < 1e-9);
    let opts = analysis::Options {
        normalize: true,
        ..analysis::Options::default()
    };
    let a = analysis::analyze(&s, &opts);
    let n = a.normalize.expect("a plan");
    assert!((n.divisor - 2.5).abs() < 1e-9);
    assert!(a.scene().lipschitz().unwrap() <= 1.0 + 1e-9);
    assert_eq!(a.scene().normalized_by, Some(n.divisor));
}

#[test]
fn figure2_precision_map_measures_the_minimum_ratio() {
    // The paper's Figure 2 setting: a disc united with a disc cut by a half-plane. The
    // measured minimum of |f| / d (pixels with d > 2h) is a sampled upper estimate of the
    // precision; the analysis proves none for this scene (the outer union's operand has
    // only a regional, estimated T1 precision), so it must say unknown, not a number.
    let path = crate::support::examples_dir().join("figure2.sdf");
    let scene = crate::support::load_file(&path).unwrap();
    let map = analysis::precision_map(&scene, 64).unwrap();
    assert!(
        (0.3..0.7).contains(&map.min_ratio),
        "measured minimum ratio {}",
        map.min_ratio
    );
    let a = analysis::analyze(&scene, &analysis::Options::default());
    assert!(a
        .scene()
        .precision()
        .is_none_or(|p| p.region == Region::Inside));
    // Where a precision is proven, the map never measures less (within the resolution).
    let half = load_text("half", &scene2("return 0.5 * sd_circle(p, 0.8);")).unwrap();
    let m = analysis::precision_map(&half, 64).unwrap();
    let q = analysis::analyze(&half, &analysis::Options::default())
        .scene()
        .precision()
        .unwrap()
        .value;
    assert!((q - 0.5).abs() < 1e-12);
    // d_ref <= d + h and d_ref > 2h give |f| / d_ref >= q (1 - h / d_ref) > q / 2.
    assert!(m.min_ratio >= 0.5 * q, "{} < {q} / 2", m.min_ratio);
}

/// Scenes that push the declared primitives to the edges of their validity conditions and
/// through isometries, so each claim (exactness, boxes through a preimage) is sampled where
/// it is hardest.
fn edge_scenes() -> Vec<(&'static str, String)> {
    vec![
        // Clockwise corners, moved and turned.
        ("triangle_cw", scene2("return sd_triangle(rotate(p - vec2(0.2, -0.1), 0.7), vec2(0.1, 0.9), vec2(0.8, -0.5), vec2(-0.9, -0.6));")),
        ("equilateral_moved", scene2("return sd_equilateral_triangle(rotate(p, 2.0) - vec2(0.1, 0.2), 1.1);")),
        ("hexagon_turned", scene2("return sd_hexagon(rotate(p, 0.4), 1.0);")),
        ("star_fat", scene2("return sd_star5(rotate(p, 0.3), 1.2, 1.0);")),
        // Sharper tips and corners than these hide zeros from the reference grid (a wedge
        // thinner than a cell has no sign change on an edge), so the scenes stay above that.
        ("star_thin", scene2("return sd_star5(p, 1.1, 0.45);")),
        // Half-aperture 120°: the reach is ra sin t = 0.69; rb just below it.
        ("arc_wide", scene2("return sd_arc(p, vec2(0.8660254037844386, -0.5), 0.8, 0.65);")),
        ("arc_thick", scene2("return sd_arc(p - vec2(0.0, -0.3), vec2(0.6, 0.8), 0.7, 0.6);")),
        ("rhombus_turned", scene2("return sd_rhombus(rotate(p, 0.5), vec2(1.2, 0.6));")),
        ("box_frame_turned", scene3("return sd_box_frame(rotate_y(p, 0.5), vec3(0.9, 0.7, 0.8), 0.2);")),
        // Bars thicker than half the box merge; still exact outside.
        ("box_frame_merged", scene3("return sd_box_frame(p, vec3(0.5, 0.9, 0.9), 0.3);")),
        ("capped_torus_wide", scene3("return sd_capped_torus(rotate_x(p, 0.6), vec2(0.8660254037844386, -0.5), 0.9, 0.4);")),
        ("link_torus", scene3("return sd_link(rotate_z(p, 0.3), 0.0, 0.7, 0.45);")),
        ("cone_flat", scene3("return sd_cone(p - vec3(0.0, 0.5, 0.0), vec2(0.8, 0.6), 0.8);")),
        ("round_cone_up", scene3("return sd_round_cone(p - vec3(0.0, -0.8, 0.0), 0.2, 0.7, 1.0);")),
        ("octahedron_turned", scene3("return sd_octahedron(rotate_x(rotate_y(p, 0.7), 0.4), 1.3);")),
        ("pyramid_tall", scene3("return sd_pyramid(p - vec3(0.0, -0.7, 0.0), 1.4);")),
        ("hex_prism_long", scene3("return sd_hex_prism(rotate_y(p, 0.8), vec2(0.5, 1.2));")),
        ("tri_prism_turned", scene3("return sd_tri_prism(rotate_x(p, 0.4) - vec3(0.1, 0.0, 0.0), vec2(1.2, 0.4));")),
        ("ellipsoid_flat", scene3("return sd_ellipsoid(rotate_y(p, 0.4), vec3(1.4, 0.3, 0.7));")),
        // rule M12: fields of disjoint coordinates, where 1 / sqrt 2 is reached (the corners
        // of a box cut from two slabs, outside; the arms of a cross, inside).
        ("slabs_box", scene2("return max(abs(p.x) - 0.5, abs(p.y - 0.1) - 0.3);")),
        ("slabs_cross", scene2("return min(abs(p.x + 0.2) - 0.4, abs(p.y) - 0.25);")),
        ("can_cut", scene3("return max(sd_infinite_cylinder(p - vec3(0.2, 0.0, 0.0), vec2(0.0), 0.5), abs(p.y) - 0.6);")),
        ("disc_cut", scene3("return max(length(p.xz) - 0.7, p.y - 0.5);")),
        // rule P6 where ρ = min r / max r is small: 1/8, bound 2ρ / (1 + ρ²) = 0.246 (a needle,
        // moved and turned).
        ("ellipsoid_needle", scene3("return sd_ellipsoid(rotate_x(p - vec3(0.3, 0.0, -0.2), 1.1), vec3(2.0, 0.25, 0.5));")),
        // `sc` that is not a unit vector: its direction counts (a seam used to jump here).
        ("capped_torus_rounded_sc", scene3("return sd_capped_torus(rotate_x(p, 0.3), vec2(0.866, -0.5), 0.9, 0.25);")),
        ("arc_long_sc", scene2("return sd_arc(p - vec2(0.1, 0.0), vec2(1.2, 1.6), 0.8, 0.2);")),
        ("arc_short_sc", scene2("return sd_arc(p, vec2(0.3, -0.15), 0.7, 0.3);")),
    ]
}

#[test]
fn declared_primitives_are_sound_at_their_edges() {
    let mut total = Tally::default();
    for (name, src) in edge_scenes() {
        let t = check(name, &src);
        total.distance_points += t.distance_points;
        total.precision_nodes += t.precision_nodes;
    }
    eprintln!(
        "edge scenes: {} nodes against the reference at {} points",
        total.precision_nodes, total.distance_points
    );
}

/// Rules M13 (a shape through a twist keeps `c / C(k R)` of its precision) and M14 (a
/// convex shape symmetric in the lanes it is elongated along stays exact outside) on the
/// scenes of `tests/data/analysis/warps/`, and the forms they leave alone: every claim
/// sampled against the reference, a param at its range's ends and inside; the figures and
/// rules in the snapshot.
#[test]
fn warped_shapes_keep_their_share_of_precision() {
    let dir = crate::support::data_dir().join("analysis").join("warps");
    let files = crate::support::sdf_files(&dir);
    let side = |q: Option<(f64, Rule)>| q.map_or("-".to_string(), |(v, r)| format!("{v:.6} ({r})"));
    let mut lines = Vec::new();
    let mut figure = std::collections::HashMap::new();
    for path in &files {
        let name = path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        let src = std::fs::read_to_string(path).expect("a scene");
        let scene = load_text(&name, &src).unwrap_or_else(|e| panic!("{name}: {e}"));
        let a = analysis::analyze(&scene, &analysis::Options::default());
        let f = a.scene();
        lines.push(format!(
            "{name}: outside {}; inside {}",
            side(f.q_out),
            side(f.q_in)
        ));
        figure.insert(name.clone(), f.q_out.map(|q| q.0));
        let values: Vec<Vec<[f64; 4]>> = match scene.params.first().and_then(|p| p.range) {
            Some((lo, hi)) => [lo, hi, 0.37 * lo + 0.63 * hi]
                .map(|v| vec![[v, 0.0, 0.0, 0.0]])
                .to_vec(),
            None => vec![vec![]],
        };
        for v in values {
            let t = check_with(&name, &src, &analysis::Options::default(), &v);
            assert!(
                f.q_out.is_none() || t.precision_nodes > 0,
                "{name}: nothing sampled"
            );
        }
    }
    insta::assert_snapshot!(lines.join("\n"));
    // M13's figure, `1 / C(k R)` with `C(x) = (x + sqrt(x^2 + 4)) / 2`, where the shape's R
    // decides it (sizes as the scene holds them, in f32): sampling alone does not refute
    // the larger figures that leaving out R_Z (0.52) or the offset (0.29) would claim.
    let f32v = |x: f32| x as f64;
    for (name, k, r) in [
        ("twist_wide.sdf", 2.0, f32v(1.8).hypot(f32v(0.6))),
        (
            "twist_moved_far.sdf",
            2.5,
            (f32v(1.2) + f32v(0.9)).hypot(f32v(0.9)),
        ),
    ] {
        let q = figure[name].expect("a precision");
        let kr: f64 = k * r;
        let c = (kr + (kr * kr + 4.0).sqrt()) / 2.0;
        assert!(
            q <= 1.0 / c && q >= (1.0 - 1e-9) / c,
            "{name}: {q} against {}",
            1.0 / c
        );
    }
}

/// The facts of the first call of library entry `entry` in `src`.
/// Rule D13's hypothesis, read off the expression: the coordinates each scene of
/// `tests/data/analysis/mirror` is even in, in a snapshot, and every one sampled
/// (`f(.., -x_k, ..) = f(.., x_k, ..)` at points of the bounds and param values of their
/// range).
#[test]
fn mirror_symmetries_read_off_the_expression_hold_when_sampled() {
    let dir = crate::support::data_dir().join("analysis").join("mirror");
    let mut rng = Rng::new(0x5e_a11);
    let mut lines = Vec::new();
    let mut sampled = 0;
    for path in crate::support::sdf_files(&dir) {
        let name = crate::support::display_name(&path);
        let src = std::fs::read_to_string(&path).expect("a scene");
        let scene = load_text(&name, &src).unwrap_or_else(|e| panic!("{name}: {e}"));
        let even = sdfc::analysis::mirror::even_axes(&scene);
        let axes: Vec<&str> = (0..scene.dim)
            .filter(|&k| even & (1 << k) != 0)
            .map(|k| ["x", "y", "z"][k])
            .collect();
        lines.push(format!("{name}: even in [{}]", axes.join(", ")));
        sampled += crate::hunt::check_mirrors(&name, &src, &mut rng);
    }
    assert!(sampled > 0);
    insta::assert_snapshot!(lines.join("\n"));
}

fn call_facts(src: &str, entry: usize) -> Option<Facts> {
    let scene = load_text("call", src).ok()?;
    let a = analysis::analyze(&scene, &analysis::Options::default());
    let g = &scene.field.graph;
    let found = g.nodes().find_map(|(id, node)| match &node.op {
        sdfc::ir::Op::Call(func, _) if scene.function(*func).entry.index() == entry => {
            Some(a.node(id).clone())
        }
        _ => None,
    });
    found
}

#[test]
fn declared_primitives_claim_what_their_shape_says() {
    // Every primitive with a declared shape is analysed, in its soundness scenes, to the
    // class its shape claims: the sampling above then checks that very claim.
    use sdfc::stdlib::{EntryFacts, Kind, Shape, ShapeClaim};
    // The entry's own scenes (named after it) and the edge scenes; other scenes may call
    // it through a fold, which rightly loses precision.
    let own = |scene: &str, entry: &str| scene.trim_end_matches(['2', '3']) == entry;
    let mut scenes: Vec<(&str, String, bool)> = entry_scenes()
        .into_iter()
        .map(|(n, s)| (n, s, false))
        .collect();
    scenes.extend(edge_scenes().into_iter().map(|(n, s)| (n, s, true)));
    for (index, e) in sdfc::stdlib::entries().enumerate() {
        let EntryFacts::Primitive(shape) = e.facts else {
            continue;
        };
        let header = if e.kind == Kind::Primitive3 { B3 } else { B2 };
        let mut seen = 0;
        for (name, src, edge) in &scenes {
            if !(*edge || own(name, e.name))
                || !src.starts_with(header)
                || !src.contains(&format!("{}(", e.name))
            {
                continue;
            }
            let f = call_facts(src, index).unwrap_or_else(|| panic!("{name}: no call"));
            let want = match (shape, shape.claim()) {
                (Shape::Segment, _) => sdfc::stdlib::Exactness::Exact,
                (_, ShapeClaim::Exact) => sdfc::stdlib::Exactness::Exact,
                (_, ShapeClaim::ExactOutside) => sdfc::stdlib::Exactness::ExactOutside,
                (_, ShapeClaim::SignOnly) => sdfc::stdlib::Exactness::NotABound,
            };
            assert_eq!(f.exactness(), want, "{name}: {f:?}");
            let unbounded = matches!(shape, Shape::HalfSpace | Shape::InfiniteCylinder);
            assert_eq!(
                f.inside.aabb.is_none(),
                unbounded,
                "{name}: inside box {:?}",
                f.inside
            );
            assert!(
                unbounded || f.diam_lo > 0.0,
                "{name}: no lower bound on the surface's size"
            );
            if shape.claim() == ShapeClaim::SignOnly {
                assert!(f.lipschitz().is_none_or(|l| l > 1.0), "{name}");
                // Only the ellipsoid's radial bound outside (rule P6).
                let p6 = shape == Shape::Ellipsoid
                    && f.q_in.is_none()
                    && f.q_out.is_some_and(|(_, r)| r == sdfc::analysis::Rule::P6);
                assert!(f.precision().is_none() || p6, "{name}: {:?}", f.precision());
            }
            seen += 1;
        }
        assert!(seen > 0, "`{}` has no scene exercising its claim", e.name);
    }
}

#[test]
fn arguments_outside_a_shapes_conditions_claim_nothing_more() {
    use sdfc::stdlib::Exactness;
    let index = |name: &str| {
        sdfc::stdlib::entries()
            .position(|e| e.name == name)
            .expect("entry")
    };
    for (name, src) in [
        // Degenerate corners: the formula is 0 everywhere.
        (
            "sd_triangle",
            scene2("return sd_triangle(p, vec2(-1.0, 0.0), vec2(0.0, 0.0), vec2(1.0, 0.0));"),
        ),
        // The tube is thicker than the arc's reach: only a bound inside.
        (
            "sd_arc",
            scene2("return sd_arc(p, vec2(0.8660254037844386, -0.5), 0.8, 0.75);"),
        ),
        (
            "sd_capped_torus",
            scene3("return sd_capped_torus(p, vec2(0.6, 0.8), 0.5, 0.6);"),
        ),
        ("sd_link", scene3("return sd_link(p, 0.3, 0.4, 0.5);")),
        // One ball holds the other.
        (
            "sd_round_cone",
            scene3("return sd_round_cone(p, 0.9, 0.2, 0.5);"),
        ),
        // Bars of negative thickness.
        (
            "sd_box_frame",
            scene3("return sd_box_frame(p, vec3(0.5, 0.9, 0.9), -0.1);"),
        ),
        ("sd_star5", scene2("return sd_star5(p, 1.0, 1.3);")),
        (
            "sd_rhombus",
            scene2("return sd_rhombus(p, vec2(1.0, 0.0));"),
        ),
    ] {
        let f = call_facts(&src, index(name)).expect("call");
        assert_ne!(f.exactness(), Exactness::Exact, "{name}: {src}");
        assert!(
            f.precision().is_none_or(|p| p.region != Region::Everywhere),
            "{name}: a global precision {:?}",
            f.precision()
        );
    }
}

#[test]
fn kd_tree_finds_the_brute_force_nearest_point() {
    use sdfc::analysis::reference::KdTree;
    let mut rng = Rng::new(77);
    // Points on a sphere and a plane patch (surface-like), plus duplicates.
    let mut pts = Vec::new();
    for _ in 0..3000 {
        let (u, v) = (rng.range(0.0, std::f64::consts::TAU), rng.range(-1.0, 1.0));
        let s = (1.0 - v * v).sqrt();
        pts.push([0.7 * s * u.cos(), 0.7 * s * u.sin(), 0.7 * v]);
        pts.push([rng.range(-2.0, 2.0), -1.0, rng.range(-2.0, 2.0)]);
    }
    pts.extend_from_within(..50);
    let tree = KdTree::new(pts.clone());
    assert_eq!(tree.len(), pts.len());
    for i in 0..2000 {
        let q = [
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
        ];
        let brute = pts
            .iter()
            .map(|p| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt())
            .fold(f64::INFINITY, f64::min);
        let got = tree.nearest(&q);
        assert!(
            (got - brute).abs() <= 1e-12,
            "query {i} at {q:?}: {got} vs {brute}"
        );
        // A limit below the distance answers "farther"; at or above it, the distance.
        assert_eq!(tree.nearest_upto(&q, brute * 0.99), f64::INFINITY);
        assert!((tree.nearest_upto(&q, brute * 1.01) - brute).abs() <= 1e-12);
    }
    assert_eq!(KdTree::new(Vec::new()).nearest(&[0.0; 3]), f64::INFINITY);
}

#[test]
fn three_d_zero_set_distance_is_the_nearest_sample() {
    // The 3D reference answers with its nearest surface sample, and stays within h of the
    // true distance to a sphere.
    let dom = Aabb {
        min: [-1.5; 3],
        max: [1.5; 3],
    };
    let f = |p: &[f64]| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.8;
    let zs = ZeroSet::sample(&f, &dom, 3, 30);
    let pts = zs.points();
    let h = zs.resolution();
    let mut rng = Rng::new(5);
    for _ in 0..500 {
        let q = [
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
        ];
        let brute = pts
            .iter()
            .map(|p| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt())
            .fold(f64::INFINITY, f64::min);
        let d = zs.distance(&q);
        assert!((d - brute).abs() <= 1e-12);
        let truth = f(&q).abs();
        assert!((d - truth).abs() <= h, "{d} vs {truth} (h = {h})");
    }
}

#[test]
fn slice_maps_measure_against_the_3d_distance() {
    let path = crate::support::data_dir().join("analysis/offset_sphere.sdf");
    let scene = crate::support::load_file(&path).unwrap();
    let map = analysis::precision_map(&scene, 96).unwrap();
    assert_eq!(map.slice, Some(analysis::Slice::Z0));
    let h = map.resolution;
    // The field is the exact 3D distance: the reference agrees within h at every pixel
    // (a reference within the slice would be off by up to 0.28 here).
    for (f, d) in map.field.iter().zip(&map.reference) {
        assert!((f - d).abs() <= h, "field {f} vs reference {d} (h = {h})");
    }
    assert!(
        map.min_ratio > 0.8 && map.min_ratio < 1.0 + 1e-9,
        "{}",
        map.min_ratio
    );
    // Another plane, and the errors.
    let y = analysis::precision_map_slice(&scene, 48, analysis::Slice::parse("y=0.5")).unwrap();
    assert_eq!(y.slice.map(|s| s.axis), Some(1));
    assert!(matches!(
        analysis::precision_map_slice(&scene, 48, analysis::Slice::parse("z=3")),
        Err(analysis::MapError::SliceOutside(_))
    ));
    let flat = load_text("flat", &scene2("return sd_circle(p, 0.5);")).unwrap();
    assert_eq!(
        analysis::precision_map_slice(&flat, 48, Some(analysis::Slice::Z0)).unwrap_err(),
        analysis::MapError::SliceOf2d
    );
}

/// Non-square bounds keep their shape: the longer side gets the pixels asked for, the
/// other its share, in the map and in each panel of the figure.
#[test]
fn precision_map_keeps_the_aspect_of_its_bounds() {
    let scene = sdfc::load(
        "wide.sdf",
        "bounds box(vec2(-3.0, -1.0), vec2(3.0, 1.0));\n\
         scene(p: vec2) -> f32 { return min(sd_circle(p, 0.6), sd_circle(p - vec2(1.5, 0.0), 0.4)); }\n",
    )
    .expect("loads");
    let map = analysis::precision_map(&scene, 96).unwrap();
    assert_eq!((map.width, map.height), (96, 32));
    assert_eq!(map.field.len(), 96 * 32);
    let tall = sdfc::load(
        "tall.sdf",
        "bounds box(vec2(-1.0, -2.0), vec2(1.0, 2.0));\n\
         scene(p: vec2) -> f32 { return sd_circle(p, 0.5); }\n",
    )
    .expect("loads");
    let map = analysis::precision_map(&tall, 64).unwrap();
    assert_eq!((map.width, map.height), (32, 64));
    let img = sdfc::report::figure::map_image(&map, "tall").unwrap();
    assert!(img.height() > 64, "{}x{}", img.width(), img.height());
}

#[test]
fn precision_map_cli_draws_a_3d_slice() {
    use crate::support::sdfc as run;
    let file = crate::support::data_dir().join("analysis/offset_sphere.sdf");
    let file = file.to_str().unwrap();
    let dir = std::env::temp_dir().join(format!("sdfc-pmap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("slice.png");
    let out_s = out.to_str().unwrap();
    let (code, stdout, stderr) = run(&[
        "precision-map",
        file,
        "-o",
        out_s,
        "--size",
        "48",
        "--slice",
        "z=0.25",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("slice z=0.25"), "{stdout}");
    assert!(stdout.contains("measured minimum ratio"), "{stdout}");
    let img = sdfc::render::image::decode_png(&std::fs::read(&out).unwrap()).unwrap();
    assert!(img.width() > 3 * 48 && img.height() > 48);
    // The minimum is marked in red in the ratio panel, the right half of the figure.
    let mark = sdfc::report::figure::MINIMUM_MARK;
    let red = (0..img.height())
        .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| img.get(x, y) == Some(mark))
        .collect::<Vec<_>>();
    assert!(!red.is_empty(), "no minimum marker");
    assert!(red.iter().all(|&(x, _)| x > img.width() / 2), "{red:?}");
    // Default slice z = 0 for a 3D scene; errors exit 2.
    let (code, stdout, _) = run(&["precision-map", file, "-o", out_s, "--size", "32"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("slice z=0 "), "{stdout}");
    for bad in ["z=5", "w=1", "z=abc"] {
        let (code, _, stderr) = run(&["precision-map", file, "-o", out_s, "--slice", bad]);
        assert_eq!(code, 2, "--slice {bad}: {stderr}");
    }
    let flat = crate::support::examples_dir().join("figure2.sdf");
    let (code, _, stderr) = run(&[
        "precision-map",
        flat.to_str().unwrap(),
        "-o",
        out_s,
        "--slice",
        "z=0",
    ]);
    assert_eq!(code, 2, "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn exact_3d_primitives_agree_with_a_fine_reference() {
    // The suite's 3D reference is coarse (h ≈ 0.29); here the 3D primitives declared with
    // their facts after the first sampling suite are checked again on their own surface box,
    // where every zero is in the sampled region, at about a third of that resolution.
    use sdfc::stdlib::Exactness;
    let names = [
        "sd_box_frame(",
        "sd_capped_torus(",
        "sd_link(",
        "sd_cone(",
        "sd_round_cone(",
        "sd_octahedron(",
        "sd_pyramid(",
        "sd_hex_prism(",
        "sd_tri_prism(",
        // Claims only its sign: checked here only if it ever claims more.
        "sd_ellipsoid(",
    ];
    let scenes: Vec<(&str, String)> = entry_scenes().into_iter().chain(edge_scenes()).collect();
    let mut checked = 0;
    for (name, src) in &scenes {
        if !src.starts_with(B3) || !names.iter().any(|n| src.contains(n)) {
            continue;
        }
        let scene = load_text(name, src).unwrap();
        let a = analysis::analyze(&scene, &analysis::Options::default());
        let f = a.scene();
        let (exact_in, exact_out) = match f.exactness() {
            Exactness::Exact => (true, true),
            Exactness::ExactOutside => (false, true),
            _ => continue,
        };
        let Some(sb) = f.surface.aabb else { continue };
        let mut bx = sb;
        for k in 0..3 {
            bx.min[k] -= 0.3;
            bx.max[k] += 0.3;
        }
        let ev = NodeEval::new(&scene);
        let field = |p: &[f64]| ev.field(p);
        let zs = ZeroSet::sample(&field, &bx, 3, 40);
        let h = zs.resolution();
        let mut rng = Rng::new(name.len() as u64 + 11);
        for _ in 0..400 {
            let x: Vec<f64> = (0..3).map(|k| rng.range(bx.min[k], bx.max[k])).collect();
            let v = field(&x);
            let d = zs.distance(&x);
            assert!(
                v.abs() <= d + h + slack(v),
                "{name}: |f| = {} > d + h = {d} + {h} at {x:?}",
                v.abs()
            );
            if (v > 0.0 && exact_out) || (v < 0.0 && exact_in) {
                assert!(
                    v.abs() >= d - h - slack(v),
                    "{name}: |f| = {} < d - h = {d} - {h} at {x:?}",
                    v.abs()
                );
            }
        }
        checked += 1;
    }
    assert!(checked > 2 * (names.len() - 1), "{checked} scenes checked");
}

#[test]
fn constants_are_the_f32_values_the_program_holds() {
    // (1e8 + 1.0) - 1e8 folds to 0 as in f32 (f64 would give 1), the largest f32 as printed
    // is a literal, and a radius of 0.1 is the f32 0.1 (slightly above 0.1) everywhere: in
    // the f64 reference and in the analysis' boxes.
    let path = crate::support::data_dir().join("ok/f32_constants.sdf");
    let scene = crate::support::load_file(&path).unwrap();
    let r = 0.1f32 as f64;
    let ev = NodeEval::new(&scene);
    assert_eq!(ev.field(&[1.0, 0.0]), 1.0 - r);
    let a = analysis::analyze(&scene, &analysis::Options::default());
    let inside = a.scene().inside.aabb.expect("a disc has an inside box");
    assert!(inside.max[0] >= r && inside.min[0] <= -r, "{inside:?}");
    // A param value is its nearest f32 too: 0.1 lies in a range that starts at 0.1.
    let src =
        "param r: f32 = 0.5 in [0.1, 1.0];\nscene(p: vec2) -> f32 { return sd_circle(p, r); }";
    let scene = load_text("range.sdf", src).unwrap();
    assert_eq!(scene.params[0].range, Some((r, 1.0)));
}

/// σ(δ) of two zero sets in the plane, each a circle `(cx, cy, r)` or a line `(px, py, angle)`,
/// by brute force: both sampled at spacing δ/400, the points within δ/2 of the analytic
/// F ∩ G dropped, the nearest remaining pair among points within δ of the other set.
fn brute_sigma(f: Zero2, g: Zero2, meet: &[[f64; 2]], delta: f64) -> f64 {
    brute_sigma_sets(&[f], &[g], meet, delta)
}

/// [`brute_sigma`] for zero sets made of several pieces (a box's four segments).
fn brute_sigma_sets(f: &[Zero2], g: &[Zero2], meet: &[[f64; 2]], delta: f64) -> f64 {
    let step = delta / 400.0;
    let distance = |set: &[Zero2], p: [f64; 2]| {
        set.iter()
            .map(|z| z.distance(p))
            .fold(f64::INFINITY, f64::min)
    };
    let piece = |s: Zero2, other: &[Zero2]| -> Vec<[f64; 2]> {
        let (n, at): (usize, Box<dyn Fn(usize) -> [f64; 2]>) = match s {
            Zero2::Seg(a, b) => {
                let n = (dist2(a, b) / step) as usize + 1;
                (
                    n + 1,
                    Box::new(move |i| {
                        let t = i as f64 / n as f64;
                        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
                    }),
                )
            }
            Zero2::Circle(c, r) => {
                let n = (std::f64::consts::TAU * r / step) as usize;
                (
                    n,
                    Box::new(move |i| {
                        let t = std::f64::consts::TAU * i as f64 / n as f64;
                        [c[0] + r * t.cos(), c[1] + r * t.sin()]
                    }),
                )
            }
            Zero2::Line(o, u) => {
                let n = (8.0 / step) as usize;
                (
                    n,
                    Box::new(move |i| {
                        let t = -4.0 + 8.0 * i as f64 / n as f64;
                        [o[0] + t * u[0], o[1] + t * u[1]]
                    }),
                )
            }
        };
        (0..n)
            .map(at)
            .filter(|p| meet.iter().all(|q| dist2(*p, *q) >= delta / 2.0))
            .filter(|p| distance(other, *p) < delta)
            .collect()
    };
    let pts = |s: &[Zero2], other: &[Zero2]| -> Vec<[f64; 2]> {
        s.iter().flat_map(|z| piece(*z, other)).collect()
    };
    let (pf, pg) = (pts(f, g), pts(g, f));
    let mut best = delta;
    for p in &pf {
        for q in &pg {
            best = best.min(dist2(*p, *q));
        }
    }
    best
}

#[derive(Clone, Copy)]
enum Zero2 {
    Circle([f64; 2], f64),
    Line([f64; 2], [f64; 2]),
    /// The segment from the first point to the second (a box is four).
    Seg([f64; 2], [f64; 2]),
}

impl Zero2 {
    fn distance(self, p: [f64; 2]) -> f64 {
        match self {
            Zero2::Circle(c, r) => (dist2(p, c) - r).abs(),
            Zero2::Line(o, u) => ((p[0] - o[0]) * u[1] - (p[1] - o[1]) * u[0]).abs(),
            Zero2::Seg(a, b) => {
                let (u, w) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
                let t = ((u[0] * w[0] + u[1] * w[1]) / (u[0] * u[0] + u[1] * u[1])).clamp(0.0, 1.0);
                dist2(p, [a[0] + t * u[0], a[1] + t * u[1]])
            }
        }
    }
}

/// The edges of the rectangle of half-extents `e` turned by `angle` about its centre `c`:
/// the zero set of `sd_box(rotate(p - c, -angle), e)`.
fn box_edges(c: [f64; 2], e: [f64; 2], angle: f64) -> Vec<Zero2> {
    let (co, si) = (angle.cos(), angle.sin());
    let corner = |x: f64, y: f64| [c[0] + co * x - si * y, c[1] + si * x + co * y];
    let k = [
        corner(-e[0], -e[1]),
        corner(e[0], -e[1]),
        corner(e[0], e[1]),
        corner(-e[0], e[1]),
    ];
    (0..4).map(|i| Zero2::Seg(k[i], k[(i + 1) % 4])).collect()
}

/// Where a line `o + t u` crosses the segments of a box (the segments' interiors).
fn line_meets_box(o: [f64; 2], u: [f64; 2], edges: &[Zero2]) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for e in edges {
        let Zero2::Seg(a, b) = *e else { continue };
        let v = [b[0] - a[0], b[1] - a[1]];
        let cross = u[0] * v[1] - u[1] * v[0];
        // o + t u = a + s v.
        let w = [a[0] - o[0], a[1] - o[1]];
        let s = (w[0] * u[1] - w[1] * u[0]) / cross;
        if (0.0..=1.0).contains(&s) {
            out.push([a[0] + s * v[0], a[1] + s * v[1]]);
        }
    }
    out
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Whether a claimed Theorem 1 precision is at most the paper's value (2.2) computed with
/// the exact σ(δ) and the exact diameter, and no more than 2% below it.
fn matches_the_paper(claimed: f64, sigma_exact: f64, diam: f64, q: f64) -> Result<(), String> {
    let paper = 0.25 * sigma_exact / diam * q;
    if claimed > paper * (1.0 + 1e-9) + 1e-15 {
        return Err(format!("claims {claimed}, above the paper's {paper}"));
    }
    if claimed < 0.98 * paper {
        return Err(format!("claims {claimed}, far below the paper's {paper}"));
    }
    Ok(())
}

/// A scene, its two zero sets in the plane, F ∩ G, and the bounded zero set's diameter.
type T1Case = (&'static str, String, Zero2, Zero2, Vec<[f64; 2]>, f64);

#[test]
fn theorem1_is_the_papers_bound_with_the_exact_sigma() {
    // Each case: the scene, the zero sets in the plane (a 3D case by its cross-section
    // through the sphere's centre), F ∩ G, the diameter of the bounded operand's zero set.
    let c = |x: f64, y: f64, r: f64| Zero2::Circle([x, y], r);
    let h = (0.81f64 - 0.09).sqrt();
    let lens_meet = [[0.6 - h, 0.0], [0.6 + h, 0.0]];
    let horizontal = Zero2::Line([0.0, 0.0], [1.0, 0.0]);
    // Two circles: centres (0, 0) and (1.2, 0.5), radii 1 and 0.7.
    let (d, r1, r2) = (1.3f64, 1.0f64, 0.7f64);
    let a = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let hh = (r1 * r1 - a * a).sqrt();
    let e = [1.2 / d, 0.5 / d];
    let m = [a * e[0], a * e[1]];
    let two_meet = [
        [m[0] - hh * e[1], m[1] + hh * e[0]],
        [m[0] + hh * e[1], m[1] - hh * e[0]],
    ];
    let sub_meet = {
        // |p| = 1 and |p - (0.9, 0)| = 0.6: x = (1 + 0.81 - 0.36) / 1.8.
        let x = (1.0 + 0.81 - 0.36) / 1.8;
        let y = (1.0f64 - x * x).sqrt();
        [[x, y], [x, -y]]
    };
    let cases: Vec<T1Case> = vec![
        (
            "disc cut by a half-plane",
            scene2(
                "return max(sd_circle(p - vec2(0.6, 0.3), 0.9), sd_plane(p, vec2(0.0, 1.0), 0.0));",
            ),
            c(0.6, 0.3, 0.9),
            horizontal,
            lens_meet.to_vec(),
            1.8,
        ),
        (
            "the same as raw math",
            scene2(
                "let x = p.x - 0.6; let y = p.y - 0.3; return max(sqrt(x * x + y * y) - 0.9, p.y);",
            ),
            c(0.6, 0.3, 0.9),
            horizontal,
            lens_meet.to_vec(),
            1.8,
        ),
        (
            "the same with length",
            scene2(
                "return op_intersect(length(p - vec2(0.6, 0.3)) - 0.9, dot(p, vec2(0.0, 1.0)));",
            ),
            c(0.6, 0.3, 0.9),
            horizontal,
            lens_meet.to_vec(),
            1.8,
        ),
        (
            "the same with dot",
            scene2("let v = p - vec2(0.6, 0.3); return max(sqrt(dot(v, v)) - 0.9, p.y);"),
            c(0.6, 0.3, 0.9),
            horizontal,
            lens_meet.to_vec(),
            1.8,
        ),
        (
            "two discs",
            scene2("return max(sd_circle(p, 1.0), sd_circle(p - vec2(1.2, 0.5), 0.7));"),
            c(0.0, 0.0, 1.0),
            c(1.2, 0.5, 0.7),
            two_meet.to_vec(),
            1.4,
        ),
        (
            "a disc minus a disc",
            scene2("return op_subtract(sd_circle(p, 1.0), sd_circle(p - vec2(0.9, 0.0), 0.6));"),
            c(0.0, 0.0, 1.0),
            c(0.9, 0.0, 0.6),
            sub_meet.to_vec(),
            2.0,
        ),
        (
            "a ball cut by a half-space",
            scene3("return max(sd_sphere(p - vec3(0.2, 0.3, 0.1), 0.9), p.y);"),
            c(0.6, 0.3, 0.9),
            horizontal,
            lens_meet.to_vec(),
            1.8,
        ),
    ];
    for (name, src, f, g, meet, diam) in &cases {
        let scene = load_text(name, src).unwrap();
        for delta in [analysis::DEFAULT_DELTA, 0.05] {
            let opts = analysis::Options {
                delta: Some(delta),
                ..Default::default()
            };
            let a = analysis::analyze(&scene, &opts);
            let p = a
                .scene()
                .precision()
                .unwrap_or_else(|| panic!("{name}: no precision"));
            assert_eq!(p.rule, Rule::T1S3, "{name}");
            assert_eq!(p.status, Status::Proven, "{name}");
            assert_eq!(p.region, Region::AwayFrom { delta }, "{name}");
            let sigma = brute_sigma(*f, *g, meet, delta);
            if let Err(e) = matches_the_paper(p.value, sigma, *diam, 1.0) {
                panic!("{name} at δ = {delta}: {e}");
            }
            // The check can fail: a bound 1.5 times too large is caught.
            assert!(
                matches_the_paper(1.5 * p.value, sigma, *diam, 1.0).is_err(),
                "{name}: a 1.5x bound passes"
            );
        }
        // And the claim survives the sampled soundness checks.
        check(name, src);
    }
}

#[test]
fn theorem1_with_a_box_is_the_papers_bound_with_the_exact_sigma() {
    // A box is four segments: its σ is certified (rule S3) and its diameter is its
    // diagonal. Each case: the scene, the box's centre, half-extents and turn, the line
    // `o + t u` that bounds the half-plane.
    type BoxCase = (
        &'static str,
        String,
        [f64; 2],
        [f64; 2],
        f64,
        [f64; 2],
        [f64; 2],
    );
    let a = 0.4f64;
    let cases: Vec<BoxCase> = vec![
        (
            "a box cut by a half-plane",
            scene2("return max(sd_box(p - vec2(0.1, 0.2), vec2(0.5, 0.3)), p.y - 0.3);"),
            [0.1, 0.2],
            [0.5, 0.3],
            0.0,
            [0.0, 0.3],
            [1.0, 0.0],
        ),
        (
            "a turned box cut by a tilted half-plane",
            scene2(
                "return max(sd_box(rotate(p - vec2(-0.1, 0.1), -0.4), vec2(0.6, 0.25)), sd_plane(p, vec2(0.6, 0.8), -0.05));",
            ),
            [-0.1, 0.1],
            [0.6, 0.25],
            a,
            // 0.6 x + 0.8 y = 0.05: through (0.03, 0.04), along (0.8, -0.6).
            [0.03, 0.04],
            [0.8, -0.6],
        ),
        (
            "the box minus a half-plane, through a translate",
            scene2(
                "return op_subtract(sd_box(translate(p, vec2(0.1, 0.2)), vec2(0.5, 0.3)), 0.2 - p.x);",
            ),
            [0.1, 0.2],
            [0.5, 0.3],
            0.0,
            [0.2, 0.0],
            [0.0, 1.0],
        ),
    ];
    for (name, src, c, e, turn, o, u) in &cases {
        let edges = box_edges(*c, *e, *turn);
        let meet = line_meets_box(*o, *u, &edges);
        assert_eq!(meet.len(), 2, "{name}");
        let diam = 2.0 * (e[0] * e[0] + e[1] * e[1]).sqrt();
        let line = [Zero2::Line(*o, *u)];
        let scene = load_text(name, src).unwrap();
        for delta in [analysis::DEFAULT_DELTA, 0.05] {
            let opts = analysis::Options {
                delta: Some(delta),
                ..Default::default()
            };
            let a = analysis::analyze(&scene, &opts);
            let p = a
                .scene()
                .precision()
                .unwrap_or_else(|| panic!("{name}: no precision"));
            assert_eq!(p.rule, Rule::T1S3, "{name}");
            assert_eq!(p.status, Status::Proven, "{name}");
            assert_eq!(p.region, Region::AwayFrom { delta }, "{name}");
            let sigma = brute_sigma_sets(&edges, &line, &meet, delta);
            if let Err(err) = matches_the_paper(p.value, sigma, diam, 1.0) {
                panic!("{name} at δ = {delta}: {err}");
            }
            assert!(
                matches_the_paper(1.5 * p.value, sigma, diam, 1.0).is_err(),
                "{name}: a 1.5x bound passes"
            );
        }
        check(name, src);
    }
}

#[test]
fn closer_factors_and_positive_factors_hold() {
    // A disc times a positive modulation: L5 needs the field's range, C2 does not, and gives
    // a smaller closer factor (1.5 against L5's 2.6); P4b keeps a precision of 1.1.
    let src = scene2("return sd_circle(p, 1.0) * (1.3 + 0.2 * sin(3.0 * p.x));");
    let s = load_text("closer", &src).unwrap();
    let a = analysis::analyze(&s, &analysis::Options::default());
    let f = a.scene();
    let (q, rule) = f.closer_factor().expect("a closer factor");
    assert_eq!(rule, Rule::C2);
    assert!(
        (q - 1.5).abs() < 1e-6 && f.lipschitz().is_some_and(|l| l > q),
        "{q}"
    );
    let p = f.precision().expect("a precision");
    assert_eq!(p.rule, Rule::P4b);
    assert!((p.value - 1.1).abs() < 1e-6, "{}", p.value);
    check("closer", &src);
    // Without bounds there is no Lipschitz bound at all, but the closer factor stays, and
    // normalising divides by it.
    let src = "scene(p: vec2) -> f32 { return sd_circle(p, 1.0) * (1.3 + 0.2 * sin(3.0 * p.x)); }";
    let s = load_text("closer_unbounded", src).unwrap();
    let opts = analysis::Options {
        normalize: true,
        ..Default::default()
    };
    let a = analysis::analyze(&s, &opts);
    let n = a.normalize.expect("a normalisation plan");
    assert!((n.divisor - 1.5).abs() < 1e-6);
    assert!(a.scene().lipschitz().is_none());
    assert!(a
        .scene()
        .closer_factor()
        .is_some_and(|(q, _)| q <= 1.0 + 1e-9));
}

/// The facts of a scene's field.
fn scene_facts(name: &str, src: &str) -> Facts {
    let s = load_text(name, src).unwrap_or_else(|e| panic!("{name}: {e}"));
    analysis::analyze(&s, &analysis::Options::default())
        .scene()
        .clone()
}

/// The extreme ratio |f| / d over the domain against the brute-force reference distance d
/// (resolution h): the largest |f| / (d + h) (`largest`), or the smallest |f| / (d - h) over
/// points with d > 2h where `region` holds. Random points, then a pattern search from the
/// five most extreme: a hunt for the steepest (or flattest) point, not a sample. The
/// reference keeps only points where the field is 0 to 1e-6: a jump across 0 without a
/// zero (a shape cut by its cell's face) is a sign change the grid would take for one.
fn hunt_ratio(name: &str, src: &str, largest: bool, region: Region) -> (f64, Vec<f64>) {
    let scene = load_text(name, src).unwrap_or_else(|e| panic!("{name}: {e}"));
    let dom = scene.bounds.expect("bounds");
    let dim = scene.dim;
    let ev = NodeEval::new(&scene);
    let field = |p: &[f64]| ev.field(p);
    let margin = 0.25 * (dom.max[0] - dom.min[0]);
    let mut big = dom;
    for k in 0..dim {
        big.min[k] -= margin;
        big.max[k] += margin;
    }
    let zs = ZeroSet::sample(&field, &big, dim, if dim == 2 { 384 } else { 48 });
    let h = zs.resolution();
    let zeros: Vec<[f64; 3]> = zs
        .points()
        .into_iter()
        .filter(|z| field(&z[..dim]).abs() <= 1e-6)
        .collect();
    assert!(zeros.len() > 10, "{name}: no zero set");
    let tree = sdfc::analysis::reference::KdTree::new(zeros);
    let ratio = |p: &[f64]| -> Option<f64> {
        let v = field(p);
        let mut q = [0.0; 3];
        q[..dim].copy_from_slice(p);
        let d = tree.nearest(&q);
        let inside = match region {
            Region::Everywhere => true,
            Region::Outside => v > 0.0,
            Region::Inside => v < 0.0,
            Region::AwayFrom { delta } => d - h >= delta,
        };
        if largest {
            Some(v.abs() / (d + h))
        } else {
            (inside && d > 2.0 * h).then(|| v.abs() / (d - h))
        }
    };
    let score = |r: f64| if largest { r } else { -r };
    let mut rng = Rng::new(0x4a11 ^ name.len() as u64);
    let mut starts: Vec<(f64, Vec<f64>)> = Vec::new();
    for _ in 0..3000 {
        let p: Vec<f64> = (0..dim)
            .map(|k| rng.range(dom.min[k], dom.max[k]))
            .collect();
        if let Some(r) = ratio(&p) {
            starts.push((score(r), p));
        }
    }
    starts.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut best = starts[0].clone();
    for (s0, p0) in starts.into_iter().take(5) {
        let (mut s, mut p) = (s0, p0);
        let mut step = 0.05 * (dom.max[0] - dom.min[0]);
        while step > 1e-4 {
            let mut moved = false;
            for k in 0..dim {
                for sign in [-1.0, 1.0] {
                    let mut q = p.clone();
                    q[k] = (q[k] + sign * step).clamp(dom.min[k], dom.max[k]);
                    if let Some(r) = ratio(&q) {
                        if score(r) > s {
                            (s, p, moved) = (score(r), q, true);
                        }
                    }
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        if s > best.0 {
            best = (s, p);
        }
    }
    (score(best.0), best.1)
}

/// Repetitions and mirrors of shapes that stay in their cells (rules M10, M11, C3):
/// each claim is checked against the reference and then hunted: the steepest point for the
/// closer factor, the flattest for the precision.
#[test]
fn repetition_and_mirror_inside_their_cells_are_sound() {
    // (name, scene, rule, seamless: a centred shape symmetric in every repeated axis, whose
    // copies meet across the faces, so the field is 1-Lipschitz)
    let cases: Vec<(&str, String, Rule, bool)> = vec![
        // An off-centre disc: no symmetry, so the nearest copy is often a neighbour's.
        ("rep_off_centre", scene2("return sd_circle(rep(p, vec2(1.0)) - vec2(0.2, 0.1), 0.2);"), Rule::M10, false),
        ("rep_box_translated", scene2("return sd_box(rep(p + vec2(0.3, 0.0), vec2(1.0, 0.8)), vec2(0.3, 0.15));"), Rule::M10, true),
        ("rep_limited_2d", scene2("return sd_box(rep_limited(p, 0.8, vec2(2.0, 1.0)) - vec2(0.1, 0.0), vec2(0.2, 0.25));"), Rule::M10, false),
        ("rep_limited_one_axis", scene2("return sd_circle(rep_limited(p, 1.0, vec2(1.0, 0.0)) - vec2(0.0, 0.4), 0.3);"), Rule::M10, true),
        ("rep_of_mirror", scene2("let q = rep(p, vec2(1.2)); return sd_circle(vec2(abs(q.x) - 0.3, q.y), 0.2);"), Rule::M10, true),
        // Centred but not symmetric in y: the triangle's copies jump at the y faces.
        ("rep_triangle_centred", scene2("return sd_equilateral_triangle(rep(p, vec2(1.0)), 0.2);"), Rule::M10, false),
        ("rep3_torus", scene3("return sd_torus(rep(p, vec3(2.0)), vec2(0.5, 0.2));"), Rule::M10, true),
        ("rep_swizzled", scene2("let q = rep(p.yx, vec2(1.0, 1.5)); return sd_box(q.yx - vec2(0.1, -0.1), vec2(0.2, 0.3));"), Rule::M10, false),
        ("mirror_off_axis", scene2("return sd_box(mirror_x(p) - vec2(0.9, 0.3), vec2(0.4, 0.5));"), Rule::M11, true),
        ("mirror_both", scene2("return sd_circle(abs(p) - vec2(0.8, 0.6), 0.5);"), Rule::M11, true),
        ("mirror_negated", scene2("return sd_circle(vec2(-abs(p.x) + 0.7, p.y), 0.4);"), Rule::M11, true),
        ("rep3_off_centre", scene3("return sd_sphere(rep(p, vec3(2.0)) - vec3(0.3, 0.0, 0.2), 0.5);"), Rule::M10, false),
        ("rep3_columns", scene3("let c = rep(p.xz, vec2(2.0)); return sd_box(vec3(c.x, p.y, c.y) - vec3(0.2, 0.0, 0.0), vec3(0.3, 1.0, 0.4));"), Rule::M10, false),
        ("rep3_columns_centred", scene3("let c = rep(p.xz, vec2(2.0)); return sd_capped_cylinder(vec3(c.x, p.y - 0.3, c.y), 1.0, 0.4);"), Rule::M10, true),
        ("mirror3", scene3("return sd_sphere(mirror_z(p) - vec3(0.0, 0.2, 0.9), 0.6);"), Rule::M11, true),
    ];
    for (name, src, rule, seamless) in &cases {
        let f = scene_facts(name, src);
        let p = f
            .precision()
            .unwrap_or_else(|| panic!("{name}: no precision: {f:?}"));
        assert_eq!(p.rule, *rule, "{name}");
        assert_eq!(p.value, 1.0, "{name}");
        if !seamless {
            // A repetition jumps across the cell faces: no Lipschitz bound, a closer factor.
            assert!(f.lipschitz().is_none(), "{name}");
            assert_eq!(f.closer.map(|c| c.1), Some(Rule::M10), "{name}");
        } else {
            assert!(f.lipschitz().is_some_and(|l| l <= 1.0 + 1e-9), "{name}");
            assert_eq!(analysis::exactness_name(&f), "exact", "{name}");
        }
        let tally = check(name, src);
        assert!(tally.distance_points > 100, "{name}: {tally:?}");
        let (lo, at) = hunt_ratio(name, src, false, p.region);
        assert!(
            lo >= p.value * (1.0 - 1e-6),
            "{name}: |f| / d = {lo} at {at:?}"
        );
        let (q, _) = f.closer_factor().expect("a closer factor");
        let (hi, at) = hunt_ratio(name, src, true, Region::Everywhere);
        assert!(
            hi <= q * (1.0 + 1e-6),
            "{name}: |f| / d = {hi} > Q = {q} at {at:?}"
        );
        if name.contains("off_centre") {
            // The closer factor is needed: somewhere the own copy is farther than another.
            assert!(
                hi > 1.05,
                "{name}: a repetition without a steep point: {hi}"
            );
        }
    }
}

/// rule C3 with the unions of repetitions: a closer factor through min and max, precision
/// outside through M1.
#[test]
fn unions_of_repetitions_keep_a_closer_factor() {
    let cases = [
        (
            "two_lattices",
            scene2("return min(sd_circle(rep(p, vec2(1.0)) - vec2(0.1, 0.0), 0.25), sd_box(rep(p + vec2(0.5), vec2(1.0)), vec2(0.1, 0.2)));"),
            Region::Outside,
        ),
        (
            "lattice_and_plane",
            scene3("return min(sd_sphere(rep(p, vec3(1.5)) - vec3(0.2, 0.0, 0.0), 0.4), p.y + 1.2);"),
            Region::Outside,
        ),
        (
            "notched",
            scene2("let q = rep(p, vec2(1.0)); return max(sd_rhombus(q - vec2(0.05, 0.0), vec2(0.4, 0.25)), -sd_circle(mirror_y(q) - vec2(0.0, 0.3), 0.1));"),
            Region::Inside,
        ),
    ];
    for (name, src, region) in &cases {
        let f = scene_facts(name, src);
        let (q, rule) = f.closer_factor().expect("a closer factor");
        assert_eq!(rule, Rule::C3, "{name}");
        let p = f.precision().expect("a precision");
        assert_eq!(p.region, *region, "{name}");
        check(name, src);
        let (hi, at) = hunt_ratio(name, src, true, Region::Everywhere);
        assert!(
            hi <= q * (1.0 + 1e-6),
            "{name}: |f| / d = {hi} > Q = {q} at {at:?}"
        );
        let (lo, at) = hunt_ratio(name, src, false, p.region);
        assert!(
            lo >= p.value * (1.0 - 1e-6),
            "{name}: |f| / d = {lo} at {at:?}"
        );
    }
}

/// The hypotheses are the point: a shape that reaches its cell's face or the mirror plane
/// gets no M10 / M11 claim, and the reference shows that the claim would be false there.
#[test]
fn shapes_crossing_their_cell_or_mirror_claim_nothing() {
    let cases = [
        // The disc reaches x = 0.6 past the face at 0.5: its part there is the neighbour's.
        (
            "rep_crossing",
            scene2("return sd_circle(rep(p, vec2(1.0)) - vec2(0.3, 0.0), 0.3);"),
        ),
        // Touching the face exactly: no margin, no claim.
        (
            "rep_touching",
            scene2("return sd_box(rep(p, vec2(1.0)), vec2(0.5, 0.2));"),
        ),
        (
            "rep3_crossing",
            scene3("return sd_sphere(rep(p, vec3(2.0)) - vec3(0.0, 0.0, 0.6), 0.8);"),
        ),
        // Two overlapping halves of a disc folded onto each other.
        (
            "mirror_crossing",
            scene2("return sd_circle(mirror_x(p) - vec2(0.3, 0.0), 0.5);"),
        ),
        (
            "mirror3_crossing",
            scene3("return sd_sphere(mirror_y(p) - vec3(0.0, 0.5, 0.0), 1.2);"),
        ),
    ];
    for (name, src) in &cases {
        let f = scene_facts(name, src);
        let rule = f.precision().map(|p| p.rule);
        assert!(
            !matches!(rule, Some(Rule::M10 | Rule::M11)),
            "{name}: claims {rule:?}"
        );
        check(name, src);
        if *name != "rep_touching" {
            // The mutation: precision 1 is false for these fields.
            let (lo, at) = hunt_ratio(name, src, false, Region::Everywhere);
            assert!(
                lo < 0.95,
                "{name}: |f| / d = {lo} at {at:?}: the hypothesis would not matter"
            );
        }
    }
}

/// `rotate_axis` with a constant unit axis and angle is affine (the cross product with a
/// constant and a constant vector times an affine scalar stay affine), so a shape rotated
/// by it keeps its facts (rules L3, P1); with an axis of f32 constants that is unit only to
/// rounding the claims hold within it, and every claim is sampled.
#[test]
fn rotate_axis_is_an_isometry() {
    let exact =
        scene3("return sd_box(rotate_axis(p, vec3(0.0, 1.0, 0.0), 0.5), vec3(0.5, 0.3, 0.4));");
    let f = scene_facts("rotate_axis_y", &exact);
    assert_eq!(analysis::exactness_name(&f), "exact");
    // (scene, the bound expected: 1 for an isometry, else only a finite one)
    for (name, src, isometry) in [
        ("rotate_axis_y", exact.clone(), true),
        ("rotate_axis_oblique", scene3("return sd_box(rotate_axis(p, vec3(0.6, 0.8, 0.0), 1.1), vec3(0.5, 0.3, 0.4));"), false),
        ("rotate_axis_normalized", scene3("return sd_torus(rotate_axis(p - vec3(0.2, 0.0, 0.0), normalize(vec3(1.0, 1.0, 1.0)), 0.7), vec2(0.8, 0.25));"), false),
        ("cross_of_points", scene3("return length(cross(p, vec3(0.0, 0.0, 1.0))) - 0.5;"), true),
    ] {
        let f = scene_facts(name, &src);
        let l = f.lipschitz().unwrap_or_else(|| panic!("{name}: no Lipschitz bound"));
        assert!(!isometry || l <= 1.0 + 1e-9, "{name}: {l}");
        check(name, &src);
    }
    // The mutation: a varying axis is no rotation, and no precision is claimed.
    let src = scene3(
        "return sd_box(rotate_axis(p, normalize(vec3(1.0, p.x, 0.5)), 0.8), vec3(0.5, 0.3, 0.4));",
    );
    assert!(scene_facts("rotate_axis_varying", &src)
        .precision()
        .is_none());
    check("rotate_axis_varying", &src);
}

/// Rule M10's seamless case rests on the primitives' symmetries (`symmetric_axes`): each
/// claimed axis is checked on sampled points, f(.., -x_i, ..) = f(.., x_i, ..) exactly,
/// and a shape that is not symmetric is shown to jump across a face.
#[test]
fn declared_shape_symmetries_hold() {
    use sdfc::stdlib::Shape;
    let cases: Vec<(Shape, String)> = vec![
        (Shape::Ball, scene3("return sd_sphere(p, 0.7);")),
        (Shape::Box, scene3("return sd_box(p, vec3(0.5, 0.3, 0.2));")),
        (
            Shape::RoundBox,
            scene3("return sd_round_box(p, vec3(0.5, 0.3, 0.2), 0.1);"),
        ),
        (
            Shape::BoxFrame,
            scene3("return sd_box_frame(p, vec3(0.5, 0.3, 0.4), 0.05);"),
        ),
        (Shape::Torus, scene3("return sd_torus(p, vec2(0.6, 0.2));")),
        (
            Shape::CappedCylinder,
            scene3("return sd_capped_cylinder(p, 0.5, 0.3);"),
        ),
        (Shape::Link, scene3("return sd_link(p, 0.3, 0.35, 0.1);")),
        (
            Shape::HexPrism,
            scene3("return sd_hex_prism(p, vec2(0.5, 0.3));"),
        ),
        (Shape::Octahedron, scene3("return sd_octahedron(p, 0.7);")),
        (
            Shape::Rhombus,
            scene2("return sd_rhombus(p, vec2(0.5, 0.3));"),
        ),
        (Shape::Hexagon, scene2("return sd_hexagon(p, 0.5);")),
        (
            Shape::VerticalCapsule,
            scene3("return sd_vertical_capsule(p, 0.8, 0.3);"),
        ),
        (
            Shape::Cone,
            scene3("return sd_cone(p, vec2(0.5, 0.866), 1.0);"),
        ),
        (
            Shape::RoundCone,
            scene3("return sd_round_cone(p, 0.4, 0.2, 1.0);"),
        ),
        (
            Shape::CappedTorus,
            scene3("return sd_capped_torus(p, vec2(0.866, 0.5), 0.6, 0.15);"),
        ),
        (
            Shape::EquilateralTriangle,
            scene2("return sd_equilateral_triangle(p, 0.5);"),
        ),
        (Shape::Star5, scene2("return sd_star5(p, 0.6, 0.5);")),
        (
            Shape::Arc,
            scene2("return sd_arc(p, vec2(0.866, 0.5), 0.6, 0.1);"),
        ),
    ];
    let mut rng = Rng::new(0x5e77);
    for (shape, src) in &cases {
        let mask = analysis::symmetric_axes(*shape);
        assert!(mask != 0, "{shape:?}");
        let scene = load_text("sym", src).unwrap();
        let ev = NodeEval::new(&scene);
        let dim = scene.dim;
        for _ in 0..2000 {
            let p: Vec<f64> = (0..dim).map(|_| rng.range(-1.5, 1.5)).collect();
            for i in 0..dim {
                if mask & (1 << i) == 0 {
                    continue;
                }
                let mut q = p.clone();
                q[i] = -q[i];
                let (a, b) = (ev.field(&p), ev.field(&q));
                assert!(a == b, "{shape:?}: f({p:?}) = {a} but f({q:?}) = {b}");
            }
        }
    }
    // The mutation: the triangle is not symmetric in y, and its repetition jumps at the
    // face y = 0.5 (a steep pair no Lipschitz bound survives).
    let src = scene2("return sd_equilateral_triangle(rep(p, vec2(1.0)), 0.2);");
    let scene = load_text("tri", &src).unwrap();
    let ev = NodeEval::new(&scene);
    let (a, b) = (ev.field(&[0.0, 0.5 - 1e-4]), ev.field(&[0.0, 0.5 + 1e-4]));
    assert!((a - b).abs() > 100.0 * 2e-4, "{a} {b}");
}

/// rule M5: a revolution of an exact 2D shape is exact when the shape stays on the side of
/// the axis that `length(p.xz) - o` reaches (u >= -o), or when o = 0 and the shape is
/// symmetric in u; each claim is sampled and hunted, and a shape that reaches past the
/// axis claims nothing, where the reference shows the claim would be false.
#[test]
fn revolutions_of_exact_shapes_off_the_axis_are_exact() {
    let cases = [
        (
            "rim",
            scene3("return sd_round_box(revolve(p, 1.2), vec2(0.2, 0.35), 0.05);"),
        ),
        ("ring", scene3("return sd_circle(revolve(p, 0.8), 0.3);")),
        (
            "hub_symmetric",
            scene3("return sd_box(revolve(p, 0.0), vec2(0.35, 0.45));"),
        ),
        (
            "disc_symmetric",
            scene3("return sd_hexagon(revolve(p, 0.0), 0.5);"),
        ),
        (
            "touching_axis",
            scene3("return sd_box(revolve(p, 0.5), vec2(0.5, 0.2));"),
        ),
        (
            "moved",
            scene3("return sd_circle(revolve(rotate_x(p - vec3(0.1, 0.2, 0.0), 0.4), 0.9), 0.25);"),
        ),
    ];
    for (name, src) in &cases {
        let f = scene_facts(name, src);
        let p = f
            .precision()
            .unwrap_or_else(|| panic!("{name}: no precision: {f:?}"));
        assert_eq!((p.rule, p.value), (Rule::M5, 1.0), "{name}");
        assert_eq!(analysis::exactness_name(&f), "exact", "{name}");
        let tally = check(name, src);
        assert!(tally.distance_points > 100, "{name}: {tally:?}");
        let (lo, at) = hunt_ratio(name, src, false, p.region);
        assert!(lo >= 1.0 - 1e-6, "{name}: |f| / d = {lo} at {at:?}");
    }
    let crossing = [
        ("box_past_axis", scene3("return sd_box(revolve(p, 0.3), vec2(0.5, 0.4));")),
        ("triangle_at_axis", scene3("return sd_triangle(revolve(p, 0.0), vec2(-0.4, -0.3), vec2(0.5, -0.3), vec2(0.1, 0.5));")),
    ];
    for (name, src) in &crossing {
        let f = scene_facts(name, src);
        let rule = f.precision().map(|p| p.rule);
        assert!(!matches!(rule, Some(Rule::M5)), "{name}: claims {rule:?}");
        check(name, src);
    }
    // The mutation: past the axis the box's part at u < -o is never reached, so on the
    // axis the solid (r <= 0.8, |y| <= 0.4) is 0.4 deep where the field says 0.2.
    let scene = sdfc::load("box_past_axis.sdf", &crossing[0].1).expect("load");
    let f = sdfc::eval::eval_f64(&scene, &[0.0, 0.0, 0.0]).expect("eval");
    assert!((f + 0.2).abs() < 1e-6 && f.abs() < 0.95 * 0.4, "{f}");
}
