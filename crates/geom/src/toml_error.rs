//! TOML parse errors as one line: `toml`'s own message spans several lines (a snippet of the
//! input and a caret); the tools print one `error:` line per failure, naming the place.

/// The error's message on one line (its lines joined with "; ").
pub fn toml_message(e: &toml::de::Error) -> String {
    e.message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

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
    fn a_parse_error_is_one_line_with_its_place() {
        let text = "a = 1\nx = ]\n";
        let e = toml::from_str::<toml::Table>(text).unwrap_err();
        let line = toml_error_line(text, &e);
        assert!(!line.contains('\n'), "{line:?}");
        assert!(line.starts_with("line 2, column 5: "), "{line:?}");
    }
}
