//! Source files and byte spans.
//!
//! Every AST node and every IR node carries a [`Span`]: the file it came from and a byte
//! range in that file. Library functions are parsed from the standard library's own source,
//! which is always [`FileId::STDLIB`]; user files get the ids a [`SourceMap`] hands out.

use std::ops::Range;

/// Identifies one source text in a [`SourceMap`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FileId(pub u32);

impl FileId {
    /// The standard library's source (see `stdlib::prelude_source`).
    pub const STDLIB: FileId = FileId(0);
}

/// A byte range in one file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Span {
    pub file: FileId,
    pub start: u32,
    pub end: u32,
}

impl Span {
    pub fn new(file: FileId, start: usize, end: usize) -> Span {
        let clamp = |x: usize| u32::try_from(x).unwrap_or(u32::MAX);
        Span {
            file,
            start: clamp(start),
            end: clamp(end.max(start)),
        }
    }

    /// The smallest span covering both (they must be in the same file; otherwise `self`).
    pub fn to(self, other: Span) -> Span {
        if self.file != other.file {
            return self;
        }
        Span {
            file: self.file,
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }

    pub fn range(self) -> Range<usize> {
        self.start as usize..self.end as usize
    }
}

/// The source texts a compilation refers to, by [`FileId`].
///
/// A new map already holds the standard library as [`FileId::STDLIB`], so diagnostics that
/// point into a library function render like any other.
#[derive(Clone, Debug)]
pub struct SourceMap {
    files: Vec<(String, String)>,
}

impl Default for SourceMap {
    fn default() -> Self {
        SourceMap {
            files: vec![(
                "<stdlib>".to_string(),
                crate::stdlib::prelude_source().to_string(),
            )],
        }
    }
}

impl SourceMap {
    pub fn new() -> SourceMap {
        SourceMap::default()
    }

    /// Adds a file and returns its id.
    pub fn add(&mut self, name: impl Into<String>, text: impl Into<String>) -> FileId {
        let id = FileId(u32::try_from(self.files.len()).unwrap_or(u32::MAX));
        self.files.push((name.into(), text.into()));
        id
    }

    pub fn name(&self, file: FileId) -> &str {
        self.files
            .get(file.0 as usize)
            .map(|f| f.0.as_str())
            .unwrap_or("<unknown>")
    }

    pub fn text(&self, file: FileId) -> &str {
        self.files
            .get(file.0 as usize)
            .map(|f| f.1.as_str())
            .unwrap_or("")
    }

    /// The length of the byte-order mark at the start of a file (0 when it has none): the
    /// lexer skips it and the first line starts after it.
    pub fn bom_len(&self, file: FileId) -> usize {
        if self.text(file).starts_with('\u{feff}') {
            '\u{feff}'.len_utf8()
        } else {
            0
        }
    }

    /// One-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, file: FileId, offset: u32) -> (usize, usize) {
        let text = self.text(file);
        let mut offset = (offset as usize).min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
        // A byte-order mark at the start of the file is not a column.
        let col = text[line_start..offset]
            .trim_start_matches('\u{feff}')
            .chars()
            .count()
            + 1;
        (line, col)
    }
}

impl<'a> codespan_reporting::files::Files<'a> for SourceMap {
    type FileId = FileId;
    type Name = &'a str;
    type Source = &'a str;

    fn name(&'a self, id: FileId) -> Result<&'a str, codespan_reporting::files::Error> {
        self.files
            .get(id.0 as usize)
            .map(|f| f.0.as_str())
            .ok_or(codespan_reporting::files::Error::FileMissing)
    }

    fn source(&'a self, id: FileId) -> Result<&'a str, codespan_reporting::files::Error> {
        self.files
            .get(id.0 as usize)
            .map(|f| f.1.as_str())
            .ok_or(codespan_reporting::files::Error::FileMissing)
    }

    fn line_index(
        &'a self,
        id: FileId,
        byte_index: usize,
    ) -> Result<usize, codespan_reporting::files::Error> {
        let text = self.source(id)?;
        let byte_index = byte_index.min(text.len());
        Ok(text.as_bytes()[..byte_index]
            .iter()
            .filter(|&&b| b == b'\n')
            .count())
    }

    fn line_range(
        &'a self,
        id: FileId,
        line_index: usize,
    ) -> Result<Range<usize>, codespan_reporting::files::Error> {
        let text = self.source(id)?;
        // A byte-order mark at the start of the file is not part of the first line.
        let mut start = if line_index == 0 { self.bom_len(id) } else { 0 };
        for _ in 0..line_index {
            match text[start..].find('\n') {
                Some(i) => start += i + 1,
                None => {
                    return Err(codespan_reporting::files::Error::LineTooLarge {
                        given: line_index,
                        max: text.matches('\n').count(),
                    })
                }
            }
        }
        let end = text[start..]
            .find('\n')
            .map(|i| start + i + 1)
            .unwrap_or(text.len());
        Ok(start..end)
    }
}
