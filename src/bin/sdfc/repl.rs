//! `sdfc repl [FILE]`: the terminal front end of `sdfc::repl::Session`.
//!
//! On a terminal: a prompt with line editing and history (rustyline), kept in
//! `$HOME/.sdfc_history` (no history when `HOME` is unset). An input whose brackets are
//! still open goes on on the next line. Ctrl-C drops the input being typed, Ctrl-D leaves.
//!
//! Otherwise (`sdfc repl scene.sdf < session.txt`): commands are read line by line, with
//! the same rule for open brackets, and only the answers are printed: results on stdout,
//! errors on stderr. The exit status is 1 if any input failed.

use std::io::{BufRead, IsTerminal, Write};
use std::path::PathBuf;

use rustyline::completion::Completer;
use rustyline::highlight::Highlighter;
use rustyline::hint::Hinter;
use rustyline::history::DefaultHistory;
use rustyline::validate::{ValidationContext, ValidationResult, Validator};
use rustyline::{Editor, Helper};
use sdfc::repl::{is_complete, Reply, Session};

use crate::common;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A program to load first; its names are in scope.
    pub file: Option<PathBuf>,
}

const PROMPT: &str = "sdf> ";

pub fn run(args: Args, color: common::Color) -> u8 {
    let interactive = std::io::stdin().is_terminal();
    let color = match color {
        common::Color::Always => true,
        common::Color::Never => false,
        common::Color::Auto => {
            interactive && std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none()
        }
    };
    let mut session = Session::new(Box::new(read_file));
    session.options_mut().color = color;
    if let Some(path) = &args.file {
        let name = path.display().to_string();
        let text = match read_file(&name) {
            Ok(text) => text,
            Err(message) => {
                eprintln!("error: {message}");
                return common::USAGE;
            }
        };
        let reply = session.load_text(&name, &text);
        if reply.is_error {
            eprint!("{}", reply.text);
            return common::FAILED;
        }
        if interactive {
            print!("{}", reply.text);
        }
    }
    if interactive {
        interactive_loop(&mut session)
    } else {
        scripted_loop(&mut session)
    }
}

fn read_file(path: &str) -> Result<String, String> {
    match common::read_source(std::path::Path::new(path))? {
        common::Source::Text(text) => Ok(text),
        common::Source::NotUtf8(_, at) => Err(format!(
            "`{path}` is not valid UTF-8 (byte {at}); sdf sources are UTF-8 text"
        )),
    }
}

/// Prints a reply: errors on stderr, the rest on stdout.
fn show(reply: &Reply) {
    if reply.is_error {
        eprint!("{}", reply.text);
    } else {
        print!("{}", reply.text);
        let _ = std::io::stdout().flush();
    }
}

fn scripted_loop(session: &mut Session) -> u8 {
    let mut failed = false;
    let mut pending: Vec<String> = Vec::new();
    // Lines handed back: those after a block comment that never closed.
    let mut again: std::collections::VecDeque<String> = std::collections::VecDeque::new();
    let stdin = std::io::stdin();
    let mut lines = stdin.lock().lines();
    let mut ended = false;
    loop {
        let line = match again.pop_front() {
            Some(l) => Some(l),
            None if ended => None,
            None => match lines.next() {
                Some(Ok(l)) => Some(l),
                Some(Err(_)) => {
                    eprintln!("error: standard input is not UTF-8 text");
                    return common::USAGE;
                }
                None => {
                    ended = true;
                    None
                }
            },
        };
        let Some(line) = line else {
            if pending.iter().all(|l| l.trim().is_empty()) {
                break;
            }
            let text = pending.join("\n");
            match open_comment_line(&pending) {
                // The input ended inside a block comment: the parser reports the comment
                // on the lines up to the one that opened it, and the lines after it are
                // read again as inputs of their own.
                Some(k) if k + 1 < pending.len() => {
                    let reply = session.handle(&pending[..=k].join("\n"));
                    show(&reply);
                    failed |= reply.is_error;
                    again.extend(pending.drain(..).skip(k + 1));
                    if reply.quit {
                        break;
                    }
                    continue;
                }
                // The input ended inside brackets: the parser says what is missing.
                _ => {
                    let reply = session.handle(&text);
                    show(&reply);
                    failed |= reply.is_error;
                    break;
                }
            }
        };
        pending.push(line);
        let text = pending.join("\n");
        if !is_complete(&text) {
            continue;
        }
        pending.clear();
        let reply = session.handle(&text);
        show(&reply);
        failed |= reply.is_error;
        if reply.quit {
            break;
        }
    }
    if failed {
        common::FAILED
    } else {
        common::OK
    }
}

/// The index of the line in `lines` that opens a block comment left open at their end.
fn open_comment_line(lines: &[String]) -> Option<usize> {
    let text = lines.join("\n");
    let at = sdfc::repl::open_comment(&text)?;
    Some(text[..at].matches('\n').count())
}

/// Tells rustyline that an input with open brackets goes on on the next line.
struct Brackets;

impl Validator for Brackets {
    fn validate(&self, ctx: &mut ValidationContext) -> rustyline::Result<ValidationResult> {
        Ok(if is_complete(ctx.input()) {
            ValidationResult::Valid(None)
        } else {
            ValidationResult::Incomplete
        })
    }
}

impl Completer for Brackets {
    type Candidate = String;
}

impl Hinter for Brackets {
    type Hint = String;
}

impl Highlighter for Brackets {}

impl Helper for Brackets {}

fn interactive_loop(session: &mut Session) -> u8 {
    let mut editor: Editor<Brackets, DefaultHistory> = match Editor::new() {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: cannot start the line editor: {e}");
            return common::USAGE;
        }
    };
    editor.set_helper(Some(Brackets));
    let history = std::env::var_os("HOME").map(|home| PathBuf::from(home).join(".sdfc_history"));
    if let Some(path) = &history {
        // A missing history file is the normal first run.
        let _ = editor.load_history(path);
    }
    println!("sdfc repl: type an expression, a definition or a command; `:help` lists them, Ctrl-D leaves.");
    loop {
        match editor.readline(PROMPT) {
            Ok(line) => {
                if line.trim().is_empty() {
                    continue;
                }
                let _ = editor.add_history_entry(line.as_str());
                let reply = session.handle(&line);
                show(&reply);
                if reply.quit {
                    break;
                }
            }
            Err(rustyline::error::ReadlineError::Interrupted) => continue,
            Err(rustyline::error::ReadlineError::Eof) => break,
            Err(e) => {
                eprintln!("error: {e}");
                save_history(&mut editor, history.as_ref());
                return common::USAGE;
            }
        }
    }
    save_history(&mut editor, history.as_ref());
    common::OK
}

fn save_history(editor: &mut Editor<Brackets, DefaultHistory>, path: Option<&PathBuf>) {
    if let Some(path) = path {
        if let Err(e) = editor.save_history(path) {
            eprintln!(
                "warning: cannot save the history to `{}`: {e}",
                path.display()
            );
        }
    }
}
