//! Evaluation of the scene IR on the CPU, and nothing else (tracing and pictures are in
//! [`crate::render`]).
//!
//! Two precisions of one meaning: f64 is the reference every other path is judged
//! against; f32 mirrors what a GPU computes. [`crate::ir::value`] defines what each
//! operation means (the constant folder uses the same code). The evaluators:
//!
//! - [`point`]: the reference evaluator, one point at a time ([`Evaluator64`],
//!   [`Evaluator32`]), through the [`PointEval`] trait;
//! - [`nodes`]: every node's value at a point, or only a [`nodes::Cone`] of them (what
//!   the analysis samples);
//! - [`tape`]: the field compiled to scalar instructions, evaluated over batches
//!   ([`BatchEval`]), bit for bit equal to the reference.
//!
//! All of them are generic over one scalar trait, [`Real`] (f64 and f32).

pub mod nodes;
mod point;
pub mod tape;

pub use point::{Evaluator32, Evaluator64};
pub use tape::{Real, Tape, Workspace32, Workspace64};

use crate::ir::Scene;

/// Whether the f32 tape is bit for bit the f32 reference evaluator on this target (x86 with
/// SSE2, where glam's `Vec4` is the SSE2 one; see [`tape`]). Elsewhere a path that must give
/// the reference's f32 values keeps [`Evaluator32`]; the f64 tape is exact everywhere.
pub const F32_TAPE_EXACT: bool = cfg!(all(
    any(target_arch = "x86", target_arch = "x86_64"),
    target_feature = "sse2"
));

/// Why a point could not be evaluated.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EvalError {
    #[error("the scene is {scene}D but the point has {point} coordinates")]
    Dimension { scene: usize, point: usize },
    #[error("{expected} points were asked for but a coordinate slice has {got}")]
    Length { expected: usize, got: usize },
    /// The scene breaks the IR's invariants (a compiler bug; see [`crate::ir::verify`]).
    #[error("internal compiler error: {0}")]
    Malformed(crate::ir::verify::VerifyError),
}

/// [`crate::ir::verify::verify`], as an [`EvalError`]: the check of every evaluator's
/// checked constructor.
pub fn verified(scene: &Scene) -> Result<(), EvalError> {
    crate::ir::verify::verify(scene).map_err(EvalError::Malformed)
}

fn check_dim(scene: &Scene, n: usize) -> Result<(), EvalError> {
    if n == scene.dim {
        Ok(())
    } else {
        Err(EvalError::Dimension {
            scene: scene.dim,
            point: n,
        })
    }
}

/// The field at one point in f64, with the parameters at their defaults; a malformed
/// scene is an error.
pub fn eval_f64(scene: &Scene, point: &[f64]) -> Result<f64, EvalError> {
    verified(scene)?;
    check_dim(scene, point.len())?;
    Ok(Evaluator64::new(scene).field(point))
}

/// The field at one point in f32, with the parameters at their defaults; a malformed
/// scene is an error.
pub fn eval_f32(scene: &Scene, point: &[f32]) -> Result<f32, EvalError> {
    verified(scene)?;
    check_dim(scene, point.len())?;
    Ok(Evaluator32::new(scene).field(point))
}

/// Something that evaluates a scene's field (and material) at single points, in one
/// precision: the reference evaluators, and whatever a tracer steps with.
pub trait PointEval {
    type R: Real;
    /// The field at `p` (the first `dim` coordinates are used).
    fn field(&mut self, p: &[Self::R]) -> Self::R;
    /// The `color` function, if the scene has one.
    fn color(&mut self, p: [Self::R; 3], n: [Self::R; 3]) -> Option<[Self::R; 3]>;
    fn set_param(&mut self, index: usize, value: [f64; 4]);
}

impl PointEval for Evaluator64<'_> {
    type R = f64;
    fn field(&mut self, p: &[f64]) -> f64 {
        Evaluator64::field(self, p)
    }
    fn color(&mut self, p: [f64; 3], n: [f64; 3]) -> Option<[f64; 3]> {
        Evaluator64::color(self, p, n)
    }
    fn set_param(&mut self, index: usize, value: [f64; 4]) {
        Evaluator64::set_param(self, index, value)
    }
}

impl PointEval for Evaluator32<'_> {
    type R = f32;
    fn field(&mut self, p: &[f32]) -> f32 {
        Evaluator32::field(self, p)
    }
    fn color(&mut self, p: [f32; 3], n: [f32; 3]) -> Option<[f32; 3]> {
        Evaluator32::color(self, p, n)
    }
    fn set_param(&mut self, index: usize, value: [f64; 4]) {
        Evaluator32::set_param(self, index, value)
    }
}

/// Something that evaluates a scene's field over batches of points (structure of arrays),
/// in one precision: the tape.
pub trait BatchEval<R: Real> {
    /// The field at `out.len()` points on this thread; for a 2D scene `zs` is ignored.
    fn eval_batch(
        &self,
        ws: &mut tape::Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError>;
}

impl<R: Real> BatchEval<R> for Tape {
    fn eval_batch(
        &self,
        ws: &mut tape::Workspace<R>,
        xs: &[R],
        ys: &[R],
        zs: &[R],
        out: &mut [R],
    ) -> Result<(), EvalError> {
        self.eval(ws, xs, ys, zs, out)
    }
}
