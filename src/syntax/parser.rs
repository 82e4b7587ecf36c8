//! Glue between the lexer, the lalrpop-generated parser and diagnostics.

use lalrpop_util::{ErrorRecovery, ParseError};

use super::ast::{self, Expr, ExprKind, TypeName, TypeRef};
use super::lexer::{LexError, Lexer};
use super::token::{LexErrorKind, Token};
use crate::diagnostic::Diagnostic;
use crate::span::{FileId, Span};

lalrpop_util::lalrpop_mod!(
    #[allow(
        clippy::all,
        clippy::pedantic,
        clippy::unwrap_used,
        clippy::panic,
        unused_parens,
        dead_code,
        unused_qualifications
    )]
    grammar,
    "/sdf.rs"
);

/// The largest source text accepted, in bytes.
pub const MAX_SOURCE_BYTES: usize = 4 << 20;

/// Parses one file. Never fails: syntax errors come back as diagnostics beside a tree in
/// which the broken parts are `Error` nodes.
pub fn parse(file: FileId, text: &str) -> (ast::File, Vec<Diagnostic>) {
    let (tree, diagnostics) = run(file, text, |recovered, deep, lexer| {
        grammar::FileParser::new().parse(file, recovered, deep, lexer)
    });
    (tree.unwrap_or(ast::File { items: Vec::new() }), diagnostics)
}

/// Parses one expression on its own (for the REPL). Never fails: after a syntax error the
/// expression is (or contains) an `Error` node.
pub fn parse_expr(file: FileId, text: &str) -> (Expr, Vec<Diagnostic>) {
    let (expr, diagnostics) = run(file, text, |recovered, deep, lexer| {
        grammar::ExprParser::new().parse(file, recovered, deep, lexer)
    });
    let whole = Span::new(file, 0, text.len());
    (expr.unwrap_or(Expr::error(whole)), diagnostics)
}

type Recovered<'s> = Vec<ErrorRecovery<usize, Token<'s>, LexError>>;
type Parsed<'s, T> = Result<T, ParseError<usize, Token<'s>, LexError>>;

/// Runs one of the generated parsers and turns every error into a diagnostic.
fn run<'s, T>(
    file: FileId,
    text: &'s str,
    parser: impl FnOnce(&mut Recovered<'s>, &mut Vec<Span>, &mut Lexer<'s>) -> Parsed<'s, T>,
) -> (Option<T>, Vec<Diagnostic>) {
    if text.len() > MAX_SOURCE_BYTES {
        let d = Diagnostic::error(
            "E0001",
            format!(
                "source file is too large ({} bytes; the limit is {} bytes)",
                text.len(),
                MAX_SOURCE_BYTES
            ),
        )
        .at(Span::new(file, 0, 0), "file starts here");
        return (None, vec![d]);
    }
    let mut recovered = Vec::new();
    let mut deep = Vec::new();
    let mut lexer = Lexer::new(text);
    let result = parser(&mut recovered, &mut deep, &mut lexer);
    let mut diagnostics: Vec<Diagnostic> = lexer
        .errors
        .iter()
        .map(|e| lex_diagnostic(file, e, text))
        .collect();
    let too_deep = lexer
        .errors
        .iter()
        .any(|e| matches!(e, LexError::TooDeep { .. }));
    let tree = match result {
        Ok(tree) => Some(tree),
        Err(e) => {
            recovered.push(ErrorRecovery {
                error: e,
                dropped_tokens: Vec::new(),
            });
            None
        }
    };
    if let Some(&span) = deep.first() {
        diagnostics.push(
            Diagnostic::error("E0004", "expression is nested too deeply")
                .at(span, "this expression")
                .note(format!(
                    "expressions may nest at most {} levels; split it with `let` bindings",
                    ast::MAX_EXPR_DEPTH
                )),
        );
    }
    if !too_deep {
        // One syntax error per line: recovery often trips again right after the first.
        let line_of = |d: &Diagnostic| {
            d.span().map(|s| {
                text.as_bytes()[..(s.start as usize).min(text.len())]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count()
            })
        };
        let mut lines: std::collections::HashSet<_> = diagnostics.iter().map(line_of).collect();
        for r in recovered {
            if let Some(d) = parse_diagnostic(file, r.error, text) {
                if lines.insert(line_of(&d)) {
                    diagnostics.push(d);
                }
            }
        }
    }
    diagnostics.sort_by_key(|d| d.span().map(|s| (s.start, s.end)));
    (tree, diagnostics)
}

/// Builds an expression node, replacing it by an error node past [`ast::MAX_EXPR_DEPTH`].
pub(crate) fn mk(
    file: FileId,
    deep: &mut Vec<Span>,
    kind: ExprKind,
    start: usize,
    end: usize,
) -> Expr {
    let span = Span::new(file, start, end);
    let e = Expr::new(kind, span);
    if e.is_too_deep() {
        if deep.is_empty() {
            deep.push(span);
        }
        return Expr::error(span);
    }
    e
}

/// Classifies `name(...) -> T { ... }` items; anything but `scene` and `color` is an error.
pub(crate) fn entry_kind<'s>(
    name: ast::Ident,
    errors: &mut Vec<ErrorRecovery<usize, Token<'s>, LexError>>,
) -> (ast::EntryKind, ast::Ident) {
    let kind = match name.name.as_str() {
        "scene" => ast::EntryKind::Scene,
        "color" => ast::EntryKind::Color,
        _ => {
            errors.push(ErrorRecovery {
                error: ParseError::User {
                    error: LexError::UnknownItem {
                        start: name.span.start as usize,
                        end: name.span.end as usize,
                    },
                },
                dropped_tokens: Vec::new(),
            });
            ast::EntryKind::Unknown
        }
    };
    (kind, name)
}

pub(crate) fn ty_ref(name: &str, span: Span) -> TypeRef {
    TypeRef {
        ty: TypeName::from_name(name),
        name: name.to_string(),
        span,
    }
}

fn lex_diagnostic(file: FileId, e: &LexError, text: &str) -> Diagnostic {
    match e {
        LexError::Invalid {
            kind: LexErrorKind::Unexpected,
            start,
            end,
        } => {
            let what = text.get(*start..*end).unwrap_or("");
            let shown: String = what.chars().take(8).collect();
            let message = if shown.chars().all(|c| !c.is_control()) && !shown.is_empty() {
                format!("unexpected character `{shown}`")
            } else {
                "unexpected character".to_string()
            };
            Diagnostic::error("E0002", message)
                .at(Span::new(file, *start, *end), "not part of any token")
        }
        LexError::Invalid {
            kind: LexErrorKind::UnterminatedComment,
            start,
            ..
        } => Diagnostic::error("E0003", "unterminated block comment").at(
            Span::new(file, *start, *start + 2),
            "this comment has no `*/`",
        ),
        LexError::TooDeep { start, end } => {
            Diagnostic::error("E0004", "brackets are nested too deeply")
                .at(Span::new(file, *start, *end), "nesting limit reached here")
                .note(format!(
                    "brackets may nest at most {} levels",
                    super::lexer::MAX_NESTING
                ))
        }
        LexError::UnknownItem { start, end } => Diagnostic::error("E0006", "expected an item")
            .at(
                Span::new(file, *start, *end),
                "not `scene`, `color` or `fn`",
            )
            .note(
                "a function definition starts with `fn`; the entry points are `scene` and `color`",
            ),
    }
}

fn describe_expected(expected: &[String]) -> String {
    let names: Vec<String> = expected
        .iter()
        .map(|e| match e.as_str() {
            "Ident" => "identifier".to_string(),
            "Number" => "number".to_string(),
            other => other.trim_matches('"').to_string(),
        })
        .filter(|e| e != "Invalid" && e != "BlockComment")
        .map(|e| {
            if e == "identifier" || e == "number" {
                e
            } else {
                format!("`{e}`")
            }
        })
        .collect();
    match names.len() {
        0 => String::new(),
        1 => format!("expected {}", names[0]),
        n if n <= 8 => format!(
            "expected one of {} or {}",
            names[..n - 1].join(", "),
            names[n - 1]
        ),
        _ => format!("expected one of {}, ...", names[..8].join(", ")),
    }
}

fn parse_diagnostic(
    file: FileId,
    error: ParseError<usize, Token<'_>, LexError>,
    text: &str,
) -> Option<Diagnostic> {
    Some(match error {
        ParseError::InvalidToken { location } => Diagnostic::error("E0005", "invalid token")
            .at(Span::new(file, location, location + 1), "here"),
        ParseError::UnrecognizedEof { location, expected } => {
            Diagnostic::error("E0005", "unexpected end of file").at(
                Span::new(file, location, location),
                describe_expected(&expected),
            )
        }
        ParseError::UnrecognizedToken {
            token: (start, token, end),
            expected,
        } => {
            // The lexer has reported this one already.
            if token == Token::Invalid {
                return None;
            }
            let mut d = Diagnostic::error("E0005", format!("unexpected {token}"))
                .at(Span::new(file, start, end), describe_expected(&expected));
            let line_start = text[..start.min(text.len())]
                .rfind('\n')
                .map(|i| i + 1)
                .unwrap_or(0);
            let first_on_line = text[line_start..start.min(text.len())].trim().is_empty();
            if first_on_line && expected.iter().any(|e| e == "\";\"") {
                d = d.note("is a `;` missing at the end of the previous line?");
            }
            if token.is_keyword() && expected.iter().any(|e| e == "Ident") {
                d = d.note(format!(
                    "`{}` is a keyword and cannot be used as a name",
                    token.text()
                ));
            }
            d
        }
        ParseError::ExtraToken {
            token: (start, token, end),
        } => Diagnostic::error("E0005", format!("unexpected {token}"))
            .at(Span::new(file, start, end), "extra token"),
        ParseError::User { error } => lex_diagnostic(file, &error, text),
    })
}
