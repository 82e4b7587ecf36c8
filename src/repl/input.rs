//! Reading input: when an input is complete, and where its words are.
//!
//! An input is complete when every bracket it opens is closed, outside comments. The front
//! end (a terminal or a script) and the golden tests use [`is_complete`] to gather the lines
//! of one input; the session then takes the input whole.

/// Whether `text` closes every `(`, `{` and `[` it opens (comments aside) and ends outside
/// a block comment. An input with more closing than opening brackets is complete: it is an
/// error, and the parser says so.
pub fn is_complete(text: &str) -> bool {
    let b = text.as_bytes();
    let mut depth: i64 = 0;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                match text[i..].find('\n') {
                    Some(n) => i += n,
                    None => break,
                }
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => match text[i + 2..].find("*/") {
                Some(n) => {
                    i += n + 4;
                    continue;
                }
                None => return false,
            },
            b'(' | b'{' | b'[' => depth += 1,
            b')' | b'}' | b']' => depth -= 1,
            _ => {}
        }
        i += 1;
    }
    depth <= 0
}

/// Where the block comment that `text` leaves open starts (a byte offset), if it leaves
/// one open.
pub fn open_comment(text: &str) -> Option<usize> {
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => match text[i..].find('\n') {
                Some(n) => i += n,
                None => return None,
            },
            b'/' if b.get(i + 1) == Some(&b'*') => match text[i + 2..].find("*/") {
                Some(n) => i += n + 4,
                None => return Some(i),
            },
            _ => i += 1,
        }
    }
    None
}

/// Whether `text` holds nothing but whitespace and comments.
pub(crate) fn is_blank(text: &str) -> bool {
    let mut rest = text.trim_start();
    loop {
        if let Some(after) = rest.strip_prefix("//") {
            rest = after.find('\n').map_or("", |i| &after[i..]).trim_start();
        } else if let Some(after) = rest.strip_prefix("/*") {
            match after.find("*/") {
                Some(i) => rest = after[i + 2..].trim_start(),
                None => return false,
            }
        } else {
            return rest.is_empty();
        }
    }
}

/// The whitespace-separated words of `text[from..]`, each with its byte offset in `text`.
pub(crate) fn words(text: &str, from: usize) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, c) in text.char_indices().skip_while(|&(i, _)| i < from) {
        match (c.is_whitespace(), start) {
            (true, Some(s)) => {
                out.push((s, &text[s..i]));
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, &text[s..]));
    }
    out
}

/// `text` with every character before byte `upto` (and the byte ranges in `also`) replaced
/// by spaces of the same byte length, line ends kept. Parsing the result gives spans that
/// point into `text`, so diagnostics show the line as it was typed.
pub(crate) fn blank(text: &str, upto: usize, also: Option<std::ops::Range<usize>>) -> String {
    let mut out = String::with_capacity(text.len());
    for (i, c) in text.char_indices() {
        let hidden = i < upto || also.as_ref().is_some_and(|r| r.contains(&i));
        if hidden && c != '\n' {
            out.extend(std::iter::repeat_n(' ', c.len_utf8()));
        } else {
            out.push(c);
        }
    }
    out
}

/// The first word of an input: an identifier, or the punctuation it starts with.
pub(crate) fn first_word(text: &str) -> &str {
    let t = text.trim_start();
    let end = t
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(t.len());
    &t[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completeness() {
        assert!(is_complete("1.0 + 2.0"));
        assert!(!is_complete("fn f(x: f32) -> f32 {"));
        assert!(is_complete("fn f(x: f32) -> f32 {\n return x; }"));
        assert!(is_complete("min(1.0, 2.0) // (("));
        assert!(!is_complete("1.0 /* unclosed"));
        assert!(is_complete("1.0 /* ( */"));
        assert_eq!(open_comment("1.0 /* unclosed"), Some(4));
        assert_eq!(open_comment("1.0 /* closed */ 2.0"), None);
        assert_eq!(open_comment("// /* in a line comment\n1.0"), None);
        assert_eq!(open_comment("/* a */ x /* b"), Some(10));
        assert!(is_complete(")"));
    }

    #[test]
    fn words_and_blanks() {
        assert_eq!(
            words(":eval f 1 -2", 5),
            vec![(6, "f"), (8, "1"), (10, "-2")]
        );
        assert_eq!(blank("let x = é;", 8, Some(10..11)), "        é ");
        assert_eq!(first_word("  fn f()"), "fn");
        assert_eq!(first_word(":load"), "");
        assert!(is_blank("  // a comment\n /* another */ "));
        assert!(!is_blank("// a comment\n1.0"));
        assert!(!is_blank("/* open"));
    }
}
