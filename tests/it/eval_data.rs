//! `tests/data/eval/*.sdf`: each file carries `// eval: X, Y[, Z] => V` lines with analytic
//! values, which every evaluator is checked against in `conformance.rs`; here, that every
//! library function has such a file.

use crate::support::*;

#[test]
fn every_library_function_has_eval_data() {
    let dir = data_dir().join("eval");
    let mut all = String::new();
    for f in sdf_files(&dir) {
        all.push_str(&std::fs::read_to_string(f).expect("read"));
    }
    let missing: Vec<&str> = sdfc::stdlib::entries()
        .map(|e| e.name)
        .filter(|name| !all.contains(&format!("{name}(")))
        .collect();
    assert!(
        missing.is_empty(),
        "library functions without eval data: {missing:?}"
    );
}
