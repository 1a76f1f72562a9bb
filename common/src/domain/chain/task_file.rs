//! Chain task files (`tasks/chain.txt`): one task a line, `#` starts a comment.
//!
//! ```text
//! chain-source short 3     # a source task: its name and its length (2..=1000 positions)
//! chain-source long 8
//! chain-target goal 12     # the target task (exactly one), both target training and test task
//! ```
//!
//! Names are unique. Every problem is reported with file, line, column and reason.

use std::path::Path;

use crate::domain::sources_and_target::SourcesAndTarget;
use crate::tasks::error::{TaskFileError, TaskFileErrors};
use crate::tasks::words::line_words;

/// The shipped chain task set.
pub const SHIPPED_CHAIN_TASKS: &str = include_str!("../../../tasks/chain.txt");

/// The longest chain accepted.
pub const MAX_LENGTH: usize = 1000;

/// One chain task: a name and a length.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChainTask {
    /// Its name.
    pub name: String,
    /// Positions on the line.
    pub length: usize,
}

/// A parsed chain task file: source tasks in file order and the target task.
pub type ChainTaskSet = SourcesAndTarget<ChainTask>;

/// True if the first word outside comments starts a chain statement.
pub fn opens_as_chain_file(text: &str) -> bool {
    statements(text)
        .next()
        .is_some_and(|(_, words)| matches!(words[0].1, "chain-source" | "chain-target"))
}

/// Parses a chain task file; every error is located.
pub fn parse_chain_file(text: &str, file: &Path) -> Result<ChainTaskSet, TaskFileErrors> {
    let mut errors = Vec::new();
    let mut error = |line: usize, column: usize, reason: String| {
        errors.push(TaskFileError::new(file, line, column, reason))
    };
    let (mut sources, mut target): (Vec<ChainTask>, Option<ChainTask>) = (Vec::new(), None);
    for (line, words) in statements(text) {
        let (column, keyword) = words[0];
        if !matches!(keyword, "chain-source" | "chain-target") {
            error(line, column, format!("unknown statement `{keyword}`: expected `chain-source NAME LENGTH` or `chain-target NAME LENGTH`"));
            continue;
        }
        if words.len() != 3 {
            error(
                line,
                column,
                format!(
                    "`{keyword}` takes a name and a length, found {} words after it",
                    words.len() - 1
                ),
            );
            continue;
        }
        let (name_column, name) = words[1];
        let (length_column, length) = words[2];
        let length = match length.parse::<usize>() {
            Ok(length) if (2..=MAX_LENGTH).contains(&length) => length,
            _ => {
                error(
                    line,
                    length_column,
                    format!("length `{length}` is not a whole number in 2..={MAX_LENGTH}"),
                );
                continue;
            }
        };
        let seen = sources
            .iter()
            .chain(target.as_ref())
            .any(|task| task.name == name);
        if seen {
            error(line, name_column, format!("task `{name}` is named twice"));
            continue;
        }
        let task = ChainTask {
            name: name.to_string(),
            length,
        };
        if keyword == "chain-source" {
            sources.push(task);
        } else if target.is_some() {
            error(
                line,
                column,
                "a second `chain-target`: a chain task set has one target".into(),
            );
        } else {
            target = Some(task);
        }
    }
    let last_line = text.lines().count().max(1);
    if sources.is_empty() {
        error(
            last_line,
            1,
            "no `chain-source` line: a task set needs at least one source".into(),
        );
    }
    if target.is_none() {
        error(
            last_line,
            1,
            "no `chain-target` line: a task set needs a target".into(),
        );
    }
    match target {
        Some(target) if errors.is_empty() => Ok(ChainTaskSet { sources, target }),
        _ => Err(TaskFileErrors(errors)),
    }
}

/// The non-empty lines outside comments: 1-based line number and the line's words.
fn statements(text: &str) -> impl Iterator<Item = (usize, Vec<(usize, &str)>)> {
    text.lines()
        .enumerate()
        .map(|(index, line)| (index + 1, line_words(line)))
        .filter(|(_, words)| !words.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_parses() {
        let set = parse_chain_file(SHIPPED_CHAIN_TASKS, Path::new("chain.txt")).unwrap();
        assert!(set.sources.len() >= 3);
        assert!(set
            .sources
            .iter()
            .all(|task| task.length < set.target.length));
    }

    #[test]
    fn errors_are_located() {
        let text = "chain-source a 3\n  chain-source a 4\nchain-source b x\nchain-walk c 2\n";
        let errors = parse_chain_file(text, Path::new("f.txt"))
            .unwrap_err()
            .to_string();
        for expected in [
            "f.txt:2:16: task `a` is named twice",
            "f.txt:3:16: length `x` is not a whole number in 2..=1000",
            "f.txt:4:1: unknown statement `chain-walk`",
            "f.txt:4:1: no `chain-target` line",
        ] {
            assert!(errors.contains(expected), "{expected} not in:\n{errors}");
        }
    }
}
