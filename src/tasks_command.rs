//! `cursus tasks check FILE...`: prints every error (file:line:column: reason) or, per valid task,
//! its name, role, size and minimum solution length.

use std::path::PathBuf;
use std::process::ExitCode;

use cursus_common::tasks::check::{check_file, SOLVER_STATE_LIMIT};
use cursus_common::tasks::solver::SolveOutcome;

/// Checks each file; exit code 1 if any file has errors.
pub fn check(files: &[PathBuf]) -> ExitCode {
    let mut failed = false;
    for path in files {
        match check_file(path) {
            Err(errors) => {
                failed = true;
                for error in &errors.0 {
                    eprintln!("{error}");
                }
                eprintln!("{}: {} error(s)", path.display(), errors.0.len());
            }
            Ok((kind, tasks)) => {
                println!("{}: {kind:?}, {} task(s)", path.display(), tasks.len());
                let width = tasks.iter().map(|task| task.name.len()).max().unwrap_or(0);
                for task in &tasks {
                    let solution = match &task.solution {
                        None => "no environment (synthetic)".to_string(),
                        Some(SolveOutcome::Solved {
                            steps,
                            states_explored,
                        }) => {
                            format!("solvable in {steps} steps ({states_explored} states explored)")
                        }
                        Some(SolveOutcome::Unsolvable { states_explored }) => {
                            format!("UNSOLVABLE (all {states_explored} reachable states explored)")
                        }
                        Some(SolveOutcome::LimitReached { states_explored }) => {
                            format!("unknown: gave up after {states_explored} states (limit {SOLVER_STATE_LIMIT})")
                        }
                    };
                    println!(
                        "  {:width$}  {:16}  {:>7}  {solution}",
                        task.name, task.role, task.size
                    );
                }
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
