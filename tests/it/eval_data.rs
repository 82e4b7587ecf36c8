//! Evaluation tests from `tests/data/eval/*.sdf`: each file carries `// eval: X, Y[, Z] => V`
//! lines with analytic values; the f64 interpreter must match to 2e-7 (absolute plus
//! relative: it computes with the f32 values of the literals), the f32 one to 1e-4.

use crate::support::*;

struct Case {
    line: usize,
    point: Vec<f64>,
    value: f64,
}

fn cases(text: &str) -> Vec<Case> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let rest = l.trim().strip_prefix("// eval:")?;
            let (point, value) = rest.split_once("=>")?;
            let point = point
                .split(',')
                .map(|x| x.trim().parse::<f64>().expect("a number"))
                .collect();
            let value = value.trim().parse::<f64>().expect("a number");
            Some(Case {
                line: i + 1,
                point,
                value,
            })
        })
        .collect()
}

#[test]
fn library_functions_match_analytic_values() {
    let files = sdf_files(&data_dir().join("eval"));
    assert!(!files.is_empty(), "no eval data");
    let mut failures = Vec::new();
    let mut n_cases = 0;
    for path in &files {
        let text = std::fs::read_to_string(path).expect("read");
        let scene = match load_file(path) {
            Ok(s) => s,
            Err(e) => {
                failures.push(format!("{}: does not load:\n{e}", path.display()));
                continue;
            }
        };
        let cases = cases(&text);
        if cases.is_empty() {
            failures.push(format!("{}: has no `// eval:` lines", path.display()));
        }
        let mut ev64 = sdfc::eval::Evaluator64::new(&scene);
        let mut ev32 = sdfc::eval::Evaluator32::new(&scene);
        for c in cases {
            n_cases += 1;
            if c.point.len() != scene.dim {
                failures.push(format!(
                    "{}:{}: point has {} coordinates",
                    path.display(),
                    c.line,
                    c.point.len()
                ));
                continue;
            }
            let got = ev64.field(&c.point);
            // Literals are f32 (relative rounding 2^-24), so the f64 interpreter computes
            // the formula at constants a few 1e-8 away from the decimal ones.
            let tol = 2e-7 * (1.0 + c.value.abs());
            let close = (got - c.value).abs() <= tol; // false for NaN
            if !close {
                failures.push(format!(
                    "{}:{}: f64 at {:?}: expected {}, got {got}",
                    path.display(),
                    c.line,
                    c.point,
                    c.value
                ));
            }
            let p32: Vec<f32> = c.point.iter().map(|&x| x as f32).collect();
            let got32 = ev32.field(&p32) as f64;
            let tol32 = 1e-4 * (1.0 + c.value.abs());
            let close32 = (got32 - c.value).abs() <= tol32;
            if !close32 {
                failures.push(format!(
                    "{}:{}: f32 at {:?}: expected {}, got {got32}",
                    path.display(),
                    c.line,
                    c.point,
                    c.value
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {n_cases} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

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
