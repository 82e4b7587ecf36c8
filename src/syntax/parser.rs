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

/// Parses the value of a `let`: an expression or an if-expression (for the REPL's `let`,
/// so it takes what a `let` in a file takes).
pub fn parse_init(file: FileId, text: &str) -> (Expr, Vec<Diagnostic>) {
    let (expr, diagnostics) = run(file, text, |recovered, deep, lexer| {
        grammar::InitParser::new().parse(file, recovered, deep, lexer)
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
    (tree, quiet_after_habits(diagnostics, text))
}

/// After a construct of another shader language (a C-style function, a loop), the parser's
/// recovery trips over the rest of the item: the later syntax errors of that item say
/// nothing the first did not, so they are dropped up to the next top-level item.
fn quiet_after_habits(diagnostics: Vec<Diagnostic>, text: &str) -> Vec<Diagnostic> {
    let mut quiet_until = 0usize;
    let mut out = Vec::with_capacity(diagnostics.len());
    for d in diagnostics {
        let at = d.span().map_or(0, |s| s.start as usize);
        if at < quiet_until && matches!(d.code, "E0005" | "E0006") {
            continue;
        }
        if d.code == HABIT {
            quiet_until = quiet_until.max(next_item(text, at));
        }
        out.push(d);
    }
    out
}

/// Where the next line that starts a top-level item begins after `at` (the text's end if
/// none does).
fn next_item(text: &str, at: usize) -> usize {
    let mut pos = text
        .get(at..)
        .and_then(|t| t.find('\n'))
        .map_or(text.len(), |i| at + i + 1);
    while pos < text.len() {
        let line = &text[pos..];
        let starts = [
            "fn ", "scene", "color", "param ", "const ", "bounds ", "camera ",
        ]
        .iter()
        .any(|k| line.starts_with(k));
        if starts {
            return pos;
        }
        pos = line.find('\n').map_or(text.len(), |i| pos + i + 1);
    }
    text.len()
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
            let d = Diagnostic::error("E0002", message)
                .at(Span::new(file, *start, *end), "not part of any token");
            match what.chars().next() {
                Some('%') => d.note("sdfc has no `%` operator: write `mod(x, y)` (it takes the sign of y, like GLSL's `mod`)"),
                Some('&' | '|' | '^' | '~') => d.note("sdfc has no bit operators; the logical ones are `&&`, `||` and `!`"),
                Some('#') => d.note("sdfc has no preprocessor: use `const NAME: f32 = ...;` for constants"),
                _ => d,
            }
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
            if let Some(d) = shader_habit(file, text, start, end, &token) {
                return Some(d);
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

/// The code of the diagnostics that recognise another shader language's way of writing.
pub const HABIT: &str = "E0007";

/// The sdfc type for a type name of GLSL and its relatives.
fn sdfc_type(glsl: &str) -> Option<&'static str> {
    Some(match glsl {
        "float" | "double" | "half" | "int" | "uint" => "f32",
        "vec2" | "float2" | "ivec2" => "vec2",
        "vec3" | "float3" | "ivec3" => "vec3",
        "vec4" | "float4" | "ivec4" => "vec4",
        "bool" => "bool",
        "void" | "mat2" | "mat3" | "mat4" => "",
        _ => return None,
    })
}

/// The identifier that ends just before `pos` (spaces skipped) and where it starts.
fn word_before(text: &str, pos: usize) -> Option<(&str, usize)> {
    let head = text.get(..pos)?.trim_end();
    let start = head
        .char_indices()
        .rev()
        .take_while(|(_, c)| c.is_alphanumeric() || *c == '_')
        .last()
        .map(|(i, _)| i)?;
    Some((&head[start..], start))
}

/// A syntax error that comes from writing GLSL (or shader-sketch) code: a typed
/// declaration, a C-style function or parameter, an assignment, a loop. Says how sdfc
/// writes it.
fn shader_habit(
    file: FileId,
    text: &str,
    start: usize,
    end: usize,
    token: &Token<'_>,
) -> Option<Diagnostic> {
    let line_start = text.get(..start)?.rfind('\n').map_or(0, |i| i + 1);
    let line = text.get(line_start..start)?;
    let lead = line.trim_start();
    let lead_at = line_start + (line.len() - lead.len());
    // Loops.
    for kw in ["for", "while", "do"] {
        if lead.starts_with(kw) && lead[kw.len()..].starts_with(['(', ' ', '{']) {
            return Some(
                Diagnostic::error(HABIT, format!("sdfc has no `{kw}` loops"))
                    .at(Span::new(file, lead_at, lead_at + kw.len()), "a loop")
                    .note("a scene is one expression of the point: write the repetitions out with `let`s (`let d1 = min(d0, ...);`), or repeat a shape in space with `rep(p, c)` or `rep_limited(p, c, l)`"),
            );
        }
    }
    if let Token::Ident(name) = token {
        if let Some((ty, ty_at)) = word_before(text, start) {
            if let Some(ours) = sdfc_type(ty) {
                let shown = if ours.is_empty() { "f32" } else { ours };
                let before = text[..ty_at].trim_end();
                let after = text[end..].trim_start();
                if before.ends_with('(') || before.ends_with(',') {
                    return Some(
                        Diagnostic::error(HABIT, "a parameter is written `name: type` in sdfc")
                            .at(
                                Span::new(file, ty_at, end),
                                format!("write `{name}: {shown}`"),
                            )
                            .note("types come after the name, as in `fn f(p: vec3, r: f32) -> f32 { ... }`"),
                    );
                }
                let depth = text[..ty_at].matches('{').count() as i64
                    - text[..ty_at].matches('}').count() as i64;
                if depth <= 0 && after.starts_with('(') {
                    let ret = if ours.is_empty() {
                        String::new()
                    } else {
                        format!(" -> {ours}")
                    };
                    return Some(
                        Diagnostic::error(HABIT, "a function is written `fn name(p: type) -> type { ... }` in sdfc")
                            .at(
                                Span::new(file, ty_at, end),
                                format!("write `fn {name}(...){ret}`"),
                            )
                            .note("parameters are `name: type` (`p: vec2`); the scene itself is `scene(p: vec2) -> f32 { ... }` (or `vec3` in 3D), with no `mainImage`"),
                    );
                }
                return Some(
                    Diagnostic::error(HABIT, format!("a local value is written `let {name} = ...;` in sdfc"))
                        .at(Span::new(file, ty_at, end), format!("write `let {name}`"))
                        .note(format!("types are inferred (`{ty}` is `{shown}`); values never change, and a new `let {name} = ...;` shadows the old one")),
                );
            }
        }
    }
    // Assignment to an existing name: `d = ...;`, `d += ...;`, `p.x = ...;`.
    if *token == Token::Eq {
        let target = lead.trim_end();
        let (target, op) = match target.chars().last() {
            Some(c @ ('+' | '-' | '*' | '/')) => (target[..target.len() - 1].trim_end(), Some(c)),
            _ => (target, None),
        };
        let plain = !target.is_empty()
            && target
                .chars()
                .all(|c| c.is_alphanumeric() || c == '_' || c == '.')
            && !target.starts_with("let");
        if plain {
            let name = target.split('.').next().unwrap_or(target);
            let rhs = match op {
                Some(o) => format!("{target} {o} ..."),
                None => "...".to_string(),
            };
            let field = if target.contains('.') {
                format!(" (build the whole vector: `let {name} = vec3(...);`)")
            } else {
                String::new()
            };
            return Some(
                Diagnostic::error(HABIT, "sdfc has no assignment: values never change")
                    .at(Span::new(file, lead_at, end), "assignment")
                    .note(format!("bind a new value instead: `let {name} = {rhs};` shadows the old `{name}`{field}")),
            );
        }
    }
    None
}
