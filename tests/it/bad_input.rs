//! Hostile input: each case gets diagnostics, never a panic, a hang or a stack overflow.

use crate::support::load_text;

fn assert_error(name: &str, text: &str, code: &str) {
    match load_text(name, text) {
        Ok(_) => panic!("{name}: loaded, expected error {code}"),
        Err(rendered) => {
            assert!(
                rendered.contains(&format!("[{code}]")),
                "{name}: expected {code}, got:\n{rendered}"
            );
            assert!(
                !rendered.contains("bug["),
                "{name}: internal error:\n{rendered}"
            );
        }
    }
}

#[test]
fn empty_and_whitespace() {
    assert_error("empty", "", "E0202");
    assert_error("blank", " \n\t\n", "E0202");
}

#[test]
fn garbage_bytes() {
    let garbage: String = (0..4000u32)
        .map(|i| char::from_u32(33 + (i * 7919) % 90).unwrap_or('?'))
        .collect();
    let rendered = load_text("garbage", &garbage).expect_err("garbage must not load");
    assert!(!rendered.contains("bug["), "{rendered}");
    // At most the rendering limit, with a count of the rest.
    assert!(rendered.matches("error[").count() <= sdfc::diagnostic::MAX_RENDERED);
}

#[test]
fn ten_megabytes() {
    let big = format!(
        "// {}\nscene(p: vec3) -> f32 {{ return length(p) - 1.0; }}\n",
        "x".repeat(10 << 20)
    );
    assert_error("big", &big, "E0001");
}

#[test]
fn deep_parentheses() {
    let deep = format!(
        "scene(p: vec3) -> f32 {{ return {}p.x{}; }}",
        "(".repeat(100_000),
        ")".repeat(100_000)
    );
    assert_error("parens", &deep, "E0004");
    let braces = format!("scene(p: vec3) -> f32 {}", "{".repeat(100_000));
    assert_error("braces", &braces, "E0004");
}

#[test]
fn long_operator_chains() {
    let chain = format!(
        "scene(p: vec3) -> f32 {{ return p.x{}; }}",
        " + 1.0".repeat(200_000)
    );
    assert_error("chain", &chain, "E0004");
    let neg = format!(
        "scene(p: vec3) -> f32 {{ return {}p.x; }}",
        "-".repeat(200_000)
    );
    assert_error("neg", &neg, "E0004");
    // Just under the limit works.
    let ok = format!(
        "scene(p: vec3) -> f32 {{ return p.x{}; }}",
        " + 1.0".repeat(200)
    );
    load_text("ok", &ok).expect("a 200-term sum loads");
}

#[test]
fn huge_numbers() {
    assert_error("inf", "scene(p: vec3) -> f32 { return 1e999; }", "E0401");
    assert_error("f32max", "scene(p: vec3) -> f32 { return 1e39; }", "E0401");
}

#[test]
fn recursion_and_call_depth() {
    assert_error(
        "rec",
        "fn f(p: vec3) -> f32 { return f(p); }\nscene(p: vec3) -> f32 { return f(p); }",
        "E0205",
    );
    // A chain of 100 distinct functions, each calling the next.
    let mut src = String::new();
    for i in 0..100 {
        src.push_str(&format!(
            "fn f{i}(p: vec3) -> f32 {{ return f{}(p) + 1.0; }}\n",
            i + 1
        ));
    }
    src.push_str(
        "fn f100(p: vec3) -> f32 { return length(p); }\nscene(p: vec3) -> f32 { return f0(p); }\n",
    );
    assert_error("chain", &src, "E0206");
}

#[test]
fn exponential_inlining_is_cut_off() {
    // Each level calls the one below twice with different arguments: 2^40 calls.
    let mut src = String::from("fn f0(p: vec3) -> f32 { return length(p) - 1.0; }\n");
    for i in 1..=40 {
        src.push_str(&format!(
            "fn f{i}(p: vec3) -> f32 {{ return min(f{j}(p + vec3(1.0, 0.0, 0.0)), f{j}(p * 2.0)); }}\n",
            j = i - 1
        ));
    }
    src.push_str("scene(p: vec3) -> f32 { return f40(p); }\n");
    assert_error("exp", &src, "E0207");
}

#[test]
fn unknown_names_and_arity() {
    assert_error(
        "unknown",
        "scene(p: vec3) -> f32 { return sd_spere(p, 1.0); }",
        "E0101",
    );
    assert_error(
        "arity",
        "scene(p: vec3) -> f32 { return sd_sphere(p); }",
        "E0103",
    );
    assert_error(
        "arity-builtin",
        "scene(p: vec3) -> f32 { return length(p, p); }",
        "E0103",
    );
}
