//! One conformance suite that every evaluator runs: the same scenes, points and
//! expectations, instantiated per evaluator by [`conformance!`]. A new evaluator gets its
//! tests by implementing [`Subject`] (a few lines of glue) and adding one line to the list
//! at the end of this file.
//!
//! Two expectations, each a test per evaluator:
//!
//! - `analytic`: the `// eval: X, Y[, Z] => V` lines of `tests/data/eval/*.sdf` (library
//!   functions against values worked out by hand), within 2e-7 in f64 (absolute plus
//!   relative: the literals are f32, so the formula runs at constants a few 1e-8 away from
//!   the decimal ones) and 1e-4 in f32;
//! - `reference`: every test scene (examples, `ok/`, `eval/`, `tape/`, `stiff/`, `lint/`),
//!   with its params at their defaults and moved within their ranges, at fixed points in
//!   and around its bounds (the origin, signed zeros, the axes, random points, large
//!   coordinates): the value the reference evaluator of the same width gives, bit for bit
//!   (any NaN equals any NaN; in f32 off x86 with SSE2, where the tape need not copy glam's
//!   `dot`, within 1e-5).
//!
//! A point evaluator answers a value. The region evaluator answers the interval of a tiny
//! box around the point (16 units of roundoff each side): it must hold the reference value
//! at the point, and for `analytic` reach the tolerance window of the analytic value, and
//! lie within it for at least 95% of the cases (so the whole line, always sound, still
//! fails; a box across a jump of the field, a cell boundary of `rep`, is soundly wide).

use std::marker::PhantomData;
use std::sync::OnceLock;

use sdfc::eval::nodes::{NodeEval, NodeEval32};
use sdfc::eval::tape::region::{Interval, Region};
use sdfc::eval::tape::{Real, Tape, Workspace};
use sdfc::eval::{BatchEval, Evaluator32, Evaluator64, PointEval};
use sdfc::Scene;

use crate::support::*;

/// What an evaluator says about a point.
enum Answer<R> {
    /// The field's value there.
    Value(R),
    /// A range holding the field's value at every point of a tiny box around it.
    Range(Interval<R>),
}

/// An evaluator under test, in one float width.
trait Subject {
    type R: Width;
    /// The answers at `pts` (a 2D scene ignores z), the params set to `params`.
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[Self::R; 3]]) -> Vec<Answer<Self::R>>;
}

/// What the suite needs of a float width: its reference evaluator and tolerance.
trait Width: Real {
    /// Analytic values must be within this, times `1 + |value|`.
    const ANALYTIC_TOL: f64;
    /// Whether the tape is bit for bit the reference in this width on this machine.
    const BIT_EXACT: bool;
    fn reference(scene: &Scene, params: &[[f64; 4]], pts: &[[Self; 3]]) -> Vec<Self>;
}

/// The answers of a point evaluator, one point at a time.
fn by_point<E: PointEval>(
    mut ev: E,
    dim: usize,
    params: &[[f64; 4]],
    pts: &[[E::R; 3]],
) -> Vec<Answer<E::R>> {
    for (i, v) in params.iter().enumerate() {
        ev.set_param(i, *v);
    }
    pts.iter()
        .map(|p| Answer::Value(ev.field(&p[..dim])))
        .collect()
}

impl Width for f64 {
    const ANALYTIC_TOL: f64 = 2e-7;
    const BIT_EXACT: bool = true;
    fn reference(scene: &Scene, params: &[[f64; 4]], pts: &[[f64; 3]]) -> Vec<f64> {
        values(Reference64::eval(scene, params, pts))
    }
}

impl Width for f32 {
    const ANALYTIC_TOL: f64 = 1e-4;
    const BIT_EXACT: bool = cfg!(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    ));
    fn reference(scene: &Scene, params: &[[f64; 4]], pts: &[[f32; 3]]) -> Vec<f32> {
        values(Reference32::eval(scene, params, pts))
    }
}

fn values<R: Real>(answers: Vec<Answer<R>>) -> Vec<R> {
    answers
        .into_iter()
        .map(|a| match a {
            Answer::Value(v) => v,
            Answer::Range(_) => unreachable!("the reference evaluators answer values"),
        })
        .collect()
}

// ---- The evaluators ----

/// `eval::Evaluator64`, the reference.
struct Reference64;
/// `eval::Evaluator32`, the reference in f32.
struct Reference32;
/// `eval::nodes::NodeEval`: every node's value at a point (what the analysis samples).
struct Nodes64;
/// `eval::nodes::NodeEval32`.
struct Nodes32;
/// The tape, one point per call (`Tape::eval`).
struct TapePoint<R>(PhantomData<R>);
/// The tape through `BatchEval`, every point in one call.
struct TapeBatch<R>(PhantomData<R>);
/// The tape's instructions one by one (`Tape::eval_unfused`).
struct TapeUnfused<R>(PhantomData<R>);
/// The tape over rayon's threads (`Tape::eval_many`).
struct TapeMany<R>(PhantomData<R>);
/// The tape with the loops of the crate's own instruction set (`Workspace::portable`).
struct TapePortable<R>(PhantomData<R>);
/// `Program::eval_points` on the tape's program.
struct ProgramPoints<R>(PhantomData<R>);
/// The program simplified for the tiny box around each point, at the point.
struct Simplified<R>(PhantomData<R>);
/// `Program::eval_region` over the tiny box around each point.
struct RegionBox<R>(PhantomData<R>);

impl Subject for Reference64 {
    type R = f64;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[f64; 3]]) -> Vec<Answer<f64>> {
        by_point(Evaluator64::new(scene), scene.dim, params, pts)
    }
}

impl Subject for Reference32 {
    type R = f32;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[f32; 3]]) -> Vec<Answer<f32>> {
        by_point(Evaluator32::new(scene), scene.dim, params, pts)
    }
}

impl Subject for Nodes64 {
    type R = f64;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[f64; 3]]) -> Vec<Answer<f64>> {
        let mut ev = NodeEval::new(scene);
        for (i, v) in params.iter().enumerate() {
            ev.set_param(i, *v);
        }
        let dim = scene.dim;
        pts.iter()
            .map(|p| Answer::Value(ev.field(&p[..dim])))
            .collect()
    }
}

impl Subject for Nodes32 {
    type R = f32;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[f32; 3]]) -> Vec<Answer<f32>> {
        let mut ev = NodeEval32::new(scene);
        for (i, v) in params.iter().enumerate() {
            ev.set_param(i, *v);
        }
        let dim = scene.dim;
        pts.iter()
            .map(|p| Answer::Value(ev.field(&p[..dim])))
            .collect()
    }
}

fn tape(scene: &Scene, params: &[[f64; 4]]) -> Tape {
    let mut tape = Tape::new(scene);
    for (i, v) in params.iter().enumerate() {
        tape.set_param(i, *v);
    }
    tape
}

/// The points as coordinate slices.
fn soa<R: Real>(pts: &[[R; 3]]) -> [Vec<R>; 3] {
    std::array::from_fn(|k| pts.iter().map(|p| p[k]).collect())
}

fn answers<R>(out: Vec<R>) -> Vec<Answer<R>> {
    out.into_iter().map(Answer::Value).collect()
}

impl<R: Width> Subject for TapePoint<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let mut ws = Workspace::new();
        let mut out = [R::ZERO];
        pts.iter()
            .map(|p| {
                tape.eval(&mut ws, &p[0..1], &p[1..2], &p[2..3], &mut out)
                    .expect("lengths match");
                Answer::Value(out[0])
            })
            .collect()
    }
}

impl<R: Width> Subject for TapeBatch<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let [xs, ys, zs] = soa(pts);
        let mut out = vec![R::ZERO; pts.len()];
        BatchEval::eval_batch(&tape, &mut Workspace::new(), &xs, &ys, &zs, &mut out)
            .expect("lengths match");
        answers(out)
    }
}

impl<R: Width> Subject for TapeUnfused<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let [xs, ys, zs] = soa(pts);
        let mut out = vec![R::ZERO; pts.len()];
        tape.eval_unfused(&mut Workspace::new(), &xs, &ys, &zs, &mut out)
            .expect("lengths match");
        answers(out)
    }
}

impl<R: Width> Subject for TapeMany<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let [xs, ys, zs] = soa(pts);
        let mut out = vec![R::ZERO; pts.len()];
        tape.eval_many(&xs, &ys, &zs, &mut out)
            .expect("lengths match");
        answers(out)
    }
}

impl<R: Width> Subject for TapePortable<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let [xs, ys, zs] = soa(pts);
        let mut out = vec![R::ZERO; pts.len()];
        tape.eval(&mut Workspace::portable(), &xs, &ys, &zs, &mut out)
            .expect("lengths match");
        answers(out)
    }
}

impl<R: Width> Subject for ProgramPoints<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let [xs, ys, zs] = soa(pts);
        let mut out = vec![R::ZERO; pts.len()];
        R::program(&tape)
            .eval_points(&mut Workspace::new(), [&xs, &ys, &zs], &mut out)
            .expect("lengths match");
        answers(out)
    }
}

/// A tiny box around `p`: 16 units of roundoff of the larger of 1 and the coordinate.
fn tiny_box<R: Real>(p: &[R; 3]) -> [[R; 2]; 3] {
    p.map(|x| {
        let h = R::from_f64(16.0 * R::EPS * x.to_f64().abs().max(1.0));
        [x - h, x + h]
    })
}

impl<R: Width> Subject for Simplified<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let prog = R::program(&tape);
        let mut region = Region::new();
        let mut ws = Workspace::new();
        let mut out = [R::ZERO];
        pts.iter()
            .map(|p| {
                prog.eval_region(&mut region, tiny_box(p));
                let simple = prog.simplify(&region);
                simple
                    .eval_points(&mut ws, [&p[0..1], &p[1..2], &p[2..3]], &mut out)
                    .expect("lengths match");
                Answer::Value(out[0])
            })
            .collect()
    }
}

impl<R: Width> Subject for RegionBox<R> {
    type R = R;
    fn eval(scene: &Scene, params: &[[f64; 4]], pts: &[[R; 3]]) -> Vec<Answer<R>> {
        let tape = tape(scene, params);
        let prog = R::program(&tape);
        let mut region = Region::new();
        pts.iter()
            .map(|p| Answer::Range(prog.eval_region(&mut region, tiny_box(p))))
            .collect()
    }
}

// ---- Scenes, points and expectations ----

/// A `// eval:` line: a point and the field's value there.
struct Case {
    line: usize,
    /// How many coordinates the line gives.
    dim: usize,
    point: [f64; 3],
    value: f64,
}

struct Loaded {
    name: String,
    scene: Scene,
    /// The param values to run with: the defaults, then moved within their ranges.
    param_sets: Vec<Vec<[f64; 4]>>,
    cases: Vec<Case>,
    /// Points in and around the scene's bounds.
    points: Vec<[f64; 3]>,
}

fn cases(path: &str, text: &str) -> Vec<Case> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let rest = l.trim().strip_prefix("// eval:")?;
            let (point, value) = rest.split_once("=>")?;
            let coords: Vec<f64> = point
                .split(',')
                .map(|x| x.trim().parse::<f64>().expect("a number"))
                .collect();
            assert!(
                (2..=3).contains(&coords.len()),
                "{path}:{}: a point has 2 or 3 coordinates",
                i + 1
            );
            let mut p = [0.0; 3];
            p[..coords.len()].copy_from_slice(&coords);
            Some(Case {
                line: i + 1,
                dim: coords.len(),
                point: p,
                value: value.trim().parse::<f64>().expect("a number"),
            })
        })
        .collect()
}

/// splitmix64: a fixed-seed generator, so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn points(scene: &Scene, seed: u64) -> Vec<[f64; 3]> {
    let (lo, hi) = match scene.bounds {
        Some(b) => (b.min, b.max),
        None => ([-3.0; 3], [3.0; 3]),
    };
    let mut pts = vec![
        [0.0; 3],
        [-0.0; 3],
        [0.5, -0.5, 1.5],
        [1.0, 2.0, -3.0],
        [1e3, -2e3, 5e2],
        [-1e6, 3e5, 2e6],
    ];
    for axis in 0..3 {
        for v in [-1.0, -0.25, 0.5, 2.0] {
            let mut p = [0.0; 3];
            p[axis] = v;
            pts.push(p);
        }
    }
    let mut rng = Rng(seed);
    while pts.len() < 64 {
        let mut p = [0.0; 3];
        for (k, x) in p.iter_mut().enumerate() {
            let pad = 0.5 * (hi[k] - lo[k]).abs().max(1.0);
            *x = rng.range(lo[k] - pad, hi[k] + pad);
        }
        if rng.next().is_multiple_of(8) {
            p[(rng.next() % 3) as usize] = 0.0;
        }
        pts.push(p);
    }
    pts
}

fn scenes() -> &'static [Loaded] {
    static SCENES: OnceLock<Vec<Loaded>> = OnceLock::new();
    SCENES.get_or_init(|| {
        let mut files = sdf_files(&examples_dir());
        for dir in ["ok", "eval", "tape", "stiff", "lint"] {
            files.extend(sdf_files(&data_dir().join(dir)));
        }
        files
            .iter()
            .map(|path| {
                let name = display_name(path);
                let text = std::fs::read_to_string(path).expect("read");
                let scene = load_file(path).unwrap_or_else(|e| panic!("{name}:\n{e}"));
                let mut param_sets = vec![scene.default_params()];
                if !scene.params.is_empty() {
                    param_sets.push(
                        scene
                            .params
                            .iter()
                            .map(|p| {
                                let (lo, hi) = p.range.unwrap_or((-1.0, 2.0));
                                p.default.map(|d| (d + 0.3 * (hi - lo)).clamp(lo, hi))
                            })
                            .collect(),
                    );
                }
                let seed = name
                    .bytes()
                    .fold(0x5eed, |h: u64, b| h.wrapping_mul(31) ^ b as u64);
                Loaded {
                    cases: cases(&name, &text),
                    points: points(&scene, seed),
                    name,
                    scene,
                    param_sets,
                }
            })
            .collect()
    })
}

fn same<R: Width>(got: R, want: R) -> bool {
    let nan = |x: R| x.partial_cmp(&x).is_none();
    if got.bits() == want.bits() || (nan(got) && nan(want)) {
        return true;
    }
    !R::BIT_EXACT && (got.to_f64() - want.to_f64()).abs() <= 1e-5 * (1.0 + want.to_f64().abs())
}

fn show<R: Real>(a: &Answer<R>) -> String {
    match a {
        Answer::Value(v) => format!("{:e}", v.to_f64()),
        Answer::Range(iv) => format!(
            "[{:e}, {:e}]{}",
            iv.lo.to_f64(),
            iv.hi.to_f64(),
            if iv.nan { " or NaN" } else { "" }
        ),
    }
}

fn to_r<R: Real>(p: &[f64; 3]) -> [R; 3] {
    p.map(R::from_f64)
}

/// Checks `S` against the analytic values of `tests/data/eval/`.
fn analytic<S: Subject>() {
    let mut failures = Vec::new();
    let mut wide = Vec::new();
    let mut n = 0;
    for s in scenes() {
        if s.cases.is_empty() {
            if s.name.starts_with("eval/") {
                failures.push(format!("{}: has no `// eval:` lines", s.name));
            }
            continue;
        }
        let pts: Vec<[S::R; 3]> = s.cases.iter().map(|c| to_r(&c.point)).collect();
        let params = &s.param_sets[0];
        let got = S::eval(&s.scene, params, &pts);
        let reference = S::R::reference(&s.scene, params, &pts);
        for ((c, a), want) in s.cases.iter().zip(&got).zip(&reference) {
            n += 1;
            if c.dim != s.scene.dim {
                failures.push(format!(
                    "{}:{}: the point has {} coordinates",
                    s.name, c.line, c.dim
                ));
                continue;
            }
            let tol = S::R::ANALYTIC_TOL * (1.0 + c.value.abs());
            let near = |x: f64| (x - c.value).abs() <= tol; // false for NaN
            let ok = match a {
                Answer::Value(v) => near(v.to_f64()),
                Answer::Range(iv) => {
                    let (lo, hi) = (iv.lo.to_f64(), iv.hi.to_f64());
                    if !(near(lo) && near(hi)) {
                        wide.push(format!("{}:{} {}", s.name, c.line, show(a)));
                    }
                    iv.contains(*want) && lo - tol <= c.value && c.value <= hi + tol
                }
            };
            if !ok {
                failures.push(format!(
                    "{}:{}: at {:?}: expected {}, got {}",
                    s.name,
                    c.line,
                    &c.point[..s.scene.dim],
                    c.value,
                    show(a)
                ));
            }
        }
    }
    assert!(n > 100, "too few analytic cases: {n}");
    // A box around a point where the field jumps or branches (a cell boundary of `rep`, a
    // select's edge) may give a wide range, soundly; most must be narrow.
    assert!(
        wide.len() * 20 <= n,
        "{} of {n} ranges are wider than the tolerance:\n{}",
        wide.len(),
        wide.join("\n")
    );
    assert!(
        failures.is_empty(),
        "{} of {n} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Checks `S` against the reference evaluator of its width on every scene.
fn reference<S: Subject>() {
    let all = scenes();
    assert!(all.len() > 100, "too few scenes: {}", all.len());
    let mut failures = Vec::new();
    let mut n = 0;
    for s in all {
        let pts: Vec<[S::R; 3]> = s.points.iter().map(to_r).collect();
        for (k, params) in s.param_sets.iter().enumerate() {
            let got = S::eval(&s.scene, params, &pts);
            let want = S::R::reference(&s.scene, params, &pts);
            assert_eq!(got.len(), pts.len(), "{}: one answer per point", s.name);
            let mut bad = 0;
            for ((p, a), w) in pts.iter().zip(&got).zip(&want) {
                n += 1;
                let ok = match a {
                    Answer::Value(v) => same(*v, *w),
                    Answer::Range(iv) => iv.contains(*w),
                };
                if !ok {
                    if bad < 3 {
                        failures.push(format!(
                            "{}{}: at {:?}: reference {:e}, got {}",
                            s.name,
                            if k > 0 { " (moved params)" } else { "" },
                            &p.map(|x| x.to_f64())[..s.scene.dim],
                            w.to_f64(),
                            show(a)
                        ));
                    }
                    bad += 1;
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures over {n} points:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// One module per evaluator, each with the suite's tests.
macro_rules! conformance {
    ($($name:ident: $subject:ty;)*) => {
        $(
            mod $name {
                #[test]
                fn analytic() {
                    super::analytic::<$subject>();
                }
                #[test]
                fn reference() {
                    super::reference::<$subject>();
                }
            }
        )*
    };
}

conformance! {
    reference_f64: super::Reference64;
    reference_f32: super::Reference32;
    nodes_f64: super::Nodes64;
    nodes_f32: super::Nodes32;
    tape_point_f64: super::TapePoint<f64>;
    tape_point_f32: super::TapePoint<f32>;
    tape_batch_f64: super::TapeBatch<f64>;
    tape_batch_f32: super::TapeBatch<f32>;
    tape_unfused_f64: super::TapeUnfused<f64>;
    tape_unfused_f32: super::TapeUnfused<f32>;
    tape_many_f64: super::TapeMany<f64>;
    tape_many_f32: super::TapeMany<f32>;
    tape_portable_f64: super::TapePortable<f64>;
    tape_portable_f32: super::TapePortable<f32>;
    program_points_f64: super::ProgramPoints<f64>;
    program_points_f32: super::ProgramPoints<f32>;
    simplified_f64: super::Simplified<f64>;
    simplified_f32: super::Simplified<f32>;
    region_f64: super::RegionBox<f64>;
    region_f32: super::RegionBox<f32>;
}
