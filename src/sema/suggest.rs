//! "Did you mean" suggestions by edit distance, and the sdfc way of writing what shader
//! languages (GLSL, and the habits of online shader sketches) write otherwise.

/// The candidate closest to `name`, if it is close enough to be a likely typo.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(1);
    candidates
        .into_iter()
        .filter(|c| *c != name)
        .map(|c| (distance(name, c), c))
        .filter(|(d, _)| *d <= limit)
        .min()
        .map(|(_, c)| c)
}

/// `1 argument`, `2 arguments`.
pub fn count(n: usize, word: &str) -> String {
    if n == 1 {
        format!("{n} {word}")
    } else {
        format!("{n} {word}s")
    }
}

/// What sdfc calls a function that shader code often calls `name`, with a note, for a call
/// with `args` arguments.
pub fn shader_function(name: &str, args: usize) -> Option<String> {
    let to = |s: &str| Some(s.to_string());
    match name {
        "atan" if args == 2 => to("the two-argument `atan(y, x)` of GLSL is `atan2(y, x)` in sdfc"),
        "smin" | "sminCubic" | "opSmoothUnion" => {
            to("a smooth minimum is `op_smooth_union(a, b, k)` in sdfc (`k` the blend radius)")
        }
        "smax" | "opSmoothIntersection" => {
            to("a smooth maximum is `op_smooth_intersect(a, b, k)` in sdfc (`k` the blend radius)")
        }
        "opSmoothSubtraction" => to("a smooth difference is `op_smooth_subtract(a, b, k)`"),
        "opUnion" => to("a union is `min(a, b)` or `op_union(a, b)`"),
        "opIntersection" => to("an intersection is `max(a, b)` or `op_intersect(a, b)`"),
        "opSubtraction" => to("a difference is `op_subtract(a, b)`"),
        "fmod" => to("the remainder is `mod(x, y)` (it takes the sign of y, like GLSL's `mod`)"),
        "lerp" => to("linear interpolation is `mix(a, b, t)`"),
        "saturate" => to("write `clamp(x, 0.0, 1.0)`"),
        "float" | "f32" => to("sdfc has no casts: every number is already an `f32`"),
        "texture" | "texture2D" | "texelFetch" => {
            to("sdfc scenes read no textures: a scene is a function of the point only")
        }
        _ => None,
    }
}

/// A note for a name that shader code often reads but an sdfc scene does not have.
pub fn shader_name(name: &str) -> Option<String> {
    match name {
        "iTime" | "iGlobalTime" | "iTimeDelta" | "iFrame" | "time" | "u_time" => Some(format!(
            "sdfc scenes have no clock: declare `param {n}: f32 = 0.0;` (with a range, `in [0.0, 10.0]`, for the linter) and set it with `--param {n}=1.5`",
            n = if name.starts_with('i') { "time" } else { name }
        )),
        "iResolution" | "fragCoord" | "gl_FragCoord" | "iMouse" | "uv" => Some(
            "a scene is a function of the point alone (its parameter, `p`); the renderer chooses the pixels and the camera (`--size`, `camera`)"
                .to_string(),
        ),
        "PI" | "M_PI" | "TAU" => Some(format!(
            "sdfc has no `{name}` built in: declare `const {name}: f32 = {};`",
            if name == "TAU" { "6.2831855" } else { "3.1415927" }
        )),
        _ => None,
    }
}

/// `sdRoundBox` as `sd_round_box`, when `name` is camel case.
pub fn snake_case(name: &str) -> Option<String> {
    if !name.chars().any(|c| c.is_ascii_uppercase()) {
        return None;
    }
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    Some(out)
}

/// Levenshtein distance in characters.
pub fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = if ca == cb {
                prev
            } else {
                1 + prev.min(cur).min(row[j])
            };
            prev = cur;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typo_finds_the_name() {
        assert_eq!(distance("sd_spere", "sd_sphere"), 1);
        assert_eq!(
            closest("sd_spere", ["sd_box", "sd_sphere", "sd_torus"]),
            Some("sd_sphere")
        );
        assert_eq!(closest("xyz", ["sd_sphere"]), None);
    }

    #[test]
    fn shader_habits() {
        assert_eq!(snake_case("sdRoundBox").as_deref(), Some("sd_round_box"));
        assert_eq!(snake_case("sd_box"), None);
        assert!(shader_function("atan", 2).unwrap().contains("atan2"));
        assert_eq!(shader_function("atan", 1), None);
        assert!(shader_function("smin", 3)
            .unwrap()
            .contains("op_smooth_union"));
        assert!(shader_name("iTime").unwrap().contains("param time"));
        assert_eq!(count(1, "argument"), "1 argument");
        assert_eq!(count(2, "argument"), "2 arguments");
    }
}
