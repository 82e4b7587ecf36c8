//! The old home of evaluation, tracing and reports, kept for one release so that build
//! scripts written against it still compile. New code uses [`crate::eval`],
//! [`crate::render`], [`crate::report`] and [`crate::ir::value`].

pub use crate::eval::{
    eval_f32, eval_f64, tape, EvalError, Evaluator32, Evaluator64, Tape, Workspace32, Workspace64,
};
pub use crate::ir::value;
pub use crate::render;
pub use crate::render::{image, skip, trace, wavefront};
pub use crate::report;
