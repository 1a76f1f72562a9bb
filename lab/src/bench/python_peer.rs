//! Section 2: the Python MiniGrid peer, run from the benchmark itself.
//!
//! 1. Find the `bench/` directory holding `minigrid_peer.py` and `requirements.txt` (see
//!    [`locate_bench_dir`] for the order tried).
//! 2. Make a virtualenv (default `.cursus/bench-venv`) with `python3 -m venv` unless it exists, and
//!    `pip install -r bench/requirements.txt` into it unless it already holds exactly these
//!    requirements (a stamp file in the virtualenv records the installed requirements text).
//! 3. Run `minigrid_peer.py --seconds S` with the virtualenv's python and read its JSON line.
//!
//! Any failure is a [`PythonPeerError`], which the report prints as the reason the peer (and the
//! Rust/Python ratio) was skipped; it never fails the other sections.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// The peer script's file name inside the bench directory.
pub const PEER_SCRIPT: &str = "minigrid_peer.py";
/// The requirements file's name inside the bench directory.
pub const REQUIREMENTS_FILE: &str = "requirements.txt";
/// Where the virtualenv records the requirements it was installed with.
const REQUIREMENTS_STAMP: &str = "cursus-installed-requirements.txt";
/// Target ratio of Rust to Python KeyCorridor steps per second.
pub const TARGET_RATIO: f64 = 1000.0;

/// Where the peer runs.
#[derive(Debug, Clone, PartialEq)]
pub struct PythonPeerOptions {
    /// The bench directory; `None` finds it with [`locate_bench_dir`].
    pub bench_dir: Option<PathBuf>,
    /// The virtualenv directory.
    pub venv_dir: PathBuf,
    /// How long the peer learns.
    pub duration: Duration,
}

/// What the peer printed (its JSON line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeerMeasurement {
    /// Steps taken.
    pub steps: u64,
    /// Seconds it ran.
    pub seconds: f64,
    /// Steps per second.
    pub steps_per_second: f64,
    /// Episodes finished.
    pub episodes: u64,
    /// States in its Q dictionary.
    pub table_entries: u64,
}

/// Section 2's result: the peer's figure and the ratio, or why it was skipped.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "kebab-case")]
pub enum PythonPeerReport {
    /// The peer ran.
    Measured {
        /// Its figures.
        peer: PeerMeasurement,
        /// The Rust KeyCorridor rate it is compared with (steps per CPU second).
        rust_steps_per_second: f64,
        /// Rust / Python.
        ratio: f64,
        /// The target ratio.
        target_ratio: f64,
        /// The virtualenv's python.
        python: PathBuf,
    },
    /// The peer could not run.
    Skipped {
        /// Why.
        reason: String,
    },
}

/// Why the Python peer could not run.
#[derive(Debug, thiserror::Error)]
pub enum PythonPeerError {
    /// No bench directory was found.
    #[error("no bench directory with {PEER_SCRIPT} and {REQUIREMENTS_FILE} found (tried {tried}); pass --bench-dir")]
    BenchDirNotFound {
        /// The directories tried.
        tried: String,
    },
    /// A command could not be started (e.g. python3 is not installed).
    #[error("cannot start `{command}`: {source}")]
    Spawn {
        /// The command line.
        command: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A command exited with an error.
    #[error("`{command}` failed ({status}): {stderr_tail}")]
    Failed {
        /// The command line.
        command: String,
        /// Its exit status.
        status: std::process::ExitStatus,
        /// The end of its standard error.
        stderr_tail: String,
    },
    /// The stamp file could not be written.
    #[error("cannot write {path}: {source}")]
    Stamp {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The requirements file could not be read.
    #[error("cannot read {path}: {source}")]
    Requirements {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The peer's output holds no JSON line with its figures.
    #[error("the peer printed no JSON line with steps_per_second: {output:?}")]
    NoFigures {
        /// What it printed.
        output: String,
    },
}

/// Finds the bench directory: `explicit` if given; else the first of `./bench`, then `bench/` in
/// each ancestor of the current directory, then in each ancestor of the executable (a
/// `target/release/cursus` inside the checkout), then the checkout this binary was built from —
/// that holds `minigrid_peer.py` and `requirements.txt`.
pub fn locate_bench_dir(explicit: Option<&Path>) -> Result<PathBuf, PythonPeerError> {
    if let Some(dir) = explicit {
        return if is_bench_dir(dir) {
            Ok(dir.to_path_buf())
        } else {
            Err(PythonPeerError::BenchDirNotFound {
                tried: dir.display().to_string(),
            })
        };
    }
    let mut candidates = Vec::new();
    if let Ok(current) = std::env::current_dir() {
        candidates.extend(current.ancestors().map(|dir| dir.join("bench")));
    }
    if let Ok(executable) = std::env::current_exe() {
        candidates.extend(executable.ancestors().skip(1).map(|dir| dir.join("bench")));
    }
    let built_from = Path::new(env!("CARGO_MANIFEST_DIR"));
    if let Some(checkout) = built_from.parent() {
        candidates.push(checkout.join("bench"));
    }
    candidates
        .iter()
        .find(|dir| is_bench_dir(dir))
        .cloned()
        .ok_or_else(|| PythonPeerError::BenchDirNotFound {
            tried: "./bench, bench/ beside each ancestor of the current directory and of the executable, and the build checkout".to_string(),
        })
}

fn is_bench_dir(dir: &Path) -> bool {
    dir.join(PEER_SCRIPT).is_file() && dir.join(REQUIREMENTS_FILE).is_file()
}

/// Sets up the virtualenv and runs the peer; returns the virtualenv's python and the figures.
pub fn run_peer(
    options: &PythonPeerOptions,
) -> Result<(PathBuf, PeerMeasurement), PythonPeerError> {
    let bench_dir = locate_bench_dir(options.bench_dir.as_deref())?;
    let python = prepare_venv(&options.venv_dir, &bench_dir.join(REQUIREMENTS_FILE))?;
    let mut command = Command::new(&python);
    command
        .arg(bench_dir.join(PEER_SCRIPT))
        .arg("--seconds")
        .arg(format!("{:.3}", options.duration.as_secs_f64()));
    let output = run(&mut command)?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let measurement = parse_peer_output(&stdout)?;
    Ok((python, measurement))
}

/// The peer's figures from its standard output (the last line that parses).
pub fn parse_peer_output(stdout: &str) -> Result<PeerMeasurement, PythonPeerError> {
    stdout
        .lines()
        .rev()
        .find_map(|line| serde_json::from_str::<PeerMeasurement>(line.trim()).ok())
        .ok_or_else(|| PythonPeerError::NoFigures {
            output: stdout.chars().take(400).collect(),
        })
}

/// Creates the virtualenv if needed and installs the requirements unless the stamp matches;
/// returns its python.
fn prepare_venv(venv_dir: &Path, requirements: &Path) -> Result<PathBuf, PythonPeerError> {
    let python = venv_dir.join("bin").join("python");
    if !python.is_file() {
        run(Command::new("python3").arg("-m").arg("venv").arg(venv_dir))?;
    }
    let wanted =
        std::fs::read_to_string(requirements).map_err(|source| PythonPeerError::Requirements {
            path: requirements.to_path_buf(),
            source,
        })?;
    let stamp = venv_dir.join(REQUIREMENTS_STAMP);
    if std::fs::read_to_string(&stamp).ok().as_deref() != Some(wanted.as_str()) {
        run(Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "-r",
            ])
            .arg(requirements))?;
        std::fs::write(&stamp, &wanted).map_err(|source| PythonPeerError::Stamp {
            path: stamp.clone(),
            source,
        })?;
    }
    Ok(python)
}

/// Runs a command to its end; an exit status other than success is an error.
fn run(command: &mut Command) -> Result<Output, PythonPeerError> {
    let command_line = format!("{command:?}").replace('"', "");
    let output = command.output().map_err(|source| PythonPeerError::Spawn {
        command: command_line.clone(),
        source,
    })?;
    if output.status.success() {
        return Ok(output);
    }
    let stderr = String::from_utf8_lossy(&output.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    Err(PythonPeerError::Failed {
        command: command_line,
        status: output.status,
        stderr_tail: lines[lines.len().saturating_sub(3)..].join(" | "),
    })
}

/// Runs the peer and compares it with the Rust rate; a failure becomes [`PythonPeerReport::Skipped`].
pub fn python_peer_section(
    options: &PythonPeerOptions,
    rust_steps_per_second: f64,
) -> PythonPeerReport {
    match run_peer(options) {
        Ok((python, peer)) => PythonPeerReport::Measured {
            ratio: rust_steps_per_second / peer.steps_per_second.max(1e-9),
            rust_steps_per_second,
            target_ratio: TARGET_RATIO,
            peer,
            python,
        },
        Err(error) => PythonPeerReport::Skipped {
            reason: error.to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peer_json_line_is_found_after_other_output() {
        let stdout = "warming up\n{\"steps\": 5000, \"seconds\": 2.5, \"steps_per_second\": 2000.0, \"episodes\": 12, \"table_entries\": 300, \"mean_return_last_100\": -380.0}\n";
        let figures = parse_peer_output(stdout).unwrap();
        assert_eq!(figures.steps, 5000);
        assert_eq!(figures.steps_per_second, 2000.0);
        assert_eq!(figures.table_entries, 300);
        assert!(matches!(
            parse_peer_output("Traceback ..."),
            Err(PythonPeerError::NoFigures { .. })
        ));
    }

    #[test]
    fn the_checkout_bench_dir_is_found_and_a_wrong_one_refused() {
        let found = locate_bench_dir(None).unwrap();
        assert!(found.join(PEER_SCRIPT).is_file());
        let empty = tempfile::tempdir().unwrap();
        assert!(matches!(
            locate_bench_dir(Some(empty.path())),
            Err(PythonPeerError::BenchDirNotFound { .. })
        ));
    }

    #[test]
    fn a_missing_interpreter_is_a_skip_with_a_reason() {
        let empty = tempfile::tempdir().unwrap();
        let bench_dir = tempfile::tempdir().unwrap();
        std::fs::write(bench_dir.path().join(PEER_SCRIPT), "").unwrap();
        std::fs::write(bench_dir.path().join(REQUIREMENTS_FILE), "").unwrap();
        // A "virtualenv" whose python is not executable: running it fails to start.
        let venv = empty.path().join("venv");
        std::fs::create_dir_all(venv.join("bin")).unwrap();
        std::fs::write(venv.join("bin").join("python"), "not a program").unwrap();
        let report = python_peer_section(
            &PythonPeerOptions {
                bench_dir: Some(bench_dir.path().to_path_buf()),
                venv_dir: venv,
                duration: Duration::from_millis(10),
            },
            1e7,
        );
        let PythonPeerReport::Skipped { reason } = report else {
            panic!("expected a skip, got {report:?}");
        };
        assert!(reason.contains("cannot start"), "{reason}");
    }
}
