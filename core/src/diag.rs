//! Diagnostics: every problem found in a diagram, with the file, line and column it comes from, the `block.port`
//! involved and a hint. Loading reports all problems at once, never only the first.

use crate::code::Code;
use crate::source::{SourceFile, Span};
use std::fmt;

/// One problem in a diagram.
#[derive(Clone, Debug)]
pub struct Diagnostic {
    /// Stable machine-readable kind (`unknown-kind`, `algebraic-loop`…); listed in `docs/diagram-language.md`.
    pub code: Code,
    /// What is wrong, naming the block, port or parameter.
    pub message: String,
    /// What to do about it.
    pub hint: Option<String>,
    /// The file and the span the problem is anchored at.
    pub at: Option<(SourceFile, Span)>,
}

impl Diagnostic {
    /// A diagnostic without a location yet.
    pub fn new(code: Code, message: impl Into<String>) -> Self {
        Diagnostic {
            code,
            message: message.into(),
            hint: None,
            at: None,
        }
    }
    /// Adds a hint.
    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }
    /// Anchors the diagnostic in a file.
    pub fn at(mut self, file: &SourceFile, span: Option<Span>) -> Self {
        self.at = Some((file.clone(), span.unwrap_or_default()));
        self
    }
    /// `(line, column)`, 1-based, when located.
    pub fn line_col(&self) -> Option<(usize, usize)> {
        self.at.as_ref().map(|(f, s)| f.line_col(s.offset))
    }
    /// `file:line:col` when located.
    pub fn location(&self) -> Option<String> {
        self.at.as_ref().map(|(f, s)| {
            let (l, c) = f.line_col(s.offset);
            format!("{}:{l}:{c}", f.path.display())
        })
    }

    /// Renders with a source snippet (miette's graphical handler, no colours when `color` is false).
    pub fn render(&self, color: bool) -> String {
        let theme = if color {
            miette::GraphicalTheme::unicode()
        } else {
            miette::GraphicalTheme::unicode_nocolor()
        };
        let handler = miette::GraphicalReportHandler::new_themed(theme).with_context_lines(1);
        let mut out = String::new();
        let named = self.at.as_ref().and_then(|(f, span)| {
            snippet_text(&f.text, span.offset)
                .map(|t| miette::NamedSource::new(printable(&f.path.display().to_string()), t))
        });
        if handler
            .render_report(&mut out, &Miette(self, named))
            .is_err()
        {
            return self.to_string();
        }
        out
    }
}

/// `file:line:col: error[code]: message` and an indented `hint:` line: the plain form tests assert on.
impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(loc) = self.location() {
            write!(f, "{}: ", printable(&loc))?;
        }
        write!(f, "error[{}]: {}", self.code, printable(&self.message))?;
        if let Some(h) = &self.hint {
            write!(f, "\n  hint: {}", printable(h))?;
        }
        Ok(())
    }
}

/// `s` as it may reach a terminal: every control character but newline and tab written as its escape
/// (`\u{1b}`), so no name, string or path from a file or the command line (a block id, an `Expr` string, a `--set`
/// key, a CSV header) can send an escape sequence through a message, a hint or a result line. The one sanitiser
/// of everything ctrlgraph renders; snippets are cleaned byte for byte by `snippet_text`.
pub fn printable(s: &str) -> std::borrow::Cow<'_, str> {
    let odd = |c: char| c.is_control() && !matches!(c, '\n' | '\t');
    if !s.chars().any(odd) {
        return std::borrow::Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 8);
    for c in s.chars() {
        if odd(c) {
            out.extend(c.escape_unicode());
        } else {
            out.push(c);
        }
    }
    std::borrow::Cow::Owned(out)
}

/// Longest line shown in a snippet (bytes): a longer one (minified or generated text, or a file that is not a
/// diagram) is not drawn, the message keeps `file:line:col`. Also keeps the renderer's column padding in range.
const MAX_SNIPPET_LINE: usize = 1000;

/// The file's text as a snippet may show it, or `None` when the error's line is too long to draw. Control
/// characters other than tab and newline become `?` (one byte for one byte, so spans stay valid): a file cannot
/// send escape sequences to the user's terminal through an error message.
fn snippet_text(text: &std::sync::Arc<str>, offset: usize) -> Option<std::sync::Arc<str>> {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    if end - start > MAX_SNIPPET_LINE {
        return None;
    }
    let odd = |c: char| c.is_control() && !matches!(c, '\n' | '\t' | '\r');
    if !text.chars().any(odd) {
        return Some(text.clone());
    }
    let mut clean = String::with_capacity(text.len());
    for c in text.chars() {
        if odd(c) {
            // As many `?` as the character had bytes (C0 controls 1, C1 controls 2), so spans stay valid.
            clean.extend(std::iter::repeat_n('?', c.len_utf8()));
        } else {
            clean.push(c);
        }
    }
    Some(clean.into())
}

struct Miette<'a>(
    &'a Diagnostic,
    Option<miette::NamedSource<std::sync::Arc<str>>>,
);

impl fmt::Debug for Miette<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}
impl fmt::Display for Miette<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let message = printable(&self.0.message);
        match self.0.location() {
            Some(loc) => write!(f, "{message} ({})", printable(&loc)),
            None => write!(f, "{message}"),
        }
    }
}
impl std::error::Error for Miette<'_> {}

impl miette::Diagnostic for Miette<'_> {
    fn code<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        Some(Box::new(format!("error[{}]", self.0.code)))
    }
    fn help<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        self.0
            .hint
            .as_ref()
            .map(|h| Box::new(printable(h).into_owned()) as Box<dyn fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        self.1.as_ref().map(|n| n as &dyn miette::SourceCode)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        // No snippet (see `snippet_text`), no label: the location stays in the message.
        self.1.as_ref()?;
        let (_, s) = self.0.at.as_ref()?;
        Some(Box::new(std::iter::once(miette::LabeledSpan::new(
            Some("here".into()),
            s.offset,
            s.len.max(1),
        ))))
    }
}

/// A list of diagnostics, as returned when a diagram does not load.
#[derive(Clone, Debug, Default)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    /// Renders every diagnostic with snippets, followed by a count.
    pub fn render(&self, color: bool) -> String {
        let mut s: String = self
            .0
            .iter()
            .map(|d| d.render(color))
            .collect::<Vec<_>>()
            .join("\n");
        s.push_str(&format!(
            "\n{} problem{} found\n",
            self.0.len(),
            if self.0.len() == 1 { "" } else { "s" }
        ));
        s
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.0 {
            writeln!(f, "{d}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}

/// Why `text` cannot be a RON file at all (a binary, `/etc/passwd`, a CSV), or `None` when it may be one, mistakes
/// and all. Asked only once parsing failed: the error about such a file names it and shows none of its text, so a
/// path that points at the wrong file does not print a line of it (a system file, a binary's bytes).
pub fn not_ron_text(text: &str) -> Option<&'static str> {
    if text.contains('\0') {
        return Some("it holds NUL bytes (a binary file, not text)");
    }
    // What may come before the value: a byte-order mark, whitespace, comments, `#![enable(…)]` attributes.
    let mut rest = text.trim_start_matches('\u{feff}');
    loop {
        rest = rest.trim_start();
        if let Some(r) = rest.strip_prefix("//") {
            rest = r.find('\n').map_or("", |i| &r[i..]);
        } else if let Some(r) = rest.strip_prefix("/*") {
            rest = r.find("*/").map_or("", |i| &r[i + 2..]);
        } else if let Some(r) = rest.strip_prefix("#![") {
            rest = r.find(']').map_or("", |i| &r[i + 1..]);
        } else {
            break;
        }
    }
    let after_name = rest.trim_start_matches(|c: char| c.is_ascii_alphanumeric() || c == '_');
    let named = after_name.len() < rest.len() && !rest.starts_with(|c: char| c.is_ascii_digit());
    let opens = |r: &str| r.is_empty() || r.starts_with(['(', '[', '{']);
    // An empty file, a bracket, or a name followed by `(` (`Diagram(`) or by nothing (a truncated file).
    if opens(rest) || (named && opens(after_name.trim_start())) {
        return None;
    }
    Some("it does not begin like one (a RON file begins with a value such as `Diagram(`)")
}

/// Deepest nesting of values (brackets) read from a RON file (diagrams, scenarios, sweeps, experiments): the parser
/// recurses per level, and deeper nesting would overflow its stack; no hand-written file comes close.
pub const MAX_RON_DEPTH: usize = 64;

/// The text of a RON error. The nesting limit's own text tells to change the parser's options, which a user cannot:
/// it is replaced by one that states the limit.
pub fn ron_message(code: &ron::Error) -> String {
    match code {
        ron::Error::ExceededRecursionLimit => format!(
            "values nested more than {MAX_RON_DEPTH} levels deep (the limit: deeper nesting would overflow the parser's stack)"
        ),
        other => other.to_string(),
    }
}

/// Turning RON errors of other files (scenarios, experiments) into located diagnostics.
pub trait SourceFileExt {
    /// A `syntax` diagnostic at the error's position; for a file that is not RON text at all (see
    /// [`not_ron_text`]) one naming the file, without a position or any of its text.
    fn ron_error(&self, e: &ron::error::SpannedError, hint: &str) -> Diagnostic;
}

impl SourceFileExt for SourceFile {
    fn ron_error(&self, e: &ron::error::SpannedError, hint: &str) -> Diagnostic {
        if let Some(why) = not_ron_text(&self.text) {
            return Diagnostic::new(
                Code::Syntax,
                format!("`{}` is not a RON file: {why}", self.path.display()),
            )
            .hint(hint.to_string());
        }
        let offset = self.offset_of(e.span.start.line, e.span.start.col);
        Diagnostic::new(Code::Syntax, ron_message(&e.code))
            .hint(hint.to_string())
            .at(self, Some(Span { offset, len: 1 }))
    }
}

#[cfg(test)]
mod snippet_tests {
    use super::*;
    use crate::source::{SourceFile, Span};

    fn render_of(text: &str, offset: usize) -> String {
        let f = SourceFile::new("t.ron", text);
        Diagnostic::new(crate::code::Code::UnknownKind, "unknown block kind `Gian`")
            .at(&f, Some(Span { offset, len: 4 }))
            .render(false)
    }

    #[test]
    fn control_characters_never_reach_the_terminal() {
        let text = "Diagram(name: \"x\") // \u{1b}]0;pwned\u{7} \u{9b}2J";
        let r = render_of(text, 1);
        assert!(!r.chars().any(|c| c.is_control() && c != '\n'), "{r:?}");
        assert!(r.contains("?]0;pwned? ??2J"), "{r}");
        assert!(r.contains("t.ron:1:2"), "{r}");
    }

    #[test]
    fn an_error_far_along_one_line_renders_without_a_snippet() {
        let text = format!("Diagram({}Gian)", " ".repeat(70_000));
        let r = render_of(&text, 70_008);
        assert!(r.contains("unknown block kind `Gian`"), "{r}");
        assert!(r.contains("t.ron:1:70009"), "{r}");
        assert!(
            r.len() < 2_000,
            "no 70 000-column snippet: {} bytes",
            r.len()
        );
    }
}

#[cfg(test)]
mod printable_tests {
    use super::*;
    use crate::code::Code;
    use crate::source::{SourceFile, Span};

    #[test]
    fn escape_sequences_in_names_never_reach_the_terminal() {
        // A block id, a path and a hint carrying ESC, BEL and a C1 control (issue 33 item 6).
        let f = SourceFile::new("evil\u{1b}[2J.ron", "Diagram(blocks: {\"x\": Gain()})");
        let d = Diagnostic::new(
            Code::UnknownKind,
            "block `a\u{1b}]0;pwned\u{7}` is bad\nsecond line",
        )
        .hint("rename `a\u{9b}31m`")
        .at(&f, Some(Span { offset: 9, len: 3 }));
        for shown in [d.render(false), d.render(true), d.to_string()] {
            let raw: Vec<char> = shown
                .chars()
                .filter(|c| c.is_control() && !matches!(c, '\n' | '\t') && *c != '\u{1b}')
                .collect();
            assert!(raw.is_empty(), "{raw:?} in {shown:?}");
            assert!(shown.contains("a\\u{1b}]0;pwned\\u{7}"), "{shown}");
            assert!(shown.contains("a\\u{9b}31m"), "{shown}");
            assert!(shown.contains("second line"), "{shown}");
            // The only ESC left are the renderer's own colours (none without colour).
            assert!(
                !shown.contains("\u{1b}]") && !shown.contains("\u{1b}[2J"),
                "{shown:?}"
            );
        }
        assert_eq!(printable("plain"), "plain");
    }
}
