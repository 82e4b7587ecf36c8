//! Diagnostics: the one place where errors of every stage become something a person reads.
//!
//! Stages report [`Diagnostic`]s with spans and plain data; [`render`] turns them into
//! codespan-reporting output, coloured or plain. Each diagnostic has a stable `code` so tests,
//! JSON output and suppressions can name it.

use codespan_reporting::diagnostic as cs;
use codespan_reporting::term;

use crate::span::{SourceMap, Span};

/// At most this many diagnostics are rendered per file; the rest are counted.
pub const MAX_RENDERED: usize = 100;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    Note,
    Warning,
    Error,
    /// A defect of sdfc itself, never of the user's program.
    Bug,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    pub span: Span,
    pub message: String,
    pub primary: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    /// A stable identifier such as `E0102`.
    pub code: &'static str,
    pub message: String,
    pub labels: Vec<Label>,
    pub notes: Vec<String>,
}

impl Diagnostic {
    pub fn error(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: message.into(),
            labels: Vec::new(),
            notes: Vec::new(),
        }
    }

    pub fn warning(code: &'static str, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }

    /// An internal compiler error: reported, never a panic.
    pub fn bug(message: impl Into<String>) -> Diagnostic {
        let mut d = Diagnostic {
            severity: Severity::Bug,
            ..Diagnostic::error("B0001", message)
        };
        d.notes
            .push("this is a bug in sdfc, not in your program; please report it".into());
        d
    }

    /// Adds the primary label.
    pub fn at(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.labels.push(Label {
            span,
            message: message.into(),
            primary: true,
        });
        self
    }

    /// Adds a secondary label.
    pub fn with(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.labels.push(Label {
            span,
            message: message.into(),
            primary: false,
        });
        self
    }

    pub fn note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity >= Severity::Error
    }

    /// The primary span, if any.
    pub fn span(&self) -> Option<Span> {
        self.labels
            .iter()
            .find(|l| l.primary)
            .or(self.labels.first())
            .map(|l| l.span)
    }
}

/// A list of diagnostics, the error type of every fallible entry point of the library.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    pub fn has_errors(&self) -> bool {
        self.0.iter().any(Diagnostic::is_error)
    }
}

impl std::fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for d in &self.0 {
            writeln!(
                f,
                "{}[{}]: {}",
                severity_word(d.severity),
                d.code,
                d.message
            )?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}

impl From<Diagnostic> for Diagnostics {
    fn from(d: Diagnostic) -> Self {
        Diagnostics(vec![d])
    }
}

fn severity_word(s: Severity) -> &'static str {
    match s {
        Severity::Note => "note",
        Severity::Warning => "warning",
        Severity::Error => "error",
        Severity::Bug => "internal error",
    }
}

fn to_codespan(d: &Diagnostic, files: &SourceMap) -> cs::Diagnostic<crate::span::FileId> {
    let severity = match d.severity {
        Severity::Note => cs::Severity::Note,
        Severity::Warning => cs::Severity::Warning,
        Severity::Error => cs::Severity::Error,
        Severity::Bug => cs::Severity::Bug,
    };
    let labels = d
        .labels
        .iter()
        .map(|l| {
            let style = if l.primary {
                cs::LabelStyle::Primary
            } else {
                cs::LabelStyle::Secondary
            };
            // The first line starts after a byte-order mark, so nothing points into it.
            let bom = files.bom_len(l.span.file);
            let r = l.span.range();
            let range = r.start.max(bom)..r.end.max(bom);
            cs::Label::new(style, l.span.file, range).with_message(&l.message)
        })
        .collect();
    cs::Diagnostic::new(severity)
        .with_code(d.code)
        .with_message(&d.message)
        .with_labels(labels)
        .with_notes(d.notes.clone())
}

/// How [`render`] colours its output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorChoice {
    Always,
    Never,
}

/// Renders diagnostics as text (with ANSI colours when asked), at most [`MAX_RENDERED`].
pub fn render(files: &SourceMap, diagnostics: &[Diagnostic], color: ColorChoice) -> String {
    let config = term::Config::default();
    let mut out = Vec::new();
    for d in diagnostics.iter().take(MAX_RENDERED) {
        let cs = to_codespan(d, files);
        let result = match color {
            ColorChoice::Never => {
                let mut s = String::new();
                let r = term::emit_to_string(&mut s, &config, files, &cs);
                out.extend_from_slice(s.as_bytes());
                r
            }
            ColorChoice::Always => {
                let mut buf = termcolor::Ansi::new(&mut out);
                term::emit_to_write_style(&mut buf, &config, files, &cs)
            }
        };
        if result.is_err() {
            // A span outside its file is a bug of ours; still say what we know.
            out.extend_from_slice(
                format!("{}[{}]: {}\n", severity_word(d.severity), d.code, d.message).as_bytes(),
            );
        }
    }
    if diagnostics.len() > MAX_RENDERED {
        out.extend_from_slice(
            format!(
                "... and {} more diagnostics not shown\n",
                diagnostics.len() - MAX_RENDERED
            )
            .as_bytes(),
        );
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// One line per diagnostic: `file:line:col: error[CODE]: message`, for logs and editors.
pub fn render_short(files: &SourceMap, d: &Diagnostic) -> String {
    match d.span() {
        Some(span) => {
            let (line, col) = files.line_col(span.file, span.start);
            format!(
                "{}:{}:{}: {}[{}]: {}",
                files.name(span.file),
                line,
                col,
                severity_word(d.severity),
                d.code,
                d.message
            )
        }
        None => format!("{}[{}]: {}", severity_word(d.severity), d.code, d.message),
    }
}

/// Every diagnostic code the front end reports, with what it means: the registry that
/// `docs/errors.md` documents and `tests/it/codes.rs` checks against the code (every code
/// used is here, every code here is used and documented). The lints have their own table,
/// [`crate::lint::CODES`].
pub const CODES: &[(&str, &str)] = &[
    ("B0001", "a bug in sdfc: an internal check failed (never the program's fault)"),
    ("E0001", "the source file is larger than the limit (4 MiB)"),
    ("E0002", "characters that are part of no token"),
    ("E0003", "a block comment without its `*/`"),
    ("E0004", "an expression or brackets nested too deeply (256 levels)"),
    ("E0005", "a token the grammar does not expect here"),
    ("E0006", "something other than an item (`fn`, `scene`, `param`, ...) at the top level"),
    ("E0007", "a habit of GLSL or ShaderToy (typed declarations, assignment, loops, `%`, `atan(y, x)`, `iTime`), with the sdfc way to write it"),
    ("E0100", "an unknown name"),
    ("E0101", "an unknown function"),
    ("E0102", "a `param` that is not `f32` or a vector, or whose default does not fit it"),
    ("E0103", "a call with the wrong number of arguments"),
    ("E0104", "a call with arguments of the wrong types"),
    ("E0105", "an operator applied to types it does not take"),
    ("E0106", "an invalid swizzle"),
    ("E0107", "a function used as a value"),
    ("E0108", "a vector constructor whose arguments do not give its components"),
    ("E0109", "an unknown type"),
    ("E0200", "a name defined twice in one scope"),
    ("E0201", "a name that cannot be redefined (a builtin, a library function or a constant)"),
    ("E0202", "a program without `scene`"),
    ("E0203", "a program with two `scene`, `color`, `camera` or `bounds`"),
    ("E0204", "a `color` function or camera that does not fit the scene (a 2D scene, a wrong signature)"),
    ("E0205", "a function that calls itself, directly or not"),
    ("E0206", "user calls nested too deeply (64 levels)"),
    ("E0207", "a scene too large after inlining (1,000,000 nodes)"),
    ("E0300", "a block without a value at its end"),
    ("E0301", "code after the block has returned its value"),
    ("E0302", "an `if` used as a value without `else`"),
    ("E0303", "`return` inside an `if` expression"),
    ("E0400", "a value that must be a constant is not"),
    ("E0401", "a number too large for `f32`"),
    ("E0402", "an empty or invalid range"),
    ("E0403", "an unknown bounds shape, or bounds that are empty"),
    ("E0404", "a camera that does not fit the scene"),
    ("E0405", "a constant defined in terms of itself"),
    ("E0406", "a constant expression that is infinite or not a number in `f32`"),
];
