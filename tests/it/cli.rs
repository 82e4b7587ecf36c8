//! The `sdfc` binary as a user runs it: exit codes, output streams, bad files.

use crate::support::*;

fn path(p: &std::path::Path) -> String {
    p.display().to_string()
}

#[test]
fn check_exit_codes() {
    let ok = path(&examples_dir().join("snowman.sdf"));
    let err = path(&data_dir().join("err/type_mismatch.sdf"));
    assert_eq!(sdfc(&["check", &ok]).0, 0);
    let (code, _, stderr) = sdfc(&["check", &ok, &err]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("type_mismatch.sdf:3:12"),
        "file:line:col in {stderr}"
    );
    assert!(stderr.contains("error[E0102]"), "{stderr}");
    assert_eq!(sdfc(&["check", "/nonexistent/file.sdf"]).0, 2);
    assert_eq!(sdfc(&["check"]).0, 2);
    assert_eq!(sdfc(&["frobnicate"]).0, 2);
    assert_eq!(sdfc(&["--help"]).0, 0);
    assert_eq!(sdfc(&["check", "--help"]).0, 0);
    let (code, stdout, _) = sdfc(&["--version"]);
    assert_eq!(code, 0);
    assert!(stdout.contains(env!("CARGO_PKG_VERSION")));
}

#[test]
fn non_utf8_files_get_a_diagnostic() {
    let dir = std::env::temp_dir().join(format!("sdfc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let file = dir.join("bad.sdf");
    std::fs::write(&file, b"scene(p: vec3) -> f32 { return \xff\xfe 1.0; }").expect("write");
    let (code, _, stderr) = sdfc(&["check", &path(&file)]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("E0007") && stderr.contains("not valid UTF-8"),
        "{stderr}"
    );
    assert!(stderr.contains("bad.sdf:1:32"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_prints_one_value_per_point() {
    let sphere = path(&examples_dir().join("sphere.sdf"));
    let (code, stdout, stderr) = sdfc(&[
        "eval", &sphere, "--at", "1,0,0", "--at", "3,0,0", "--at", "-1,0,0",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(stdout, "-0.5\n1.5\n1.5\n");
    let (code, stdout, _) = sdfc(&["eval", &sphere, "--f32", "--at", "1.0,0.5,0"]);
    assert_eq!(code, 0);
    assert_eq!(stdout.trim().parse::<f32>().ok(), Some(0.0));
    // Wrong dimension and junk coordinates are usage errors.
    assert_eq!(sdfc(&["eval", &sphere, "--at", "1,0"]).0, 2);
    assert_eq!(sdfc(&["eval", &sphere, "--at", "a,b,c"]).0, 2);
    let circle = path(&examples_dir().join("circle.sdf"));
    let (code, stdout, _) = sdfc(&["eval", &circle, "--at", "1,0"]);
    assert_eq!(code, 0);
    assert_eq!(stdout.trim().parse::<f64>().ok(), Some(-0.5));
}

#[test]
fn eval_takes_parameters() {
    let dir = std::env::temp_dir().join(format!("sdfc-cli-param-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let file = dir.join("param.sdf");
    std::fs::write(
        &file,
        "param r: f32 = 1.0 in [0.5, 2.0];\nscene(p: vec3) -> f32 { return sd_sphere(p, r); }\n",
    )
    .expect("write");
    let file = path(&file);
    assert_eq!(sdfc(&["eval", &file, "--at", "3,0,0"]).1, "2\n");
    assert_eq!(
        sdfc(&["eval", &file, "--param", "r=1.5", "--at", "3,0,0"]).1,
        "1.5\n"
    );
    let (code, _, stderr) = sdfc(&["eval", &file, "--param", "r=5", "--at", "3,0,0"]);
    assert_eq!(code, 0);
    assert!(stderr.contains("outside its declared range"), "{stderr}");
    assert_eq!(
        sdfc(&["eval", &file, "--param", "nope=1", "--at", "0,0,0"]).0,
        2
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A reader that stops early (`sdfc facts x.sdf | head -1`) ends the run quietly: status
/// 0 and no panic message, whichever command was writing.
#[test]
fn closed_stdout_is_not_a_crash() {
    use std::process::{Command, Stdio};
    let file = path(&examples_dir().join("snowman.sdf"));
    for args in [
        vec!["facts", file.as_str()],
        vec!["facts", "--format", "json", file.as_str()],
        vec!["compile", "--target", "wgsl", file.as_str()],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_sdfc"))
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("run sdfc");
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("wait");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
    }
}

#[test]
fn theorem1_delta_is_the_tracers_tolerance_unless_set() {
    let f = path(&data_dir().join("lint/sdf006_fire.sdf"));
    // The rules' facts only: the prover proves a global precision for this scene, which
    // `facts` would show instead of Theorem 1's regional one.
    let (code, stdout, _) = sdfc(&["facts", &f, "--no-prove"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("at least 0.001 from the surface (T1+S3, proven)"),
        "{stdout}"
    );
    let (code, stdout, _) = sdfc(&["facts", &f, "--no-prove", "--delta", "0.05"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("at least 0.05 from the surface"),
        "{stdout}"
    );
    let (_, stdout, _) = sdfc(&["facts", &f, "--epsilon", "0.01", "--format", "json"]);
    assert!(stdout.contains("\"delta\": 0.01"), "{stdout}");
    for bad in ["0", "-1", "nan", "inf"] {
        assert_eq!(sdfc(&["facts", &f, "--delta", bad]).0, 2, "--delta {bad}");
        assert_eq!(
            sdfc(&["lint", &f, &format!("--delta={bad}")]).0,
            2,
            "--delta {bad}"
        );
    }
}

/// A picture that cannot be trusted says so: L > 1 without `--normalize`, rays out of
/// steps (any at all, counted), certified tracing without a q (it ran plain).
#[test]
fn render_warns_when_the_picture_cannot_be_trusted() {
    let dir = std::env::temp_dir().join(format!("sdfc-trust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = path(&dir.join("t.png"));
    let twisted = path(&examples_dir().join("twisted.sdf"));
    let (code, _, err) = sdfc(&["render", &twisted, "-o", &out, "--width", "32"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: the field's Lipschitz bound is 9.9494")
            && err.contains("--normalize"),
        "{err}"
    );
    let (code, _, err) = sdfc(&[
        "render",
        &twisted,
        "-o",
        &out,
        "--width",
        "32",
        "--normalize",
        "--max-steps",
        "8",
        "--variant",
        "certified",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("Lipschitz bound is 9.9494 (rule"), "{err}");
    assert!(
        err.contains("rays (") && err.contains("ran out of steps (--max-steps 8)"),
        "{err}"
    );
    assert!(err.contains("f64, plain (certified was asked for"), "{err}");
    let sphere = path(&examples_dir().join("sphere.sdf"));
    let (code, _, err) = sdfc(&["render", &sphere, "-o", &out, "--width", "32"]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("warning: the field"), "{err}");
    // Only PNG is written, so another name is refused before any work.
    let jpg = path(&dir.join("t.jpg"));
    let (code, _, err) = sdfc(&["render", &sphere, "-o", &jpg]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("PNG images only"), "{err}");
    assert!(!dir.join("t.jpg").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `eval` prints the shortest digits that read back as the value, in scientific notation
/// where the plain form would be long.
#[test]
fn eval_prints_short_round_trip_numbers() {
    let dir = std::env::temp_dir().join(format!("sdfc-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("tiny.sdf");
    std::fs::write(&scene, "scene(p: vec2) -> f32 { return p.x * 1e-20; }\n").unwrap();
    let (code, out, err) = sdfc(&["eval", &path(&scene), "--at", "0.3,0"]);
    assert_eq!(code, 0, "{err}");
    let v: f64 = out.trim().parse().expect("a number");
    assert!(out.trim().contains('e'), "{out}");
    assert!((v - 0.3 * 1e-20).abs() < 1e-26, "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sdfc lint DIR` lints the `.sdf` files directly in the folder, in name order: the same
/// output and exit code as naming them, and a folder that cannot be read is a usage error.
#[test]
fn lint_takes_a_folder() {
    let dir = examples_dir();
    let files: Vec<String> = sdf_files(&dir).iter().map(|p| path(p)).collect();
    assert!(files.len() > 5);
    let mut args = vec!["lint", "--format", "json"];
    args.extend(files.iter().map(String::as_str));
    let listed = sdfc(&args);
    let folder = sdfc(&["lint", "--format", "json", &path(&dir)]);
    assert_eq!(folder, listed);
    assert!(
        folder.1.contains(&format!("\"files\": {}", files.len())),
        "{}",
        folder.1
    );
    assert_eq!(sdfc(&["lint", "/nonexistent/folder/"]).0, 2);
}
