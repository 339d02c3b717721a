//! Located errors. Every problem found in a spec, syntactic or semantic, becomes a [`SpecError`]
//! that knows its byte span; [`SpecErrors`] carries all of them with the source so that each can
//! be shown as `file:line:col` with a snippet and a caret (miette) or as one plain line.

use std::fmt;
use std::sync::Arc;

use miette::{Diagnostic, LabeledSpan, NamedSource, SourceCode};

use crate::ast::Span;

/// One problem, before it is tied to a file.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// Stable short code, e.g. `hac::unknown-name`, so tests and tools need not match prose.
    pub code: &'static str,
    pub message: String,
    pub span: Span,
    /// What the caret points at ("expected 2 rows here").
    pub label: String,
    pub help: Option<String>,
}

impl SpecError {
    pub fn new(code: &'static str, span: Span, message: impl Into<String>) -> Self {
        SpecError {
            code,
            message: message.into(),
            span,
            label: String::new(),
            help: None,
        }
    }
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }
    pub fn help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let mut line = 1;
    let mut line_start = 0;
    for (i, b) in src.bytes().enumerate() {
        if i >= offset {
            break;
        }
        if b == b'\n' {
            line += 1;
            line_start = i + 1;
        }
    }
    // Columns count characters, not bytes, so a caret under a `µ` lands where an editor says.
    let col = src
        .get(line_start..offset)
        .map_or(offset - line_start, |s| s.chars().count())
        + 1;
    (line, col)
}

/// All problems found in one spec file.
#[derive(Debug, Clone)]
pub struct SpecErrors {
    pub path: String,
    pub source: Arc<String>,
    pub errors: Vec<SpecError>,
}

impl SpecErrors {
    pub fn new(path: &str, source: &str, errors: Vec<SpecError>) -> Self {
        SpecErrors {
            path: path.to_string(),
            source: Arc::new(source.to_string()),
            errors,
        }
    }

    /// Each error as a renderable miette diagnostic.
    pub fn diagnostics(&self) -> impl Iterator<Item = LocatedError> + '_ {
        self.errors.iter().map(|e| LocatedError {
            src: NamedSource::new(self.path.clone(), self.source.clone()),
            error: e.clone(),
            location: self.location(e),
        })
    }

    /// `path:line:col` of an error.
    pub fn location(&self, e: &SpecError) -> String {
        let (l, c) = line_col(&self.source, e.span.start);
        format!("{}:{}:{}", self.path, l, c)
    }

    /// One line per error, `path:line:col: message`, for logs and tests.
    pub fn plain(&self) -> String {
        let mut out = String::new();
        for e in &self.errors {
            out.push_str(&format!("{}: error: {}", self.location(e), e.message));
            if let Some(h) = &e.help {
                out.push_str(&format!(" (help: {h})"));
            }
            out.push('\n');
        }
        out
    }
}

impl fmt::Display for SpecErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.plain().trim_end())
    }
}

impl std::error::Error for SpecErrors {}

/// An error tied to its file, rendered by miette with a snippet and caret.
#[derive(Debug)]
pub struct LocatedError {
    src: NamedSource<Arc<String>>,
    pub error: SpecError,
    pub location: String,
}

impl fmt::Display for LocatedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.location, self.error.message)
    }
}

impl std::error::Error for LocatedError {}

impl Diagnostic for LocatedError {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Some(Box::new(self.error.code))
    }
    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.error
            .help
            .as_ref()
            .map(|h| Box::new(h.clone()) as Box<dyn fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&self.src)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let label = if self.error.label.is_empty() {
            None
        } else {
            Some(self.error.label.clone())
        };
        Some(Box::new(std::iter::once(LabeledSpan::new_with_span(
            label,
            self.error.span,
        ))))
    }
}

/// "did you mean `x`?" for a misspelt name, when one candidate is close enough.
/// A number for people: as Rust prints it between 1e-4 and 1e15 in magnitude (and 0), in
/// exponent form outside (`1e150`, not a 151-digit decimal).
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// [`num`] with `prec` decimals where it prints plainly.
pub fn num_prec(v: f64, prec: usize) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v:.prec$}")
    } else {
        format!("{v:.prec$e}")
    }
}

/// The closest candidate to a misspelt name as a help line (Jaro-Winkler similarity above 0.8).
///
/// Ties go to the name that sorts first: some callers' candidates come from hash maps, and the
/// same mistake must get the same help on every run.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<String> {
    let mut best: Option<(f64, &str)> = None;
    for c in candidates {
        let score = strsim::jaro_winkler(name, c);
        let better = best.is_none_or(|(s, b)| score > s || (score == s && c < b));
        if score > 0.8 && better {
            best = Some((score, c));
        }
    }
    best.map(|(_, c)| format!("did you mean `{c}`?"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equally_close_names_suggest_the_same_one_in_any_order() {
        let a = suggest("x_eq", ["h_eq", "g_eq"]);
        let b = suggest("x_eq", ["g_eq", "h_eq"]);
        assert_eq!(a, b);
        assert_eq!(a.as_deref(), Some("did you mean `g_eq`?"));
    }

    #[test]
    fn line_col_counts_from_one() {
        let src = "ab\ncd\n";
        assert_eq!(line_col(src, 0), (1, 1));
        assert_eq!(line_col(src, 3), (2, 1));
        assert_eq!(line_col(src, 4), (2, 2));
        assert_eq!(line_col(src, 99), (3, 1));
    }
}
