//! The REPL: the library session on golden transcripts, the binary reading a script, and
//! the binary in a pseudo-terminal.
//!
//! A transcript in `tests/data/repl/*.txt` holds input lines (`> ...`; an input with open
//! brackets goes on over several) each followed by the expected answer. Run with
//! `UPDATE_GOLDEN=1` to rewrite the answers from what the session says now, then read the
//! diff.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use sdfc::repl::{is_complete, Session};

use crate::support::data_dir;

fn repl_dir() -> PathBuf {
    data_dir().join("repl")
}

/// A session whose `:load` reads files relative to `tests/data/repl`.
fn session() -> Session {
    let dir = repl_dir();
    Session::new(Box::new(move |path| {
        std::fs::read_to_string(dir.join(path)).map_err(|e| format!("cannot read `{path}`: {e}"))
    }))
}

/// The inputs of a transcript, each a complete input (its lines joined).
fn inputs(transcript: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut pending = String::new();
    for line in transcript.lines() {
        if let Some(input) = line.strip_prefix("> ") {
            pending.push_str(input);
            pending.push('\n');
            if is_complete(&pending) {
                out.push(pending.trim_end_matches('\n').to_string());
                pending.clear();
            }
        }
    }
    assert!(pending.is_empty(), "the transcript ends inside an input");
    out
}

/// Runs a transcript's inputs through a fresh session; returns the transcript it makes.
fn run_transcript(transcript: &str) -> String {
    let mut s = session();
    let mut out = String::new();
    for input in inputs(transcript) {
        for line in input.lines() {
            out.push_str("> ");
            out.push_str(line);
            out.push('\n');
        }
        let reply = s.handle(&input);
        out.push_str(&reply.text);
        if reply.quit {
            break;
        }
    }
    out
}

fn transcripts() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repl_dir())
        .expect("tests/data/repl")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "txt"))
        .collect();
    files.sort();
    files
}

#[test]
fn transcripts_match() {
    let update = std::env::var_os("UPDATE_GOLDEN").is_some();
    let mut failed = Vec::new();
    let files = transcripts();
    assert!(files.len() >= 3, "the transcripts are missing");
    for path in files {
        let expected = std::fs::read_to_string(&path).expect("read transcript");
        let actual = run_transcript(&expected);
        if actual != expected {
            if update {
                std::fs::write(&path, &actual).expect("write transcript");
            } else {
                failed.push(format!(
                    "--- {} (expected)\n{expected}\n--- (actual)\n{actual}",
                    path.display()
                ));
            }
        }
    }
    assert!(
        failed.is_empty(),
        "transcripts differ (UPDATE_GOLDEN=1 rewrites them):\n{}",
        failed.join("\n")
    );
}

fn sdfc_repl(args: &[&str], stdin: &str, dir: &Path) -> (i32, String, String) {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_sdfc"))
        .arg("repl")
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run sdfc repl");
    // The session may end before it reads everything (`:quit`, a file that does not
    // load), and then the write fails with a broken pipe: that is no failure here.
    let _ = child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes());
    let out = child.wait_with_output().expect("wait");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn piped_stdin_prints_only_the_answers() {
    let transcript = std::fs::read_to_string(repl_dir().join("file.txt")).expect("read transcript");
    let script: String = transcript
        .lines()
        .filter_map(|l| l.strip_prefix("> "))
        .map(|l| format!("{l}\n"))
        .collect();
    // The answers of inputs that succeed, which is all of them but the one `:set radius 5`
    // and the `:eval` of a 2D scene at three coordinates.
    let (code, stdout, stderr) = sdfc_repl(&[], &script, &repl_dir());
    assert_eq!(
        code, 1,
        "one input fails, so the status is 1; stderr: {stderr}"
    );
    let expected = run_transcript(&transcript);
    let mut answers = String::new();
    let mut s = session();
    for input in inputs(&transcript) {
        let reply = s.handle(&input);
        if !reply.is_error {
            answers.push_str(&reply.text);
        }
    }
    assert_eq!(stdout, answers, "whole transcript:\n{expected}");
    assert!(stderr.contains("error[R0002]"), "{stderr}");
    assert!(!stdout.contains("sdf> "), "no prompt when piped: {stdout}");

    // A script without errors exits 0; a file given on the command line is loaded first.
    let (code, stdout, stderr) = sdfc_repl(&["scene.sdf"], "radius\n:quit\n1.0\n", &repl_dir());
    assert_eq!(
        (code, stdout.as_str(), stderr.as_str()),
        (0, "1.0 : f32\n", "")
    );

    // A file that does not check stops the session before it starts.
    let (code, _, stderr) = sdfc_repl(&["broken.sdf"], "1.0\n", &repl_dir());
    assert_eq!(code, 1);
    assert!(stderr.contains("broken.sdf:2:"), "{stderr}");
    let (code, _, _) = sdfc_repl(&["nonexistent.sdf"], "", &repl_dir());
    assert_eq!(code, 2);
}

/// A block comment that never closes is an error in a piped session, and the lines after
/// the one that opened it are still read as inputs.
#[test]
fn piped_unterminated_comment_swallows_nothing() {
    let script = "1.0 /* never closed\n2.0 + 1.0\nlet z = if 1.0 > 0.0 { 4.0 } else { 5.0 };\nz\n";
    let (code, stdout, stderr) = sdfc_repl(&[], script, &repl_dir());
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("unterminated block comment"), "{stderr}");
    assert!(stderr.contains("<repl:1>"), "{stderr}");
    assert_eq!(stdout, "3.0 : f32\nz = 4.0 : f32\n4.0 : f32\n", "{stderr}");
    // A comment that closes on a later line is one input, as before.
    let (code, stdout, stderr) = sdfc_repl(&[], "1.0 /* a\nb */ + 2.0\n", &repl_dir());
    assert_eq!((code, stdout.as_str()), (0, "3.0 : f32\n"), "{stderr}");
}

#[cfg(unix)]
#[test]
fn terminal_session() {
    use expectrl::{ControlCode, Expect};
    use std::time::Duration;

    let home = std::env::temp_dir().join(format!("sdfc-repl-home-{}", std::process::id()));
    std::fs::create_dir_all(&home).expect("temp home");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sdfc"));
    cmd.arg("repl")
        .env("HOME", &home)
        .env("TERM", "xterm")
        .env("NO_COLOR", "1");
    let mut p = expectrl::Session::spawn(cmd).expect("spawn sdfc repl in a pty");
    p.set_expect_timeout(Some(Duration::from_secs(10)));
    // Each input waits for its prompt: before printing one, rustyline asks the terminal
    // where the cursor is, and would take keys typed during the question for its answer.
    p.expect("sdf> ").expect("a prompt");
    p.send_line("1.0 + 2.0").expect("send");
    p.expect("3.0 : f32").expect("the value");
    p.expect("sdf> ").expect("a prompt");
    // Within one multi-line input, wait for each line's echo before typing the next, so
    // that a slow machine never has keys arrive while the editor redraws.
    p.send_line("fn twice(x: f32) -> f32 {").expect("send");
    p.expect("-> f32 {").expect("the first line's echo");
    p.send_line("  return x * 2.0;").expect("send");
    p.expect("return x * 2.0;").expect("the second line's echo");
    p.send_line("}").expect("send");
    // The editor redraws the whole input, prompt included, as it grows: wait for the
    // definition's answer, then for the next prompt.
    p.expect("fn twice(x: f32) -> f32\r\n")
        .expect("the definition's answer");
    p.expect("sdf> ").expect("a prompt");
    p.send_line("twice(2.5)").expect("send");
    p.expect("5.0 : f32").expect("the multi-line fn works");
    p.expect("sdf> ").expect("a prompt");
    p.send(ControlCode::EndOfTransmission).expect("Ctrl-D");
    let status = p.get_process().wait().expect("wait for exit");
    assert!(
        matches!(status, expectrl::process::unix::WaitStatus::Exited(_, 0)),
        "exit status {status:?}"
    );
    let history = std::fs::read_to_string(home.join(".sdfc_history")).unwrap_or_default();
    assert!(history.contains("twice(2.5)"), "history: {history}");
    let _ = std::fs::remove_dir_all(&home);
}

const PIECES: &[&str] = &[
    ":eval",
    ":type",
    ":set",
    ":render",
    ":load",
    ":reload",
    ":help",
    ":trace",
    "let",
    "fn",
    "const",
    "param",
    "scene",
    "bounds",
    "box",
    "x",
    "p",
    "radius",
    "ball",
    "sd_sphere",
    "vec2",
    "vec3",
    "(",
    ")",
    "{",
    "}",
    ",",
    ";",
    ":",
    "=",
    "->",
    "+",
    "-",
    "/",
    ".",
    "1.0",
    "0",
    "-1",
    "1e9",
    "nan",
    "f32",
    "vec3",
    "true",
    "return",
    "1 2 3",
    " ",
    "\n",
    "é",
    "//",
    "/*",
];

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 128, .. Default::default() })]

    /// Any input, after a file is loaded, gets a reply and never a panic; the session
    /// still answers afterwards.
    #[test]
    fn any_input_gets_a_reply(pieces in proptest::collection::vec(0..PIECES.len(), 0..12)) {
        let input: String = pieces.iter().map(|&i| PIECES[i]).collect::<Vec<_>>().join(" ");
        let mut s = session();
        let loaded = s.handle(":load scene.sdf");
        proptest::prop_assert!(!loaded.is_error, "{}", loaded.text);
        let _ = s.handle(&input);
        let after = s.handle("1.0 + 1.0");
        proptest::prop_assert_eq!(after.text, "2.0 : f32\n");
    }
}
