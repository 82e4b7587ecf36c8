//! The text of `:help`: one entry per command.

/// One command: how it is typed, a one-line summary, and more.
pub(crate) struct Command {
    pub name: &'static str,
    pub usage: &'static str,
    pub summary: &'static str,
    pub details: &'static str,
}

pub(crate) const COMMANDS: &[Command] = &[
    Command {
        name: "help",
        usage: ":help [COMMAND]",
        summary: "list the commands, or explain one",
        details: "`:help :eval` (or `:help eval`) explains `:eval`.",
    },
    Command {
        name: "load",
        usage: ":load FILE",
        summary: "load a program; its names come into scope",
        details: "The file must check cleanly, as with `sdfc check`. Its functions, constants and \
params are then in scope, and its `scene` is the one `:eval scene` and `:render` use. \
A new file starts afresh: the session's definitions and `:set` param values are dropped.",
    },
    Command {
        name: "reload",
        usage: ":reload",
        summary: "read the loaded file again",
        details: "Reads the file given to `:load` (or on the command line) again, after you edit it. \
The session's definitions stay, and still replace the file's items of the same name.",
    },
    Command {
        name: "type",
        usage: ":type EXPR",
        summary: "the type of an expression, without evaluating it",
        details: "`:type vec3(1.0, 2.0, 3.0).xy` prints `vec2`.",
    },
    Command {
        name: "facts",
        usage: ":facts [NAME]",
        summary: "the analysis facts, with the rule behind each",
        details: "`:facts` shows the scene's facts (exactness, Lipschitz bound, precision with its region, boxes), each with the rule of the precision calculus behind it and whether it is proven or estimated; `:facts NAME` shows those of a `let` of the scene.",
    },
    Command {
        name: "eval",
        usage: ":eval NAME X Y [Z]",
        summary: "a function of one point, or `scene`, at a point",
        details: "`:eval scene 0 0 0` evaluates the scene; `:eval f 1 2 3` calls `f(vec3(1.0, 2.0, 3.0))` \
(two coordinates make a `vec2`). Params take their defaults unless `:set` gave them values.",
    },
    Command {
        name: "trace",
        usage: ":trace OX OY OZ DX DY DZ [VARIANT]",
        summary: "sphere-trace one ray: hit, t, steps, why it stopped, the distances",
        details: "Traces from the origin O along the direction D (normalised; `:trace OX OY DX DY` in \
2D) with the interpreter's tracer, at the session's precision, with ε the tolerance of \
`:set tolerance` and at most 256 steps. It prints whether the ray hit, t, the steps, why it \
stopped, the stop point, and the field at every evaluation along the ray. VARIANT is \
`plain` (the default), `certified`, `over-relaxed` or `reference`.",
    },
    Command {
        name: "render",
        usage: ":render [W H]",
        summary: "a distance map of the scene in the terminal",
        details: "Draws W × H characters (64 × 32 by default): `#` where the surface passes, `+` and `=` \
rings inside, `.` and blank rings outside, in colour when colour is on. A 2D scene is drawn \
whole; a 3D scene is drawn as its slice at z = 0 (this is a map of the field, not a \
ray-traced picture). The window is the scene's `bounds`, or -2 to 2 without them.",
    },
    Command {
        name: "wgsl",
        usage: ":wgsl [STAGE]",
        summary: "the scene compiled to WGSL",
        details: "STAGE is `fragment` (the default: a sphere tracer, or the field of a 2D scene), \
`vertex` (a full-screen triangle) or `compute` (the field at a buffer of points). Params \
are uniforms in the shader; values from `:set` do not change it.",
    },
    Command {
        name: "glsl",
        usage: ":glsl [STAGE]",
        summary: "the scene compiled to GLSL",
        details: "As `:wgsl`: GLSL ES 3.00 for `fragment` and `vertex`, GLSL 4.50 for `compute`.",
    },
    Command {
        name: "set",
        usage: ":set [OPTION VALUE]",
        summary: "show or change options, or give a param a value",
        details: "`:set` shows the options. `:set precision f32` (or `:set f32`) evaluates as a GPU \
would, `:set precision f64` (or `:set f64`) in the f64 reference. `:set tolerance 0.001` \
is how near zero counts as the surface. `:set color always|never` (as `--color`; `on|off` too). `:set NAME V...` gives the \
param NAME a value (one number per component) for the rest of the session.",
    },
    Command {
        name: "quit",
        usage: ":quit",
        summary: "leave (Ctrl-D does too)",
        details: "`:q` is short for `:quit`.",
    },
];

/// The text of `:help` without an argument.
pub(crate) fn overview() -> String {
    let mut out = String::from(
        "Type an expression to see its value and type, or a definition (`fn`, `const`, `param`,\n\
`let NAME = EXPR;`, even `scene`) to keep it for the session. A definition replaces an\n\
earlier one of the same name; `let` keeps the value it had when typed. Open brackets\n\
continue the input on the next line.\n\nCommands:\n",
    );
    let width = COMMANDS.iter().map(|c| c.usage.len()).max().unwrap_or(0);
    for c in COMMANDS {
        out.push_str(&format!("  {:width$}  {}\n", c.usage, c.summary));
    }
    out
}

/// The text of `:help COMMAND`, wrapped to fit a terminal.
pub(crate) fn detail(c: &Command) -> String {
    let mut out = format!("{}\n", c.usage);
    for paragraph in [format!("{}.", capitalise(c.summary)), c.details.to_string()] {
        let mut line = String::from(" ");
        for word in paragraph.split_whitespace() {
            if line.len() + 1 + word.len() > 88 {
                out.push_str(&line);
                out.push('\n');
                line = String::from(" ");
            }
            line.push(' ');
            line.push_str(word);
        }
        out.push_str(&line);
        out.push('\n');
    }
    out
}

fn capitalise(s: &str) -> String {
    let mut chars = s.chars();
    match chars.next() {
        Some(c) => c.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

pub(crate) fn find(name: &str) -> Option<&'static Command> {
    let name = name.trim_start_matches(':');
    let name = if name == "q" { "quit" } else { name };
    COMMANDS.iter().find(|c| c.name == name)
}
