//! The compiler's table hasher (`ir::hash::FastBuild`, `rustc-hash`'s `FxHasher`) beside
//! the standard library's default, on the workload the tables see: hash-consing the nodes
//! of large generated scenes (every node inserted once, then every node looked up).
//!
//! `cargo bench --bench hash` prints, for CSG scenes of 1,000 and 10,000 primitives and a
//! union of 20,000 spheres, nanoseconds per insert and per lookup with each hasher, the
//! best of `--runs N` (default 5), all in one run.

#[path = "common/mod.rs"]
mod common;

use std::collections::HashMap;
use std::hash::{BuildHasher, RandomState};
use std::time::Instant;

use common::arg;
use sdfc::ir::hash::FastBuild;
use sdfc::ir::Node;

/// Best (insert, lookup) nanoseconds per node over `runs` runs.
fn time<S: BuildHasher + Default>(nodes: &[Node], runs: usize) -> (f64, f64) {
    let (mut ins, mut look) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..runs {
        let mut map: HashMap<&Node, u32, S> = HashMap::with_hasher(S::default());
        let t = Instant::now();
        for (i, n) in nodes.iter().enumerate() {
            map.entry(n).or_insert(i as u32);
        }
        ins = ins.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let mut found = 0u64;
        for n in nodes {
            found += u64::from(*map.get(n).unwrap_or(&0));
        }
        look = look.min(t.elapsed().as_secs_f64());
        std::hint::black_box(found);
    }
    let n = nodes.len().max(1) as f64;
    (ins * 1e9 / n, look * 1e9 / n)
}

fn main() {
    let runs = arg("--runs", 5).max(1);
    let scenes = [
        ("csg 1000", common::csg_source_decimals(1000, 7, 6)),
        ("csg 10000", common::csg_source_decimals(10_000, 7, 6)),
        (
            "spheres 20000",
            common::sphere_union_source(&common::spheres(20_000, 3)),
        ),
    ];
    println!(
        "{:<14} {:>8} | {:>20} {:>20}",
        "scene", "nodes", "FxHasher ins/look", "std ins/look"
    );
    for (name, src) in scenes {
        let scene = match sdfc::load(name, &src) {
            Ok(s) => s,
            Err(_) => {
                println!("{name}: does not load");
                continue;
            }
        };
        let nodes: Vec<Node> = scene.field.graph.nodes().map(|(_, n)| n.clone()).collect();
        let fx = time::<FastBuild>(&nodes, runs);
        let std = time::<RandomState>(&nodes, runs);
        let cell = |(a, b): (f64, f64)| format!("{a:.1} / {b:.1} ns");
        println!(
            "{name:<14} {:>8} | {:>20} {:>20}",
            nodes.len(),
            cell(fx),
            cell(std)
        );
    }
}
