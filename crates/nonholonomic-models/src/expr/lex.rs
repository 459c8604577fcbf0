//! Tokens of the expression language, with byte spans.

use super::{ErrorKind, ExprError};

/// What a token is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Tok {
    /// A number literal (finite).
    Number(f64),
    /// A name: a variable, a function or `pi`.
    Name,
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    Open,
    Close,
    /// The end of the text.
    End,
}

/// A token and the byte range of the text it was read from.
#[derive(Debug, Clone, Copy)]
pub(super) struct Token {
    pub tok: Tok,
    pub start: usize,
    pub end: usize,
}

impl Tok {
    /// How a token is named in messages.
    pub fn describe(self, text: &str, start: usize, end: usize) -> String {
        match self {
            Tok::Number(_) => format!("the number {}", &text[start..end]),
            Tok::Name => format!("the name '{}'", &text[start..end]),
            Tok::End => "the end of the expression".to_string(),
            _ => format!("'{}'", &text[start..end]),
        }
    }
}

/// Length in bytes of the number literal at the start of `s` (the rule
/// `[0-9]+(\.[0-9]*)?|\.[0-9]+` with an optional exponent `[eE][+-]?[0-9]+`).
fn number_len(s: &[u8]) -> usize {
    let digits = |from: usize| s[from..].iter().take_while(|c| c.is_ascii_digit()).count();
    let mut i = digits(0);
    if i > 0 {
        if s.get(i) == Some(&b'.') {
            i += 1 + digits(i + 1);
        }
    } else if s.first() == Some(&b'.') && digits(1) > 0 {
        i = 1 + digits(1);
    } else {
        return 0;
    }
    if matches!(s.get(i), Some(b'e' | b'E')) {
        let sign = usize::from(matches!(s.get(i + 1), Some(b'+' | b'-')));
        let exp = digits(i + 1 + sign);
        if exp > 0 {
            i += 1 + sign + exp;
        }
    }
    i
}

/// Split `text` into tokens, ending with [`Tok::End`].
pub(super) fn tokens(text: &str) -> Result<Vec<Token>, ExprError> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        let single = match c {
            b'+' => Some(Tok::Plus),
            b'-' => Some(Tok::Minus),
            b'*' => Some(Tok::Star),
            b'/' => Some(Tok::Slash),
            b'^' => Some(Tok::Caret),
            b'(' => Some(Tok::Open),
            b')' => Some(Tok::Close),
            _ => None,
        };
        if let Some(tok) = single {
            out.push(Token {
                tok,
                start: i,
                end: i + 1,
            });
            i += 1;
            continue;
        }
        if c.is_ascii_digit() || c == b'.' {
            let len = number_len(&bytes[i..]);
            if len == 0 {
                return Err(ExprError::new(text, i, ErrorKind::Char('.')));
            }
            let lit = &text[i..i + len];
            let value: f64 = lit
                .parse()
                .map_err(|_| ExprError::new(text, i, ErrorKind::Number(lit.to_string())))?;
            if !value.is_finite() {
                return Err(ExprError::new(text, i, ErrorKind::Number(lit.to_string())));
            }
            out.push(Token {
                tok: Tok::Number(value),
                start: i,
                end: i + len,
            });
            i += len;
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            let len = bytes[i..]
                .iter()
                .take_while(|b| b.is_ascii_alphanumeric() || **b == b'_')
                .count();
            out.push(Token {
                tok: Tok::Name,
                start: i,
                end: i + len,
            });
            i += len;
            continue;
        }
        let ch = text[i..].chars().next().unwrap_or('?');
        if ch.is_whitespace() {
            i += ch.len_utf8();
            continue;
        }
        return Err(ExprError::new(text, i, ErrorKind::Char(ch)));
    }
    out.push(Token {
        tok: Tok::End,
        start: text.len(),
        end: text.len(),
    });
    Ok(out)
}
