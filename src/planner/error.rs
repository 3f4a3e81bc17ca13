//! Diagnostics: the public [`PddlError`] (rendered with miette) and the planner's
//! [`PlannerError`].
//!
//! Internally the parser and checker produce a small [`Diag`] (kind, span, labels); only the
//! public entry points turn it into a [`PddlError`] with the source text attached, so line and
//! column are computed once, when reporting.
//!
//! May depend on: `planner::span`.

use super::span::Span;
use miette::{Diagnostic, LabeledSpan, NamedSource, SourceCode};
use std::fmt;
use std::sync::Arc;

/// How serious a diagnostic is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Severity {
    /// The input is wrong; `check` exits 1.
    Error,
    /// A lint (unused predicate, unreachable goal); the input is still usable.
    Warning,
}

/// An internal, source-free diagnostic: message, primary span, optional expectation, extra
/// labels. Kept small (see the size test).
#[derive(Debug, Clone)]
pub(crate) struct Diag {
    pub message: String,
    pub span: Span,
    pub expected: Option<Box<str>>,
    pub labels: Vec<(Span, String)>,
    pub severity: Severity,
}

impl Diag {
    pub fn new(span: Span, message: impl Into<String>) -> Self {
        Diag {
            message: message.into(),
            span,
            expected: None,
            labels: Vec::new(),
            severity: Severity::Error,
        }
    }
    pub fn expected(span: Span, expected: &str, found: &str) -> Self {
        let mut d = Diag::new(span, format!("expected {expected}, found {found}"));
        d.expected = Some(expected.into());
        d
    }
    pub fn warning(span: Span, message: impl Into<String>) -> Self {
        let mut d = Diag::new(span, message);
        d.severity = Severity::Warning;
        d
    }
    pub fn label(mut self, span: Span, text: impl Into<String>) -> Self {
        self.labels.push((span, text.into()));
        self
    }
    /// Attaches the source: the public form.
    pub fn into_public(self, src: &SourceFile) -> PddlError {
        let (line, column) = self.span.location(&src.text);
        PddlError {
            message: self.message,
            expected: self.expected,
            file: Arc::from(src.name.as_str()),
            line,
            column,
            span: self.span,
            labels: self.labels,
            severity: self.severity,
            source: src.named.clone(),
        }
    }
}

/// A source text with its file name, shared by all diagnostics about it.
#[derive(Debug, Clone)]
pub(crate) struct SourceFile {
    pub name: String,
    pub text: Arc<str>,
    pub named: Arc<NamedSource<Arc<str>>>,
}

impl SourceFile {
    pub fn new(name: &str, text: &str) -> Self {
        let text: Arc<str> = Arc::from(text);
        SourceFile {
            name: name.to_string(),
            named: Arc::new(NamedSource::new(name, text.clone())),
            text,
        }
    }
}

/// A located PDDL diagnostic (syntax or meaning error, or a lint warning).
///
/// `Display` gives `file:line:col: error: message`; [`PddlError::render`] adds the offending
/// line with a caret under the error, through miette.
///
/// ```
/// use shelfbot::planner::parse_domain;
/// let err = parse_domain("(define (domain d)\n  (:predicates (p ?x))\n  (:action a :parameters (?x) :effect (q ?x)))", "d.pddl")
///     .unwrap_err();
/// assert_eq!((err.line(), err.column()), (3, 40));
/// assert!(err.to_string().starts_with("d.pddl:3:40: error: undeclared predicate `q`"));
/// assert!(err.render().contains('^') || err.render().contains('─'));
/// ```
#[derive(Clone)]
pub struct PddlError {
    message: String,
    expected: Option<Box<str>>,
    file: Arc<str>,
    line: usize,
    column: usize,
    span: Span,
    labels: Vec<(Span, String)>,
    severity: Severity,
    source: Arc<NamedSource<Arc<str>>>,
}

impl PddlError {
    /// 1-based line of the primary span.
    pub fn line(&self) -> usize {
        self.line
    }
    /// 1-based column (in characters) of the primary span.
    pub fn column(&self) -> usize {
        self.column
    }
    /// The file name given to the parser.
    pub fn file(&self) -> &str {
        &self.file
    }
    /// The message without location (`expected ..., found ...`, `undeclared type ...`).
    pub fn message(&self) -> &str {
        &self.message
    }
    /// The expected token, for syntax errors.
    pub fn expected(&self) -> Option<&str> {
        self.expected.as_deref()
    }
    /// The primary span (byte offsets).
    pub fn span(&self) -> Span {
        self.span
    }
    /// Error or warning.
    pub fn severity(&self) -> Severity {
        self.severity
    }
    /// True for warnings (lints).
    pub fn is_warning(&self) -> bool {
        self.severity == Severity::Warning
    }
    /// The offending source line with a `^` caret under the error column (plain text).
    pub fn snippet(&self) -> String {
        let text = self.source.inner();
        let line_text = text.lines().nth(self.line.saturating_sub(1)).unwrap_or("");
        let width = self.span.len().clamp(1, line_text.len().max(1));
        let gutter = format!("{}", self.line);
        format!(
            "{gutter} | {line_text}\n{} | {}{}",
            " ".repeat(gutter.len()),
            " ".repeat(self.column.saturating_sub(1)),
            "^".repeat(
                width.min(
                    line_text
                        .chars()
                        .count()
                        .saturating_sub(self.column - 1)
                        .max(1)
                )
            )
        )
    }
    /// The full report with miette's graphical handler (no colours): message, file:line:col,
    /// the snippet with the caret and labels.
    pub fn render(&self) -> String {
        let mut out = String::new();
        let handler =
            miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor());
        if handler.render_report(&mut out, self).is_err() {
            return format!("{self}\n{}", self.snippet());
        }
        out
    }
}

impl fmt::Display for PddlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        write!(
            f,
            "{}:{}:{}: {sev}: {}",
            self.file, self.line, self.column, self.message
        )
    }
}

impl fmt::Debug for PddlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "PddlError({self})")
    }
}

impl std::error::Error for PddlError {}

impl Diagnostic for PddlError {
    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        })
    }
    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&*self.source)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let primary = LabeledSpan::new_primary_with_span(
            Some(
                self.expected
                    .as_ref()
                    .map_or_else(|| "here".to_string(), |e| format!("expected {e}")),
            ),
            (self.span.start as usize, self.span.len()),
        );
        let rest = self
            .labels
            .iter()
            .map(|(s, t)| LabeledSpan::new_with_span(Some(t.clone()), (s.start as usize, s.len())));
        Some(Box::new(std::iter::once(primary).chain(rest)))
    }
}

/// Errors of grounding, planning, simulation and validation (bad input, never "no plan").
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlannerError {
    /// The domain or problem is malformed (undeclared names, arity, types...).
    #[error(transparent)]
    Pddl(#[from] Box<PddlError>),
    /// A problem that does not fit its domain, found without a source text to point into.
    #[error("planner: invalid task: {0}")]
    Invalid(String),
    /// A construct the planner does not support.
    #[error("planner: not supported: {0}")]
    Unsupported(String),
    /// Grounding grew beyond the configured limits.
    #[error("planner: task too large: {0}")]
    TooLarge(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diag_stays_small() {
        assert!(
            std::mem::size_of::<Diag>() <= 80,
            "{}",
            std::mem::size_of::<Diag>()
        );
    }
}
