//! The prover over the bounds (rules D0-D9) on every example, at its default budget.
//!
//! `cargo bench --bench prove` prints, per example with `bounds`: the symbolic facts' L and
//! precision, the prover's claims, its box evaluations and depth, and its time (the best of
//! `--runs N`, default 1); then the totals: how many examples end with a proven Lipschitz
//! bound (or a witness that the field is not a bound) and how many with a proven precision
//! outside the solid. The examples without bounds are counted with their symbolic facts.

#[path = "common/mod.rs"]
mod common;

use std::time::Instant;

use common::arg;
use sdfc::analysis::prove::{Budget, Claim};
use sdfc::analysis::{self, Options};

fn claim(c: &Claim) -> String {
    match c {
        Claim::Proven { value, .. } => format!("{value:.4}"),
        Claim::Unknown { why, .. } => format!("unknown ({why:?})"),
        Claim::NotAsked => "-".into(),
    }
}

fn main() {
    let runs = arg("--runs", 1).max(1);
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("examples")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "sdf"))
        .collect();
    files.sort();
    let (mut with_l, mut with_q, mut total) = (0, 0, 0);
    println!(
        "{:<14} {:>9} {:>9} | {:>22} {:>22} {:>22} | {:>13} | {:>7} {:>5} {:>8}",
        "example",
        "rules L",
        "rules q+",
        "proof L",
        "proof q outside",
        "proof q inside",
        "q+ (rule)",
        "evals",
        "depth",
        "seconds"
    );
    for path in files {
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let text = std::fs::read_to_string(&path).expect("read");
        let Ok(scene) = sdfc::load(&path.display().to_string(), &text) else {
            println!("{name:<14} does not load");
            continue;
        };
        total += 1;
        let rules = analysis::analyze(&scene, &Options::default());
        let rf = rules.scene();
        let opts = Options {
            prove: Some(Budget::for_dim(scene.dim)),
            ..Options::default()
        };
        let mut best = f64::INFINITY;
        let mut a = None;
        for _ in 0..runs {
            let t = Instant::now();
            let r = analysis::analyze(&scene, &opts);
            best = best.min(t.elapsed().as_secs_f64());
            a = Some(r);
        }
        let Some(a) = a else { continue };
        let f = a.scene();
        if f.lipschitz.is_some() || a.proof.as_ref().is_some_and(|p| p.witness.is_some()) {
            with_l += 1;
        }
        if f.q_out.is_some_and(|(q, _)| q > 0.0) {
            with_q += 1;
        }
        let num = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.4}"));
        // What the scene ends with outside: the rules over the proofs of its nodes (rule
        // D12) and of itself.
        let fin = f
            .q_out
            .map_or("-".to_string(), |(q, r)| format!("{q:.4} {r}"));
        match &a.proof {
            Some(p) => println!(
                "{name:<14} {:>9} {:>9} | {:>22} {:>22} {:>22} | {:>13} | {:>7} {:>5} {:>8.3}",
                num(rf.lipschitz),
                num(rf.q_out.map(|q| q.0)),
                match &p.witness {
                    Some(w) => format!("witness: slope {:.3e}", w.slope),
                    None => claim(&p.lipschitz),
                },
                claim(&p.outside),
                claim(&p.inside),
                fin,
                p.evals,
                p.depth,
                best
            ),
            None => println!(
                "{name:<14} {:>9} {:>9} | {:>22} {:>22} {:>22} | {:>13} |",
                num(rf.lipschitz),
                num(rf.q_out.map(|q| q.0)),
                if scene.bounds.is_none() {
                    "no bounds"
                } else {
                    "not needed"
                },
                "",
                "",
                fin
            ),
        }
    }
    println!("proven Lipschitz bound (or a witness): {with_l} of {total}");
    println!("proven precision outside the solid: {with_q} of {total}");
}
