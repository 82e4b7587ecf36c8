//! The wording the checker shares between its diagnostics: types that do not match,
//! signatures, operator symbols, reserved names and constants as printed.

use super::*;

pub(super) fn binary_symbol(op: BinaryOp) -> &'static str {
    match op {
        BinaryOp::Add => "+",
        BinaryOp::Sub => "-",
        BinaryOp::Mul => "*",
        BinaryOp::Div => "/",
        BinaryOp::Lt => "<",
        BinaryOp::Le => "<=",
        BinaryOp::Gt => ">",
        BinaryOp::Ge => ">=",
        BinaryOp::Eq => "==",
        BinaryOp::Ne => "!=",
        BinaryOp::And => "&&",
        BinaryOp::Or => "||",
    }
}

pub(super) fn mismatch(want: Ty, found: Ty, span: Span) -> Diagnostic {
    let mut d = Diagnostic::error("E0102", format!("expected `{want}`, found `{found}`"))
        .at(span, format!("this is `{found}`"));
    if want.is_vector() && found == Ty::F32 {
        d = d.note(format!("to repeat a scalar, write `{want}(x)`"));
    } else if want == Ty::F32 && found.is_vector() {
        d = d.note("pick a component with a swizzle such as `.x`, or use `length`");
    } else if want.is_vector() && found.is_vector() {
        d = d.note(format!(
            "use a swizzle (`.xy`, `.xyz`) or a constructor (`{want}(...)`) to change the size"
        ));
    }
    d
}

pub(super) fn signature(f: &ast::FnDecl) -> String {
    let params: Vec<String> = f
        .params
        .iter()
        .map(|(n, t)| format!("{}: {}", n.name, t.name))
        .collect();
    format!("{}({}) -> {}", f.name.name, params.join(", "), f.ret.name)
}

pub(super) fn reserved(prelude: &Prelude, name: &str) -> Option<&'static str> {
    if matches!(
        name,
        "vec2" | "vec3" | "vec4" | "select" | "f32" | "bool" | "box"
    ) {
        Some("a built-in name")
    } else if MathFn::from_name(name).is_some() {
        Some("a built-in function")
    } else if prelude.by_name.contains_key(name) {
        Some("a library function")
    } else {
        None
    }
}

/// Lanes of a constant as the checker prints them: `inf`, `NaN`, `vec2(1, inf)`.
pub(super) fn fmt_lanes(v: &[f64]) -> String {
    let one = |x: f64| {
        if x.is_nan() {
            "NaN".to_string()
        } else {
            format!("{}", x as f32)
        }
    };
    match v {
        [x] => one(*x),
        _ => format!(
            "vec{}({})",
            v.len(),
            v.iter().map(|&x| one(x)).collect::<Vec<_>>().join(", ")
        ),
    }
}
