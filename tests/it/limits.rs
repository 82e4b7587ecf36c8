//! Limits that must hold at the command line: endless inputs, thresholds that would turn a
//! lint off, outputs that would overwrite an input.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::*;

fn path(p: &Path) -> String {
    p.display().to_string()
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sdfc-limits-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("tmp");
    dir
}

/// Runs `sdfc` and waits at most `limit`: exit code and stderr, or a failure when it
/// runs longer (the process is killed first).
fn sdfc_within(args: &[&str], limit: Duration) -> (i32, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sdfc"))
        .args(args)
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run sdfc");
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let out = child.wait_with_output().expect("stderr");
            return (
                status.code().unwrap_or(-1),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            );
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("sdfc {args:?} ran past {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

const LIMIT: Duration = Duration::from_secs(60);

#[test]
fn endless_sources_stop_at_the_size_limit() {
    if !Path::new("/dev/zero").exists() {
        return;
    }
    for cmd in ["check", "lint", "facts"] {
        let (code, stderr) = sdfc_within(&[cmd, "/dev/zero"], LIMIT);
        assert_eq!(code, 2, "{cmd}: {stderr}");
        assert!(
            stderr.contains("larger than the limit on sources (4194304 bytes)"),
            "{cmd}: {stderr}"
        );
    }
}

#[test]
fn a_file_just_over_the_limit_is_refused_and_one_at_it_is_read() {
    let dir = scratch("size");
    let over = dir.join("over.sdf");
    let limit = sdfc::syntax::MAX_SOURCE_BYTES;
    let body = "scene(p: vec3) -> f32 { return length(p) - 1.0; }\n";
    let pad = |n: usize| format!("{}\n{body}", "/".repeat(n - body.len() - 1));
    std::fs::write(&over, pad(limit + 1)).expect("write");
    let (code, stderr) = sdfc_within(&["check", &path(&over)], LIMIT);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("larger than the limit"), "{stderr}");
    let at = dir.join("at.sdf");
    std::fs::write(&at, pad(limit)).expect("write");
    let (code, stderr) = sdfc_within(&["check", &path(&at)], LIMIT);
    assert_eq!(code, 0, "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_huge_sdfc_toml_stops_at_its_limit() {
    let dir = scratch("toml");
    let scene = dir.join("a.sdf");
    std::fs::copy(data_dir().join("lint/sdf001_clean.sdf"), &scene).expect("copy");
    // A sparse `sdfc.toml` of 8 GiB beside the scene: only its first MiB and a byte are read.
    let toml = std::fs::File::create(dir.join("sdfc.toml")).expect("toml");
    toml.set_len(8 << 30).expect("sparse file");
    drop(toml);
    let (code, stderr) = sdfc_within(&["lint", &path(&scene)], LIMIT);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("larger than the limit on configuration files"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn thresholds_must_be_finite() {
    let scene = path(&data_dir().join("lint/sdf001_fire.sdf"));
    for (flag, value) in [
        ("--max-lipschitz", "nan"),
        ("--max-lipschitz", "inf"),
        ("--max-lipschitz=", "-inf"),
        ("--min-precision", "NaN"),
        ("--min-precision", "infinity"),
    ] {
        // `--flag=-inf`: a value that starts with `-` must be joined to its flag.
        let joined = format!("{flag}{value}");
        let args: Vec<&str> = if flag.ends_with('=') {
            vec!["lint", &scene, &joined]
        } else {
            vec!["lint", &scene, flag, value]
        };
        let (code, _, stderr) = sdfc(&args);
        assert_eq!(code, 2, "{flag} {value}: {stderr}");
        assert!(
            stderr.contains("not a finite number"),
            "{flag} {value}: {stderr}"
        );
    }
    let (code, _, stderr) = sdfc(&["lint", &scene, "--max-lipschitz=-1"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("positive finite number"), "{stderr}");
    // A finite threshold still works: above the bound, SDF001 is quiet.
    assert_eq!(sdfc(&["lint", &scene, "--max-lipschitz", "100"]).0, 0);
}

#[test]
fn sdfc_toml_thresholds_must_be_finite() {
    for (key, value) in [
        ("max-lipschitz", "nan"),
        ("max-lipschitz", "inf"),
        ("min-precision", "nan"),
        ("tangent-ratio", "-inf"),
        ("f32-ratio", "nan"),
    ] {
        let dir = scratch("toml-nan");
        let scene = dir.join("a.sdf");
        std::fs::copy(data_dir().join("lint/sdf001_fire.sdf"), &scene).expect("copy");
        std::fs::write(dir.join("sdfc.toml"), format!("[lint]\n{key} = {value}\n")).expect("toml");
        let (code, _, stderr) = sdfc(&["lint", &path(&scene)]);
        assert_eq!(code, 2, "{key} = {value}: {stderr}");
        assert!(
            stderr.contains(&format!("`{key}` must be")) && stderr.contains("sdfc.toml"),
            "{key} = {value}: {stderr}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn render_floats_must_be_finite() {
    let dir = scratch("render-nan");
    let out = path(&dir.join("out.png"));
    let sphere = path(&examples_dir().join("sphere.sdf"));
    for args in [
        ["--epsilon", "nan"],
        ["--epsilon", "inf"],
        ["--omega", "nan"],
        ["--omega", "inf"],
        ["--omega", "3"],
    ] {
        let (code, _, stderr) = sdfc(&[
            "render", &sphere, "-o", &out, "--width", "8", args[0], args[1],
        ]);
        assert_eq!(code, 2, "{args:?}: {stderr}");
    }
    assert!(!dir.join("out.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn outputs_never_overwrite_an_input() {
    let dir = scratch("overwrite");
    let scene = dir.join("s.sdf");
    std::fs::copy(examples_dir().join("sphere.sdf"), &scene).expect("copy");
    let before = std::fs::read(&scene).expect("read");
    let same = path(&scene);
    // The same file under another spelling, and through a hard link.
    let dotted = path(&dir.join(".").join("s.sdf"));
    let linked = dir.join("link.sdf");
    std::fs::hard_link(&scene, &linked).expect("hard link");
    let linked = path(&linked);
    let cases: Vec<Vec<&str>> = vec![
        vec!["compile", &same, "--target", "wgsl", "-o", &same],
        vec!["compile", &same, "--target", "glsl", "-o", &dotted],
        vec!["compile", &same, "--target", "wgsl", "-o", &linked],
        vec!["render", &same, "--width", "8", "-o", &same],
        vec!["precision-map", &same, "--size", "16", "-o", &dotted],
        vec!["report", &same, "--width", "8", "--plot", &same],
    ];
    for args in cases {
        let (code, _, stderr) = sdfc(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(
            stderr.contains("refusing to write over it"),
            "{args:?}: {stderr}"
        );
        assert_eq!(std::fs::read(&scene).expect("read"), before, "{args:?}");
    }
    // Another output beside it is written.
    let out = path(&dir.join("s.wgsl"));
    assert_eq!(
        sdfc(&["compile", &same, "--target", "wgsl", "-o", &out]).0,
        0
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn facts_json_keeps_every_binding_of_a_shadowed_name() {
    let file = path(&data_dir().join("analysis/shadowed_lets.sdf"));
    let (code, out, stderr) = sdfc(&["facts", "--format", "json", &file]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let lets = v["lets"].as_array().expect("`lets` is a list");
    let d: Vec<&serde_json::Value> = lets.iter().filter(|l| l["name"] == "d").collect();
    assert_eq!(d.len(), 3, "{lets:#?}");
    let lines: Vec<u64> = d.iter().filter_map(|l| l["line"].as_u64()).collect();
    assert_eq!(lines, [5, 6, 7]);
    // Each binding has its own facts: the lone disc is exact, the union is not.
    assert_eq!(d[0]["facts"]["exactness"], "exact");
    assert!(d.iter().all(|l| l["facts"]["lipschitz"].is_number()));
    assert!(lets.iter().any(|l| l["name"] == "e"));
    // `named` still maps each name to its last binding.
    assert_eq!(v["named"]["d"], d[2]["facts"]);
    let (code, out, _) = sdfc(&["facts", &file]);
    assert_eq!(code, 0);
    for line in [5, 6, 7] {
        assert!(out.contains(&format!("d (line {line}):")), "{out}");
    }
    assert!(out.contains("\ne:"), "{out}");
}

/// The SDF011 findings of a 2D scene's body.
fn empty_findings(body: &str) -> Vec<sdfc::lint::Finding> {
    let src = format!("bounds box(vec2(-4.0), vec2(4.0));\nscene(p: vec2) -> f32 {{\n{body}\n}}\n");
    let scene = sdfc::load("empty.sdf", &src).expect("loads");
    let config = sdfc::lint::Config::default();
    let a = sdfc::analysis::analyze(&scene, &sdfc::lint::analysis_options(&config));
    sdfc::lint::lint(&scene, &a, &src, &config)
        .into_iter()
        .filter(|f| f.code == sdfc::lint::EMPTY_INTERSECTION)
        .collect()
}

#[test]
fn empty_intersections_are_reported_only_when_proven() {
    let apart = "sd_circle(p - vec2(1.5, 0.0), 0.5), sd_circle(p + vec2(1.5, 0.0), 0.5)";
    for op in ["max", "op_intersect"] {
        let found = empty_findings(&format!("    return {op}({apart});"));
        assert_eq!(found.len(), 1, "{op}: {found:#?}");
        assert!(found[0].message.contains("no surface at all"), "{found:#?}");
    }
    // Inside a union with a disc, the intersection is empty but the scene is not.
    let found = empty_findings(&format!(
        "    let e = max({apart});\n    return min(e, sd_circle(p, 0.25));"
    ));
    assert_eq!(found.len(), 1, "{found:#?}");
    assert!(!found[0].message.contains("no surface"), "{found:#?}");
    // A union of two empty intersections is empty as a whole: one finding each, and one
    // for the scene.
    let found = empty_findings(&format!(
        "    let e = max({apart});\n    let f = max(sd_circle(p - vec2(0.0, 2.0), 0.5), sd_circle(p + vec2(0.0, 2.0), 0.5));\n    return min(e, f);"
    ));
    assert_eq!(found.len(), 3, "{found:#?}");
    assert!(found
        .iter()
        .any(|f| f.message.starts_with("the field's solid is empty")));
    // Overlapping or touching operands, and an unbounded operand, are not reported.
    for body in [
        "    return max(sd_circle(p - vec2(0.25, 0.0), 0.5), sd_circle(p + vec2(0.25, 0.0), 0.5));",
        "    return max(sd_box(p - vec2(1.0, 0.0), vec2(1.0)), sd_box(p + vec2(1.0, 0.0), vec2(1.0)));",
        "    return max(sd_circle(p - vec2(1.5, 0.0), 0.5), p.x + 1.0);",
    ] {
        assert!(empty_findings(body).is_empty(), "{body}");
    }
}
