//! `cursus tasks check`: parse task files of any format, collect every located error, and solve
//! each valid task by breadth-first search over its full state.

use std::path::Path;
use std::sync::Arc;

use crate::env::blockdude::{BlockDude, DEFAULT_MAX_STEPS};
use crate::env::keycorridor::{KeyCorridor, KeyCorridorConfig};
use crate::env::Environment;
use crate::synthetic::parse_synthetic_file;
use crate::tasks::blockdude_file::{parse_blockdude_file, BlockDudeRole};
use crate::tasks::error::{TaskFileError, TaskFileErrors};
use crate::tasks::keycorridor_file::parse_keycorridor_file;
use crate::tasks::solver::{minimum_steps, SolveOutcome};

/// The most states the solver explores per task before giving up.
pub const SOLVER_STATE_LIMIT: usize = 20_000_000;

/// The formats `tasks check` understands, told apart by their first statement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskFileKind {
    /// `[name] width=.. height=..` sections.
    BlockDude,
    /// `source NAME room_size ..` statements.
    KeyCorridor,
    /// `sources A B ..` first.
    Synthetic,
}

impl TaskFileKind {
    /// The format of `text`, from its first line that is neither blank nor a comment.
    pub fn detect(text: &str) -> Option<Self> {
        let first = text
            .lines()
            .map(str::trim)
            .find(|line| !line.is_empty() && !line.starts_with("# ") && *line != "#")?;
        let word = first.split_whitespace().next()?;
        match word {
            _ if first.starts_with('[') => Some(TaskFileKind::BlockDude),
            "sources" => Some(TaskFileKind::Synthetic),
            "source" | "target" | "target_training_seeds" | "target_test_seeds" => {
                Some(TaskFileKind::KeyCorridor)
            }
            _ => None,
        }
    }
}

/// One checked task (a map, or one KeyCorridor layout).
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedTask {
    /// Name (KeyCorridor: class and seed).
    pub name: String,
    /// Its role in the task set.
    pub role: String,
    /// `W×H`.
    pub size: String,
    /// The solver's answer (`None` for the synthetic domain, which has no environment).
    pub solution: Option<SolveOutcome>,
}

/// Parses and solves every task of one file; every parse error is returned, located.
pub fn check_file(path: &Path) -> Result<(TaskFileKind, Vec<CheckedTask>), TaskFileErrors> {
    let located = |reason: String| {
        TaskFileErrors(vec![TaskFileError {
            file: path.to_path_buf(),
            line: 1,
            column: 1,
            reason,
        }])
    };
    let text = std::fs::read_to_string(path)
        .map_err(|error| located(format!("cannot read the file: {error}")))?;
    let kind = TaskFileKind::detect(&text).ok_or_else(|| {
        located("unknown task-file format: expected a Block Dude map header `[name] ...`, a KeyCorridor `source`/`target` statement, or a synthetic `sources` line".into())
    })?;
    let tasks = match kind {
        TaskFileKind::BlockDude => parse_blockdude_file(&text, path)?
            .into_iter()
            .map(|task| {
                let map = Arc::new(task.map);
                let mut env = BlockDude::new(map.clone(), DEFAULT_MAX_STEPS);
                CheckedTask {
                    name: map.name().to_string(),
                    role: match task.role {
                        BlockDudeRole::Source(index) => format!("source {index}"),
                        BlockDudeRole::Target => "target".into(),
                        BlockDudeRole::Unassigned => "spare".into(),
                    },
                    size: format!("{}x{}", map.width(), map.height()),
                    solution: Some(minimum_steps(&mut env, 0, SOLVER_STATE_LIMIT)),
                }
            })
            .collect(),
        TaskFileKind::KeyCorridor => {
            let set = parse_keycorridor_file(&text, path)?;
            let mut tasks = Vec::new();
            let mut layout =
                |name: &str, role: &str, room_size: usize, num_rows: usize, seed: u64| {
                    let config = KeyCorridorConfig {
                        room_size,
                        num_rows,
                        max_steps: 400,
                    };
                    let mut env = KeyCorridor::new(config);
                    env.reset(seed);
                    let (width, height) = ((room_size - 1) * 3 + 1, (room_size - 1) * num_rows + 1);
                    tasks.push(CheckedTask {
                        name: format!("{name} seed {seed}"),
                        role: role.to_string(),
                        size: format!("{width}x{height}"),
                        solution: Some(minimum_steps(&mut env, seed, SOLVER_STATE_LIMIT)),
                    });
                };
            for (index, source) in set.sources.iter().enumerate() {
                for &seed in &source.layout_seeds {
                    layout(
                        &source.name,
                        &format!("source {index}"),
                        source.room_size,
                        source.num_rows,
                        seed,
                    );
                }
            }
            for &seed in &set.target_training_seeds {
                layout(
                    &set.target_name,
                    "target training",
                    set.target_room_size,
                    set.target_num_rows,
                    seed,
                );
            }
            for &seed in &set.target_test_seeds {
                layout(
                    &set.target_name,
                    "target test",
                    set.target_room_size,
                    set.target_num_rows,
                    seed,
                );
            }
            tasks
        }
        TaskFileKind::Synthetic => parse_synthetic_file(&text, path)?
            .sources
            .into_iter()
            .enumerate()
            .map(|(index, name)| CheckedTask {
                name,
                role: format!("source {index}"),
                size: "-".into(),
                solution: None,
            })
            .collect(),
    };
    Ok((kind, tasks))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_are_detected() {
        assert_eq!(
            TaskFileKind::detect("# c\n\n[pit] width=1 height=1\n"),
            Some(TaskFileKind::BlockDude)
        );
        assert_eq!(
            TaskFileKind::detect("sources a b\n"),
            Some(TaskFileKind::Synthetic)
        );
        assert_eq!(
            TaskFileKind::detect("source S3R1 room_size 3\n"),
            Some(TaskFileKind::KeyCorridor)
        );
        assert_eq!(TaskFileKind::detect("hello\n"), None);
    }

    #[test]
    fn shipped_files_check_and_solve() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks");
        let (kind, tasks) = check_file(&root.join("blockdude-maps.txt")).unwrap();
        assert_eq!((kind, tasks.len()), (TaskFileKind::BlockDude, 36));
        let pit = tasks.iter().find(|task| task.name == "pit").unwrap();
        assert_eq!(
            pit.solution.as_ref().and_then(SolveOutcome::steps),
            Some(10)
        );
        let (kind, tasks) = check_file(&root.join("keycorridor.txt")).unwrap();
        assert_eq!(
            (kind, tasks.len()),
            (TaskFileKind::KeyCorridor, 15 + 5 + 15)
        );
        assert!(tasks.iter().all(|task| task
            .solution
            .as_ref()
            .and_then(SolveOutcome::steps)
            .is_some()));
    }

    #[test]
    fn unreadable_and_unknown_files_are_located_errors() {
        let errors = check_file(Path::new("/no/such/file")).unwrap_err();
        assert!(errors
            .to_string()
            .starts_with("/no/such/file:1:1: cannot read the file"));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.txt");
        std::fs::write(&path, "bogus\n").unwrap();
        assert!(check_file(&path)
            .unwrap_err()
            .to_string()
            .contains("unknown task-file format"));
    }
}
