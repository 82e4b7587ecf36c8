//! The CPU interpreter over the scene IR.
//!
//! Two precisions of one evaluator: f64 is the reference every other path is judged
//! against; f32 mirrors what a GPU computes. [`value`] defines what each operation means
//! (and the lowering folds constants with the same code).

mod eval;
pub mod image;
pub mod render;
pub mod report;
pub mod skip;
pub mod tape;
pub mod trace;
pub mod value;
pub mod wavefront;

pub use eval::{Evaluator32, Evaluator64};
pub use tape::{Tape, Workspace32, Workspace64};

use crate::ir::Scene;

/// Why a point could not be evaluated.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EvalError {
    #[error("the scene is {scene}D but the point has {point} coordinates")]
    Dimension { scene: usize, point: usize },
    #[error("{expected} points were asked for but a coordinate slice has {got}")]
    Length { expected: usize, got: usize },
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

/// The field at one point in f64, with the parameters at their defaults.
pub fn eval_f64(scene: &Scene, point: &[f64]) -> Result<f64, EvalError> {
    check_dim(scene, point.len())?;
    Ok(Evaluator64::new(scene).field(point))
}

/// The field at one point in f32, with the parameters at their defaults.
pub fn eval_f32(scene: &Scene, point: &[f32]) -> Result<f32, EvalError> {
    check_dim(scene, point.len())?;
    Ok(Evaluator32::new(scene).field(point))
}
