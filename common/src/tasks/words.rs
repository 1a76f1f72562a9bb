//! The words of a line of a word-based task file (synthetic, chain; Block Dude's headers):
//! white-space separated, after dropping everything from the first `#`, each with its 1-based
//! column counted in characters, so errors point where an editor shows the word.

/// The words of `line` before any `#`, with their 1-based columns (in characters).
pub fn line_words(line: &str) -> Vec<(usize, &str)> {
    words_at(line.split('#').next().unwrap_or(""), 1)
}

/// The white-space separated words of `text` with their 1-based columns in characters, `text`
/// itself starting at column `first_column`.
pub fn words_at(text: &str, first_column: usize) -> Vec<(usize, &str)> {
    let mut words = Vec::new();
    let mut start = None;
    for (char_index, (byte_index, character)) in text.char_indices().enumerate() {
        match (character.is_whitespace(), start) {
            (false, None) => start = Some((byte_index, first_column + char_index)),
            (true, Some((start_byte, start_column))) => {
                words.push((start_column, &text[start_byte..byte_index]));
                start = None;
            }
            _ => {}
        }
    }
    if let Some((start_byte, start_column)) = start {
        words.push((start_column, &text[start_byte..]));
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
