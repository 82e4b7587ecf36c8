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
    if f.deps.iter().all(|d| *d == 0) {
        // A param, a constant or a value of them: a number, not a field with a surface.
        return format!(
            "{name}: constant in the point (a param, a constant or a value of them), so not a field: no surface, bound or precision"
        );
    }
    let l = match (f.lipschitz(), f.closer) {
        (Some(l), _) => format!(
            "L <= {} ({})",
            short(l),
            super::rule::text(f.lipschitz_rule)
        ),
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
            if p.rule == super::Rule::D2D4 {
                // The prover's figures hold on the bounds, where the tracer runs.
                format!("{} on the bounds", p.region.name())
            } else {
                p.region.name()
            },
            p.rule,
            match p.status {
                Status::Proven => "proven".to_string(),
                Status::Estimated { samples } => {
                    format!("estimated from {samples} samples, erring low; not a proof")
                }
            },
            if p.rule.is_theorem1() {
                "; Theorem 1 is a worst case that shrinks with δ, often far below the true precision (`sdfc precision-map` measures it)"
            } else {
                ""
            }
        ),
        None => "precision unknown".into(),
    };
    let b = |x: &BoxFact| match x.aabb {
        Some(a) => {
            let v = |c: &[f64; 3], up: bool| {
                let parts: Vec<String> = c.iter().map(|&x| outward(x, up)).collect();
                format!("({})", parts.join(", "))
            };
            format!("[{} .. {}]", v(&a.min, false), v(&a.max, true))
        }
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

/// `x` with four significant digits, rounded down (`up`: up), so a printed box still
/// contains the box: the shortest text that claims no more than the fact.
pub(crate) fn outward(x: f64, up: bool) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    let decimals = (3 - e).max(0) as usize;
    let scale = 10f64.powi(3 - e);
    let mut k = if up {
        (x * scale).ceil()
    } else {
        (x * scale).floor()
    };
    for _ in 0..4 {
        let text = format!("{:.*}", decimals, k / scale);
        match text.parse::<f64>() {
            Ok(v) if (up && v >= x) || (!up && v <= x) => {
                return trim(&text);
            }
            _ => k += if up { 1.0 } else { -1.0 },
        }
    }
    format!("{x:?}")
}

fn trim(text: &str) -> String {
    if text.contains('.') {
        let t = text.trim_end_matches('0').trim_end_matches('.');
        if t == "-0" {
            "0".into()
        } else {
            t.to_string()
        }
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::outward;

    #[test]
    fn a_param_is_not_a_field() {
        let scene = crate::load(
            "x",
            "param r: f32 = 0.5;\nscene(p: vec2) -> f32 { let k = 2.0 * r; return sd_circle(p, k); }",
        )
        .unwrap();
        let a = crate::analysis::analyze(&scene, &crate::analysis::Options::default());
        let g = &scene.field.graph;
        let (k, _) = g.nodes().find(|(id, _)| g.name(*id) == Some("k")).unwrap();
        let text = super::describe("k", a.node(k));
        assert!(text.starts_with("k: constant in the point"), "{text}");
        assert!(super::describe("scene", a.scene()).starts_with("scene: exact"));
    }

    #[test]
    fn boxes_print_short_and_outward() {
        assert_eq!(outward(-9.946546858568288, false), "-9.947");
        assert_eq!(outward(-9.946546858568288, true), "-9.946");
        assert_eq!(outward(0.3000000122215293, true), "0.3001");
        assert_eq!(outward(0.3000000122215293, false), "0.3");
        assert_eq!(outward(-2.0, false), "-2");
        assert_eq!(outward(12345.6, true), "12350");
        assert_eq!(outward(1.5e-7, false), "0.00000015");
        for x in [0.1f64, -0.7, 3.3333333, 1e-3, -123.456789] {
            assert!(outward(x, false).parse::<f64>().unwrap() <= x);
            assert!(outward(x, true).parse::<f64>().unwrap() >= x);
        }
    }
}
