//! The layer order of the library (ARCHITECTURE.md, "Layers"), enforced: every `crate::X`
//! path in a module's code (comments and doc comments aside) must name a module of a lower
//! layer, or the module itself.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Each top-level module and the modules it may use: the stated order, closed under
/// "what a lower layer may use, a higher one may too".
fn allowed() -> BTreeMap<&'static str, BTreeSet<&'static str>> {
    let direct: &[(&str, &[&str])] = &[
        ("span", &[]),
        ("diagnostic", &["span"]),
        ("syntax", &["span", "diagnostic"]),
        ("stdlib", &["syntax"]),
        ("ir", &["stdlib"]),
        ("sema", &["ir"]),
        ("eval", &["ir"]),
        ("analysis", &["eval"]),
        // The look: camera basis, default framing, light, palette, gamma.
        ("look", &["ir"]),
        ("lint", &["analysis"]),
        ("codegen", &["analysis", "look"]),
        ("render", &["analysis", "look"]),
        ("report", &["render"]),
        ("gpu", &["codegen"]),
        ("repl", &["sema", "lint", "codegen", "render", "root"]),
        // The crate root (`lib.rs`): the pipeline's entry points over the front end.
        ("root", &["sema"]),
    ];
    let mut out: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    fn close<'a>(m: &'a str, direct: &[(&'a str, &[&'a str])], acc: &mut BTreeSet<&'a str>) {
        let deps = direct
            .iter()
            .find(|(n, _)| *n == m)
            .map_or(&[][..], |(_, d)| *d);
        for d in deps {
            if acc.insert(d) {
                close(d, direct, acc);
            }
        }
    }
    for (m, _) in direct {
        let mut acc = BTreeSet::new();
        close(m, direct, &mut acc);
        out.insert(m, acc);
    }
    out
}

/// Upward edges that are allowed, each with its reason.
const EXCEPTIONS: &[(&str, &str, &str)] = &[(
    "span",
    "stdlib",
    "a new SourceMap holds the library's source text as file 0, so spans into library \
     code render like any other (data only: span calls no library logic)",
)];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file under `src/` belongs to; `None` for the CLI and the shim.
fn module_of(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.strip_suffix(".rs").unwrap_or(&first).to_string();
    match name.as_str() {
        "bin" | "interp" => None,
        "lib" => Some("root".into()),
        _ => Some(name),
    }
}

/// The modules named by `crate::` paths in the code of `text` (comments stripped; unit
/// tests, from `#[cfg(test)]` on, may use the whole crate).
fn uses(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            break;
        }
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            if let Some(group) = rest.strip_prefix('{') {
                let end = group.find('}').unwrap_or(group.len());
                for item in group[..end].split(',') {
                    let name: String = item
                        .trim()
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if !name.is_empty() {
                        out.insert(name);
                    }
                }
            } else {
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                out.insert(name);
            }
        }
    }
    out
}

#[test]
fn every_module_uses_only_lower_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let allowed = allowed();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut violations = Vec::new();
    let mut seen = BTreeSet::new();
    for file in &files {
        let rel = file.strip_prefix(&src).expect("under src");
        let Some(module) = module_of(rel) else {
            continue;
        };
        let Some(ok) = allowed.get(module.as_str()) else {
            violations.push(format!(
                "{}: module `{module}` has no place in the layer order (add it to this test and to ARCHITECTURE.md)",
                rel.display()
            ));
            continue;
        };
        seen.insert(module.clone());
        let text = std::fs::read_to_string(file).expect("read");
        for used in uses(&text) {
            // Root-level items (`crate::load`, `crate::Scene` re-exports) belong to the root.
            let used = if allowed.contains_key(used.as_str()) || used == "interp" {
                used
            } else {
                "root".to_string()
            };
            if used == module || ok.contains(used.as_str()) {
                continue;
            }
            if module == "root" {
                continue; // lib.rs declares and re-exports every module.
            }
            if EXCEPTIONS
                .iter()
                .any(|(from, to, _)| *from == module && *to == used)
            {
                continue;
            }
            violations.push(format!(
                "{}: `{module}` uses `crate::{used}`, which is not below it",
                rel.display()
            ));
        }
    }
    assert!(
        violations.is_empty(),
        "layer order broken:\n{}",
        violations.join("\n")
    );
    // The check must have looked at the modules it names.
    for m in [
        "span", "syntax", "ir", "eval", "analysis", "render", "codegen",
    ] {
        assert!(seen.contains(m), "no file of module `{m}` was checked");
    }
}

#[test]
fn the_layer_check_sees_grouped_and_plain_paths() {
    let u = uses(
        "use crate::{eval::Real, ir};\nlet x = crate::render::f(); // crate::lint\n#[cfg(test)]\nuse crate::load;\n",
    );
    let names: Vec<&str> = u.iter().map(String::as_str).collect();
    assert_eq!(names, ["eval", "ir", "render"]);
}
