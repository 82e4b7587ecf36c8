//! `sdfc facts FILE [--format human|json] [--normalize]`

use std::path::PathBuf;

use serde_json::{json, Value};

use sdfc::analysis::{self, Analysis, BoxFact, Facts, Status};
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
}

fn box_json(b: &BoxFact) -> Value {
    match b.aabb {
        Some(a) => json!({ "min": a.min, "max": a.max, "rule": b.rule }),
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
        "lipschitz_rule": f.lipschitz_rule,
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
            "rule": if c.certified { "S3" } else { "S2" },
        })),
        "stretch": f.warp.map(|w| json!({
            "upper": f.lipschitz().map(num).unwrap_or(Value::Null),
            "lower": w.lower, "bijective": w.bijective, "rule": w.rule,
        })),
        "normalized_by": f.normalized_by,
    })
}

/// The named sub-expressions: `let` names bound to nodes of the field graph.
fn named(scene: &sdfc::Scene) -> Vec<(String, NodeId)> {
    let g = &scene.field.graph;
    g.nodes()
        .filter_map(|(id, _)| g.name(id).map(|n| (n.to_string(), id)))
        .collect()
}

pub fn document(scene: &sdfc::Scene, a: &Analysis) -> Value {
    let mut subs = serde_json::Map::new();
    for (name, id) in named(scene) {
        subs.insert(name, facts_json(a.node(id)));
    }
    json!({
        "scene": facts_json(a.scene()),
        "domain": a.domain.map(|d| json!({ "min": d.min, "max": d.max })),
        "normalize": a.normalize.map(|n| json!({ "divisor": n.divisor, "rule": n.rule })),
        "named": subs,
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
        ..analysis::Options::default()
    };
    let a = analysis::analyze(&scene, &opts);
    match args.format {
        Format::Json => println!("{:#}", document(&scene, &a)),
        Format::Human => {
            let mut out = analysis::describe("scene", a.scene());
            if let Some(n) = a.normalize {
                out.push_str(&format!(
                    "\n    normalised: divided by {} (rule {})",
                    n.divisor, n.rule
                ));
            }
            for (name, id) in named(&scene) {
                out.push('\n');
                out.push_str(&analysis::describe(&name, a.node(id)));
            }
            println!("{out}");
        }
    }
    common::OK
}
