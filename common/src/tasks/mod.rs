//! What every task-file format shares: located errors, `cursus tasks check`, and the breadth-first
//! solver. Each format and its parser live with their domain (`domain::*::task_file`).
//!
//! - [`error`]: the located parse error shared by every task-file format, and reading a file.
//! - [`words`]: the words of a line, with columns, for the word-based formats and Block Dude's
//!   headers.
//! - [`check`]: `cursus tasks check` (detect the format, collect errors, solve each task).
//! - [`checked_task`]: what the check reports of one task (each domain makes them).
//! - [`solver`]: minimum solution length by breadth-first search over the full state, bounded.
//! - [`file_budget`]: the bound of one file's check, all its searches together.
//! - `fuzzing` (tests only): the seeded configuration, checks and mutations of the parsers'
//!   property tests.

pub mod check;
pub mod checked_task;
pub mod error;
pub mod file_budget;
#[cfg(test)]
pub(crate) mod fuzzing;
pub mod solver;
pub mod words;
