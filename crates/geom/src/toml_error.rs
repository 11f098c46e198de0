//! Parse errors as one line: TOML's message spans several lines (a snippet of the input and a
//! caret) and XML parsers quote the input; the tools print one `error:` line per failure.

/// The error's message on one line (its lines joined with "; ").
pub fn toml_message(e: &toml::de::Error) -> String {
    e.message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// `msg` on one line of at most [`ONE_LINE_MAX`] characters: runs of whitespace (newlines
/// included) become one space, other control characters (a binary file's NULs) U+FFFD, and a
/// longer message is cut with "…". For parsers' messages that
/// quote the input (quick-xml's do, newlines and all).
pub fn one_line(msg: &str) -> String {
    let joined = msg
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace(|c: char| c.is_control(), "\u{fffd}");
    if joined.chars().count() <= ONE_LINE_MAX {
        return joined;
    }
    let mut cut: String = joined.chars().take(ONE_LINE_MAX - 1).collect();
    cut.push('…');
    cut
}

/// The longest message [`one_line`] gives, in characters.
pub const ONE_LINE_MAX: usize = 400;

/// "line L, column C: message" for an error in `text` (the message alone where the error has
/// no place).
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let msg = toml_message(e);
    match e.span() {
        Some(s) => {
            let (line, column) = line_col(text, s.start);
            format!("line {line}, column {column}: {msg}")
        }
        None => msg,
    }
}

/// The 1-based line and column (in bytes) of byte `offset` of `text` (its end past the end).
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text.as_bytes()[..offset.min(text.len())];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let column = before.iter().rev().take_while(|&&b| b != b'\n').count() + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_joins_and_cuts() {
        assert_eq!(
            one_line("expected `</a>`, but `</a<\n    <b x=\"1\">` was found"),
            "expected `</a>`, but `</a< <b x=\"1\">` was found"
        );
        assert_eq!(one_line("a\0b\r\n c"), "a\u{fffd}b c");
        let long = one_line(&"ab ".repeat(300));
        assert_eq!(long.chars().count(), ONE_LINE_MAX);
        assert!(long.ends_with('…'));
    }

    #[test]
    fn a_parse_error_is_one_line_with_its_place() {
        let text = "a = 1\nx = ]\n";
        let e = toml::from_str::<toml::Table>(text).unwrap_err();
        let line = toml_error_line(text, &e);
        assert!(!line.contains('\n'), "{line:?}");
        assert!(line.starts_with("line 2, column 5: "), "{line:?}");
    }
}
