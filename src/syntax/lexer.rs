//! The lexer: logos tokens with byte offsets, in the shape lalrpop's external-lexer
//! interface expects.
//!
//! It never fails. Input that starts no token becomes one [`Token::Invalid`] per run of bad
//! characters, and the error is recorded beside the stream, so the parser's error recovery
//! goes on past it and one run reports every mistake. Bracket nesting is counted here: past
//! [`MAX_NESTING`] the stream ends early with a recorded error, so no later stage can be
//! driven into deep recursion by `((((...`.

use logos::Logos;

use super::token::{LexErrorKind, Token};

/// The deepest bracket nesting (`(`, `[`, `{` together) a source may have.
pub const MAX_NESTING: usize = 256;

#[derive(Clone, Debug, PartialEq)]
pub enum LexError {
    Invalid {
        kind: LexErrorKind,
        start: usize,
        end: usize,
    },
    TooDeep {
        start: usize,
        end: usize,
    },
    /// `name(...) -> T { ... }` where name is neither `scene` nor `color` (found by the
    /// parser, reported through the same channel).
    UnknownItem {
        start: usize,
        end: usize,
    },
}

/// A token stream over one source text. Errors collect in [`Lexer::errors`].
pub struct Lexer<'s> {
    inner: logos::SpannedIter<'s, Token<'s>>,
    depth: usize,
    stopped: bool,
    pub errors: Vec<LexError>,
}

impl<'s> Lexer<'s> {
    /// A lexer over `source`. A UTF-8 byte-order mark at the start is skipped: tokens after
    /// it keep their byte offsets in the whole text.
    pub fn new(source: &'s str) -> Lexer<'s> {
        let mut inner = Token::lexer(source);
        if source.starts_with('\u{feff}') {
            inner.bump('\u{feff}'.len_utf8());
        }
        Lexer {
            inner: inner.spanned(),
            depth: 0,
            stopped: false,
            errors: Vec::new(),
        }
    }
}

impl<'s> Iterator for Lexer<'s> {
    type Item = Result<(usize, Token<'s>, usize), LexError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.stopped {
            return None;
        }
        let (result, range) = self.inner.next()?;
        let token = match result {
            Ok(token) => token,
            Err(kind) => {
                // Merge a run of adjacent bad characters into one error.
                match self.errors.last_mut() {
                    Some(LexError::Invalid {
                        kind: LexErrorKind::Unexpected,
                        end,
                        ..
                    }) if *end == range.start && kind == LexErrorKind::Unexpected => {
                        *end = range.end;
                    }
                    _ => self.errors.push(LexError::Invalid {
                        kind,
                        start: range.start,
                        end: range.end,
                    }),
                }
                Token::Invalid
            }
        };
        match token {
            Token::LParen | Token::LBracket | Token::LBrace => {
                self.depth += 1;
                if self.depth > MAX_NESTING {
                    self.errors.push(LexError::TooDeep {
                        start: range.start,
                        end: range.end,
                    });
                    self.stopped = true;
                    return None;
                }
            }
            Token::RParen | Token::RBracket | Token::RBrace => {
                self.depth = self.depth.saturating_sub(1);
            }
            _ => {}
        }
        Some(Ok((range.start, token, range.end)))
    }
}
