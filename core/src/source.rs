//! Source files and positions: where in a diagram's text a block id, a parameter, a wire end or a probe was
//! written, so that every diagnostic can point at it.
//!
//! RON's deserializer reports positions only for syntax errors; for semantic errors a small lexer re-reads the text
//! and records where each name appears. The lexer knows the diagram layout (`blocks: { "id": Kind(key: …) }`,
//! `wires: [("a.y", "b.u")]`, `probes: [...]`, `consts: {...}`).

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A diagram file's path and text.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// Path as given by the user (kept relative for readable messages).
    pub path: PathBuf,
    /// Full text.
    pub text: Arc<str>,
}

/// A byte range in a source file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Span {
    /// Byte offset of the first character.
    pub offset: usize,
    /// Length in bytes.
    pub len: usize,
}

impl SourceFile {
    /// Wraps a text.
    pub fn new(path: impl AsRef<Path>, text: impl Into<Arc<str>>) -> Self {
        SourceFile {
            path: path.as_ref().to_path_buf(),
            text: text.into(),
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..floor_char_boundary(&self.text, offset)];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }

    /// Byte offset of a 1-based line and column.
    pub fn offset_of(&self, line: usize, col: usize) -> usize {
        let mut off = 0;
        for (i, l) in self.text.split_inclusive('\n').enumerate() {
            if i + 1 == line {
                let c: usize = l
                    .chars()
                    .take(col.saturating_sub(1))
                    .map(char::len_utf8)
                    .sum();
                return off + c;
            }
            off += l.len();
        }
        self.text.len()
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// A token, borrowing from the text: a 100 000-block diagram has a million of them, and only a string literal with
/// an escape needs its own copy.
#[derive(Clone, Debug, PartialEq)]
enum Tok<'a> {
    Str(Cow<'a, str>),
    Ident(&'a str),
    Punct(char),
    Other,
}

impl Tok<'_> {
    /// The text of a string literal or an identifier (both name keys: `"id": …`, `param: …`).
    fn name(&self) -> Option<&str> {
        match self {
            Tok::Str(s) => Some(s),
            Tok::Ident(s) => Some(s),
            _ => None,
        }
    }
}

fn lex(text: &str) -> Vec<(Tok<'_>, Span)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if c == b'"' {
            let start = i;
            i += 1;
            let body = i;
            // `\x` stands for `x`; a literal without backslashes is its own text.
            let mut unescaped: Option<String> = None;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    unescaped.get_or_insert_with(|| text[body..i].to_string());
                    i += 1;
                }
                if i < b.len() {
                    let ch_end = next_boundary(text, i);
                    if let Some(s) = unescaped.as_mut() {
                        s.push_str(&text[i..ch_end]);
                    }
                    i = ch_end;
                }
            }
            let value = match unescaped {
                Some(s) => Cow::Owned(s),
                None => Cow::Borrowed(&text[body..i]),
            };
            i = (i + 1).min(b.len());
            out.push((
                Tok::Str(value),
                Span {
                    offset: start,
                    len: i - start,
                },
            ));
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push((
                Tok::Ident(&text[start..i]),
                Span {
                    offset: start,
                    len: i - start,
                },
            ));
        } else if b"{}[]():,".contains(&c) {
            out.push((Tok::Punct(c as char), Span { offset: i, len: 1 }));
            i += 1;
        } else {
            let start = i;
            i = next_boundary(text, i);
            out.push((
                Tok::Other,
                Span {
                    offset: start,
                    len: i - start,
                },
            ));
        }
    }
    out
}

fn next_boundary(s: &str, i: usize) -> usize {
    let mut j = i + 1;
    while j < s.len() && !s.is_char_boundary(j) {
        j += 1;
    }
    j
}

/// Where the names of a diagram appear in its text.
#[derive(Clone, Debug, Default)]
pub struct Locations {
    /// Block id → span of its quoted id, plus the spans of its parameter names and of its kind.
    pub blocks: Vec<BlockLoc>,
    /// Per wire: spans of the source and destination strings.
    pub wires: Vec<(Span, Span)>,
    /// Per probe: span of its string.
    pub probes: Vec<Span>,
    /// Const name → span.
    pub consts: Vec<(String, Span)>,
    /// Top-level fields of the diagram (`name`, `period`, …) → span of the field name.
    pub fields: Vec<(String, Span)>,
    /// Every string literal of the file (for `$const` references).
    strings: Vec<(String, Span)>,
    /// Block id → index into `blocks` (large diagrams look ids up once per block).
    block_index: std::collections::HashMap<String, usize>,
}

/// Where one block was declared.
#[derive(Clone, Debug, Default)]
pub struct BlockLoc {
    /// Block id.
    pub id: String,
    /// Span of the quoted id.
    pub id_span: Span,
    /// Span of the kind identifier.
    pub kind_span: Span,
    /// Span of everything between the kind's parentheses.
    pub body: Span,
    /// Parameter name → span of the name.
    pub params: Vec<(String, Span)>,
}

impl Locations {
    /// Scans a diagram's text.
    pub fn scan(text: &str) -> Self {
        let toks = lex(text);
        let mut loc = Locations::default();
        // Top level of `Diagram( … )` is depth 1.
        let mut depth = 0usize;
        let mut i = 0;
        while i < toks.len() {
            match &toks[i].0 {
                Tok::Punct('(' | '[' | '{') => depth += 1,
                Tok::Punct(')' | ']' | '}') => depth = depth.saturating_sub(1),
                Tok::Ident(name)
                    if depth == 1 && matches!(toks.get(i + 1), Some((Tok::Punct(':'), _))) =>
                {
                    loc.fields.push((name.to_string(), toks[i].1));
                    let end = matching_end(&toks, i + 2);
                    let section = &toks[(i + 2).min(toks.len())..end];
                    match *name {
                        "blocks" => {
                            // A broken file may hold two `blocks:` sections (the parser reports that); the
                            // index must describe the one kept, or a lookup indexes past its end.
                            loc.blocks = scan_blocks(section);
                            loc.block_index.clear();
                            for (i, b) in loc.blocks.iter().enumerate() {
                                loc.block_index.entry(b.id.clone()).or_insert(i);
                            }
                        }
                        "wires" => loc.wires = scan_wires(section),
                        "probes" => {
                            loc.probes = section
                                .iter()
                                .filter_map(|(t, s)| matches!(t, Tok::Str(_)).then_some(*s))
                                .collect()
                        }
                        "consts" => loc.consts = scan_keys(section),
                        _ => {}
                    }
                    i = end;
                    continue;
                }
                _ => {}
            }
            i += 1;
        }
        loc.strings = toks
            .into_iter()
            .filter_map(|(t, s)| match t {
                Tok::Str(v) => Some((v.into_owned(), s)),
                _ => None,
            })
            .collect();
        loc
    }

    /// Span of top-level field `name` (e.g. `period`).
    pub fn field(&self, name: &str) -> Option<Span> {
        self.fields.iter().find(|(k, _)| k == name).map(|(_, s)| *s)
    }

    /// Location of block `id`.
    pub fn block(&self, id: &str) -> Option<&BlockLoc> {
        // First declaration wins (a duplicate is reported at its own position by `nth_block_span`).
        self.block_index.get(id).and_then(|&i| self.blocks.get(i))
    }

    /// Span of parameter `param` of block `id`, or of the block id when the parameter is not written.
    pub fn param(&self, id: &str, param: &str) -> Option<Span> {
        let b = self.block(id)?;
        b.params
            .iter()
            .find(|(k, _)| k == param)
            .map(|(_, s)| *s)
            .or(Some(b.id_span))
    }

    /// Span of the first string literal equal to `value` inside block `id`'s parentheses (or anywhere).
    pub fn string_in_block(&self, id: &str, value: &str) -> Option<Span> {
        let body = self.block(id).map(|b| b.body);
        self.strings
            .iter()
            .find(|(v, s)| {
                v == value
                    && body.is_none_or(|b| s.offset >= b.offset && s.offset < b.offset + b.len)
            })
            .map(|(_, s)| *s)
    }

    /// Span of const `name`.
    pub fn konst(&self, name: &str) -> Option<Span> {
        self.consts.iter().find(|(k, _)| k == name).map(|(_, s)| *s)
    }

    /// Span of the first string literal equal to `value` after const `name`'s key (its value, for a string
    /// constant), quotes included.
    pub fn konst_string(&self, name: &str, value: &str) -> Option<Span> {
        let key = self.konst(name)?;
        self.strings
            .iter()
            .find(|(v, s)| v == value && s.offset > key.offset)
            .map(|(_, s)| *s)
    }
}

/// Index one past the end of the value starting at `start` (a bracketed group or a single token).
fn matching_end(toks: &[(Tok<'_>, Span)], start: usize) -> usize {
    let mut depth = 0usize;
    let mut i = start;
    while i < toks.len() {
        match toks[i].0 {
            Tok::Punct('(' | '[' | '{') => depth += 1,
            Tok::Punct(')' | ']' | '}') => {
                if depth <= 1 {
                    return i + 1;
                }
                depth -= 1;
            }
            Tok::Punct(',') if depth == 0 => return i,
            _ if depth == 0 && i > start => return i,
            _ => {}
        }
        i += 1;
    }
    toks.len()
}

fn scan_keys(section: &[(Tok<'_>, Span)]) -> Vec<(String, Span)> {
    let mut out = Vec::new();
    let mut depth = 0usize;
    for (i, (t, s)) in section.iter().enumerate() {
        match t {
            Tok::Punct('(' | '[' | '{') => depth += 1,
            Tok::Punct(')' | ']' | '}') => depth = depth.saturating_sub(1),
            Tok::Str(_) | Tok::Ident(_)
                if depth == 1 && matches!(section.get(i + 1), Some((Tok::Punct(':'), _))) =>
            {
                out.push((t.name().unwrap_or_default().to_string(), *s))
            }
            _ => {}
        }
    }
    out
}

fn scan_blocks(section: &[(Tok<'_>, Span)]) -> Vec<BlockLoc> {
    let mut out = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    while i < section.len() {
        match &section[i].0 {
            Tok::Punct('(' | '[' | '{') => depth += 1,
            Tok::Punct(')' | ']' | '}') => depth = depth.saturating_sub(1),
            Tok::Str(id)
                if depth == 1 && matches!(section.get(i + 1), Some((Tok::Punct(':'), _))) =>
            {
                let mut b = BlockLoc {
                    id: id.to_string(),
                    id_span: section[i].1,
                    ..Default::default()
                };
                if let Some((Tok::Ident(_), ks)) = section.get(i + 2) {
                    b.kind_span = *ks;
                    if let Some((Tok::Punct('('), open)) = section.get(i + 3) {
                        let end = matching_end(section, i + 3);
                        let close = section[end - 1].1;
                        b.body = Span {
                            offset: open.offset,
                            len: close.offset + close.len - open.offset,
                        };
                        b.params = scan_keys(&section[i + 3..end]);
                        out.push(b);
                        i = end;
                        continue;
                    }
                }
                out.push(b);
            }
            _ => {}
        }
        i += 1;
    }
    out
}

fn scan_wires(section: &[(Tok<'_>, Span)]) -> Vec<(Span, Span)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i + 3 < section.len() {
        if let (Tok::Punct('('), Tok::Str(_), Tok::Punct(','), Tok::Str(_)) = (
            &section[i].0,
            &section[i + 1].0,
            &section[i + 2].0,
            &section[i + 3].0,
        ) {
            out.push((section[i + 1].1, section[i + 3].1));
            i += 4;
        } else {
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"Diagram(
    name: "x", // a comment with "quotes"
    period: 0.01,
    consts: { "k": 2.0 },
    blocks: {
        "a": Constant(value: [1.0]),
        "b": Gain(k: "$k", every: 2),
    },
    wires: [ ("a.y", "b.u") ],
    probes: ["b.y"],
)"#;

    #[test]
    fn finds_names_and_positions() {
        let f = SourceFile::new("x.ron", TEXT);
        let l = Locations::scan(TEXT);
        assert_eq!(l.blocks.len(), 2);
        let b = l.block("b").unwrap();
        assert_eq!(f.line_col(b.id_span.offset), (7, 9));
        assert_eq!(b.params.len(), 2);
        assert_eq!(f.line_col(l.param("b", "every").unwrap().offset), (7, 28));
        assert_eq!(f.line_col(l.wires[0].1.offset), (9, 22));
        assert_eq!(f.line_col(l.probes[0].offset), (10, 14));
        assert_eq!(f.line_col(l.konst("k").unwrap().offset), (4, 15));
        assert_eq!(
            f.line_col(l.string_in_block("b", "$k").unwrap().offset),
            (7, 22)
        );
        assert_eq!(f.offset_of(7, 9), b.id_span.offset);
    }
}
