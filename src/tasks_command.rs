//! `cursus tasks check FILE...`: prints every error (file:line:column: reason) or, per valid task,
//! its name, role, size and minimum solution length, each solver search within
//! `--max-states` / `--max-memory` and each file's searches together within `--max-file-states`
//! (the tasks after that are listed as not searched, and a line says how many).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_common::tasks::check::check_file;
use cursus_common::tasks::file_budget::FileBudget;
use cursus_common::tasks::solver::{SolveOutcome, SolverLimit, SolverLimits};

/// Options of `cursus tasks check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Task files (Block Dude maps, KeyCorridor task sets, synthetic sets).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// The most distinct states the solver discovers per task before it gives up.
    #[arg(long, default_value_t = SolverLimits::DEFAULT_MAX_STATES)]
    max_states: usize,
    /// The most memory the solver's states may take per task (estimated), in bytes or with a
    /// suffix K, M, G (KiB, MiB, GiB), e.g. 512M.
    #[arg(long, default_value = "512M", value_parser = parse_memory_size)]
    max_memory: usize,
    /// The most distinct states all of one file's searches discover together; the tasks after
    /// that are not searched (and listed so).
    #[arg(long, default_value_t = FileBudget::DEFAULT_MAX_FILE_STATES)]
    max_file_states: usize,
}

/// `512M` → 512 MiB; a plain number is bytes.
fn parse_memory_size(text: &str) -> Result<usize, String> {
    let trimmed = text.trim();
    let (digits, unit) = match trimmed.char_indices().last() {
        Some((i, 'k' | 'K')) => (&trimmed[..i], 1usize << 10),
        Some((i, 'm' | 'M')) => (&trimmed[..i], 1 << 20),
        Some((i, 'g' | 'G')) => (&trimmed[..i], 1 << 30),
        _ => (trimmed, 1),
    };
    digits
        .parse::<usize>()
        .ok()
        .and_then(|value| value.checked_mul(unit))
        .filter(|&bytes| bytes > 0)
        .ok_or_else(|| {
            format!("`{text}` is not a memory size: write a whole number of bytes above 0, or use a suffix K, M or G (e.g. 512M)")
        })
}

/// Checks each file; exit code 1 if any file has errors.
pub fn check(args: &CheckArgs) -> ExitCode {
    let limits = SolverLimits {
        max_states: args.max_states,
        max_memory: args.max_memory,
    };
    let mut failed = false;
    for path in &args.files {
        let budget = FileBudget::new(limits, args.max_file_states);
        match check_file(path, &budget) {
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
                        None => format!("no environment in Cursus ({})", kind.name()),
                        Some(SolveOutcome::Solved {
                            steps,
                            states_explored,
                        }) => {
                            format!("solvable in {steps} steps ({states_explored} states explored)")
                        }
                        Some(SolveOutcome::Unsolvable { states_explored }) => {
                            format!("UNSOLVABLE (all {states_explored} reachable states explored)")
                        }
                        Some(SolveOutcome::LimitReached {
                            states_explored,
                            memory_bytes,
                            limit,
                        }) => {
                            let bound = match limit {
                                SolverLimit::States => {
                                    format!("--max-states {}", limits.max_states)
                                }
                                SolverLimit::Memory => format!(
                                    "--max-memory {} bytes; the states took about {memory_bytes}",
                                    limits.max_memory
                                ),
                                SolverLimit::FileStates => format!(
                                    "the rest of the file's --max-file-states {}",
                                    args.max_file_states
                                ),
                            };
                            format!("unknown: search limit reached after {states_explored} states ({bound})")
                        }
                        Some(SolveOutcome::NotSearched) => format!(
                            "not searched: the file's --max-file-states {} were spent",
                            args.max_file_states
                        ),
                    };
                    println!(
                        "  {:width$}  {:16}  {:>7}  {solution}",
                        task.name, task.role, task.size
                    );
                }
                let not_searched = tasks
                    .iter()
                    .filter(|task| task.solution == Some(SolveOutcome::NotSearched))
                    .count();
                if not_searched > 0 {
                    println!(
                        "{}: {not_searched} of {} task(s) not searched: the file's searches reached --max-file-states {} (raise it to check them)",
                        path.display(),
                        tasks.len(),
                        args.max_file_states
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_sizes_take_binary_suffixes_and_refuse_nonsense() {
        assert_eq!(parse_memory_size("4096"), Ok(4096));
        assert_eq!(parse_memory_size("8K"), Ok(8 << 10));
        assert_eq!(parse_memory_size("512M"), Ok(512 << 20));
        assert_eq!(parse_memory_size("2g"), Ok(2 << 30));
        for bad in ["", "0", "M", "-1M", "1.5G", "99999999999999999999G"] {
            assert!(parse_memory_size(bad).is_err(), "{bad:?}");
        }
    }
}
