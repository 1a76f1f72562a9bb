//! The located error of a task file, and reading one (an unreadable file is an error at 1:1; a
//! leading UTF-8 byte-order mark, which Windows editors write, is dropped by every reader).

use std::fmt;
use std::path::{Path, PathBuf};

/// One problem in a task file, at a 1-based line and column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskFileError {
    /// The file, as given by the user (or `<memory>` for text parsed from a string).
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column (1 when the problem is the whole line or section).
    pub column: usize,
    /// What is wrong, in words a user can act on.
    pub reason: String,
}

impl TaskFileError {
    /// The problem `reason` at `line` and `column` of `file`.
    pub fn new(file: &Path, line: usize, column: usize, reason: impl Into<String>) -> Self {
        TaskFileError {
            file: file.to_path_buf(),
            line,
            column,
            reason: reason.into(),
        }
    }
}

impl fmt::Display for TaskFileError {
    /// `file:line:column: reason`, the form compilers use, so editors can jump to it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file.display(),
            self.line,
            self.column,
            self.reason
        )
    }
}

impl std::error::Error for TaskFileError {}

/// Every error found in one file (a parser reports all of them, not only the first).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskFileErrors(pub Vec<TaskFileError>);

impl fmt::Display for TaskFileErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, error) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{error}")?;
        }
        Ok(())
    }
}

impl std::error::Error for TaskFileErrors {}

/// The text of the task file at `path`; a file that cannot be read is one error at line 1,
/// column 1.
pub fn read_task_file(path: &Path) -> Result<String, TaskFileErrors> {
    std::fs::read_to_string(path)
        .map(without_bom)
        .map_err(|error| {
            TaskFileErrors(vec![TaskFileError::new(
                path,
                1,
                1,
                format!("cannot read the file: {error}"),
            )])
        })
}

/// The UTF-8 byte-order mark, U+FEFF.
const BOM: char = '\u{feff}';

/// `text` without a leading byte-order mark: what every reader of a task file parses (and what a
/// run hashes and sends its workers), so `cursus tasks check`, `cursus run` and the coordinator
/// agree on a file saved with one.
pub fn without_bom(text: String) -> String {
    match text.strip_prefix(BOM) {
        Some(rest) => rest.to_string(),
        None => text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_leading_byte_order_mark_is_dropped_and_only_that() {
        assert_eq!(without_bom("\u{feff}sources a\n".into()), "sources a\n");
        assert_eq!(without_bom("sources a\n".into()), "sources a\n");
        // Only the first character: a mark elsewhere is the file's content.
        assert_eq!(without_bom("a\u{feff}".into()), "a\u{feff}");
        assert_eq!(without_bom("\u{feff}\u{feff}a".into()), "\u{feff}a");
    }
}
