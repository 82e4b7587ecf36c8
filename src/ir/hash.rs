//! The hasher of the compiler's own tables: `rustc-hash`'s `FxHasher`.
//!
//! The standard library's default hasher resists keys chosen to collide, which costs
//! several times more per key than the maps of the front end and the tape builder can
//! afford: they hash every node of a scene (hash-consing, inlining memos, common
//! subexpressions), and their keys are small integers and enums the compiler made itself.
//! `FxHasher` is fast and deterministic; `cargo bench --bench hash` measures it beside the
//! standard one on the hash-consing workload (it replaced a hand-written multiply-and-rotate
//! mix that measured the same, 32-50 ns an insert on large scenes, against 90-137 ns).

use std::collections::{HashMap, HashSet};

pub type FastBuild = rustc_hash::FxBuildHasher;
pub type FastMap<K, V> = HashMap<K, V, FastBuild>;
pub type FastSet<T> = HashSet<T, FastBuild>;
