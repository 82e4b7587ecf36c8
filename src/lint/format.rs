//! Output formats for findings: human (codespan), JSON, SARIF 2.1.0 and GitHub Actions
//! workflow commands. The JSON schema is documented in `docs/lints.md`.

use serde_json::{json, Value};

use super::{Finding, Level, CODES};
use crate::diagnostic::{self, ColorChoice, Diagnostic};
use crate::span::SourceMap;

/// Where a finding starts and ends: file name, 1-based line and column.
fn location(files: &SourceMap, f: &Finding) -> (String, usize, usize, usize, usize) {
    let (l0, c0) = files.line_col(f.span.file, f.span.start);
    let (l1, c1) = files.line_col(f.span.file, f.span.end);
    (files.name(f.span.file).to_string(), l0, c0, l1, c1)
}

/// The findings as codespan diagnostics.
pub fn human(files: &SourceMap, findings: &[Finding], color: ColorChoice) -> String {
    let diags: Vec<Diagnostic> = findings
        .iter()
        .map(|f| {
            let msg = format!("{} [{}]", f.message, f.code.name);
            let d = match f.level {
                Level::Error => Diagnostic::error(f.code.code, msg),
                Level::Warning => Diagnostic::warning(f.code.code, msg),
            };
            d.at(f.span, "here").note(format!("help: {}", f.help))
        })
        .collect();
    diagnostic::render(files, &diags, color)
}

/// The JSON document (schema version 1).
pub fn json(files: &SourceMap, findings: &[Finding]) -> Value {
    let items: Vec<Value> = findings
        .iter()
        .map(|f| {
            let (file, line, column, end_line, end_column) = location(files, f);
            json!({
                "code": f.code.code,
                "name": f.code.name,
                "level": f.level.name(),
                "message": f.message,
                "help": f.help,
                "file": file,
                "line": line,
                "column": column,
                "end_line": end_line,
                "end_column": end_column,
            })
        })
        .collect();
    json!({ "version": 1, "findings": items })
}

/// A SARIF 2.1.0 log with one run.
pub fn sarif(files: &SourceMap, findings: &[Finding]) -> Value {
    let rules: Vec<Value> = CODES
        .iter()
        .map(|c| {
            json!({
                "id": c.code,
                "name": c.name,
                "shortDescription": { "text": c.summary },
                "helpUri": format!("docs/lints.md#{}", c.code.to_ascii_lowercase()),
                "defaultConfiguration": { "level": c.level.name() },
            })
        })
        .collect();
    let results: Vec<Value> = findings
        .iter()
        .map(|f| {
            let (file, line, column, end_line, end_column) = location(files, f);
            json!({
                "ruleId": f.code.code,
                "ruleIndex": CODES.iter().position(|c| c.code == f.code.code).unwrap_or(0),
                "level": f.level.name(),
                "message": { "text": format!("{} Help: {}", f.message, f.help) },
                "locations": [{
                    "physicalLocation": {
                        "artifactLocation": { "uri": file },
                        "region": {
                            "startLine": line,
                            "startColumn": column,
                            "endLine": end_line,
                            "endColumn": end_column,
                        }
                    }
                }]
            })
        })
        .collect();
    json!({
        "$schema": "https://json.schemastore.org/sarif-2.1.0.json",
        "version": "2.1.0",
        "runs": [{
            "tool": { "driver": {
                "name": "sdfc",
                "version": env!("CARGO_PKG_VERSION"),
                "rules": rules,
            }},
            "results": results,
        }]
    })
}

/// One `::warning file=..,line=..,col=..::message` line per finding.
pub fn github(files: &SourceMap, findings: &[Finding]) -> String {
    let mut out = String::new();
    for f in findings {
        let (file, line, column, end_line, end_column) = location(files, f);
        let msg = format!("{}: {} Help: {}", f.code.code, f.message, f.help);
        out.push_str(&format!(
            "::{} file={},line={},col={},endLine={},endColumn={},title={}::{}\n",
            f.level.name(),
            escape_property(&file),
            line,
            column,
            end_line,
            end_column,
            escape_property(f.code.name),
            escape_data(&msg)
        ));
    }
    out
}

fn escape_data(s: &str) -> String {
    s.replace('%', "%25")
        .replace('\r', "%0D")
        .replace('\n', "%0A")
}

fn escape_property(s: &str) -> String {
    escape_data(s).replace(':', "%3A").replace(',', "%2C")
}
