//! `:trace`: one ray through [`crate::render::trace`], with the field at every evaluation.
//!
//! The tracer is the interpreter's; this module only wraps the evaluator it runs on so the
//! distances it sees along the ray can be shown, and formats the result.

use crate::ir::{ParamValues, Scene};
use crate::render::trace::{FieldEval, Ray, RayHit, Real, TraceOptions, Tracer};

use super::{number, Precision};

/// An evaluator that remembers every field value it returns.
struct Recording<E> {
    inner: E,
    values: Vec<f64>,
}

impl<E: FieldEval> FieldEval for Recording<E> {
    type R = E::R;

    fn field(&mut self, p: &[E::R]) -> E::R {
        let v = self.inner.field(p);
        self.values.push(v.to_f64());
        v
    }

    fn color(&mut self, p: [E::R; 3], n: [E::R; 3]) -> Option<[E::R; 3]> {
        self.inner.color(p, n)
    }

    fn set_param(&mut self, index: usize, value: [f64; 4]) {
        self.inner.set_param(index, value);
    }
}

/// What one traced ray gives: the hit, the field at each evaluation, the tracer's notes.
pub(crate) struct Traced {
    pub hit: RayHit,
    pub values: Vec<f64>,
    pub notes: Vec<String>,
}

/// Traces `ray` through `scene` on `eval`, with the given param values.
pub(crate) fn run<E: FieldEval>(
    scene: &Scene,
    mut eval: E,
    params: &ParamValues,
    opts: &TraceOptions,
    ray: &Ray,
) -> Traced {
    for (index, value) in params {
        eval.set_param(index, value);
    }
    let recording = Recording {
        inner: eval,
        values: Vec::new(),
    };
    let mut tracer = Tracer::new(scene, recording, opts);
    tracer.eval_mut().values.clear();
    let hit = tracer.trace(ray);
    Traced {
        hit,
        notes: tracer.notes().to_vec(),
        values: std::mem::take(&mut tracer.eval_mut().values),
    }
}

/// The answer to `:trace`.
pub(crate) fn describe(t: &Traced, dim: usize, precision: Precision) -> String {
    let n = |x: f64| number(x, precision);
    let h = &t.hit;
    let steps = if h.steps == 1 { "step" } else { "steps" };
    let point: Vec<String> = h.point[..dim.min(3)].iter().map(|&x| n(x)).collect();
    let mut out = format!(
        "{} at t = {} after {} {steps} ({})\npoint ({}), field {}\n",
        if h.hit { "hit" } else { "miss" },
        n(h.t),
        h.steps,
        h.stop.name(),
        point.join(", "),
        n(h.value)
    );
    out.push_str(&format!("distances ({}):", t.values.len()));
    let mut line_len = out.len() - out.rfind('\n').map_or(0, |i| i + 1);
    for (i, &v) in t.values.iter().enumerate() {
        let word = n(v);
        if line_len + word.len() + 2 > 88 {
            out.push_str("\n ");
            line_len = 1;
        }
        out.push(' ');
        out.push_str(&word);
        if i + 1 < t.values.len() {
            out.push(',');
        }
        line_len += word.len() + 2;
    }
    for note in &t.notes {
        out.push_str(&format!("\nnote: {note}"));
    }
    out
}
