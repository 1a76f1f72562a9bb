//! Task files: the human-editable formats of the shipped task sets, their parsers (errors located
//! by file, line and column), and the breadth-first solver behind `cursus tasks check`.
//!
//! - [`error`]: the located parse error shared by every task-file format.
//! - [`blockdude_file`]: Block Dude map files (`tasks/blockdude-maps.txt`).
//! - [`keycorridor_file`]: KeyCorridor task-set files (`tasks/keycorridor.txt`).
//! - [`check`]: `cursus tasks check` (detect the format, collect errors, solve each task).
//! - [`solver`]: minimum solution length by breadth-first search over the full state, bounded.
//! - `fuzzing` (tests only): the seeded configuration and checks of the parsers' property tests.

pub mod blockdude_file;
pub mod check;
pub mod error;
#[cfg(test)]
pub(crate) mod fuzzing;
pub mod keycorridor_file;
pub mod solver;
