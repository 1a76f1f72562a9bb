//! The words of a line of a word-based task file (synthetic, chain): white-space separated, after
//! dropping everything from the first `#`, each with its 1-based column counted in characters, so
//! errors point where an editor shows the word.

/// The words of `line` before any `#`, with their 1-based columns (in characters).
pub fn line_words(line: &str) -> Vec<(usize, &str)> {
    let content = line.split('#').next().unwrap_or("");
    let mut words = Vec::new();
    let mut start = None;
    for (column, (i, c)) in content.char_indices().enumerate() {
        match (c.is_whitespace(), start) {
            (false, None) => start = Some((i, column + 1)),
            (true, Some((s, start_column))) => {
                words.push((start_column, &content[s..i]));
                start = None;
            }
            _ => {}
        }
    }
    if let Some((s, start_column)) = start {
        words.push((start_column, &content[s..]));
    }
    words
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_stop_at_a_comment_and_columns_count_characters() {
        assert_eq!(
            line_words("  ab\tcé d # x y"),
            [(3, "ab"), (6, "cé"), (9, "d")]
        );
        assert_eq!(line_words("# only a comment"), []);
    }
}
