//! Byte spans into a source text, and their rendering as `file:line:col`.
//!
//! May depend on: nothing in the crate.

use serde::{Deserialize, Serialize};

/// A half-open byte range `[start, end)` into one source text.
///
/// Line and column are computed only when an error is rendered ([`Span::location`]).
///
/// ```
/// use shelfbot::planner::Span;
/// let src = "(define\n  (domain x))";
/// let span = Span::new(11, 17);
/// assert_eq!(&src[span.to_range()], "domain");
/// assert_eq!(span.location(src), (2, 4));
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Span {
    /// First byte.
    pub start: u32,
    /// One past the last byte.
    pub end: u32,
}

impl Span {
    /// A span over `[start, end)`.
    pub fn new(start: usize, end: usize) -> Self {
        Span {
            start: start as u32,
            end: end as u32,
        }
    }

    /// The smallest span that covers both.
    pub fn until(self, other: Span) -> Span {
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }

    /// Length in bytes.
    pub fn len(self) -> usize {
        self.end.saturating_sub(self.start) as usize
    }

    /// True for an empty span.
    pub fn is_empty(self) -> bool {
        self.end <= self.start
    }

    /// The byte range, for slicing the source.
    pub fn to_range(self) -> std::ops::Range<usize> {
        self.start as usize..self.end as usize
    }

    /// 1-based (line, column) of the span's start in `source` (columns count characters).
    pub fn location(self, source: &str) -> (usize, usize) {
        let start = (self.start as usize).min(source.len());
        let mut line = 1;
        let mut col = 1;
        for (i, c) in source.char_indices() {
            if i >= start {
                break;
            }
            if c == '\n' {
                line += 1;
                col = 1;
            } else {
                col += 1;
            }
        }
        (line, col)
    }
}
