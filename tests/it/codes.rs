//! The registry of diagnostic codes (`diagnostic::CODES`, documented in `docs/errors.md`)
//! against the code: every code a source file reports is registered and documented, and
//! every registered code is still reported somewhere.

use std::collections::BTreeSet;
use std::path::Path;

fn literals(dir: &Path, out: &mut BTreeSet<String>) {
    for entry in std::fs::read_dir(dir).expect("read src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            literals(&path, out);
            continue;
        }
        if path.extension().is_none_or(|e| e != "rs") {
            continue;
        }
        let mut text = std::fs::read_to_string(&path).expect("read");
        if path.ends_with("diagnostic.rs") {
            // The registry itself does not count as a use.
            if let Some(i) = text.find("pub const CODES") {
                text.truncate(i);
            }
        }
        let b = text.as_bytes();
        for i in 0..b.len().saturating_sub(6) {
            // `"E0123"` or `"B0001"`.
            if b[i] == b'"'
                && matches!(b[i + 1], b'E' | b'B')
                && b[i + 2..i + 6].iter().all(u8::is_ascii_digit)
                && b[i + 6] == b'"'
            {
                out.insert(text[i + 1..i + 6].to_string());
            }
        }
    }
}

#[test]
fn every_code_is_registered_documented_and_used() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut used = BTreeSet::new();
    literals(&root.join("src"), &mut used);
    assert!(
        used.len() > 30,
        "only {} codes found in the source",
        used.len()
    );
    let registered: BTreeSet<String> = sdfc::diagnostic::CODES
        .iter()
        .map(|(c, _)| c.to_string())
        .collect();
    assert_eq!(
        registered.len(),
        sdfc::diagnostic::CODES.len(),
        "a code is registered twice"
    );
    let missing: Vec<_> = used.difference(&registered).collect();
    assert!(missing.is_empty(), "used but not registered: {missing:?}");
    let stale: Vec<_> = registered.difference(&used).collect();
    assert!(stale.is_empty(), "registered but never reported: {stale:?}");
    let docs = std::fs::read_to_string(root.join("docs/errors.md")).expect("docs/errors.md");
    for (code, meaning) in sdfc::diagnostic::CODES {
        let row = format!("| `{code}` | {meaning} |");
        assert!(docs.contains(&row), "docs/errors.md lacks the row {row}");
    }
    // The lint codes have their own table and docs.
    let lints = std::fs::read_to_string(root.join("docs/lints.md")).expect("docs/lints.md");
    for code in sdfc::lint::CODES {
        assert!(
            lints.contains(code.code),
            "docs/lints.md does not mention {}",
            code.code
        );
    }
}
