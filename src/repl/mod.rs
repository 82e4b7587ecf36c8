//! The REPL core: a [`Session`] takes one input at a time and answers with a [`Reply`].
//!
//! It sits after the front end, beside the interpreter: every input becomes source text
//! that the parser, the checker and the evaluator handle as they handle files. The session
//! keeps what was typed as AST items (functions, constants, params, `let`s captured as
//! constants of their value, even a `scene`), and the loaded file's tree. To answer an
//! expression it puts the file's items and the session's items together, the session's
//! replacing the file's of the same name, and lowers the expression against them with
//! [`sema::lower_expression`]; to answer `:eval scene` or `:render` it lowers the whole
//! program with [`sema::lower_file`].
//!
//! Each input is a file of its own in the session's [`SourceMap`], named `<repl:N>`, whose
//! text is exactly what was typed; inputs such as `:type EXPR` are parsed with their prefix
//! blanked out, so every diagnostic points into the line as typed.
//!
//! The session does no I/O: `:load` reads through the [`ReadFile`] it is given, and the
//! front end (`sdfc repl`) does the terminal, history and multi-line input
//! ([`is_complete`]).

mod help;
mod input;
mod render;
mod trace;

use std::collections::HashMap;

use crate::codegen;
use crate::diagnostic::{self, ColorChoice, Diagnostic};
use crate::eval::{Evaluator32, Evaluator64};
use crate::ir::{Node, Op, Scene, Swizzle, Ty, F64};
use crate::sema;
use crate::span::{FileId, SourceMap, Span};
use crate::syntax::{self, ast};

pub use input::{is_complete, open_comment};

/// Reads a file for `:load` and `:reload`: the front end's I/O, lent to the session.
/// The error is a message such as "cannot read `x.sdf`: No such file or directory".
pub type ReadFile = Box<dyn FnMut(&str) -> Result<String, String>>;

/// Which evaluator answers: the f32 or the f64 one.
pub type Precision = crate::ir::FloatWidth;

/// What `:set` changes.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    pub precision: Precision,
    /// How near zero counts as the surface (`:render`).
    pub tolerance: f64,
    /// ANSI colours in diagnostics and in `:render`.
    pub color: bool,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            precision: Precision::F32,
            tolerance: 1e-3,
            color: false,
        }
    }
}

/// The answer to one input.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Reply {
    /// What to show; empty, or ending in a line break.
    pub text: String,
    /// The input failed; `text` says why (rendered diagnostics).
    pub is_error: bool,
    /// The session is over (`:quit`).
    pub quit: bool,
}

impl Reply {
    fn ok(text: impl Into<String>) -> Reply {
        let mut text = text.into();
        if !text.is_empty() && !text.ends_with('\n') {
            text.push('\n');
        }
        Reply {
            text,
            ..Reply::default()
        }
    }
}

/// A value computed by the session: its type and components (unused ones are 0; a
/// `bool` is 1 or 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Value {
    pub ty: Ty,
    pub lanes: [f64; 4],
}

impl Value {
    /// `1.0`, `vec2(1.0, -0.5)` or `true`, with as many digits as the precision needs.
    pub fn show(&self, precision: Precision) -> String {
        match self.ty {
            Ty::F32 => number(self.lanes[0], precision),
            Ty::Bool => (self.lanes[0] != 0.0).to_string(),
            ty => {
                let parts: Vec<String> = self.lanes[..ty.width()]
                    .iter()
                    .map(|&x| number(x, precision))
                    .collect();
                format!("{ty}({})", parts.join(", "))
            }
        }
    }
}

/// The shortest text that reads back as `x` at `precision`; always with a point or an
/// exponent (`1.0`, `0.1`, `1e-7`).
pub fn number(x: f64, precision: Precision) -> String {
    match precision {
        Precision::F32 => format!("{:?}", x as f32),
        Precision::F64 => format!("{x:?}"),
    }
}

/// A REPL session: the loaded file, the definitions typed so far, and the options.
pub struct Session {
    files: SourceMap,
    loaded: Option<Loaded>,
    defs: Vec<Definition>,
    /// Values given to params with `:set NAME V...`.
    param_values: HashMap<String, [f64; 4]>,
    options: Options,
    n_inputs: usize,
    read: ReadFile,
}

struct Loaded {
    path: String,
    tree: ast::File,
}

/// What a definition defines: a name, or one of the program's single items.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Key {
    Name(String),
    Scene,
    Color,
    Bounds,
    Camera,
}

struct Definition {
    key: Key,
    item: ast::Item,
}

type Answer = Result<String, Vec<Diagnostic>>;

impl Session {
    /// A session with nothing loaded, reading files for `:load` through `read`.
    pub fn new(read: ReadFile) -> Session {
        Session {
            files: SourceMap::new(),
            loaded: None,
            defs: Vec::new(),
            param_values: HashMap::new(),
            options: Options::default(),
            n_inputs: 0,
            read,
        }
    }

    pub fn options(&self) -> &Options {
        &self.options
    }

    pub fn options_mut(&mut self) -> &mut Options {
        &mut self.options
    }

    /// Every source the session has seen (the loaded files and each input), to render
    /// diagnostics against.
    pub fn files(&self) -> &SourceMap {
        &self.files
    }

    /// Loads a program from text already read, as `:load` does; `path` names it in
    /// diagnostics and for `:reload`.
    pub fn load_text(&mut self, path: &str, text: &str) -> Reply {
        let (file, result) = crate::load_into(&mut self.files, path, text);
        match result {
            Ok(scene) => {
                let (tree, _) = syntax::parse(file, text);
                let summary = summary(path, &scene, &tree);
                self.loaded = Some(Loaded {
                    path: path.to_string(),
                    tree,
                });
                Reply::ok(summary)
            }
            Err(diags) => self.failure(diags.0),
        }
    }

    /// Answers one complete input (see [`is_complete`]): an expression, a definition or a
    /// command.
    pub fn handle(&mut self, input: &str) -> Reply {
        if input::is_blank(input) {
            return Reply::default();
        }
        self.n_inputs += 1;
        let file = self.files.add(format!("<repl:{}>", self.n_inputs), input);
        let start = input.len() - input.trim_start().len();
        let answer = if input[start..].starts_with(':') {
            match self.command(file, input, start) {
                Ok(reply) => return reply,
                Err(diags) => Err(diags),
            }
        } else {
            match input::first_word(input) {
                "fn" | "const" | "param" | "bounds" | "camera" | "scene" | "color" => {
                    self.define(file, input)
                }
                "let" => self.define_let(file, input, start),
                _ => self.lower(file, input, start).map(|e| {
                    let v = self.evaluate(&e);
                    format!("{} : {}", v.show(self.options.precision), v.ty)
                }),
            }
        };
        match answer {
            Ok(text) => Reply::ok(text),
            Err(diags) => self.failure(diags),
        }
    }

    fn failure(&self, diags: Vec<Diagnostic>) -> Reply {
        let color = if self.options.color {
            ColorChoice::Always
        } else {
            ColorChoice::Never
        };
        Reply {
            text: diagnostic::render(&self.files, &diags, color),
            is_error: true,
            quit: false,
        }
    }

    // -- commands -----------------------------------------------------------------------

    fn command(
        &mut self,
        file: FileId,
        input: &str,
        start: usize,
    ) -> Result<Reply, Vec<Diagnostic>> {
        let name_end = input[start + 1..]
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .map_or(input.len(), |i| start + 1 + i);
        let name = &input[start + 1..name_end];
        let here = Span::new(file, start, name_end);
        let text = match name {
            "help" | "h" => self.help(file, input, name_end)?,
            "load" => {
                let path = input[name_end..].trim();
                if path.is_empty() {
                    return Err(vec![usage(here, "load")]);
                }
                let reply = self.load_path(path, Span::new(file, name_end, input.len()))?;
                if !reply.is_error {
                    // A new file starts a fresh session; `:reload` keeps the definitions.
                    self.defs.clear();
                    self.param_values.clear();
                }
                return Ok(reply);
            }
            "reload" => {
                let Some(path) = self.loaded.as_ref().map(|l| l.path.clone()) else {
                    return Err(vec![Diagnostic::error("R0005", "nothing is loaded")
                        .at(here, "nothing to reload")
                        .note("load a file with `:load FILE`")]);
                };
                return self.load_path(&path, here);
            }
            "type" => {
                let e = self.lower(file, input, name_end)?;
                e.body.ret.to_string()
            }
            "eval" => self.eval_at(file, input, name_end, here)?,
            "render" => self.render(file, input, name_end, here)?,
            "trace" => self.trace(file, input, name_end, here)?,
            "set" => self.set(file, input, name_end, here)?,
            "facts" => self.facts(file, input, name_end, here)?,
            "wgsl" => self.shader(file, input, name_end, here, codegen::Target::Wgsl)?,
            "glsl" => self.shader(file, input, name_end, here, codegen::Target::Glsl)?,
            "quit" | "q" => {
                return Ok(Reply {
                    quit: true,
                    ..Reply::default()
                })
            }
            _ => {
                return Err(vec![Diagnostic::error(
                    "R0001",
                    format!("unknown command `:{name}`"),
                )
                .at(here, "not a command")
                .note("`:help` lists the commands")]);
            }
        };
        Ok(Reply::ok(text))
    }

    fn help(&self, file: FileId, input: &str, from: usize) -> Answer {
        let words = input::words(input, from);
        match words.as_slice() {
            [] => Ok(help::overview()),
            [(at, word)] => match help::find(word) {
                Some(c) => Ok(help::detail(c)),
                None => Err(vec![Diagnostic::error(
                    "R0001",
                    format!("there is no command `{word}`"),
                )
                .at(Span::new(file, *at, at + word.len()), "not a command")
                .note("`:help` lists the commands")]),
            },
            _ => Err(vec![usage(Span::new(file, from, input.len()), "help")]),
        }
    }

    fn load_path(&mut self, path: &str, span: Span) -> Result<Reply, Vec<Diagnostic>> {
        match (self.read)(path) {
            Ok(text) => Ok(self.load_text(path, &text)),
            Err(message) => Err(vec![
                Diagnostic::error("R0006", message).at(span, "this file")
            ]),
        }
    }

    /// `:eval NAME X Y [Z]`
    fn eval_at(&self, file: FileId, input: &str, from: usize, here: Span) -> Answer {
        let words = input::words(input, from);
        if !(3..=4).contains(&words.len()) {
            return Err(vec![usage(here, "eval")]);
        }
        let (name_at, name) = words[0];
        let mut point = Vec::new();
        for &(at, word) in &words[1..] {
            point.push(coordinate(file, at, word)?);
        }
        let coords_span = Span::new(file, words[1].0, input.trim_end().len());
        if name == "scene" {
            let scene = self.scene(file, here)?;
            if point.len() != scene.dim {
                return Err(vec![Diagnostic::error(
                    "R0002",
                    format!("the scene is {}D", scene.dim),
                )
                .at(coords_span, format!("give {} coordinates", scene.dim))]);
            }
            let d = self.with_field(&scene, |field| field(&point));
            return Ok(format!("{} : f32", number(d, self.options.precision)));
        }
        let args = words[1..]
            .iter()
            .map(|&(at, word)| {
                ast::Expr::new(
                    ast::ExprKind::Number(word.to_string()),
                    Span::new(file, at, at + word.len()),
                )
            })
            .collect();
        let vector = ast::Expr::new(
            ast::ExprKind::Call {
                callee: ast::Ident {
                    name: format!("vec{}", point.len()),
                    span: coords_span,
                },
                args,
            },
            coords_span,
        );
        let call = ast::Expr::new(
            ast::ExprKind::Call {
                callee: ast::Ident {
                    name: name.to_string(),
                    span: Span::new(file, name_at, name_at + name.len()),
                },
                args: vec![vector],
            },
            Span::new(file, name_at, coords_span.end as usize),
        );
        let e = sema::lower_expression(file, &self.program(&[]), &call)?;
        let v = self.evaluate(&e);
        Ok(format!("{} : {}", v.show(self.options.precision), v.ty))
    }

    /// `:render [W H]`
    fn render(&self, file: FileId, input: &str, from: usize, here: Span) -> Answer {
        let words = input::words(input, from);
        let (width, height) = match words.as_slice() {
            [] => (render::DEFAULT_WIDTH, render::DEFAULT_HEIGHT),
            [(wa, w), (ha, h)] => (size(file, *wa, w)?, size(file, *ha, h)?),
            _ => return Err(vec![usage(here, "render")]),
        };
        let scene = self.scene(file, here)?;
        let (tolerance, color) = (self.options.tolerance, self.options.color);
        Ok(self.with_batch(&scene, |field| {
            render::distance_map(&scene, field, width, height, tolerance, color)
        }))
    }

    /// `:trace OX OY [OZ] DX DY [DZ] [VARIANT]`: one ray through the interpreter's tracer.
    fn trace(&self, file: FileId, input: &str, from: usize, here: Span) -> Answer {
        use crate::render::trace::{Ray, TraceOptions, Variant};
        let words = input::words(input, from);
        let scene = self.scene(file, here)?;
        let dim = scene.dim;
        let (numbers, variant) = match words.len() {
            n if n == 2 * dim => (&words[..], Variant::Plain),
            n if n == 2 * dim + 1 => {
                let (at, name) = words[n - 1];
                let Some(v) = Variant::from_name(name) else {
                    let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
                    return Err(vec![Diagnostic::error(
                        "R0002",
                        format!("`{name}` is not a tracing variant"),
                    )
                    .at(Span::new(file, at, at + name.len()), "not a variant")
                    .note(format!("the variants are {}", names.join(", ")))]);
                };
                (&words[..n - 1], v)
            }
            _ => {
                return Err(vec![usage(here, "trace").note(format!(
                    "the scene is {dim}D: give {dim} numbers for the origin and {dim} for the direction"
                ))])
            }
        };
        let mut v = [0.0; 6];
        for (slot, &(at, word)) in v.iter_mut().zip(numbers) {
            *slot = coordinate(file, at, word)?;
        }
        let (origin, dir) = if dim == 2 {
            ([v[0], v[1], 0.0], [v[2], v[3], 0.0])
        } else {
            ([v[0], v[1], v[2]], [v[3], v[4], v[5]])
        };
        if dir.iter().all(|&x| x == 0.0) {
            return Err(vec![Diagnostic::error("R0002", "the direction is zero")
                .at(
                    Span::new(file, numbers[dim].0, input.trim_end().len()),
                    "give a direction that is not zero",
                )]);
        }
        // Certified and over-relaxed tracing use the precision the analysis proves, as
        // `sdfc render` does; without one, certified tracing runs plain and says so.
        let precision = matches!(variant, Variant::Certified | Variant::OverRelaxed)
            .then(|| proven_precision(&scene))
            .flatten();
        let opts = TraceOptions {
            variant,
            epsilon: self.options.tolerance,
            precision,
            ..TraceOptions::default()
        };
        let ray = Ray { origin, dir };
        let params = self.param_overrides(&scene);
        let traced = match self.options.precision {
            Precision::F64 => trace::run(&scene, Evaluator64::new(&scene), &params, &opts, &ray),
            Precision::F32 => trace::run(&scene, Evaluator32::new(&scene), &params, &opts, &ray),
        };
        Ok(trace::describe(&traced, dim, self.options.precision))
    }

    /// `:wgsl [STAGE]`, `:glsl [STAGE]`: the scene through `codegen::compile`.
    /// `:facts [NAME]`: the analysis facts of the scene, or of a named sub-expression
    /// (a `let` of the scene), each with the rule behind it.
    fn facts(&self, file: FileId, input: &str, from: usize, here: Span) -> Answer {
        let words = input::words(input, from);
        let scene = self.scene(file, here)?;
        let analysis = crate::analysis::analyze(&scene, &crate::analysis::Options::default());
        let g = &scene.field.graph;
        match words.as_slice() {
            [] => {
                let mut out = crate::analysis::describe("scene", analysis.scene());
                let names: Vec<&str> = g.nodes().filter_map(|(id, _)| g.name(id)).collect();
                if !names.is_empty() {
                    out.push_str(&format!(
                        "\n(named: {}; `:facts NAME` shows one)",
                        names.join(", ")
                    ));
                }
                Ok(out)
            }
            [(at, name)] => {
                let found = g.nodes().find(|(id, _)| g.name(*id) == Some(*name));
                match found {
                    Some((id, _)) => Ok(crate::analysis::describe(name, analysis.node(id))),
                    None => Err(vec![Diagnostic::error(
                        "R0010",
                        format!("the scene has no sub-expression named `{name}`"),
                    )
                    .at(Span::new(file, *at, *at + name.len()), "not a `let` of the scene")
                    .note("only `let` names of the scene's own body are kept; library internals are not")]),
                }
            }
            _ => Err(vec![usage(here, "facts")]),
        }
    }

    fn shader(
        &self,
        file: FileId,
        input: &str,
        from: usize,
        here: Span,
        target: codegen::Target,
    ) -> Answer {
        let words = input::words(input, from);
        let stage = match words.as_slice() {
            [] | [(_, "fragment")] => codegen::Stage::Fragment,
            [(_, "vertex")] => codegen::Stage::Vertex,
            [(_, "compute")] => codegen::Stage::Compute,
            _ => {
                let name = if target == codegen::Target::Wgsl {
                    "wgsl"
                } else {
                    "glsl"
                };
                return Err(vec![usage(here, name)]);
            }
        };
        let scene = self.scene(file, here)?;
        match codegen::compile(&scene, &codegen::Options { target, stage }) {
            Ok(output) => Ok(output.code.trim_end().to_string()),
            Err(e) => Err(vec![
                Diagnostic::error("R0007", e.to_string()).at(here, "while compiling the scene")
            ]),
        }
    }

    /// `:set`, `:set OPTION VALUE`, `:set PARAM V...`
    fn set(&mut self, file: FileId, input: &str, from: usize, here: Span) -> Answer {
        let words = input::words(input, from);
        let span = |at: usize, word: &str| Span::new(file, at, at + word.len());
        match words.as_slice() {
            [] => {
                let o = &self.options;
                let mut out = format!(
                    "precision {}\ntolerance {}\ncolor {}",
                    o.precision.name(),
                    o.tolerance,
                    if o.color { "always" } else { "never" }
                );
                let mut params: Vec<_> = self.param_values.iter().collect();
                params.sort_by(|a, b| a.0.cmp(b.0));
                for (name, _) in params {
                    out.push('\n');
                    out.push_str(&self.show_name(file, name, here)?);
                }
                Ok(out)
            }
            [(_, "f32")] | [(_, "precision"), (_, "f32")] => {
                self.options.precision = Precision::F32;
                Ok("precision f32".into())
            }
            [(_, "f64")] | [(_, "precision"), (_, "f64")] => {
                self.options.precision = Precision::F64;
                Ok("precision f64".into())
            }
            [(_, "tolerance"), (at, word)] => match word.parse::<f64>() {
                Ok(t) if t.is_finite() && t > 0.0 => {
                    self.options.tolerance = t;
                    Ok(format!("tolerance {t}"))
                }
                _ => Err(vec![Diagnostic::error(
                    "R0002",
                    "the tolerance must be a positive number",
                )
                .at(span(*at, word), "not a positive number")]),
            },
            // The CLI's words (`--color always|never`), and on/off.
            [(_, "color"), (_, "always" | "on")] => {
                self.options.color = true;
                Ok("color always".into())
            }
            [(_, "color"), (_, "never" | "off")] => {
                self.options.color = false;
                Ok("color never".into())
            }
            [(at, name), values @ ..]
                if !values.is_empty() && !matches!(*name, "precision" | "tolerance" | "color") =>
            {
                let name_span = span(*at, name);
                let e = self.lower_name(file, name, name_span)?;
                let Some(p) = e.params.iter().find(|p| p.name == *name) else {
                    return Err(vec![Diagnostic::error(
                        "R0002",
                        format!("`{name}` is not a param"),
                    )
                    .at(name_span, "only params can be set")
                    .note("options are `precision`, `tolerance` and `color`")]);
                };
                if values.len() != p.ty.width() {
                    return Err(vec![Diagnostic::error(
                        "R0002",
                        format!("`{name}` is a `{}`", p.ty),
                    )
                    .at(
                        Span::new(file, values[0].0, input.trim_end().len()),
                        format!("give {} numbers", p.ty.width()),
                    )]);
                }
                let mut v = [0.0; 4];
                for (slot, &(at, word)) in v.iter_mut().zip(values) {
                    // A param is an f32 uniform: its value is the nearest f32.
                    *slot = coordinate(file, at, word)? as f32 as f64;
                    if let Some((lo, hi)) = p.range {
                        if *slot < lo || *slot > hi {
                            return Err(vec![Diagnostic::error(
                                "R0002",
                                format!("`{name}` must lie in [{}, {}]", lo as f32, hi as f32),
                            )
                            .at(span(at, word), "outside the param's range")]);
                        }
                    }
                }
                self.param_values.insert(name.to_string(), v);
                self.show_name(file, name, name_span)
            }
            _ => Err(vec![usage(here, "set")]),
        }
    }

    // -- definitions --------------------------------------------------------------------

    /// `fn`, `const`, `param`, `scene`, `color`, `bounds` and `camera` items.
    fn define(&mut self, file: FileId, input: &str) -> Answer {
        let (tree, diags) = syntax::parse(file, input);
        if diags.iter().any(Diagnostic::is_error) {
            return Err(diags);
        }
        self.commit(file, tree.items)
    }

    /// `let NAME [: TYPE] = EXPR;`: kept as a constant holding the value it has now.
    fn define_let(&mut self, file: FileId, input: &str, start: usize) -> Answer {
        let after_let = start + 3;
        let end = input.trim_end().len();
        let bad = |message: &str| {
            vec![Diagnostic::error("R0002", message.to_string())
                .at(Span::new(file, start, end), "here")
                .note("write `let NAME = EXPR;` or `let NAME: TYPE = EXPR;`")]
        };
        let Some(eq) = input[after_let..].find('=').map(|i| after_let + i) else {
            return Err(bad("expected `=` after `let NAME`"));
        };
        let head = &input[after_let..eq];
        let (name_part, ty_part) = match head.split_once(':') {
            Some((n, t)) => (n, Some((after_let + n.len() + 1, t))),
            None => (head, None),
        };
        let name = name_part.trim();
        let name_at = after_let + (name_part.len() - name_part.trim_start().len());
        let is_ident = name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !is_ident {
            return Err(bad("expected a name after `let`"));
        }
        let ty = ty_part.map(|(at, t)| {
            let name = t.trim();
            let at = at + (t.len() - t.trim_start().len());
            crate::syntax::ast::TypeRef {
                ty: ast::TypeName::from_name(name),
                name: name.to_string(),
                span: Span::new(file, at, at + name.len()),
            }
        });
        let semi = input[..end].ends_with(';').then(|| end - 1..end);
        let text = input::blank(input, eq + 1, semi);
        let (expr, diags) = syntax::parse_init(file, &text);
        if diags.iter().any(Diagnostic::is_error) {
            return Err(diags);
        }
        let e = sema::lower_expression(file, &self.program(&[]), &expr)?;
        let v = self.evaluate(&e);
        if v.lanes.iter().any(|x| !x.is_finite()) {
            return Err(vec![Diagnostic::error(
                "R0004",
                format!("the value of `{name}` is not finite"),
            )
            .at(
                expr.span,
                format!("this is {}", v.show(self.options.precision)),
            )
            .note(
                "`let` keeps the value; `const NAME = EXPR;` keeps the expression",
            )]);
        }
        let item = ast::Item::Const(ast::ConstDecl {
            name: ast::Ident {
                name: name.to_string(),
                span: Span::new(file, name_at, name_at + name.len()),
            },
            ty,
            value: literal(&v, self.options.precision, expr.span),
            span: Span::new(file, start, end),
        });
        self.commit(file, vec![item])
    }

    /// Checks new items against the program, describes them, and keeps them.
    fn commit(&mut self, file: FileId, items: Vec<ast::Item>) -> Answer {
        let program = self.program(&items);
        let has_scene = program
            .items
            .iter()
            .any(|i| matches!(i, ast::Item::Entry(ast::EntryKind::Scene, _)));
        if let Err(diags) = sema::lower_file(file, &program) {
            // Without a scene the file is still checked; only its absence is no error here.
            let diags: Vec<_> = diags
                .into_iter()
                .filter(|d| has_scene || d.code != "E0202")
                .collect();
            if diags.iter().any(Diagnostic::is_error) {
                return Err(diags);
            }
        }
        // A param defined again starts from its new default.
        let saved = self.param_values.clone();
        self.param_values.retain(|name, _| {
            !items
                .iter()
                .any(|i| matches!(i, ast::Item::Param(p) if p.name.name == *name))
        });
        let mut lines = Vec::new();
        for item in &items {
            match self.describe(file, &program, item) {
                Ok(line) => lines.push(line),
                Err(diags) => {
                    self.param_values = saved;
                    return Err(diags);
                }
            }
        }
        for item in items {
            if let Some(key) = key_of(&item) {
                self.defs.retain(|d| d.key != key);
                self.defs.push(Definition { key, item });
            }
        }
        Ok(lines.join("\n"))
    }

    fn describe(&self, file: FileId, program: &ast::File, item: &ast::Item) -> Answer {
        Ok(match item {
            ast::Item::Fn(f) => format!("fn {}", signature(f)),
            ast::Item::Entry(_, f) => signature(f),
            ast::Item::Const(c) => {
                let v = self.value_of_name(file, program, &c.name)?;
                format!(
                    "{} = {} : {}",
                    c.name.name,
                    v.show(self.options.precision),
                    v.ty
                )
            }
            ast::Item::Param(p) => {
                let v = self.value_of_name(file, program, &p.name)?;
                format!(
                    "param {} = {} : {}",
                    p.name.name,
                    v.show(self.options.precision),
                    v.ty
                )
            }
            ast::Item::Bounds(_) => "bounds".to_string(),
            ast::Item::Camera(_) => "camera".to_string(),
            ast::Item::Error(_) => String::new(),
        })
    }

    // -- lowering and evaluation --------------------------------------------------------

    /// The program the session means now: the loaded file's items, less those the session
    /// replaces, then the session's definitions, less those `new` replaces, then `new`.
    fn program(&self, new: &[ast::Item]) -> ast::File {
        let new_keys: Vec<Key> = new.iter().filter_map(key_of).collect();
        let mut items = Vec::new();
        if let Some(loaded) = &self.loaded {
            for item in &loaded.tree.items {
                let replaced = key_of(item)
                    .is_some_and(|k| new_keys.contains(&k) || self.defs.iter().any(|d| d.key == k));
                if !replaced {
                    items.push(item.clone());
                }
            }
        }
        for d in &self.defs {
            if !new_keys.contains(&d.key) {
                items.push(d.item.clone());
            }
        }
        items.extend(new.iter().cloned());
        ast::File { items }
    }

    /// Parses and lowers the expression in `input[from..]` (a final `;` is allowed).
    fn lower(
        &self,
        file: FileId,
        input: &str,
        from: usize,
    ) -> Result<sema::Expression, Vec<Diagnostic>> {
        let end = input.trim_end().len();
        let semi = input[..end].ends_with(';').then(|| end - 1..end);
        let text = input::blank(input, from, semi);
        let (expr, diags) = syntax::parse_expr(file, &text);
        if diags.iter().any(Diagnostic::is_error) {
            return Err(diags);
        }
        sema::lower_expression(file, &self.program(&[]), &expr)
    }

    fn lower_name(
        &self,
        file: FileId,
        name: &str,
        span: Span,
    ) -> Result<sema::Expression, Vec<Diagnostic>> {
        let expr = ast::Expr::new(ast::ExprKind::Name(name.to_string()), span);
        sema::lower_expression(file, &self.program(&[]), &expr)
    }

    fn value_of_name(
        &self,
        file: FileId,
        program: &ast::File,
        name: &ast::Ident,
    ) -> Result<Value, Vec<Diagnostic>> {
        let expr = ast::Expr::new(ast::ExprKind::Name(name.name.clone()), name.span);
        let e = sema::lower_expression(file, program, &expr)?;
        Ok(self.evaluate(&e))
    }

    /// `NAME = VALUE : TYPE` for a name in scope.
    fn show_name(&self, file: FileId, name: &str, span: Span) -> Answer {
        let e = self.lower_name(file, name, span)?;
        let v = self.evaluate(&e);
        Ok(format!(
            "{name} = {} : {}",
            v.show(self.options.precision),
            v.ty
        ))
    }

    /// The scene of the program, or why there is none.
    fn scene(&self, file: FileId, here: Span) -> Result<Scene, Vec<Diagnostic>> {
        let program = self.program(&[]);
        let has_scene = program
            .items
            .iter()
            .any(|i| matches!(i, ast::Item::Entry(ast::EntryKind::Scene, _)));
        if !has_scene {
            return Err(vec![Diagnostic::error("R0003", "there is no scene")
                .at(here, "this needs a scene")
                .note(
                    "load a file with `:load FILE`, or type `scene(p: vec3) -> f32 { ... }`",
                )]);
        }
        sema::lower_file(file, &program)
    }

    /// Evaluates an expression's body once per component, at the session's precision.
    fn evaluate(&self, e: &sema::Expression) -> Value {
        let ty = e.body.ret;
        let mut lanes = [0.0; 4];
        for (i, lane) in lanes.iter_mut().enumerate().take(ty.width()) {
            let mut body = e.body.clone();
            let span = body.graph.span(body.result);
            let result = body.result;
            let scalar = |op| Node { op, ty: Ty::F32 };
            body.result = match ty {
                Ty::F32 => result,
                Ty::Bool => {
                    let one = body.graph.add(scalar(Op::Const(F64(1.0))), span);
                    let zero = body.graph.add(scalar(Op::Const(F64(0.0))), span);
                    body.graph.add(scalar(Op::Select(result, one, zero)), span)
                }
                _ => {
                    let lane = Swizzle {
                        len: 1,
                        lanes: [i as u8, 0, 0, 0],
                    };
                    body.graph.add(scalar(Op::Swizzle(result, lane)), span)
                }
            };
            body.ret = Ty::F32;
            let scene = Scene {
                file: span.file,
                dim: 3,
                field: body,
                color: None,
                functions: e.functions.clone(),
                params: e.params.clone(),
                bounds: None,
                camera: None,
            };
            *lane = self.with_field(&scene, |field| field(&[0.0, 0.0, 0.0]));
        }
        Value { ty, lanes }
    }

    /// The values `:set` gave the scene's params, by index.
    fn param_overrides(&self, scene: &Scene) -> crate::ir::ParamValues {
        scene
            .params
            .iter()
            .enumerate()
            .filter_map(|(i, p)| self.param_values.get(&p.name).map(|v| (i, *v)))
            .collect()
    }

    /// Runs `f` with the scene's field at the session's precision and param values.
    fn with_field<R>(
        &self,
        scene: &Scene,
        f: impl FnOnce(&mut dyn FnMut(&[f64]) -> f64) -> R,
    ) -> R {
        let values = self.param_overrides(scene);
        match self.options.precision {
            Precision::F64 => {
                let mut ev = Evaluator64::new(scene);
                for (i, v) in values {
                    ev.set_param(i, v);
                }
                f(&mut |p: &[f64]| ev.field(p))
            }
            Precision::F32 => {
                let mut ev = Evaluator32::new(scene);
                for (i, v) in values {
                    ev.set_param(i, v);
                }
                f(&mut |p: &[f64]| {
                    let q: Vec<f32> = p.iter().map(|&x| x as f32).collect();
                    f64::from(ev.field(&q))
                })
            }
        }
    }
}

impl Session {
    /// Runs `f` with the scene's field over batches of points (structure of arrays; `zs`
    /// is ignored in 2D) at the session's precision and param values: the tape, whose values
    /// are [`Self::with_field`]'s bit for bit (in f32 only where
    /// [`crate::eval::F32_TAPE_EXACT`] holds; elsewhere the reference, point by point).
    fn with_batch<R>(&self, scene: &Scene, f: impl FnOnce(&mut render::BatchField) -> R) -> R {
        let values = self.param_overrides(scene);
        let f32 = matches!(self.options.precision, Precision::F32);
        if f32 && !crate::eval::F32_TAPE_EXACT {
            return self.with_field(scene, |field| {
                f(&mut |xs: &[f64], ys: &[f64], zs: &[f64], out: &mut [f64]| {
                    for (i, o) in out.iter_mut().enumerate() {
                        *o = field(&[xs[i], ys[i], zs[i]][..scene.dim]);
                    }
                })
            });
        }
        let mut tape = crate::eval::Tape::new(scene);
        for (i, v) in values {
            tape.set_param(i, v);
        }
        let mut ws64 = crate::eval::Workspace64::new();
        let mut ws32 = crate::eval::Workspace32::new();
        let mut buf: [Vec<f32>; 4] = Default::default();
        f(&mut |xs: &[f64], ys: &[f64], zs: &[f64], out: &mut [f64]| {
            // The lengths agree by construction; a refusal leaves NaN, drawn as unknown.
            if !f32 {
                if tape.eval_f64(&mut ws64, xs, ys, zs, out).is_err() {
                    out.fill(f64::NAN);
                }
                return;
            }
            for (b, c) in buf.iter_mut().zip([xs, ys, zs]) {
                b.clear();
                b.extend(c.iter().map(|&x| x as f32));
            }
            let [bx, by, bz, bo] = &mut buf;
            bo.clear();
            bo.resize(out.len(), 0.0);
            if tape.eval_f32(&mut ws32, bx, by, bz, bo).is_err() {
                bo.fill(f32::NAN);
            }
            for (o, &v) in out.iter_mut().zip(bo.iter()) {
                *o = f64::from(v);
            }
        })
    }
}

fn key_of(item: &ast::Item) -> Option<Key> {
    Some(match item {
        ast::Item::Fn(f) => Key::Name(f.name.name.clone()),
        ast::Item::Param(p) => Key::Name(p.name.name.clone()),
        ast::Item::Const(c) => Key::Name(c.name.name.clone()),
        ast::Item::Entry(ast::EntryKind::Scene, _) => Key::Scene,
        ast::Item::Entry(ast::EntryKind::Color, _) => Key::Color,
        ast::Item::Bounds(_) => Key::Bounds,
        ast::Item::Camera(_) => Key::Camera,
        ast::Item::Entry(ast::EntryKind::Unknown, _) | ast::Item::Error(_) => return None,
    })
}

/// `f(x: f32, p: vec3) -> f32`
fn signature(f: &ast::FnDecl) -> String {
    let params: Vec<String> = f
        .params
        .iter()
        .map(|(n, t)| format!("{}: {}", n.name, t.name))
        .collect();
    format!("{}({}) -> {}", f.name.name, params.join(", "), f.ret.name)
}

/// What `:load` says about a file that loaded.
fn summary(path: &str, scene: &Scene, tree: &ast::File) -> String {
    let mut out = format!("loaded {path}: a {}D scene", scene.dim);
    let mut group = |what: &str, names: Vec<&str>| {
        if !names.is_empty() {
            out.push_str(&format!("\n  {what}: {}", names.join(", ")));
        }
    };
    let names = |pick: fn(&ast::Item) -> Option<&str>| tree.items.iter().filter_map(pick).collect();
    group(
        "fn",
        names(|i| match i {
            ast::Item::Fn(f) => Some(f.name.name.as_str()),
            _ => None,
        }),
    );
    group(
        "const",
        names(|i| match i {
            ast::Item::Const(c) => Some(c.name.name.as_str()),
            _ => None,
        }),
    );
    group(
        "param",
        names(|i| match i {
            ast::Item::Param(p) => Some(p.name.name.as_str()),
            _ => None,
        }),
    );
    out
}

/// The value as an expression, for `let`: `1.5`, `-2.0`, `vec2(1.0, 0.0)`, `true`.
fn literal(v: &Value, precision: Precision, span: Span) -> ast::Expr {
    let num = |x: f64| {
        let e = ast::Expr::new(ast::ExprKind::Number(number(x.abs(), precision)), span);
        if x.is_sign_negative() {
            ast::Expr::new(ast::ExprKind::Unary(ast::UnOp::Neg, Box::new(e)), span)
        } else {
            e
        }
    };
    match v.ty {
        Ty::Bool => ast::Expr::new(ast::ExprKind::Bool(v.lanes[0] != 0.0), span),
        Ty::F32 => num(v.lanes[0]),
        ty => ast::Expr::new(
            ast::ExprKind::Call {
                callee: ast::Ident {
                    name: ty.name().to_string(),
                    span,
                },
                args: v.lanes[..ty.width()].iter().map(|&x| num(x)).collect(),
            },
            span,
        ),
    }
}

fn usage(span: Span, command: &str) -> Diagnostic {
    let usage = help::find(command).map_or("", |c| c.usage);
    Diagnostic::error("R0002", format!("usage: `{usage}`"))
        .at(span, "wrong arguments")
        .note(format!("`:help {command}` says more"))
}

fn coordinate(file: FileId, at: usize, word: &str) -> Result<f64, Vec<Diagnostic>> {
    match word.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(vec![Diagnostic::error(
            "R0002",
            format!("`{word}` is not a number"),
        )
        .at(Span::new(file, at, at + word.len()), "expected a number")]),
    }
}

fn size(file: FileId, at: usize, word: &str) -> Result<usize, Vec<Diagnostic>> {
    match word.parse::<usize>() {
        Ok(n) if (1..=render::MAX_SIDE).contains(&n) => Ok(n),
        _ => Err(vec![Diagnostic::error(
            "R0002",
            format!(
                "a size must be a whole number from 1 to {}",
                render::MAX_SIDE
            ),
        )
        .at(Span::new(file, at, at + word.len()), "not a size")]),
    }
}

/// The precision q the analysis proves on both sides of the surface of a distance bound
/// (L at most 1), for certified tracing; `None` when it proves none.
fn proven_precision(scene: &Scene) -> Option<crate::render::trace::Precision> {
    let analysis = crate::analysis::analyze(scene, &crate::analysis::Options::default());
    let f = analysis.scene();
    let l = f.lipschitz?;
    let ((q_in, rule_in), (q_out, rule_out)) = (f.q_in?, f.q_out?);
    (l <= 1.0 && q_in > 0.0 && q_out > 0.0).then(|| crate::render::trace::Precision {
        inside: q_in.min(1.0),
        outside: q_out.min(1.0),
        source: format!(
            "proven by the analysis (inside: rule {rule_in}, outside: rule {rule_out})"
        ),
    })
}

#[cfg(test)]
mod tape_tests {
    use super::*;

    /// `:render` samples through the tape (`with_batch`); drawn through the reference
    /// evaluator point by point (`with_field`) every example gives the same map, in both
    /// precisions and with a param moved.
    #[test]
    fn render_through_the_tape_is_the_reference_map() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
        let mut paths: Vec<_> = std::fs::read_dir(&dir)
            .expect("examples")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "sdf"))
            .collect();
        paths.sort();
        assert!(paths.len() >= 10, "{} examples", paths.len());
        let mut compared = 0;
        for path in &paths {
            let source = std::fs::read_to_string(path).expect("read");
            let name = path.display().to_string();
            let scene = crate::load(&name, &source).expect("examples load");
            for precision in [Precision::F64, Precision::F32] {
                let mut s = Session::new(Box::new(|_| Err("no files".into())));
                s.options_mut().precision = precision;
                if let Some(p) = scene.params.first() {
                    let (lo, hi) = p.range.unwrap_or((-1.0, 1.0));
                    let moved = p.default.map(|d| (d + 0.3 * (hi - lo)).clamp(lo, hi));
                    s.param_values.insert(p.name.clone(), moved);
                }
                let draw = |field: &mut render::BatchField| {
                    render::distance_map(&scene, field, 48, 20, 1e-3, false)
                };
                let tape = s.with_batch(&scene, draw);
                let reference = s.with_field(&scene, |field| {
                    draw(&mut |xs: &[f64], ys: &[f64], zs: &[f64], out: &mut [f64]| {
                        for (i, o) in out.iter_mut().enumerate() {
                            *o = field(&[xs[i], ys[i], zs[i]][..scene.dim]);
                        }
                    })
                });
                assert_eq!(tape, reference, "{name} in {precision:?}");
                // And the values under the map, to the bit.
                let k = 257;
                let c = |i: usize, m: f64| -2.5 + 5.0 * ((i * 37 + 11) % k) as f64 / k as f64 * m;
                let xs: Vec<f64> = (0..k).map(|i| c(i, 1.0)).collect();
                let ys: Vec<f64> = (0..k).map(|i| c(i * 3, 0.9)).collect();
                let zs: Vec<f64> = (0..k).map(|i| c(i * 7, 0.8)).collect();
                let mut a = vec![0.0; k];
                s.with_batch(&scene, |field| field(&xs, &ys, &zs, &mut a));
                let b: Vec<f64> = s.with_field(&scene, |field| {
                    (0..k)
                        .map(|i| field(&[xs[i], ys[i], zs[i]][..scene.dim]))
                        .collect()
                });
                for i in 0..k {
                    let same = a[i].to_bits() == b[i].to_bits() || (a[i].is_nan() && b[i].is_nan());
                    assert!(
                        same,
                        "{name} {precision:?} at {i}: tape {} reference {}",
                        a[i], b[i]
                    );
                }
                // The map draws something: not one character everywhere.
                let mut chars: Vec<char> = tape.lines().next().unwrap_or("").chars().collect();
                chars.dedup();
                compared += usize::from(tape.contains('#') || chars.len() > 1);
            }
        }
        assert!(
            compared > paths.len(),
            "{compared} maps show a surface or rings"
        );
    }
}
