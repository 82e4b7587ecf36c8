//! Lint golden tests: each `tests/data/lint/sdfNNN_fire.sdf` must raise SDFNNN, each
//! `sdfNNN_clean.sdf` and `sdfNNN_allowed.sdf` must not, and the JSON output of every file
//! is locked by a snapshot. Thresholds come from `tests/data/lint/sdfc.toml`, as the CLI
//! reads them. Also the `sdfc lint` / `sdfc facts` command lines: exit codes and formats.

use std::path::Path;

use sdfc::lint::{self, format, Config};
use sdfc::span::SourceMap;

use crate::support::*;

fn config() -> Config {
    let mut c = Config::default();
    let text = std::fs::read_to_string(data_dir().join("lint/sdfc.toml")).expect("sdfc.toml");
    c.apply_toml(&text).expect("valid sdfc.toml");
    c
}

fn lint_file(path: &Path) -> (Vec<lint::Finding>, SourceMap) {
    let text = std::fs::read_to_string(path).expect("read");
    let mut files = SourceMap::new();
    let (_, scene) = sdfc::load_into(&mut files, &display_name(path), &text);
    let scene = scene.unwrap_or_else(|_| panic!("{} must load", path.display()));
    let c = config();
    let a = sdfc::analysis::analyze(&scene, &lint::analysis_options(&c));
    (lint::lint(&scene, &a, &text, &c), files)
}

#[test]
fn every_lint_code_has_a_firing_and_a_clean_case() {
    let files = sdf_files(&data_dir().join("lint"));
    for c in lint::CODES {
        let stem = c.code.to_ascii_lowercase();
        for kind in ["fire", "clean"] {
            assert!(
                files
                    .iter()
                    .any(|f| f.ends_with(format!("{stem}_{kind}.sdf"))),
                "no {stem}_{kind}.sdf"
            );
        }
    }
    for f in &files {
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        let (code, kind) = name.split_once('_').unwrap();
        let (found, _) = lint_file(f);
        let fired = found.iter().any(|x| x.code.code.eq_ignore_ascii_case(code));
        match kind {
            "fire" => assert!(fired, "{name} must raise {code}: {found:#?}"),
            _ => assert!(!fired, "{name} must not raise {code}: {found:#?}"),
        }
    }
}

#[test]
fn lint_json_matches_snapshots() {
    insta::glob!("../data/lint", "*.sdf", |path| {
        let (found, files) = lint_file(path);
        insta::assert_snapshot!(format!("{:#}", format::json(&files, &found)));
    });
}

#[test]
fn sarif_and_github_outputs_are_well_formed() {
    let (found, files) = lint_file(&data_dir().join("lint/sdf001_fire.sdf"));
    let sarif = format::sarif(&files, &found);
    assert_eq!(sarif["version"], "2.1.0");
    let results = sarif["runs"][0]["results"].as_array().unwrap();
    assert_eq!(results[0]["ruleId"], "SDF001");
    assert_eq!(
        results[0]["locations"][0]["physicalLocation"]["region"]["startLine"],
        4
    );
    let gh = format::github(&files, &found);
    assert!(
        gh.starts_with("::error file=lint/sdf001_fire.sdf,line=4,col=12,"),
        "{gh}"
    );
    assert!(
        gh.contains("divide the field by 2 or pass --normalize"),
        "{gh}"
    );
}

#[test]
fn normalisation_silences_not_a_bound() {
    let mut c = config();
    c.normalize = true;
    let path = data_dir().join("lint/sdf001_fire.sdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let scene = sdfc::load("x", &text).unwrap();
    let a = sdfc::analysis::analyze(&scene, &lint::analysis_options(&c));
    assert_eq!(a.normalize.map(|n| n.divisor), Some(2.0));
    let found = lint::lint(&scene, &a, &text, &c);
    assert!(found.iter().all(|f| f.code.code != "SDF001"), "{found:#?}");
}

/// The normalised scene (what `sdfc compile --normalize` emits) is `k * f` with `k <= 1/L`,
/// its own analysis proves it a distance bound with no plan, and the shader's header says so.
/// The scene in `path` and its normalised form, checked to be proven a distance bound
/// (with no further plan) by its own analysis.
fn normalised(path: &std::path::Path) -> (sdfc::Scene, sdfc::Scene) {
    let text = std::fs::read_to_string(path).unwrap();
    let scene = sdfc::load("x", &text).unwrap();
    let opts = sdfc::analysis::Options {
        normalize: true,
        ..Default::default()
    };
    let plan = sdfc::analysis::analyze(&scene, &opts)
        .normalize
        .expect("a plan");
    let scaled = sdfc::analysis::normalized_scene(&scene, &plan);
    let again = sdfc::analysis::analyze(&scaled, &opts);
    assert!(again.normalize.is_none());
    let l = again.scene().lipschitz().expect("a proven bound");
    assert!(l <= 1.0 && l > 0.99, "{l}");
    (scene, scaled)
}

#[test]
fn normalised_scene_is_a_distance_bound() {
    let path = data_dir().join("lint/sdf001_fire.sdf");
    let (scene, scaled) = normalised(&path);
    for p in [[0.0, 0.0], [0.3, -1.2], [1.9, 1.9]] {
        let f = sdfc::eval::eval_f64(&scene, &p).unwrap();
        let g = sdfc::eval::eval_f64(&scaled, &p).unwrap();
        assert!(
            g.abs() <= f.abs() / 2.0 && (g - f / 2.0).abs() < 1e-7,
            "{f} {g}"
        );
    }
    let (code, out, err) = sdfc(&[
        "compile",
        "--normalize",
        "--target",
        "wgsl",
        &path.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    let line = out.lines().nth(1).unwrap_or("");
    assert_eq!(
        line,
        "// Normalised: the field is divided by 2 (rule P4), its proven Lipschitz bound."
    );
    let png = std::env::temp_dir().join(format!("sdfc-normalised-{}.png", std::process::id()));
    let (code, _, err) = sdfc(&[
        "render",
        "--normalize",
        "--width",
        "16",
        &path.display().to_string(),
        "-o",
        &png.display().to_string(),
    ]);
    let _ = std::fs::remove_file(&png);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("note: normalised: the field is divided by 2"),
        "{err}"
    );
    // A field that is already a distance bound is left alone, with a note.
    let clean = data_dir().join("lint/sdf001_clean.sdf");
    let (code, out, err) = sdfc(&[
        "compile",
        "--normalize",
        "--target",
        "glsl",
        &clean.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.contains("Normalised"), "{out}");
    assert!(err.contains("left the field as it is"), "{err}");
}

#[test]
fn bad_configuration_is_an_error() {
    let mut c = Config::default();
    assert!(c.apply_toml("[lint]\nmin-precision = \"high\"").is_err());
    assert!(c.apply_toml("[lint]\ndeny = [\"SDF999\"]").is_err());
    assert!(c.apply_toml("[lint]\nfrobnicate = 1").is_err());
    assert!(c
        .apply_toml("[lint]\ndeny = [\"near-tangent-contact\"]\nmax-lipschitz = 2")
        .is_ok());
    assert_eq!(c.max_lipschitz, 2.0);
}

#[test]
fn lint_exit_codes() {
    let d = data_dir().join("lint");
    let p = |n: &str| d.join(n).display().to_string();
    assert_eq!(sdfc(&["lint", &p("sdf001_clean.sdf")]).0, 0);
    let (code, _, stderr) = sdfc(&["lint", &p("sdf001_fire.sdf")]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("error[SDF001]"), "{stderr}");
    assert!(stderr.contains("--normalize"), "{stderr}");
    // Warnings pass unless denied.
    assert_eq!(sdfc(&["lint", &p("sdf003_fire.sdf")]).0, 0);
    assert_eq!(
        sdfc(&["lint", "--deny", "warnings", &p("sdf003_fire.sdf")]).0,
        1
    );
    assert_eq!(
        sdfc(&["lint", "--deny", "SDF003", &p("sdf003_fire.sdf")]).0,
        1
    );
    assert_eq!(sdfc(&["lint", "--normalize", &p("sdf001_fire.sdf")]).0, 0);
    assert_eq!(
        sdfc(&["lint", "--max-lipschitz", "2.5", &p("sdf001_fire.sdf")]).0,
        0
    );
    // Usage and input errors.
    assert_eq!(
        sdfc(&["lint", "--deny", "nonsense", &p("sdf001_clean.sdf")]).0,
        2
    );
    assert_eq!(sdfc(&["lint", "/nonexistent.sdf"]).0, 2);
    assert_eq!(
        sdfc(&[
            "lint",
            &data_dir()
                .join("err/type_mismatch.sdf")
                .display()
                .to_string()
        ])
        .0,
        2
    );
    let (code, out, _) = sdfc(&["lint", "--format", "sarif", &p("sdf001_fire.sdf")]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&out).expect("SARIF is JSON");
    assert_eq!(v["version"], "2.1.0");
    let (_, out, _) = sdfc(&["lint", "--format", "github", &p("sdf007_fire.sdf")]);
    assert!(out.contains("::error file="), "{out}");
}

#[test]
fn facts_json_has_the_documented_fields() {
    let f = examples_dir().join("circle.sdf").display().to_string();
    let (code, out, err) = sdfc(&["facts", "--format", "json", &f]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let s = &v["scene"];
    for key in [
        "lipschitz",
        "precision",
        "exactness",
        "inside",
        "outside",
        "surface",
    ] {
        assert!(s.get(key).is_some(), "missing {key}: {s}");
    }
    assert_eq!(s["exactness"], "exact");
    assert_eq!(s["precision"]["value"], 1.0);
    assert_eq!(s["precision"]["region"], "everywhere");
    assert_eq!(s["precision"]["status"], "proven");
    assert!(s["inside"]["min"].is_array());
    assert!(s["outside"].is_null());
    let (code, out, _) = sdfc(&["facts", &f]);
    assert_eq!(code, 0);
    assert!(out.starts_with("scene: exact;"), "{out}");
}

/// Normalising a union scales each operand (`min(k a, k b)`, the same bits as
/// `k min(a, b)` for `k > 0`), so rule K1 still finds the operands and their boxes.
#[test]
fn normalised_union_keeps_its_operands_for_skipping() {
    use sdfc::eval::tape::{Tape, Workspace32, Workspace64};
    let path = data_dir().join("analysis/stretched_union.sdf");
    let (scene, scaled) = normalised(&path);
    // k = 1/2 exactly here, so the values are the field's halves, to the bit.
    let (t, ts) = (Tape::new(&scene), Tape::new(&scaled));
    let xs: Vec<f64> = (0..400).map(|i| -3.0 + 0.015 * f64::from(i)).collect();
    let ys: Vec<f64> = xs.iter().map(|x| 0.7 * x.sin()).collect();
    let zs: Vec<f64> = xs.iter().map(|x| 0.3 - 0.5 * x).collect();
    let (mut f, mut g) = (vec![0.0; 400], vec![0.0; 400]);
    t.eval_f64(&mut Workspace64::new(), &xs, &ys, &zs, &mut f)
        .unwrap();
    ts.eval_f64(&mut Workspace64::new(), &xs, &ys, &zs, &mut g)
        .unwrap();
    for (f, g) in f.iter().zip(&g) {
        assert_eq!((f * 0.5).to_bits(), g.to_bits(), "{f} {g}");
    }
    let [xs, ys, zs] = [&xs, &ys, &zs].map(|v| v.iter().map(|&x| x as f32).collect::<Vec<_>>());
    let (mut f, mut g) = (vec![0.0f32; 400], vec![0.0f32; 400]);
    t.eval_f32(&mut Workspace32::new(), &xs, &ys, &zs, &mut f)
        .unwrap();
    ts.eval_f32(&mut Workspace32::new(), &xs, &ys, &zs, &mut g)
        .unwrap();
    for (f, g) in f.iter().zip(&g) {
        assert_eq!((f * 0.5).to_bits(), g.to_bits(), "{f} {g}");
    }
    let (code, out, err) = sdfc(&[
        "compile",
        "--normalize",
        "--skip-bounded",
        "--target",
        "wgsl",
        &path.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    let skip = out
        .lines()
        .find(|l| l.starts_with("// skip_bounded:"))
        .unwrap_or("");
    // Applied (before, the top was `k * min(..)`: "not applied"); the sphere and the box
    // have boxes through their stretch.
    assert!(
        skip.starts_with("// skip_bounded: `scene_sdf` evaluates 2 operand(s) only where"),
        "{skip}"
    );
}

/// The codes written in bold on a `` `sdfc lint` reports ... `` line of docs/lints.md.
fn bold_codes(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(i) = rest.find("**") {
        let tail = &rest[i + 2..];
        let Some(j) = tail.find("**") else { break };
        out.push(tail[..j].to_string());
        rest = &tail[j + 2..];
    }
    out.sort();
    out
}

/// Every example of docs/lints.md, firing and clean, is the file it names, and `sdfc lint`
/// reports on it exactly the codes the docs write in bold after it.
#[test]
fn docs_lint_examples_report_what_they_say() {
    let docs = std::fs::read_to_string(data_dir().join("../../docs/lints.md")).expect("docs");
    let mut seen = 0;
    for c in lint::CODES {
        let start = docs
            .find(&format!("### {} ", c.code))
            .unwrap_or_else(|| panic!("docs/lints.md has no section for {}", c.code));
        let section = &docs[start + 4..];
        let end = section
            .find("\n## ")
            .into_iter()
            .chain(section.find("\n### "))
            .min();
        let section = &section[..end.unwrap_or(section.len())];
        for (label, kind) in [("Fires on", "fire"), ("Clean counterpart", "clean")] {
            let rel = format!("tests/data/lint/{}_{kind}.sdf", c.code.to_ascii_lowercase());
            let head = format!("{label} (`{rel}`):\n\n```\n");
            let at = section
                .find(&head)
                .unwrap_or_else(|| panic!("{}: no `{head}`", c.code));
            let body = &section[at + head.len()..];
            let close = body.find("```\n").expect("closed code block");
            let file = data_dir().join(rel.trim_start_matches("tests/data/"));
            let text = std::fs::read_to_string(&file).expect("example file");
            assert_eq!(
                &body[..close],
                text,
                "{rel}: the docs' block is not the file"
            );
            let after = body[close + 4..].trim_start();
            let line = after.lines().next().unwrap_or_default();
            assert!(
                line.starts_with("`sdfc lint` reports "),
                "{rel}: no `sdfc lint` reports line after the block: {line}"
            );
            let (found, _) = lint_file(&file);
            let mut codes: Vec<String> = found.iter().map(|f| f.code.code.to_string()).collect();
            codes.sort();
            codes.dedup();
            assert_eq!(bold_codes(line), codes, "{rel}: the docs say `{line}`");
            if kind == "fire" {
                assert!(
                    codes.iter().any(|x| x == c.code),
                    "{rel} must raise {}",
                    c.code
                );
            } else {
                assert!(
                    codes.iter().all(|x| x != c.code),
                    "{rel} must not raise {}",
                    c.code
                );
            }
            seen += 1;
        }
    }
    assert_eq!(seen, 2 * lint::CODES.len());
}

/// `sdfc lint examples/*.sdf`: a finding inlined at many calls is shown once with its count,
/// the error is on screen, and the summary line counts files, errors, warnings and codes.
#[test]
fn lint_of_the_examples_fits_a_screen_and_shows_its_error() {
    let dir = data_dir().join("../../examples");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .expect("examples")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "sdf"))
        .map(|p| p.display().to_string())
        .collect();
    files.sort();
    let mut args = vec!["lint", "--color", "never"];
    args.extend(files.iter().map(String::as_str));
    let (code, _, err) = sdfc(&args);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("error[SDF001]"), "{err}");
    assert!(err.contains("twisted.sdf"), "{err}");
    // crowd and material; bracket's holes, whose mirrored mount is exact (rule M11), and
    // the unions of pillars and tiles, whose repetitions are exact (rule M10): Theorem 1 is
    // tried there, and none of their operands has a bounded side.
    assert_eq!(err.matches("warning[SDF005]").count(), 5, "{err}");
    assert!(err.contains("and 99 more call sites"), "{err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with(&format!("sdfc lint: {} files: 1 error, ", files.len()))
            && last.contains("SDF001: 1"),
        "{last}"
    );
    // The JSON carries the same counts.
    let mut args = vec!["lint", "--format", "json"];
    args.extend(files.iter().map(String::as_str));
    let (_, out, _) = sdfc(&args);
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(v["summary"]["files"], files.len());
    assert_eq!(v["summary"]["errors"], 1);
    assert_eq!(v["summary"]["by_code"]["SDF001"], 1);
    let n = v["findings"].as_array().map_or(0, Vec::len);
    assert_eq!(
        v["summary"]["errors"].as_u64().unwrap() + v["summary"]["warnings"].as_u64().unwrap(),
        n as u64
    );
}

/// Over the cap, errors are chosen before warnings and the rest are counted.
#[test]
fn human_output_keeps_errors_over_the_cap() {
    let (found, files) = lint_file(&data_dir().join("lint/sdf001_fire.sdf"));
    let error = found[0].clone();
    let mut warning = error.clone();
    warning.level = lint::Level::Warning;
    warning.code = lint::LIPSCHITZ_UNKNOWN;
    let mut many = vec![warning; format::MAX_SHOWN + 5];
    many.push(error);
    let out = format::human(&files, &many, sdfc::diagnostic::ColorChoice::Never);
    assert_eq!(out.matches("error[SDF001]").count(), 1, "{out}");
    assert_eq!(
        out.matches("warning[SDF002]").count(),
        format::MAX_SHOWN - 1
    );
    assert!(
        out.contains("... and 6 more findings not shown (0 of them errors)"),
        "{out}"
    );
}
