//! One-line reports of TOML errors: `line L, column C: message (in: the line)`,
//! instead of the parser's multi-line caret drawing.

/// 1-based line and column of byte `offset` in `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// `line L, column C: message (in: <the offending line>)` for an error of
/// parsing `text`.
pub fn one_line(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', "; ");
    match e.span() {
        Some(span) => {
            let (line, column) = line_column(text, span.start);
            let shown = text.lines().nth(line - 1).unwrap_or("").trim();
            format!("line {line}, column {column}: {message} (in: {shown})")
        }
        None => message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_one_line_with_their_place() {
        let text = "a = 1\nb = \"x\"\n";
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct T {
            a: f64,
            b: f64,
        }
        let e = toml::from_str::<T>(text).expect_err("b is not a number");
        let s = one_line(text, &e);
        assert!(!s.contains('\n'), "{s}");
        assert!(s.starts_with("line 2, column 5: invalid type"), "{s}");
        assert!(s.ends_with("(in: b = \"x\")"), "{s}");
    }
}
