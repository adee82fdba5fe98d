//! Tokens, each with its 1-based column.

use super::LangError;

#[derive(Clone, Debug, PartialEq)]
pub(super) enum Tok {
    Num(f64),
    Name(String),
    /// One of `+ - * / ^ ( ) [ ] ,` or a comparison.
    Sym(&'static str),
    End,
}

#[derive(Clone, Debug)]
pub(super) struct Token {
    pub(super) tok: Tok,
    /// The token's text as written.
    pub(super) text: String,
    /// 1-based column.
    pub(super) col: usize,
}

pub(super) const SYMBOLS: [&str; 16] = [
    "<=", ">=", "==", "!=", "<", ">", "+", "-", "*", "/", "^", "(", ")", "[", "]", ",",
];

pub(super) const OPERATORS_HINT: &str =
    "an expression is made of numbers, names, + - * / ^, comparisons (< <= > >= == !=), \
                              parentheses and calls such as sin(x) or if(c, a, b)";

pub(super) fn lex(src: &str) -> Result<Vec<Token>, LangError> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let col = i + 1;
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit))
        {
            let start = i;
            while i < chars.len() && chars[i].is_ascii_digit() {
                i += 1;
            }
            if i < chars.len() && chars[i] == '.' {
                i += 1;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text: String = chars[start..i].iter().collect();
            let v: f64 = text.parse().map_err(|_| LangError {
                col,
                message: format!("`{text}` is not a number"),
                hint: "write numbers as 2, 0.5, .5 or 1e-3".into(),
            })?;
            if !v.is_finite() {
                return Err(LangError {
                    col,
                    message: format!("number `{text}` is out of range"),
                    hint: format!("numbers must be below {:e} in magnitude", f64::MAX),
                });
            }
            out.push(Token {
                tok: Tok::Num(v),
                text,
                col,
            });
        } else if c.is_ascii_alphabetic()
            || c == '_'
            || (c == '$'
                && chars
                    .get(i + 1)
                    .is_some_and(|c| c.is_ascii_alphabetic() || *c == '_'))
        {
            let start = i;
            i += 1;
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            out.push(Token {
                tok: Tok::Name(text.clone()),
                text,
                col,
            });
        } else {
            let two: String = chars[i..(i + 2).min(chars.len())].iter().collect();
            let sym = SYMBOLS
                .iter()
                .find(|s| two.starts_with(**s))
                .ok_or_else(|| LangError {
                    col,
                    message: format!("unexpected character `{c}`"),
                    hint: match c {
                        '=' => "compare with `==`; an expression cannot assign".into(),
                        '$' => "a diagram constant is written `$name`, e.g. `2*$k`".into(),
                        '&' | '|' | '!' => {
                            "there are no logical operators: use a product of comparisons for \"and\", \
                             or if(c, a, b)"
                                .into()
                        }
                        _ => OPERATORS_HINT.into(),
                    },
                })?;
            out.push(Token {
                tok: Tok::Sym(sym),
                text: sym.to_string(),
                col,
            });
            i += sym.len();
        }
    }
    out.push(Token {
        tok: Tok::End,
        text: String::new(),
        col: chars.len() + 1,
    });
    Ok(out)
}
