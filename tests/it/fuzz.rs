//! Property tests: random and mutated programs through the whole front end must come back
//! with a scene or diagnostics, never a panic.

use proptest::prelude::*;

const SEEDS: &[&str] = &[
    "scene(p: vec3) -> f32 { return sd_sphere(p - vec3(1.0, 0.0, 0.0), 0.5); }",
    "scene(p: vec2) -> f32 { return sd_circle(p, 0.5); }",
    "param t: f32 = 0.5 in [0.0, 1.0];\nfn body(p: vec3) -> f32 { let a = sd_box(p, vec3(0.5)); return op_smooth_union(a, sd_sphere(p, t), 0.2); }\nscene(p: vec3) -> f32 { if p.y > 2.0 { return p.y; } return min(body(rotate_y(p, t)), p.y + 1.0); }",
    "const K = 0.1;\nscene(p: vec3) -> f32 { let q = vec4(p, 1.0).zyx; return select(q.x < 0.0, length(q) - K, dot(q, q)); }",
];

const TOKENS: &[&str] = &[
    "scene",
    "fn",
    "let",
    "const",
    "param",
    "return",
    "if",
    "else",
    "(",
    ")",
    "{",
    "}",
    "[",
    "]",
    ",",
    ";",
    ":",
    ".",
    "->",
    "=",
    "+",
    "-",
    "*",
    "/",
    "<",
    "==",
    "&&",
    "||",
    "!",
    "p",
    "x",
    "vec3",
    "vec2",
    "f32",
    "bool",
    "1.0",
    "0",
    "1e999",
    "sd_sphere",
    "min",
    "length",
    ".xyz",
    "@",
    "/*",
    "*/",
    "//",
    "\n",
    "true",
    "select",
    "in",
];

fn check_no_panic(src: &str) {
    let _ = sdfc::load("fuzz.sdf", src);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn random_token_soup(tokens in prop::collection::vec(0..TOKENS.len(), 0..80)) {
        let src: Vec<&str> = tokens.iter().map(|&i| TOKENS[i]).collect();
        check_no_panic(&src.join(" "));
    }

    #[test]
    fn mutated_programs(seed in 0..SEEDS.len(), edits in prop::collection::vec((0usize..400, 0..TOKENS.len(), 0u8..3), 1..6)) {
        let mut src = SEEDS[seed].to_string();
        for (pos, tok, kind) in edits {
            let mut pos = pos % (src.len() + 1);
            while !src.is_char_boundary(pos) { pos -= 1; }
            match kind {
                0 => src.insert_str(pos, TOKENS[tok]),
                1 => { let end = (pos + 3).min(src.len()); if src.is_char_boundary(end) { src.replace_range(pos..end, ""); } }
                _ => { let end = (pos + 1).min(src.len()); if src.is_char_boundary(end) { src.replace_range(pos..end, TOKENS[tok]); } }
            }
        }
        check_no_panic(&src);
    }

    #[test]
    fn arbitrary_text(src in "\\PC{0,200}") {
        check_no_panic(&src);
    }
}
