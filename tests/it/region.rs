//! Region evaluation: the interval of the tape over a box holds every value the point
//! evaluator returns in it (f64 and f32, rounding included), and the tape simplified for
//! a box gives the full tape's bits at every point of the box. Every test scene, random
//! boxes of many sizes, params at their values and over their declared ranges.

use std::path::PathBuf;

use sdfc::eval::tape::region::{Interval, Region};
use sdfc::eval::tape::{Program, Real, Tape, Workspace};

use crate::support::*;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

fn scenes() -> Vec<PathBuf> {
    let mut files = sdf_files(&examples_dir());
    for dir in ["ok", "eval", "tape", "stiff", "lint"] {
        files.extend(sdf_files(&data_dir().join(dir)));
    }
    files
}

/// A random box in or around `[lo, hi]`: widths from the whole domain down to a few
/// units of roundoff, some on an axis, some degenerate (a point).
fn random_box(rng: &mut Rng, lo: [f64; 3], hi: [f64; 3]) -> [[f64; 2]; 3] {
    let size = 10f64.powf(-rng.range(0.0, 6.0));
    std::array::from_fn(|k| {
        let span = (hi[k] - lo[k]).max(1e-3) * 1.2;
        let w = span * size * rng.unit();
        let c = lo[k] - 0.1 * span + rng.unit() * span;
        match rng.next() % 16 {
            0 => [0.0, w],
            1 => [-w, 0.0],
            2 => [c, c],
            _ => [c - 0.5 * w, c + 0.5 * w],
        }
    })
}

struct Check<'a, R: Real> {
    name: &'a str,
    prog: &'a Program<R>,
    region: Region<R>,
    ws: Workspace<R>,
    ws_simple: Workspace<R>,
    failures: Vec<String>,
    decided: usize,
    evaluated: usize,
    full_ops: usize,
    simple_ops: usize,
}

impl<'a, R: Real> Check<'a, R> {
    fn new(name: &'a str, prog: &'a Program<R>) -> Self {
        Check {
            name,
            prog,
            region: Region::new(),
            ws: Workspace::new(),
            ws_simple: Workspace::new(),
            failures: Vec::new(),
            decided: 0,
            evaluated: 0,
            full_ops: 0,
            simple_ops: 0,
        }
    }

    /// Evaluates the box, then `n` points in it (corners included) with the full and the
    /// simplified program.
    fn run(&mut self, bx: [[f64; 2]; 3], rng: &mut Rng, n: usize) {
        let b: [[R; 2]; 3] = bx.map(|[l, h]| [R::from_f64(l), R::from_f64(h)]);
        // The box in R: its ends rounded, the points drawn between them.
        let iv: Interval<R> = self.prog.eval_region(&mut self.region, b);
        let simple = self.prog.simplify(&self.region);
        self.decided += self.region.decided();
        self.evaluated += 1;
        self.full_ops += self.prog.steps().len();
        self.simple_ops += simple.steps().len();
        let mut pts: [Vec<R>; 3] = Default::default();
        for i in 0..n {
            for k in 0..3 {
                let [l, h] = b[k];
                let v = match i {
                    0 => l,
                    1 => h,
                    _ if i < 8 => {
                        if (i >> k) & 1 == 1 {
                            h
                        } else {
                            l
                        }
                    }
                    _ => {
                        let t = R::from_f64(rng.unit());
                        let v = l + (h - l) * t;
                        if v < l {
                            l
                        } else if v > h {
                            h
                        } else {
                            v
                        }
                    }
                };
                pts[k].push(v);
            }
        }
        let mut full = vec![R::ZERO; n];
        let mut simp = vec![R::ZERO; n];
        let inputs = [&pts[0][..], &pts[1][..], &pts[2][..]];
        if let Err(e) = self.prog.eval_points(&mut self.ws, inputs, &mut full) {
            self.failures.push(format!("{}: {e}", self.name));
            return;
        }
        if let Err(e) = simple.eval_points(&mut self.ws_simple, inputs, &mut simp) {
            self.failures.push(format!("{}: {e}", self.name));
            return;
        }
        for i in 0..n {
            let p = [pts[0][i], pts[1][i], pts[2][i]];
            if !iv.contains(full[i]) && self.failures.len() < 20 {
                self.failures.push(format!(
                    "{} ({}): value {:?} at {p:?} outside the box's interval {iv:?}, box {bx:?}",
                    self.name,
                    R::NAME,
                    full[i]
                ));
            }
            if full[i].bits() != simp[i].bits() && self.failures.len() < 20 {
                self.failures.push(format!(
                    "{} ({}): simplified program gives {:?}, full {:?} at {p:?}, box {bx:?}",
                    self.name,
                    R::NAME,
                    simp[i],
                    full[i]
                ));
            }
        }
    }
}

pub(crate) fn check_scene<R: Real>(
    name: &str,
    scene: &sdfc::Scene,
    prog: &Program<R>,
    ranges: bool,
    seed: u64,
) -> (Vec<String>, usize, usize, usize, usize) {
    let (lo, hi) = match scene.bounds {
        Some(b) => (b.min, b.max),
        None => ([-3.0; 3], [3.0; 3]),
    };
    let mut rng = Rng(seed);
    let mut c = Check::new(name, prog);
    if ranges {
        for (i, p) in scene.params.iter().enumerate() {
            if let Some((l, h)) = p.range {
                c.region.set_param_range(i, l, h);
            }
        }
    }
    for _ in 0..60 {
        let bx = random_box(&mut rng, lo, hi);
        c.run(bx, &mut rng, 24);
    }
    (c.failures, c.decided, c.evaluated, c.full_ops, c.simple_ops)
}

#[test]
fn intervals_hold_every_point_value_and_simplified_tapes_are_bit_exact() {
    let files = scenes();
    assert!(files.len() > 80, "too few scenes: {}", files.len());
    let mut failures = Vec::new();
    let (mut decided, mut boxes, mut full, mut simple) = (0, 0, 0, 0);
    for (n, path) in files.iter().enumerate() {
        let name = display_name(path);
        let Ok(scene) = load_file(path) else {
            continue; // lint cases that are meant not to load
        };
        let tape = Tape::new(&scene);
        for (f, d, b, fo, so) in [
            check_scene(&name, &scene, tape.program64(), false, n as u64),
            check_scene(&name, &scene, tape.program32(), false, n as u64 + 7),
        ] {
            failures.extend(f);
            decided += d;
            boxes += b;
            full += fo;
            simple += so;
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The check must have exercised simplification, not only evaluated boxes.
    assert!(boxes > 5000, "{boxes} boxes");
    assert!(
        decided > 500,
        "only {decided} choices decided over {boxes} boxes"
    );
    assert!(
        simple < full,
        "simplification dropped nothing: {simple} of {full} steps"
    );
}

#[test]
fn params_over_their_declared_ranges_hold_for_every_value() {
    let mut failures = Vec::new();
    let mut any = 0;
    for (n, path) in scenes().iter().enumerate() {
        let name = display_name(path);
        let Ok(scene) = load_file(path) else {
            continue;
        };
        if !scene.params.iter().any(|p| p.range.is_some()) {
            continue;
        }
        any += 1;
        // Each param moved across its range: the box's interval (taken over the whole range)
        // must still hold the values, and the simplified tape (valid for the whole range)
        // must still be bit-exact.
        for t in [0.0, 0.37, 1.0] {
            let mut tape = Tape::new(&scene);
            for (i, p) in scene.params.iter().enumerate() {
                if let Some((l, h)) = p.range {
                    let v = l + t * (h - l);
                    tape.set_param(i, [v; 4]);
                }
            }
            let (f, ..) = check_scene(&name, &scene, tape.program64(), true, n as u64);
            failures.extend(f);
            let (f, ..) = check_scene(&name, &scene, tape.program32(), true, n as u64 + 3);
            failures.extend(f);
        }
    }
    assert!(any >= 3, "only {any} scenes with ranged params");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_decided_union_keeps_one_side_and_an_undecided_one_both() {
    let scene = load_text(
        "u.sdf",
        "scene(p: vec2) -> f32 { return min(length(p - vec2(-2.0, 0.0)) - 0.5, length(p - vec2(2.0, 0.0)) - 0.5); }",
    )
    .expect("loads");
    let tape = Tape::new(&scene);
    let prog = tape.program64();
    let mut region = Region::new();
    // Near the left circle: the right one cannot win.
    let iv = prog.eval_region(&mut region, [[-2.5, -1.5], [-0.5, 0.5], [0.0, 0.0]]);
    assert!(iv.lo <= -0.5 && iv.hi >= 0.2, "{iv:?}");
    assert_eq!(region.decided(), 1);
    let left = prog.simplify(&region);
    assert!(
        left.ssa_len() < prog.ssa_len() / 2 + 2,
        "{} of {}",
        left.ssa_len(),
        prog.ssa_len()
    );
    // Over both: nothing decided, nothing dropped.
    prog.eval_region(&mut region, [[-3.0, 3.0], [-1.0, 1.0], [0.0, 0.0]]);
    assert_eq!(region.decided(), 0);
    assert_eq!(prog.simplify(&region).ssa_len(), prog.ssa_len());
}

#[test]
fn a_tree_of_unions_drops_a_far_leaf_its_own_sibling_cannot() {
    // Over [-1, 1]^2: the far disc lies in [3.0, 5.1], the plane beside it in [-0.5, 3.5],
    // the near disc in [-0.5, 0.92]. Neither `min` is decided by its own operands, but the
    // tree's value is below 0.92 everywhere, so the far disc never gives it.
    let scene = load_text(
        "t.sdf",
        "scene(p: vec2) -> f32 { return min(min(length(p - vec2(4.5, 0.0)) - 0.5, 2.0 * p.y + 1.5), length(p) - 0.5); }",
    )
    .expect("loads");
    let tape = Tape::new(&scene);
    let prog = tape.program64();
    let mut region = Region::new();
    prog.eval_region(&mut region, [[-1.0, 1.0], [-1.0, 1.0], [0.0, 0.0]]);
    assert_eq!(region.decided(), 1);
    let simple = prog.simplify(&region);
    assert!(
        simple.ssa_len() + 4 <= prog.ssa_len(),
        "{} of {}",
        simple.ssa_len(),
        prog.ssa_len()
    );
    // With a second operand that is NaN where p.y < 0, the inner `min` is the far disc
    // there (NaN as the second operand loses), and the near disc wins the outer one: the
    // far disc may not be dropped, or the field would be NaN there.
    let scene = load_text(
        "n.sdf",
        "scene(p: vec2) -> f32 { return min(min(length(p - vec2(4.5, 0.0)) - 0.5, sqrt(p.y) - 0.5), length(p) - 0.5); }",
    )
    .expect("loads");
    let tape = Tape::new(&scene);
    tape.program64()
        .eval_region(&mut region, [[-1.0, 1.0], [-1.0, 1.0], [0.0, 0.0]]);
    assert_eq!(region.decided(), 0);
    // A leaf whose low end only touches the threshold may tie: at p = (0, 1) the first
    // leaf is +0 and the last -0, and the tree keeps the first. Dropping it gives -0.
    let scene = load_text(
        "z.sdf",
        "scene(p: vec2) -> f32 { return min(min(abs(p.x), 3.0 * p.y), -abs(p.x)); }",
    )
    .expect("loads");
    let tape = Tape::new(&scene);
    let prog = tape.program64();
    prog.eval_region(&mut region, [[-1.0, 1.0], [-1.0, 1.0], [0.0, 0.0]]);
    let simple = prog.simplify(&region);
    let (mut ws, mut full, mut simp) = (Workspace::new(), [1.0], [1.0]);
    prog.eval_points(&mut ws, [&[0.0], &[1.0], &[0.0]], &mut full)
        .expect("evaluates");
    simple
        .eval_points(&mut ws, [&[0.0], &[1.0], &[0.0]], &mut simp)
        .expect("evaluates");
    assert_eq!(full[0].to_bits(), 0.0f64.to_bits());
    assert_eq!(simp[0].to_bits(), full[0].to_bits(), "{simp:?}");
}

#[test]
fn operations_that_may_be_nan_or_infinite_say_so() {
    let cases = [
        ("sqrt(p.x)", [-1.0, 1.0], true),
        ("sqrt(p.x)", [0.0, 1.0], false),
        ("1.0 / p.x", [-1.0, 1.0], true),
        ("log(p.x)", [-1.0, 1.0], true),
        ("log(p.x)", [0.0, 1.0], false),
        ("pow(p.x, 0.5)", [-1.0, 1.0], true),
        ("asin(p.x)", [-2.0, 0.0], true),
        ("asin(p.x)", [-1.0, 1.0], false),
    ];
    for (expr, [lo, hi], nan) in cases {
        let src = format!("scene(p: vec2) -> f32 {{ return {expr}; }}");
        let scene = load_text("n.sdf", &src).expect("loads");
        let tape = Tape::new(&scene);
        let mut region = Region::new();
        let iv = tape
            .program64()
            .eval_region(&mut region, [[lo, hi], [0.0, 0.0], [0.0, 0.0]]);
        assert_eq!(iv.nan, nan, "{expr} over [{lo}, {hi}]: {iv:?}");
    }
}

fn scenes_2d() -> Vec<(String, sdfc::Scene)> {
    let mut out = Vec::new();
    for path in scenes() {
        if let Ok(scene) = load_file(&path) {
            if scene.dim == 2 {
                out.push((display_name(&path), scene));
            }
        }
    }
    out
}

/// A page of many small parts, like lettering (the shape of scene the tiles are for).
fn lettering() -> sdfc::Scene {
    let mut src = String::from(
        "bounds box(vec2(-1.0), vec2(1.0));\nscene(p: vec2) -> f32 {\n    let d0 = 1e3;\n",
    );
    let mut rng = Rng(11);
    for i in 0..120 {
        let (x, y) = (rng.range(-0.95, 0.95), rng.range(-0.95, 0.95));
        let part = match i % 3 {
            0 => format!(
                "sd_segment(p, vec2({x:.4}, {y:.4}), vec2({:.4}, {:.4})) - 0.01",
                x + rng.range(-0.1, 0.1),
                y + rng.range(-0.1, 0.1)
            ),
            1 => format!("sd_arc(p - vec2({x:.4}, {y:.4}), vec2(0.8, 0.6), 0.05, 0.01)"),
            _ => format!("sd_box(p - vec2({x:.4}, {y:.4}), vec2(0.04, 0.01))"),
        };
        src.push_str(&format!("    let d{} = min(d{i}, {part});\n", i + 1));
    }
    src.push_str("    return d120;\n}\n");
    load_text("lettering.sdf", &src).expect("loads")
}

#[test]
fn tiled_2d_renders_are_the_per_pixel_renders_byte_for_byte() {
    use sdfc::render::{render_with, Engine, RenderOptions, Tracing, View};
    let mut scenes = scenes_2d();
    assert!(scenes.len() >= 10, "only {} 2D scenes", scenes.len());
    scenes.push(("lettering".into(), lettering()));
    let scalar = Engine {
        tracing: Tracing::Scalar,
        skip_bounded: false,
        ..Engine::default()
    };
    let mut failures = Vec::new();
    let mut filled = 0;
    for (name, scene) in &scenes {
        for f32 in [false, true] {
            for view in [View::Shaded, View::Sign] {
                // Sizes that are no multiple of the tiles, so that edge tiles are partial.
                let opts = RenderOptions {
                    width: 300,
                    height: 173,
                    view,
                    float: sdfc::ir::FloatWidth::f32_if(f32),
                    ..RenderOptions::default()
                };
                let tiled = render_with(scene, &opts, &Engine::default(), None).expect("renders");
                let plain = render_with(scene, &opts, &scalar, None).expect("renders");
                if tiled.image != plain.image {
                    let n = tiled
                        .image
                        .rgb()
                        .iter()
                        .zip(plain.image.rgb())
                        .filter(|(a, b)| a != b)
                        .count();
                    failures.push(format!("{name} ({view:?}, f32 {f32}): {n} bytes differ"));
                }
                if view == View::Sign {
                    filled += tiled
                        .notes
                        .iter()
                        .filter(|n| !n.contains(" 0 pixels filled"))
                        .count();
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The sign view must have filled tiles from intervals, not evaluated everything.
    assert!(
        filled > scenes.len(),
        "tiles filled in only {filled} sign renders"
    );
}

#[test]
fn pruned_3d_marching_gives_the_plain_wavefronts_hits_steps_and_pixels() {
    use sdfc::render::{render_with, Engine, RenderOptions, View};
    let mut files = sdf_files(&examples_dir());
    files.extend(sdf_files(&data_dir().join("stiff")));
    let pruned = Engine {
        prune_3d: true,
        ..Engine::default()
    };
    let plain = Engine {
        prune_3d: false,
        ..Engine::default()
    };
    let mut failures = Vec::new();
    let mut checked = 0;
    for path in &files {
        let name = display_name(path);
        let Ok(scene) = load_file(path) else {
            continue;
        };
        if scene.dim != 3 {
            continue;
        }
        for f32 in [false, true] {
            // Two tile rows and partial tiles at the edges.
            let opts = RenderOptions {
                width: 72,
                height: 40,
                view: View::Shaded,
                float: sdfc::ir::FloatWidth::f32_if(f32),
                ..RenderOptions::default()
            };
            let a = render_with(&scene, &opts, &plain, None).expect("renders");
            let b = render_with(&scene, &opts, &pruned, None).expect("renders");
            checked += 1;
            if a.image != b.image || a.frame != b.frame {
                failures.push(format!("{name} (f32 {f32}): pruned marching differs"));
            }
        }
    }
    assert!(checked >= 20, "only {checked} renders compared");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_pruning_tree_cuts_a_large_scene_into_small_shared_tapes_and_leaves_small_ones_alone() {
    use sdfc::render::wavefront::Prune;
    let crowd = load_file(&examples_dir().join("crowd.sdf")).expect("crowd loads");
    let tape = Tape::new(&crowd);
    let whole = tape.program64().ssa_len();
    let (lo, hi) = ([-10.5, -0.6, -10.5], [10.5, 0.6, 10.5]);
    let tree = Prune::<f64>::build(tape.program64(), lo, hi, 3).expect("a tree for crowd");
    let st = tree.stats();
    assert!(st.leaves > 1 && st.boxes == 2 * st.leaves - 1, "{st:?}");
    // Every leaf runs a tape far smaller than the whole (on crowd, all of them differ).
    assert!(st.tapes <= st.leaves, "{st:?}");
    assert!(st.max_leaf_steps * 4 < whole, "{st:?}, whole tape {whole}");
    // The unions are decided as trees (a far object goes wherever it sits in the rows of
    // `min`s), so boxes reach a leaf's size sooner: 711 boxes; deciding each `min` by its
    // own two operands alone took 1,713.
    assert!(st.boxes < 1000, "{st:?}");
    // Leaves with equal tapes share one: along a ground plane far from a cluster of balls,
    // every leaf keeps the plane alone.
    let balls: Vec<String> = (0..80)
        .map(|i| {
            let (x, z) = (0.05 * (i % 9) as f64, 0.05 * (i / 9) as f64);
            format!("length(p - vec3({x:.2}, 0.0, {z:.2})) - 0.1")
        })
        .collect();
    let fold = balls
        .iter()
        .skip(1)
        .fold(balls[0].clone(), |acc, b| format!("min({acc}, {b})"));
    let src = format!("scene(p: vec3) -> f32 {{ return min({fold}, p.y + 5.0); }}");
    let ground = sdfc::load("ground.sdf", &src).expect("loads");
    let tape = Tape::new(&ground);
    let tree = Prune::<f64>::build(tape.program64(), [-20.0, -5.5, -20.0], [20.0, 0.5, 20.0], 3)
        .expect("a tree for the balls");
    let st = tree.stats();
    assert!(st.tapes * 2 < st.leaves, "{st:?}");
    // A scene whose whole tape is already a leaf's size gets no tree (it marches plain).
    let small = sdfc::load(
        "small.sdf",
        "scene(p: vec3) -> f32 { return length(p) - 1.0; }",
    )
    .expect("loads");
    let tape = Tape::new(&small);
    assert!(Prune::<f64>::build(tape.program64(), [-1.0; 3], [1.0; 3], 3).is_none());
}
