//! `sdfc facts FILE [--format human|json] [--normalize]`

use std::path::PathBuf;

use serde_json::{json, Value};

use sdfc::analysis::{self, Analysis, BoxFact, Facts, Rule, Status};
use sdfc::diagnostic::ColorChoice;
use sdfc::ir::NodeId;
use sdfc::span::SourceMap;

use crate::common;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Human,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.sdf` file.
    pub file: PathBuf,
    #[arg(long, value_enum, default_value_t = Format::Human)]
    pub format: Format,
    /// Divide the field by its Lipschitz bound when that exceeds 1, and report the divisor.
    #[arg(long)]
    pub normalize: bool,
    /// Theorem 1's δ, the distance from the surface beyond which its precision holds: the
    /// tracer's tolerance ε (hence the alias); default 1e-3.
    #[arg(long, visible_alias = "epsilon", value_name = "D", value_parser = common::positive)]
    pub delta: Option<f64>,
    /// Do not prove over the bounds by subdivision (rules D1-D13): the rules' facts only.
    #[arg(long)]
    pub no_prove: bool,
    /// The prover's budget in box evaluations (default 250000); its cap on instructions
    /// evaluated (36 million by default) grows in proportion.
    #[arg(long, value_name = "N")]
    pub prove_budget: Option<usize>,
}

fn box_json(b: &BoxFact) -> Value {
    match b.aabb {
        Some(a) => json!({ "min": a.min, "max": a.max, "rule": analysis::rule_text(b.rule) }),
        None => Value::Null,
    }
}

fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

fn claim_json(c: &analysis::prove::Claim) -> Value {
    use analysis::prove::Claim;
    match c {
        Claim::Proven {
            value,
            boxes,
            depth,
        } => json!({ "status": "proven", "value": value, "boxes": boxes, "depth": depth }),
        Claim::Unknown { why, at } => json!({
            "status": "unknown",
            "why": why.describe(),
            "at": { "min": at.min, "max": at.max },
        }),
        Claim::NotAsked => json!({ "status": "not asked" }),
    }
}

/// The JSON object of a proof over the bounds.
pub fn proof_json(p: &analysis::prove::Proof) -> Value {
    json!({
        "lipschitz": claim_json(&p.lipschitz),
        "outside": claim_json(&p.outside),
        "inside": claim_json(&p.inside),
        "witness": p.witness.map(|w| json!({ "a": w.a, "b": w.b, "slope": w.slope })),
        "evals": p.evals,
        "depth": p.depth,
        "seconds": p.seconds,
    })
}

/// The JSON object of one node's facts.
pub fn facts_json(f: &Facts) -> Value {
    let precision = match f.precision() {
        Some(p) => {
            let mut o = json!({
                "value": p.value,
                "region": p.region.name(),
                "rule": p.rule,
                "status": p.status.name(),
            });
            if let Status::Estimated { samples } = p.status {
                o["samples"] = json!(samples);
            }
            o
        }
        None => Value::Null,
    };
    let w = f.ty.width();
    let range: Vec<Value> = f.range[..w]
        .iter()
        .map(|r| json!([num(r.lo()), num(r.hi())]))
        .collect();
    json!({
        "type": f.ty.name(),
        "lipschitz": f.lipschitz().map(num).unwrap_or(Value::Null),
        "lipschitz_rule": analysis::rule_text(f.lipschitz_rule),
        "precision": precision,
        "exactness": analysis::exactness_name(f),
        "inside": box_json(&f.inside),
        "outside": box_json(&f.outside),
        "surface": box_json(&f.surface),
        "range": range,
        "contact": f.contact.map(|c| json!({
            "delta": c.delta, "sigma": c.sigma, "angle_degrees": c.angle.to_degrees(), "samples": c.samples,
            "resolution": c.resolution,
            "status": if c.certified { "proven" } else { "estimated" },
            "rule": if c.certified { Rule::S3 } else { Rule::S2 },
        })),
        "stretch": f.warp.map(|w| json!({
            "upper": f.lipschitz().map(num).unwrap_or(Value::Null),
            "lower": w.lower, "bijective": w.bijective, "rule": w.rule,
        })),
        "closer": f.closer_factor().map(|(q, rule)| json!({ "value": q, "rule": rule })),
        "normalized_by": f.normalized_by,
    })
}

/// A named sub-expression: a `let` name bound to a node of the field graph, with the
/// one-based line and column where that node starts.
struct Named {
    name: String,
    id: NodeId,
    line: usize,
    column: usize,
}

/// The named sub-expressions in graph (evaluation) order, every binding of a shadowed name
/// included.
fn named(files: &SourceMap, scene: &sdfc::Scene) -> Vec<Named> {
    let g = &scene.field.graph;
    let text = files.text(scene.file);
    // Line starts once, so many names cost a search each, not a scan of the file each.
    let starts: Vec<usize> = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    g.nodes()
        .filter_map(|(id, _)| {
            let name = g.name(id)?;
            let span = g.span(id);
            let offset = if span.file == scene.file {
                (span.start as usize).min(text.len())
            } else {
                0
            };
            let line = starts.partition_point(|&s| s <= offset);
            let start = starts[line - 1];
            let column = text
                .get(start..offset)
                .map(|t| t.trim_start_matches('\u{feff}').chars().count() + 1)
                .unwrap_or(1);
            Some(Named {
                name: name.to_string(),
                id,
                line,
                column,
            })
        })
        .collect()
}

pub fn document(files: &SourceMap, scene: &sdfc::Scene, a: &Analysis) -> Value {
    let all = named(files, scene);
    // `named`: one entry per name, the last binding (as before `lets`); `lets`: every one.
    let mut subs = serde_json::Map::new();
    for n in &all {
        subs.insert(n.name.clone(), facts_json(a.node(n.id)));
    }
    let lets: Vec<Value> = all
        .iter()
        .map(|n| {
            json!({
                "name": n.name,
                "line": n.line,
                "column": n.column,
                "facts": facts_json(a.node(n.id)),
            })
        })
        .collect();
    json!({
        "scene": facts_json(a.scene()),
        "domain": a.domain.map(|d| json!({ "min": d.min, "max": d.max })),
        "normalize": a.normalize.map(|n| json!({ "divisor": n.divisor, "rule": n.rule })),
        "proof": a.proof.as_ref().map(proof_json),
        "named": subs,
        "lets": lets,
    })
}

pub fn run(args: Args, color: ColorChoice) -> u8 {
    let mut files = SourceMap::new();
    let scene = match common::load(&mut files, &args.file, color) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let opts = analysis::Options {
        normalize: args.normalize,
        delta: args.delta,
        prove: common::prove_budget(&scene, args.no_prove, args.prove_budget),
        ..analysis::Options::default()
    };
    let a = analysis::analyze(&scene, &opts);
    match args.format {
        Format::Json => println!("{:#}", document(&files, &scene, &a)),
        Format::Human => {
            let mut out = analysis::describe("scene", a.scene());
            if let Some(n) = a.normalize {
                out.push_str(&format!(
                    "\n    normalised: divided by {} (rule {})",
                    n.divisor, n.rule
                ));
            }
            if let Some(p) = &a.proof {
                out.push('\n');
                out.push_str(&analysis::prove::describe(p));
            } else if a.domain.is_none() && !args.no_prove {
                out.push_str("\n    proof: no domain to prove on (add `bounds box(MIN, MAX);` to prove facts over it)");
            }
            let all = named(&files, &scene);
            let mut bindings: std::collections::HashMap<&str, usize> = Default::default();
            for n in &all {
                *bindings.entry(n.name.as_str()).or_default() += 1;
            }
            for n in &all {
                // A shadowed name says which binding it is.
                let label = if bindings[n.name.as_str()] > 1 {
                    format!("{} (line {})", n.name, n.line)
                } else {
                    n.name.clone()
                };
                out.push('\n');
                out.push_str(&analysis::describe(&label, a.node(n.id)));
            }
            println!("{out}");
        }
    }
    common::OK
}
