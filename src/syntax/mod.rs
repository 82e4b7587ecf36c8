//! Syntax: source text to an AST.
//!
//! [`parse`] runs the logos lexer ([`lexer`]) and the lalrpop parser (`grammar/sdf.lalrpop`)
//! and returns a tree plus diagnostics: parsing never fails, it recovers at statement and
//! item boundaries so one run reports several mistakes. Limits that protect later stages
//! (source size, bracket and expression depth) are enforced here.

pub mod ast;
pub mod lexer;
mod parser;
pub mod token;

pub use parser::{parse, parse_expr, parse_init, MAX_SOURCE_BYTES};
