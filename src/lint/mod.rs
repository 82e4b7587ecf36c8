//! The linter: turns the analysis' facts into findings with stable codes.
//!
//! Lints read facts only ([`crate::analysis::Analysis`]) and the spans of the nodes they
//! point at. Each finding says what to do. A comment `// sdfc: allow(CODE)` on the line of
//! a finding or the line before suppresses it; thresholds come from [`Config`] (the CLI
//! fills it from flags and from an `sdfc.toml` `[lint]` table). The codes are documented in
//! `docs/lints.md`; [`CODES`] is the table they are rendered from.

mod config;
pub mod format;

pub use config::{Config, ConfigError, MAX_CONFIG_BYTES};

use crate::analysis::{self, Analysis, Facts, Region, Status};
use crate::ir::{MathFn, NodeId, Op, Scene, Ty};
use crate::span::Span;

/// How serious a finding is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    Warning,
    Error,
}

impl Level {
    pub fn name(self) -> &'static str {
        match self {
            Level::Warning => "warning",
            Level::Error => "error",
        }
    }
}

/// One lint: a stable code, a stable name, its default level and what it means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Code {
    pub code: &'static str,
    pub name: &'static str,
    pub level: Level,
    pub summary: &'static str,
}

pub const NOT_A_BOUND: Code = Code {
    code: "SDF001",
    name: "not-a-distance-bound",
    level: Level::Error,
    summary: "the Lipschitz bound exceeds the limit: the tracer may step through the surface",
};
pub const LIPSCHITZ_UNKNOWN: Code = Code {
    code: "SDF002",
    name: "lipschitz-unknown",
    level: Level::Warning,
    summary: "no Lipschitz bound is known: the field is not known to be a distance bound",
};
pub const PRECISION_UNKNOWN: Code = Code {
    code: "SDF003",
    name: "precision-unknown",
    level: Level::Warning,
    summary: "no precision is known: no convergence guarantee for sphere tracing",
};
pub const PRECISION_LOW: Code = Code {
    code: "SDF004",
    name: "precision-below-threshold",
    level: Level::Warning,
    summary: "the precision is below the threshold: tracing may be slow",
};
pub const T1_UNBOUNDED: Code = Code {
    code: "SDF005",
    name: "theorem1-unbounded",
    level: Level::Warning,
    summary: "Theorem 1's boundedness condition is unmet: no precision for this CSG node",
};
pub const NEAR_TANGENT: Code = Code {
    code: "SDF006",
    name: "near-tangent-contact",
    level: Level::Warning,
    summary: "the operands meet at a small angle (estimated σ(δ)/δ small): the stiff case",
};
pub const REPEAT_CROSSES_CELL: Code = Code {
    code: "SDF007",
    name: "repetition-crosses-cell",
    level: Level::Error,
    summary: "a repeated shape reaches past its cell: the field overestimates the distance",
};
pub const UNGUARDED: Code = Code {
    code: "SDF008",
    name: "unguarded-operation",
    level: Level::Warning,
    summary: "a division, sqrt, log or normalize whose argument may be 0 or negative, or a constant that may not be finite in f32",
};
pub const F32_MAGNITUDE: Code = Code {
    code: "SDF009",
    name: "f32-hostile-magnitude",
    level: Level::Warning,
    summary: "features much smaller than the coordinates: f32 cannot resolve them",
};
pub const PARAM_RANGE: Code = Code {
    code: "SDF010",
    name: "param-range",
    level: Level::Warning,
    summary: "a parameter's range makes a finding fire that its default does not",
};
pub const EMPTY_INTERSECTION: Code = Code {
    code: "SDF011",
    name: "empty-intersection",
    level: Level::Warning,
    summary: "an intersection's operands cannot meet (disjoint boxes): its solid is empty",
};

/// Every lint, in code order.
pub const CODES: &[Code] = &[
    NOT_A_BOUND,
    LIPSCHITZ_UNKNOWN,
    PRECISION_UNKNOWN,
    PRECISION_LOW,
    T1_UNBOUNDED,
    NEAR_TANGENT,
    REPEAT_CROSSES_CELL,
    UNGUARDED,
    F32_MAGNITUDE,
    PARAM_RANGE,
    EMPTY_INTERSECTION,
];

/// Looks a lint up by code or name (case-insensitive).
pub fn code(name: &str) -> Option<Code> {
    CODES
        .iter()
        .copied()
        .find(|c| c.code.eq_ignore_ascii_case(name) || c.name.eq_ignore_ascii_case(name))
}

/// One finding.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub code: Code,
    /// The level after `deny` is applied.
    pub level: Level,
    pub message: String,
    /// What to do about it.
    pub help: String,
    pub span: Span,
    pub node: NodeId,
    /// How many more places (inlined calls of the same function) raise the same finding
    /// with the same message at the same span; they are reported once.
    pub more_sites: usize,
}

/// Counts over a lint run, for the summary line and the machine formats.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Summary {
    pub files: usize,
    pub errors: usize,
    pub warnings: usize,
    /// Findings per code, in code order (only codes that fired).
    pub by_code: Vec<(&'static str, usize)>,
}

impl Summary {
    /// The counts of `findings` over `files` files.
    pub fn of(files: usize, findings: &[Finding]) -> Summary {
        let count = |l: Level| findings.iter().filter(|f| f.level == l).count();
        let by_code = CODES
            .iter()
            .map(|c| (c.code, findings.iter().filter(|f| f.code == *c).count()))
            .filter(|(_, n)| *n > 0)
            .collect();
        Summary {
            files,
            errors: count(Level::Error),
            warnings: count(Level::Warning),
            by_code,
        }
    }

    /// `3 files: 1 error, 2 warnings (SDF001: 1, SDF005: 2)`.
    pub fn line(&self) -> String {
        let plural = |n: usize, w: &str| format!("{n} {w}{}", if n == 1 { "" } else { "s" });
        let mut s = format!(
            "{}: {}, {}",
            plural(self.files, "file"),
            plural(self.errors, "error"),
            plural(self.warnings, "warning")
        );
        if !self.by_code.is_empty() {
            let parts: Vec<String> = self
                .by_code
                .iter()
                .map(|(c, n)| format!("{c}: {n}"))
                .collect();
            s.push_str(&format!(" ({})", parts.join(", ")));
        }
        s
    }
}

/// Runs every lint over a scene and its facts. `source` is the scene's file text (for
/// suppression comments).
pub fn lint(scene: &Scene, analysis: &Analysis, source: &str, config: &Config) -> Vec<Finding> {
    let mut out = raw_findings(scene, analysis, config);
    // rule: a finding that only the parameters' ranges cause is reported as SDF010.
    if scene.params.iter().any(|p| p.range.is_some()) {
        let mut fixed = scene.clone();
        for p in &mut fixed.params {
            p.range = None;
        }
        let fixed_analysis = analysis::analyze(&fixed, &analysis_options(config));
        let at_default = raw_findings(&fixed, &fixed_analysis, config);
        for f in &mut out {
            // The findings about the whole field point at the node that decided, which
            // may differ at the defaults: for them the code is the cause.
            let whole = [
                NOT_A_BOUND,
                LIPSCHITZ_UNKNOWN,
                PRECISION_UNKNOWN,
                PRECISION_LOW,
            ]
            .contains(&f.code);
            let fires_anyway = at_default
                .iter()
                .any(|g| g.code == f.code && (whole || g.node == f.node));
            if !fires_anyway {
                f.message = format!(
                    "{} (only over the parameters' ranges, not at their defaults)",
                    f.message
                );
                f.help = format!("{}; or narrow the range of {}", f.help, param_names(scene));
                f.code = PARAM_RANGE;
            }
        }
    }
    let allowed = suppressions(source);
    out.retain(|f| {
        let line = line_of(source, f.span.start as usize);
        let hit = |l: usize, c: &str| {
            allowed
                .iter()
                .any(|(al, code)| *al == l && (code == c || code == "all"))
        };
        let suppressed = [f.code.code, f.code.name].iter().any(|c| {
            hit(line, &c.to_ascii_lowercase())
                || hit(line.saturating_sub(1), &c.to_ascii_lowercase())
        });
        !suppressed && !config.is_allowed(f.code)
    });
    for f in &mut out {
        f.level = config.level(f.code);
    }
    out.sort_by_key(|f| (f.span.start, f.code.code));
    dedup(out)
}

/// One finding per cause: the same code with the same message at the same span (a library
/// or user function inlined at many calls) is kept once, counting the other sites.
fn dedup(found: Vec<Finding>) -> Vec<Finding> {
    let mut out: Vec<Finding> = Vec::with_capacity(found.len());
    let mut index: std::collections::HashMap<(Span, &'static str, String), usize> =
        std::collections::HashMap::new();
    for f in found {
        let key = (f.span, f.code.code, f.message.clone());
        match index.get(&key) {
            Some(&i) => out[i].more_sites += 1,
            None => {
                index.insert(key, out.len());
                out.push(f);
            }
        }
    }
    out
}

/// The node that decided a verdict about the whole field: from the result, follow an
/// argument that has the same defect (`bad`, through `through` nodes only) down to the
/// first node whose arguments do not. That node is where the property was lost.
fn deciding(
    scene: &Scene,
    analysis: &Analysis,
    through: impl Fn(&Op) -> bool,
    bad: impl Fn(&Facts) -> bool,
) -> NodeId {
    let g = &scene.field.graph;
    let mut id = analysis.result;
    while through(&g.node(id).op) {
        let next = g.node(id).op.args().into_iter().find(|a| {
            let f = &analysis.facts[a.index()];
            f.deps.iter().any(|d| *d != 0) && bad(f)
        });
        match next {
            Some(a) if a != id => id = a,
            _ => break,
        }
    }
    id
}

/// `; it is lost here (rule R)` when the deciding node is not the field's result.
fn where_lost(analysis: &Analysis, node: NodeId, what: &str) -> String {
    if node == analysis.result {
        return String::new();
    }
    match analysis.facts[node.index()].lipschitz_rule {
        Some(rule) if what == "Lipschitz" => {
            format!("; it is lost at this expression (rule {rule})")
        }
        _ => "; it is lost at this expression".to_string(),
    }
}

/// The analysis options a lint configuration implies.
pub fn analysis_options(config: &Config) -> analysis::Options {
    analysis::Options {
        normalize: config.normalize,
        delta: Some(config.delta),
        prove: None,
        ..analysis::Options::default()
    }
}

/// [`analysis_options`] for one scene: with the prover's default budget when the
/// configuration asks for proofs.
pub fn analysis_options_for(config: &Config, scene: &Scene) -> analysis::Options {
    analysis::Options {
        prove: config
            .prove
            .then(|| analysis::prove::Budget::for_dim(scene.dim)),
        ..analysis_options(config)
    }
}

fn point_text(p: &[f64; 3], dim: usize) -> String {
    let parts: Vec<String> = p[..dim].iter().map(|v| short(*v)).collect();
    format!("({})", parts.join(", "))
}

/// Why the proof over the bounds did not decide a claim, for a lint message.
fn proof_text(
    analysis: &Analysis,
    claim: impl Fn(&analysis::prove::Proof) -> &analysis::prove::Claim,
) -> String {
    use analysis::prove::Claim;
    match analysis.proof.as_ref().map(|p| (p, claim(p))) {
        Some((p, Claim::Unknown { why, at })) => format!(
            "; the proof over the bounds ({} box evaluations) stopped at the box {} .. {}{}: {}",
            p.evals,
            point_text(&at.min, 3),
            point_text(&at.max, 3),
            if p.slice.is_some() {
                " (of the half-plane z = 0, x >= 0 that the field's symmetry about the y axis reduces the bounds to)"
            } else {
                ""
            },
            why.describe()
        ),
        _ => String::new(),
    }
}

fn param_names(scene: &Scene) -> String {
    let names: Vec<String> = scene
        .params
        .iter()
        .filter(|p| p.range.is_some())
        .map(|p| format!("`{}`", p.name))
        .collect();
    names.join(", ")
}

fn finding(code: Code, scene: &Scene, node: NodeId, message: String, help: String) -> Finding {
    Finding {
        code,
        level: code.level,
        message,
        help,
        span: scene.field.graph.span(node),
        node,
        more_sites: 0,
    }
}

fn raw_findings(scene: &Scene, analysis: &Analysis, config: &Config) -> Vec<Finding> {
    let mut out = Vec::new();
    let root = analysis.result;
    let f = analysis.scene();
    let g = &scene.field.graph;
    // The scene as a whole.
    match f.lipschitz() {
        Some(l) if l > config.max_lipschitz * (1.0 + 1e-9) => {
            let over = |x: &Facts| {
                x.lipschitz
                    .is_some_and(|k| k > config.max_lipschitz * (1.0 + 1e-9))
            };
            let at = deciding(scene, analysis, |_| true, over);
            let here = if at == root {
                String::new()
            } else {
                let k = &analysis.facts[at.index()];
                format!(
                    "; it first exceeds {} at this expression ({}, rule {})",
                    config.max_lipschitz,
                    k.lipschitz.map_or("unknown".into(), short),
                    analysis::rule_text(k.lipschitz_rule)
                )
            };
            out.push(finding(
                NOT_A_BOUND,
                scene,
                at,
                format!(
                    "the field's Lipschitz bound is {} (rule {}), above {}{here}",
                    short(l),
                    analysis::rule_text(f.lipschitz_rule),
                    config.max_lipschitz
                ),
                format!("divide the field by {} or pass --normalize", short(l)),
            ))
        }
        Some(_) => {}
        // A closer factor at most the limit is all tracing needs: |f| <= Q d, so a step of
        // f never passes the surface.
        None => match f.closer {
            Some((q, _)) if q <= config.max_lipschitz * (1.0 + 1e-9) => {}
            Some((q, rule)) => out.push(finding(
                LIPSCHITZ_UNKNOWN,
                scene,
                root,
                format!(
                    "no Lipschitz bound is known for the field, and its closer factor is {} (rule {rule}): |f| may exceed the distance up to that factor",
                    short(q)
                ),
                format!("divide the field by {} or pass --normalize", short(q)),
            )),
            None => {
                let at = deciding(scene, analysis, |_| true, |x| x.lipschitz.is_none());
                if let Some(w) = analysis.proof.as_ref().and_then(|p| p.witness) {
                    out.push(finding(
                        NOT_A_BOUND,
                        scene,
                        at,
                        format!(
                            "the field is not a distance bound: {} (found by the proof over the bounds){}",
                            w.text(scene.dim),
                            if at == root { "" } else { "; the bound is lost at this expression" }
                        ),
                        "the field changes faster than the distance there (a jump, or a slope above 1): remove the discontinuity, or divide the field by its slope".into(),
                    ))
                } else {
                    out.push(finding(
                        LIPSCHITZ_UNKNOWN,
                        scene,
                        at,
                        format!(
                            "no Lipschitz bound is known for the field{}{}",
                            where_lost(analysis, at, "Lipschitz"),
                            proof_text(analysis, |p| &p.lipschitz)
                        ),
                        lipschitz_help(analysis),
                    ))
                }
            }
        },
    }
    match f.precision().filter(|p| p.region != Region::Inside) {
        None => {
            // Through the unions and intersections at the top only: below them, an operand
            // without precision is where it was lost.
            let csg = |op: &Op| matches!(op, Op::Math(MathFn::Min | MathFn::Max, _));
            let lacks = |x: &Facts| {
                x.ty == Ty::F32
                    && x.precision()
                        .filter(|p| p.region != Region::Inside)
                        .is_none()
            };
            let at = deciding(scene, analysis, csg, lacks);
            let warped = scene.field.graph.node(at).op.args().iter().any(|a| {
                let x = &analysis.facts[a.index()];
                !matches!(x.ty, Ty::F32 | Ty::Bool)
                    && x.deps.iter().any(|d| *d != 0)
                    && !x.warp.is_some_and(|w| {
                        w.lower >= 1.0 - 1e-9 && x.lipschitz.is_some_and(|l| l <= 1.0 + 1e-9)
                    })
            });
            let help = if warped {
                "the point this shape reads is warped by a map that is not an isometry (a twist, bend, repetition or non-uniform scale changes distances), and no precision survives it: move shapes with rotations, translations and mirrors only, or add `// sdfc: allow(SDF003)`"
            } else if analysis.domain.is_some() {
                "build it from exact primitives with isometries and disjoint unions (a sum, product or smooth blend of fields has no proven precision), or add `// sdfc: allow(SDF003)`"
            } else {
                "build it from exact primitives with isometries and disjoint unions, give the scene `bounds` so Theorem 1 can apply, or add `// sdfc: allow(SDF003)`"
            };
            out.push(finding(
                PRECISION_UNKNOWN,
                scene,
                at,
                format!(
                    "no precision is known for the field outside the solid, where the tracer runs{}{}",
                    where_lost(analysis, at, "precision"),
                    proof_text(analysis, |p| &p.outside)
                ),
                help.into(),
            ))
        }
        Some(p) if matches!(p.status, Status::Estimated { .. }) => {
            let how = f
                .contact
                .filter(|c| !c.certified)
                .map(|c| {
                    format!(
                        ": σ(δ) was sampled at resolution {} (it errs low by construction, but a near miss within 2×{} of touching cannot be told from a contact)",
                        short(c.resolution),
                        short(c.resolution)
                    )
                })
                .unwrap_or_default();
            out.push(finding(
                PRECISION_UNKNOWN,
                scene,
                root,
                format!(
                    "no precision is proven outside the solid; the only one known is an estimate, {} {} (rule {}, {}){how}",
                    short(p.value),
                    region_text(p.region),
                    p.rule,
                    status_text(p.status),
                ),
                "make the operands that meet closed forms the analysis knows (circles, spheres, lines, planes: rule S3 proves σ for them), keep their surfaces apart (rule S1), or add `// sdfc: allow(SDF003)`".into(),
            ))
        }
        Some(p) if p.value < config.min_precision => out.push(finding(
            PRECISION_LOW,
            scene,
            root,
            format!(
                "the field's precision is {} {} (rule {}, {}), below {}",
                short(p.value),
                region_text(p.region),
                p.rule,
                status_text(p.status),
                config.min_precision
            ),
            "separate tangent or overlapping operands, or lower --min-precision".into(),
        )),
        Some(_) => {}
    }
    // rule: disjoint inside boxes prove an intersection empty.
    let empty = analysis::empty_solids(scene, analysis);
    for e in &empty.intersections {
        let whole = if e.node == root {
            "; it is the whole field, so the scene has no surface at all"
        } else {
            ""
        };
        out.push(finding(
            EMPTY_INTERSECTION,
            scene,
            e.node,
            format!(
                "the operands of this intersection cannot meet: their solids lie in the disjoint boxes {} and {}, so the intersection is empty{whole}",
                box_text(&e.boxes[0], scene.dim),
                box_text(&e.boxes[1], scene.dim)
            ),
            "move the operands so they overlap, or use a union (`min`, `op_union`) if both shapes are meant to be there".into(),
        ));
    }
    if empty.scene && !empty.intersections.iter().any(|e| e.node == root) {
        out.push(finding(
            EMPTY_INTERSECTION,
            scene,
            root,
            "the field's solid is empty: every part of it is an intersection whose operands cannot meet, so the scene has no surface at all".into(),
            "fix the empty intersections reported above".into(),
        ));
    }
    for (id, node) in g.nodes() {
        let nf = &analysis.facts[id.index()];
        if let Some(reason) = nf.t1_unmet {
            out.push(finding(
                T1_UNBOUNDED,
                scene,
                id,
                format!("Theorem 1 does not apply here: {reason}"),
                t1_help(analysis, node, nf),
            ));
        }
        if let Some(c) = nf.contact {
            let ratio = c.sigma / c.delta;
            let planar = (c.angle / 2.0).sin();
            if ratio < config.tangent_ratio || planar < config.tangent_ratio {
                out.push(finding(
                    NEAR_TANGENT,
                    scene,
                    id,
                    if c.certified {
                        format!(
                            "the operands meet almost tangentially: σ(δ)/δ = {} at δ = {} (rule S3, proven from their closed forms; two lines with this σ cross at {}°)",
                            short(ratio),
                            short(c.delta),
                            short(c.angle.to_degrees()),
                        )
                    } else {
                        format!(
                            "the operands meet almost tangentially: estimated contact angle {}°, σ(δ)/δ = {} at δ = {} ({} samples, resolution {})",
                            short(c.angle.to_degrees()),
                            short(ratio),
                            short(c.delta),
                            c.samples,
                            short(c.resolution)
                        )
                    },
                    "move the operands apart or make them cross at a larger angle; a tangential contact drives the precision to 0".into(),
                ));
            }
        }
        if let Some((e, half)) = nf.crosses_cell {
            out.push(finding(
                REPEAT_CROSSES_CELL,
                scene,
                id,
                format!(
                    "the repeated shape reaches {} from its cell's centre, past the half cell {}",
                    short(e),
                    short(half)
                ),
                format!(
                    "make the cell at least {} wide or the shape smaller",
                    short(2.0 * e)
                ),
            ));
        }
        if let Some((h, inside)) = nf.hazard {
            let wher = inside.map(|n| format!(" inside `{n}`")).unwrap_or_default();
            out.push(finding(
                UNGUARDED,
                scene,
                id,
                format!("{}{}", h.describe(), wher),
                h.help().into(),
            ));
        }
        if let (Op::Call(..), Some(dom)) = (&node.op, analysis.domain) {
            if nf.diam_lo > 0.0 && nf.diam_lo < f64::MAX {
                let mag = (0..scene.dim)
                    .map(|k| dom.min[k].abs().max(dom.max[k].abs()))
                    .fold(0.0, f64::max);
                if nf.diam_lo < mag * config.f32_ratio {
                    out.push(finding(
                        F32_MAGNITUDE,
                        scene,
                        id,
                        format!(
                            "a feature of size {} among coordinates up to {}: f32 resolves about {} there",
                            short(nf.diam_lo),
                            short(mag),
                            short(mag * f32::EPSILON as f64)
                        ),
                        "shrink the bounds around the features, or scale the scene up".into(),
                    ));
                }
            }
        }
    }
    out
}

/// What to change when Theorem 1's boundedness condition fails at `node`, from its
/// operands' facts.
fn t1_help(analysis: &Analysis, node: &crate::ir::Node, nf: &Facts) -> String {
    let ops: Vec<&Facts> = node
        .op
        .args()
        .iter()
        .map(|a| &analysis.facts[a.index()])
        .collect();
    let union = matches!(node.op, Op::Math(MathFn::Min, _));
    let both_solids_bounded = ops.len() == 2 && ops.iter().all(|x| x.inside.aabb.is_some());
    let mut help = if nf.t1_unmet.is_some_and(|r| r.contains("single point")) {
        "give the bounded operand a zero set larger than a point (a positive radius or size)"
            .to_string()
    } else if union && both_solids_bounded {
        "both operands are bounded shapes, and Theorem 1 for a union needs one whose outside {f >= 0} is bounded (the complement of a shape, such as `-sd_circle(p, r)`), so it cannot apply to this union; keep the two solids apart (disjoint boxes give the union its inside precision by rule M2)".to_string()
    } else if union {
        "Theorem 1 for a union needs an operand whose outside {f >= 0} is bounded (the complement of a bounded shape, such as `-sd_circle(p, r)`); replace an unbounded operand by a bounded one, or intersect the union with a box around the scene".to_string()
    } else {
        "make one operand's solid bounded (a bounded primitive, or intersect it with a box) so the combination gets a precision".to_string()
    };
    if let Some((q, rule)) = nf.q_out.filter(|_| union) {
        help.push_str(&format!(
            "; its precision outside the solid, where the tracer runs, is already proven ({} by rule {rule}), so `// sdfc: allow(SDF005)` loses nothing for tracing",
            short(q)
        ));
    }
    help
}

fn lipschitz_help(analysis: &Analysis) -> String {
    if analysis.domain.is_none() {
        "give the scene `bounds` (nonlinear terms need a domain), or avoid discontinuous operations (floor, sign, select on the point)".into()
    } else {
        "avoid discontinuous operations (floor, mod, sign, a select on the point) and unbounded derivatives (sqrt near 0)".into()
    }
}

pub(crate) fn short(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{x:.3e}")
    }
}

/// `[min, max]` of a box over the scene's coordinates.
fn box_text(b: &crate::ir::Aabb, dim: usize) -> String {
    let v = |x: &[f64; 3]| {
        let parts: Vec<String> = x[..dim.min(3)].iter().map(|&c| short(c)).collect();
        format!("({})", parts.join(", "))
    };
    format!("[{}, {}]", v(&b.min), v(&b.max))
}

fn region_text(r: Region) -> String {
    r.name()
}

fn status_text(s: Status) -> String {
    match s {
        Status::Proven => "proven".into(),
        Status::Estimated { samples } => format!("estimated from {samples} samples"),
    }
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    let offset = offset.min(text.len());
    text.as_bytes()[..offset]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// `(line, code)` for every `// sdfc: allow(a, b)` comment (codes lowercased).
fn suppressions(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let Some(pos) = line.find("//") else { continue };
        let comment = line[pos + 2..].trim_start();
        let Some(rest) = comment.strip_prefix("sdfc:") else {
            continue;
        };
        let rest = rest.trim_start();
        let Some(rest) = rest.strip_prefix("allow(") else {
            continue;
        };
        let Some(end) = rest.find(')') else { continue };
        for c in rest[..end].split(',') {
            out.push((i + 1, c.trim().to_ascii_lowercase()));
        }
    }
    out
}

/// Whether facts make `f` a distance bound (for callers that want the verdict only).
pub fn is_distance_bound(f: &Facts) -> bool {
    f.lipschitz().is_some_and(|l| l <= 1.0 + 1e-9)
}
