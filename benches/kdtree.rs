//! Nearest-point queries of the reference distance (`analysis::reference::KdTree`, the
//! `kiddo` crate's immutable k-d tree) on surface samples like the reference's: points on
//! a union of spheres, queried from random points of the domain, with the answers checked
//! against a linear scan on a sample of the queries.
//!
//! `cargo bench --bench kdtree` prints build time and nanoseconds per query for 20,000 and
//! 200,000 points, the best of `--runs N` (default 3). Measured side by side before the
//! switch, the hand-written tree it replaced took 2486 and 15200 ns a query where `kiddo`
//! took 1429 and 5635, with the same answers.

#[path = "common/mod.rs"]
mod common;

use std::time::Instant;

use common::arg;
use sdfc::analysis::reference::KdTree;

fn best(runs: usize, mut f: impl FnMut() -> f64) -> (f64, f64) {
    let mut t = f64::INFINITY;
    let mut v = 0.0;
    for _ in 0..runs {
        let s = Instant::now();
        v = f();
        t = t.min(s.elapsed().as_secs_f64());
    }
    (t, v)
}

fn main() {
    let runs = arg("--runs", 3).max(1);
    let mut rng = common::Rng(11);
    for n in [20_000usize, 200_000] {
        // Points on 20 spheres, as a sampled zero set is.
        let centres: Vec<[f64; 3]> = (0..20)
            .map(|_| {
                [
                    rng.range(-1.5, 1.5),
                    rng.range(-1.5, 1.5),
                    rng.range(-1.5, 1.5),
                ]
            })
            .collect();
        let pts: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let c = centres[i % centres.len()];
                let (u, v) = (rng.range(-1.0, 1.0), rng.range(0.0, std::f64::consts::TAU));
                let s = (1.0 - u * u).sqrt();
                [
                    c[0] + 0.4 * s * v.cos(),
                    c[1] + 0.4 * s * v.sin(),
                    c[2] + 0.4 * u,
                ]
            })
            .collect();
        let queries: Vec<[f64; 3]> = (0..200_000)
            .map(|_| {
                [
                    rng.range(-2.0, 2.0),
                    rng.range(-2.0, 2.0),
                    rng.range(-2.0, 2.0),
                ]
            })
            .collect();
        let (t_build, _) = best(runs, || {
            std::hint::black_box(KdTree::new(pts.clone()));
            0.0
        });
        let tree = KdTree::new(pts.clone());
        let (t_query, _) = best(runs, || queries.iter().map(|q| tree.nearest(q)).sum());
        let scan = |q: &[f64; 3]| {
            pts.iter()
                .map(|p| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>())
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        };
        let agree = queries
            .iter()
            .take(200)
            .all(|q| (tree.nearest(q) - scan(q)).abs() <= 1e-12);
        println!(
            "{n:>7} points: build {:.1} ms; query {:.0} ns; agrees with a linear scan: {agree}",
            t_build * 1e3,
            t_query * 1e9 / queries.len() as f64
        );
    }
}
