//! Scene generators and points shared by the benchmarks (and the peer comparison).
#![allow(dead_code)]

/// The value after `name` on the command line (`--runs 5`), or `default`.
pub fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// splitmix64: fixed seeds, so every run measures the same scenes and points.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// A number printed with three decimals, as the source will contain it.
    fn num(&mut self, lo: f64, hi: f64) -> f64 {
        self.num_to(lo, hi, 3)
    }

    /// A number rounded to `decimals` places.
    fn num_to(&mut self, lo: f64, hi: f64, decimals: usize) -> f64 {
        let scale = 10f64.powi(decimals as i32);
        (self.range(lo, hi) * scale).round() / scale
    }
}

/// A sphere: centre and radius, exactly as written in the generated source.
pub type Sphere = ([f64; 3], f64);

/// `n` spheres in `[-3, 3]^3`, radii in `[0.1, 0.5]`.
pub fn spheres(n: usize, seed: u64) -> Vec<Sphere> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let c = [rng.num(-3.0, 3.0), rng.num(-3.0, 3.0), rng.num(-3.0, 3.0)];
            (c, rng.num(0.1, 0.5))
        })
        .collect()
}

/// The union (a chain of `min`) of the spheres.
pub fn sphere_union_source(spheres: &[Sphere]) -> String {
    let mut src = String::from("scene(p: vec3) -> f32 {\n    let d0 = 1e30;\n");
    for (i, (c, r)) in spheres.iter().enumerate() {
        src.push_str(&format!(
            "    let d{} = min(d{i}, sd_sphere(p - vec3({:.3}, {:.3}, {:.3}), {:.3}));\n",
            i + 1,
            c[0],
            c[1],
            c[2],
            r
        ));
    }
    src.push_str(&format!("    return d{};\n}}\n", spheres.len()));
    src
}

/// A random CSG tree over `n_prims` primitives (spheres, boxes, tori, capsules, each
/// moved and some rotated), combined pairwise by union, intersection, subtraction and
/// smooth union, as a balanced tree of `let`s.
pub fn csg_source(n_prims: usize, seed: u64) -> String {
    csg_source_decimals(n_prims, seed, 3)
}

/// [`csg_source`] with every generated number written to `decimals` places. With three,
/// large scenes repeat many constants, which the IR shares (hash-consing), so the IR grows
/// more slowly than the source; with six, nearly every constant is new and the IR, the
/// source and the calls all grow in step.
pub fn csg_source_decimals(n_prims: usize, seed: u64, decimals: usize) -> String {
    let d = decimals;
    let mut rng = Rng(seed);
    let mut src = String::from("scene(p: vec3) -> f32 {\n");
    let mut names: Vec<String> = Vec::new();
    for i in 0..n_prims {
        let (cx, cy, cz) = (
            rng.num_to(-3.0, 3.0, d),
            rng.num_to(-3.0, 3.0, d),
            rng.num_to(-3.0, 3.0, d),
        );
        let q = format!("(p - vec3({cx:.d$}, {cy:.d$}, {cz:.d$}))");
        let prim = match rng.next() % 4 {
            0 => format!("sd_sphere({q}, {:.d$})", rng.num_to(0.1, 0.6, d)),
            1 => format!(
                "sd_box(rotate_y({q}, {:.d$}), vec3({:.d$}, {:.d$}, {:.d$}))",
                rng.num_to(0.0, 3.1, d),
                rng.num_to(0.1, 0.5, d),
                rng.num_to(0.1, 0.5, d),
                rng.num_to(0.1, 0.5, d)
            ),
            2 => format!(
                "sd_torus({q}, vec2({:.d$}, {:.d$}))",
                rng.num_to(0.3, 0.6, d),
                rng.num_to(0.05, 0.2, d)
            ),
            _ => format!(
                "sd_capsule({q}, vec3(0.0), vec3({:.d$}, {:.d$}, {:.d$}), {:.d$})",
                rng.num_to(-0.5, 0.5, d),
                rng.num_to(-0.5, 0.5, d),
                rng.num_to(-0.5, 0.5, d),
                rng.num_to(0.05, 0.2, d)
            ),
        };
        src.push_str(&format!("    let a{i} = {prim};\n"));
        names.push(format!("a{i}"));
    }
    let mut level = 0;
    while names.len() > 1 {
        let mut next = Vec::new();
        for (j, pair) in names.chunks(2).enumerate() {
            let name = format!("l{level}_{j}");
            let e = match pair {
                [a, b] => match rng.next() % 4 {
                    0 => format!("op_union({a}, {b})"),
                    1 => format!(
                        "op_smooth_union({a}, {b}, {:.d$})",
                        rng.num_to(0.05, 0.3, d)
                    ),
                    2 => format!("op_intersect({a}, {b})"),
                    _ => format!("op_subtract({a}, {b})"),
                },
                [a] => a.clone(),
                _ => unreachable!(),
            };
            src.push_str(&format!("    let {name} = {e};\n"));
            next.push(name);
        }
        names = next;
        level += 1;
    }
    src.push_str(&format!("    return {};\n}}\n", names[0]));
    src
}

/// `n` points in `[-4, 4]^3`, as three coordinate slices.
pub fn points(n: usize, seed: u64) -> [Vec<f64>; 3] {
    let mut rng = Rng(seed);
    let mut out: [Vec<f64>; 3] = Default::default();
    for _ in 0..n {
        for o in &mut out {
            o.push(rng.range(-4.0, 4.0));
        }
    }
    out
}

/// A 2D union of `n` small intersections (a disc cut by a box, each its own Theorem 1
/// site), with bounds: the shape whose analysis once grew with the square of `n`.
pub fn intersections_source(n: usize, seed: u64) -> String {
    let mut rng = Rng(seed);
    let mut src = String::from("bounds box(vec2(-4.0), vec2(4.0));\nscene(p: vec2) -> f32 {\n");
    src.push_str("    let d0 = 1e30;\n");
    for i in 0..n {
        let (x, y) = (rng.num(-3.0, 3.0), rng.num(-3.0, 3.0));
        let r = rng.num(0.1, 0.3);
        src.push_str(&format!(
            "    let d{} = min(d{i}, max(sd_circle(p - vec2({x:.3}, {y:.3}), {r:.3}), sd_box(p - vec2({:.3}, {y:.3}), vec2({:.3}))));\n",
            i + 1,
            x + 0.5 * r,
            r,
        ));
    }
    src.push_str(&format!("    return d{n};\n}}\n"));
    src
}

/// A page of generated lettering, 2D: `rows` lines of `cols` glyphs, each glyph the union
/// of four strokes (segments of width 0.02, arcs and small bars), all glyphs in one union.
/// The shape of a page of text drawn as an SDF: thousands of tape instructions of small
/// parts, most of them far from any one point.
pub fn lettering_source(rows: usize, cols: usize, seed: u64) -> String {
    let mut rng = Rng(seed);
    let mut src = String::from("bounds box(vec2(-1.0), vec2(1.0));\n\nscene(p: vec2) -> f32 {\n");
    let cell = 1.8 / cols.max(rows) as f64;
    let mut names = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let gx = -0.9 + (c as f64 + 0.5) * cell;
            let gy = 0.9 - (r as f64 + 0.5) * cell;
            let h = 0.35 * cell;
            let mut strokes = Vec::new();
            for _ in 0..4 {
                let pt = |rng: &mut Rng| (gx + rng.range(-h, h), gy + rng.range(-h, h));
                let s = match rng.next() % 3 {
                    0 => {
                        let (ax, ay) = pt(&mut rng);
                        let (bx, by) = pt(&mut rng);
                        format!(
                            "sd_segment(p, vec2({ax:.4}, {ay:.4}), vec2({bx:.4}, {by:.4})) - {:.4}",
                            0.06 * cell
                        )
                    }
                    1 => {
                        let (cx, cy) = pt(&mut rng);
                        let a = rng.range(0.5, 2.8);
                        format!(
                            "sd_arc(p - vec2({cx:.4}, {cy:.4}), vec2({:.4}, {:.4}), {:.4}, {:.4})",
                            a.sin(),
                            a.cos(),
                            0.5 * h,
                            0.06 * cell
                        )
                    }
                    _ => {
                        let (cx, cy) = pt(&mut rng);
                        format!(
                            "sd_box(p - vec2({cx:.4}, {cy:.4}), vec2({:.4}, {:.4}))",
                            rng.range(0.05, 0.4) * h,
                            0.06 * cell
                        )
                    }
                };
                strokes.push(s);
            }
            let name = format!("g{}", names.len());
            src.push_str(&format!(
                "    let {name} = min(min({}, {}), min({}, {}));\n",
                strokes[0], strokes[1], strokes[2], strokes[3]
            ));
            names.push(name);
        }
    }
    // A balanced union of the glyphs.
    let mut level = names;
    let mut k = 0;
    while level.len() > 1 {
        let mut next = Vec::new();
        for pair in level.chunks(2) {
            if pair.len() == 2 {
                let name = format!("u{k}");
                k += 1;
                src.push_str(&format!(
                    "    let {name} = min({}, {});\n",
                    pair[0], pair[1]
                ));
                next.push(name);
            } else {
                next.push(pair[0].clone());
            }
        }
        level = next;
    }
    src.push_str(&format!("    return {};\n}}\n", level[0]));
    src
}
