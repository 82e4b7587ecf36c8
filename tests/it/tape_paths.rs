//! The many-point paths that run on the tape, against the reference evaluator that was
//! their path before: `sdfc eval --points`, the precision map and the reference zero set
//! it samples. Each must give the reference's output to the bit, on every scene the tests
//! know (`examples/`, `tests/data/ok/`, `tests/data/eval/`, `tests/data/tape/`).

use std::fmt::Write as _;
use std::path::PathBuf;

use sdfc::analysis::{self, MapProgress, Sampling};
use sdfc::eval::{Evaluator32, Evaluator64};

use crate::support::*;

fn all_scenes() -> Vec<PathBuf> {
    let mut files = sdf_files(&examples_dir());
    for dir in ["ok", "eval", "tape"] {
        files.extend(sdf_files(&data_dir().join(dir)));
    }
    files
}

/// A few hundred points in and around the scene's bounds (or `[-3, 3]`), with the origin,
/// signed zeros, axes and large and tiny coordinates; fixed, so failures reproduce.
fn points(scene: &sdfc::Scene) -> Vec<[f64; 3]> {
    let (lo, hi) = match scene.bounds {
        Some(b) => (b.min, b.max),
        None => ([-3.0; 3], [3.0; 3]),
    };
    let mut out = vec![
        [0.0; 3],
        [-0.0; 3],
        [1e30, -1e30, 3e29],
        [1e-30, -1e-30, 5e-324],
        [1.0, 0.0, 0.0],
        [0.0, -1.0, 0.5],
    ];
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    let mut unit = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..600 {
        out.push(std::array::from_fn(|k| {
            let m = 0.25 * (hi[k] - lo[k]);
            lo[k] - m + (hi[k] - lo[k] + 2.0 * m) * unit()
        }));
    }
    out
}

fn same64(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// `sdfc eval --points FILE` prints, for every point, the shortest digits of the reference
/// evaluator's value: read back, the same f64 to the bit (and in f32 the f32 reference's,
/// where the f32 tape is exact), in the order of the file.
#[test]
fn eval_points_prints_the_reference_values() {
    let dir = std::env::temp_dir().join(format!("sdfc-tape-paths-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let files = all_scenes();
    assert!(files.len() > 50, "too few scenes: {}", files.len());
    let mut failures = Vec::new();
    let mut checked = 0;
    for path in &files {
        let name = display_name(path);
        let scene = load_file(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let pts = points(&scene);
        let dim = scene.dim;
        // Commas, spaces, a comment and a blank line: the forms a point file may take.
        let mut text = String::from("# points\n\n");
        for (i, p) in pts.iter().enumerate() {
            let sep = if i % 2 == 0 { "," } else { "  " };
            let coords: Vec<String> = p[..dim].iter().map(|x| format!("{x}")).collect();
            writeln!(text, "{}", coords.join(sep)).expect("string");
        }
        let file = dir.join("points.txt");
        std::fs::write(&file, &text).expect("write");
        let file = file.display().to_string();
        let path = path.display().to_string();
        let mut ev64 = Evaluator64::new(&scene);
        let mut ev32 = Evaluator32::new(&scene);
        for (args, f32) in [
            (vec!["eval", &path, "--points", &file], false),
            (vec!["eval", &path, "--points", &file, "--f32"], true),
        ] {
            let (code, stdout, stderr) = sdfc(&args);
            if code != 0 {
                failures.push(format!("{name}: exit {code}: {stderr}"));
                continue;
            }
            let lines: Vec<&str> = stdout.lines().collect();
            if lines.len() != pts.len() {
                failures.push(format!(
                    "{name}: {} lines for {} points",
                    lines.len(),
                    pts.len()
                ));
                continue;
            }
            for (p, line) in pts.iter().zip(&lines) {
                let ok = if f32 {
                    let q: Vec<f32> = p[..dim].iter().map(|&x| x as f32).collect();
                    let want = ev32.field(&q);
                    // The tape where it is exact, else the reference itself: bits either way.
                    line.parse::<f32>().is_ok_and(|got| {
                        got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan())
                    })
                } else {
                    let want = ev64.field(&p[..dim]);
                    line.parse::<f64>().is_ok_and(|got| same64(got, want))
                };
                if !ok {
                    failures.push(format!(
                        "{name} (f32: {f32}) at {:?}: printed {line}",
                        &p[..dim]
                    ));
                    break;
                }
                checked += 1;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(checked > 50 * 600, "{checked} values checked");
}

/// `--points -` reads standard input; `--at` points come first; a bad line is a usage error
/// that names the file and line; neither `--at` nor `--points` is a usage error.
#[test]
fn eval_points_reads_stdin_and_reports_bad_lines() {
    use std::io::Write as _;
    let sphere = examples_dir().join("sphere.sdf").display().to_string();
    let run = |args: &[&str], input: &str| {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sdfc"))
            .args(args)
            .env("NO_COLOR", "1")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("run sdfc");
        child
            .stdin
            .take()
            .expect("stdin")
            .write_all(input.as_bytes())
            .expect("write");
        let out = child.wait_with_output().expect("wait");
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, stdout, stderr) = run(
        &["eval", &sphere, "--at", "3,0,0", "--points", "-"],
        "1,0,0\n# skip\n\n-1 0 0\n",
    );
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(stdout, "1.5\n-0.5\n1.5\n");
    let (code, stdout, stderr) = run(&["eval", &sphere, "--points", "-"], "1,0,0\n1,zero,0\n");
    assert_eq!(code, 2);
    assert_eq!(stdout, "");
    assert!(stderr.contains("line 2"), "{stderr}");
    let (code, _, stderr) = run(&["eval", &sphere, "--points", "-"], "1,0\n");
    assert_eq!(code, 2);
    assert!(
        stderr.contains("line 1") && stderr.contains("3D"),
        "{stderr}"
    );
    let (code, _, stderr) = run(&["eval", &sphere, "--points", "-"], "inf,0,0\n");
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(sdfc(&["eval", &sphere]).0, 2);
    assert_eq!(
        sdfc(&["eval", &sphere, "--points", "/nonexistent/points"]).0,
        2
    );
}

/// The precision map sampled with the tape is the map sampled with the reference evaluator,
/// to the bit: field, reference distance and ratio at every pixel, the minimum and where it
/// lies, on every scene with bounds (3D scenes on their z = 0 slice).
#[test]
fn precision_map_on_the_tape_is_the_reference_map() {
    let mut compared = 0;
    for path in all_scenes() {
        let name = display_name(&path);
        let scene = load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        if scene.bounds.is_none() {
            continue;
        }
        let none = |_: MapProgress| {};
        let size = if scene.dim == 2 { 40 } else { 24 };
        let tape = analysis::precision_map_by(&scene, size, None, Sampling::Tape, &none);
        let reference = analysis::precision_map_by(&scene, size, None, Sampling::Reference, &none);
        let (tape, reference) = match (tape, reference) {
            (Ok(t), Ok(r)) => (t, r),
            (Err(a), Err(b)) => {
                assert_eq!(a, b, "{name}");
                continue;
            }
            (a, b) => panic!("{name}: tape {:?}, reference {:?}", a.err(), b.err()),
        };
        assert_eq!(
            (tape.width, tape.height, tape.samples, tape.min_at),
            (
                reference.width,
                reference.height,
                reference.samples,
                reference.min_at
            ),
            "{name}"
        );
        assert!(same64(tape.min_ratio, reference.min_ratio), "{name}");
        assert!(same64(tape.resolution, reference.resolution), "{name}");
        for (what, a, b) in [
            ("field", &tape.field, &reference.field),
            ("reference", &tape.reference, &reference.reference),
            ("ratio", &tape.ratio, &reference.ratio),
        ] {
            assert_eq!(a.len(), b.len(), "{name} {what}");
            if let Some(i) = (0..a.len()).find(|&i| !same64(a[i], b[i])) {
                panic!(
                    "{name}: {what} at pixel {i}: tape {:e}, reference {:e}",
                    a[i], b[i]
                );
            }
        }
        compared += 1;
    }
    assert!(compared >= 10, "only {compared} maps compared");
}
