//! Output formats for findings: human (codespan), JSON, SARIF 2.1.0 and GitHub Actions
//! workflow commands. The JSON schema is documented in `docs/lints.md`.

use serde_json::{json, Value};

use super::{Finding, Level, Summary, CODES};
use crate::diagnostic::{self, ColorChoice, Diagnostic};
use crate::span::SourceMap;

/// Where a finding starts and ends: file name, 1-based line and column.
fn location(files: &SourceMap, f: &Finding) -> (String, usize, usize, usize, usize) {
    let (l0, c0) = files.line_col(f.span.file, f.span.start);
    let (l1, c1) = files.line_col(f.span.file, f.span.end);
    (files.name(f.span.file).to_string(), l0, c0, l1, c1)
}

/// At most this many findings are shown in the human form; errors are chosen first.
pub const MAX_SHOWN: usize = diagnostic::MAX_RENDERED;

/// The findings as codespan diagnostics, at most [`MAX_SHOWN`]: when there are more, every
/// error is kept before any warning (so a warning repeated many times cannot hide an error),
/// the chosen ones stay in file order, and a last line says how many were left out.
pub fn human(files: &SourceMap, findings: &[Finding], color: ColorChoice) -> String {
    let mut chosen: Vec<usize> = (0..findings.len())
        .filter(|&i| findings[i].level == Level::Error)
        .take(MAX_SHOWN)
        .collect();
    let room = MAX_SHOWN - chosen.len();
    chosen.extend(
        (0..findings.len())
            .filter(|&i| findings[i].level != Level::Error)
            .take(room),
    );
    chosen.sort_unstable();
    let diags: Vec<Diagnostic> = chosen
        .iter()
        .map(|&i| {
            let f = &findings[i];
            let msg = format!("{} [{}]", f.message, f.code.name);
            let d = match f.level {
                Level::Error => Diagnostic::error(f.code.code, msg),
                Level::Warning => Diagnostic::warning(f.code.code, msg),
            };
            let d = d.at(f.span, "here");
            let d = if f.more_sites > 0 {
                d.note(format!(
                    "and {} more call site{} of this function, with the same finding",
                    f.more_sites,
                    if f.more_sites == 1 { "" } else { "s" }
                ))
            } else {
                d
            };
            d.note(format!("help: {}", f.help))
        })
        .collect();
    let mut out = diagnostic::render(files, &diags, color);
    let left = findings.len() - chosen.len();
    if left > 0 {
        let errors = findings.iter().filter(|f| f.level == Level::Error).count()
            - chosen
                .iter()
                .filter(|&&i| findings[i].level == Level::Error)
                .count();
        out.push_str(&format!(
            "... and {left} more finding{} not shown ({errors} of them errors); --format json lists them all\n",
            if left == 1 { "" } else { "s" }
        ));
    }
    out
}

/// The summary as JSON: `{files, errors, warnings, by_code: {CODE: n}}`.
pub fn summary_json(summary: &Summary) -> Value {
    let by_code: serde_json::Map<String, Value> = summary
        .by_code
        .iter()
        .map(|(c, n)| (c.to_string(), json!(n)))
        .collect();
    json!({
        "files": summary.files,
        "errors": summary.errors,
        "warnings": summary.warnings,
        "by_code": by_code,
    })
}

/// The JSON document (schema version 1) with the summary of a run over `summary.files`.
pub fn json_with_summary(files: &SourceMap, findings: &[Finding], summary: &Summary) -> Value {
    let mut v = json(files, findings);
    v["summary"] = summary_json(summary);
    v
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
                "more_sites": f.more_sites,
            })
        })
        .collect();
    json!({ "version": 1, "findings": items })
}

/// ` (and N more call sites)` when a finding stands for several.
fn sites_text(f: &Finding) -> String {
    match f.more_sites {
        0 => String::new(),
        1 => " (and 1 more call site)".into(),
        n => format!(" (and {n} more call sites)"),
    }
}

/// A SARIF 2.1.0 log with one run, the summary in the run's property bag.
pub fn sarif_with_summary(files: &SourceMap, findings: &[Finding], summary: &Summary) -> Value {
    let mut v = sarif(files, findings);
    v["runs"][0]["properties"] = json!({ "summary": summary_json(summary) });
    v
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
                "message": { "text": format!("{}{} Help: {}", f.message, sites_text(f), f.help) },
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
        let msg = format!(
            "{}: {}{} Help: {}",
            f.code.code,
            f.message,
            sites_text(f),
            f.help
        );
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

/// The summary as a workflow `::notice`, after [`github`]'s findings.
pub fn github_summary(summary: &Summary) -> String {
    format!(
        "::notice title=sdfc lint::{}\n",
        escape_data(&summary.line())
    )
}

fn escape_data(s: &str) -> String {
    s.replace('%', "%25")
        .replace('\r', "%0D")
        .replace('\n', "%0A")
}

fn escape_property(s: &str) -> String {
    escape_data(s).replace(':', "%3A").replace(',', "%2C")
}
