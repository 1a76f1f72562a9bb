//! Test support for the property tests ("fuzzing") of every parser and decoder a user or a peer
//! can reach: the task-file formats, the synthetic format, the policy codec.
//!
//! Every such test runs a bounded number of cases from a fixed seed (so CI is reproducible and
//! its time fixed) and asserts no panic plus a typed error or a valid value; a located error must
//! point into the text it came from.

use std::ops::Range;
use std::path::Path;

use proptest::prelude::{any, prop, Strategy};
use proptest::sample::Index;
use proptest::test_runner::Config;

use super::error::TaskFileErrors;

/// The seed of every parser property test (change it to explore other inputs locally).
pub const FUZZ_SEED: u64 = 0x00C0_FFEE_5EED;

/// A proptest configuration of `cases` cases from [`FUZZ_SEED`], without regression files.
pub fn fuzz_config(cases: u32) -> Config {
    crate::testing::proptest_config(cases, FUZZ_SEED)
}

/// A random file: `lines` lines of `line`, joined by `\n` or, as often, by `\r\n`.
pub fn random_file<S: Strategy<Value = String>>(
    line: S,
    lines: Range<usize>,
) -> impl Strategy<Value = String> {
    (prop::collection::vec(line, lines), any::<bool>())
        .prop_map(|(lines, crlf)| lines.join(if crlf { "\r\n" } else { "\n" }))
}

/// The regular expression of a comment line (indented by up to three blanks), for the line
/// strategies of the word-based formats.
pub const COMMENT_LINE: &str = "[ \t]{0,3}#[ -~]{0,8}";

/// `text` with the character at `position` replaced by `replacement` (which may be empty, or
/// several characters): a mutation of a valid file.
pub fn mutated(text: &str, position: Index, replacement: &str) -> String {
    let mut characters: Vec<char> = text.chars().collect();
    let at = position.index(characters.len());
    characters.splice(at..=at, replacement.chars());
    characters.into_iter().collect()
}

/// Asserts that `errors` are a parser's report on `text` read from `file`: at least one, sorted by
/// line and column, each within the text (a line that exists, or line 1 of an empty text; a
/// column at most one past the line's end, counted in characters) with a reason.
pub fn assert_located_in(errors: &TaskFileErrors, text: &str, file: &Path) {
    assert!(!errors.0.is_empty(), "an error report with no error");
    let lines: Vec<&str> = text.lines().collect();
    let mut previous = (0, 0);
    for error in &errors.0 {
        assert_eq!(error.file, file, "{error}");
        assert!(!error.reason.trim().is_empty(), "{error}");
        assert!(error.line >= 1 && error.column >= 1, "{error}");
        let line_length = match lines.get(error.line - 1) {
            Some(line) => line.chars().count(),
            None => {
                assert!(
                    error.line == 1 && lines.is_empty(),
                    "line {} of {}: {error}",
                    error.line,
                    lines.len()
                );
                0
            }
        };
        assert!(
            error.column <= line_length + 1,
            "column {} of a {line_length}-character line: {error}",
            error.column
        );
        assert!(
            (error.line, error.column) >= previous,
            "errors out of order: {error}"
        );
        previous = (error.line, error.column);
    }
}
