//! What `render` and `report` say when their pictures cannot be trusted: a field that is
//! not known to be a distance bound (a step of its value may pass through the surface),
//! rays that ran out of steps, and a certified run without a proven precision.

use sdfc::analysis::{self, Analysis};
use sdfc::render::trace::Variant;
use sdfc::Scene;

/// Warnings about the field itself; `normalized` when `--normalize` already divided it.
pub fn field_warnings(scene: &Scene, normalized: bool) -> Vec<String> {
    let a = analysis::analyze(scene, &analysis::Options::default());
    field_warnings_of(&a, normalized)
}

fn field_warnings_of(a: &Analysis, normalized: bool) -> Vec<String> {
    let f = a.scene();
    let cure = if normalized {
        "--normalize could not divide it by a proven bound"
    } else {
        "pass --normalize to trace the field divided by it"
    };
    match f.lipschitz() {
        Some(l) if l > 1.0 + 1e-9 => vec![format!(
            "the field's Lipschitz bound is {} (rule {}), above 1: it is not a distance bound, so a step of its value may pass through the surface and parts of the picture may be missing or misplaced; {cure}",
            short(l),
            sdfc::analysis::rule_text(f.lipschitz_rule)
        )],
        Some(_) => Vec::new(),
        None => match f.closer {
            Some((q, _)) if q <= 1.0 + 1e-9 => Vec::new(),
            Some((q, rule)) => vec![format!(
                "no Lipschitz bound is known for the field, and its closer factor is {} (rule {rule}): its value may exceed the distance to the surface, so steps may pass through it; {cure}",
                short(q)
            )],
            None => vec![
                "no Lipschitz bound is known for the field, so it is not known to be a distance bound: a step of its value may pass through the surface, and the picture may miss parts of it (`sdfc lint` says where the bound is lost)"
                    .to_string(),
            ],
        },
    }
}

/// A warning when any ray ran out of steps: how many, and what to do.
pub fn step_limit_warning(limited: usize, rays: usize, max_steps: u32) -> Option<String> {
    (limited > 0).then(|| {
        format!(
            "{limited} of {rays} rays ({:.2}%) ran out of steps (--max-steps {max_steps}) before reaching the surface or leaving the scene: those pixels are not traced to the end; raise --max-steps, or see where with --view steps",
            100.0 * limited as f64 / rays.max(1) as f64
        )
    })
}

/// The variant's name as it ran: certified without a q runs plain.
pub fn ran_as(asked: Variant, has_q: bool) -> String {
    if asked == Variant::Certified && !has_q {
        "plain (certified was asked for, but without a proven or given q nothing is certified)"
            .to_string()
    } else {
        asked.name().to_string()
    }
}

fn short(x: f64) -> String {
    let s = format!("{x:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn certified_without_q_runs_plain() {
        assert!(ran_as(Variant::Certified, false).starts_with("plain"));
        assert_eq!(ran_as(Variant::Certified, true), "certified");
        assert_eq!(ran_as(Variant::Plain, false), "plain");
    }

    #[test]
    fn step_limit_warning_counts() {
        assert_eq!(step_limit_warning(0, 100, 256), None);
        let w = step_limit_warning(74, 65536, 256).unwrap();
        assert!(w.starts_with("74 of 65536 rays (0.11%)"), "{w}");
    }

    #[test]
    fn a_scaled_field_is_not_trusted() {
        let scene = sdfc::load(
            "x",
            "bounds box(vec2(-2.0), vec2(2.0));\nscene(p: vec2) -> f32 { return 2.0 * sd_circle(p, 0.5); }",
        )
        .unwrap();
        let w = field_warnings(&scene, false);
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("Lipschitz bound is 2 "), "{w:?}");
        assert!(w[0].contains("--normalize"), "{w:?}");
        let exact = sdfc::load("x", "scene(p: vec2) -> f32 { return sd_circle(p, 0.5); }").unwrap();
        assert!(field_warnings(&exact, false).is_empty());
    }
}
