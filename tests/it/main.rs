//! The integration tests: one binary, one module per area. Tests are data-driven: the
//! programs live in `tests/data/`, the expectations beside them or in `snapshots/`.

mod analysis;
mod bad_input;
mod browser;
mod cli;
mod codegen;
mod codes;
mod conformance;
mod eval_data;
mod frontend;
mod fuzz;
#[cfg(feature = "gpu")]
mod gpu;
mod hunt;
mod layers;
mod limits;
mod lint;
mod prove;
mod region;
mod render;
mod repl;
mod stiff;
mod support;
mod tape;
mod tape_paths;
mod trace;
mod verify;
#[cfg(feature = "gpu")]
mod wgpu_host;
