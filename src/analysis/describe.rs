//! Facts as one or two lines of text, for `sdfc facts` and the REPL's `:facts`.

use super::{BoxFact, Facts, Status};
use crate::stdlib::Exactness;

/// The exactness class as a word.
pub fn exactness_name(f: &Facts) -> &'static str {
    match f.exactness() {
        Exactness::Exact => "exact",
        Exactness::ExactOutside => "exact-outside",
        Exactness::ExactInside => "exact-inside",
        Exactness::Bound => "bound",
        Exactness::NotABound => "not-known-to-be-a-bound",
        Exactness::NotAField => "not-a-field",
    }
}

/// `NAME: exactness; L <= ... (rule); precision >= ... (rule, status)` and the boxes.
pub fn describe(name: &str, f: &Facts) -> String {
    let l = match (f.lipschitz(), f.closer) {
        (Some(l), _) => format!("L <= {} ({})", short(l), f.lipschitz_rule),
        (None, Some((q, rule))) => format!(
            "L unknown, but |f| <= {} × distance (closer factor, {rule})",
            short(q)
        ),
        (None, None) => "L unknown".into(),
    };
    let p = match f.precision() {
        Some(p) => format!(
            "precision >= {} {} ({}, {}){}",
            short(p.value),
            p.region.name(),
            p.rule,
            match p.status {
                Status::Proven => "proven".to_string(),
                Status::Estimated { samples } => {
                    format!("estimated from {samples} samples, erring low; not a proof")
                }
            },
            if p.rule.starts_with("T1") {
                "; Theorem 1 is a worst case that shrinks with δ, often far below the true precision (`sdfc precision-map` measures it)"
            } else {
                ""
            }
        ),
        None => "precision unknown".into(),
    };
    let b = |x: &BoxFact| match x.aabb {
        Some(a) => format!("[{:?} .. {:?}]", a.min, a.max),
        None => "unbounded".into(),
    };
    format!(
        "{name}: {}; {l}; {p}\n    inside {}; outside {}; surface {}",
        exactness_name(f),
        b(&f.inside),
        b(&f.outside),
        b(&f.surface)
    )
}

fn short(x: f64) -> String {
    let s = format!("{x:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}
