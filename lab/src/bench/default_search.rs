//! Part of section 6: the default search (`cursus run`, Block Dude, its default budget) as a user
//! runs it, in processes started from the `cursus` executable: `cursus run --workers 1` against
//! `cursus coordinator` with one `cursus worker` (issue 25, item 5: within 1.2× of the local run).
//! Each is timed from its start to the moment it prints its result (`best curriculum: …`), so the
//! coordinator's finish linger, which comes after the result, is not counted; process start-up,
//! the worker's connection and every policy's round trip are. Runs alternate, each from an empty
//! cache, and the medians are compared.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use serde::Serialize;

/// Runs of each kind.
pub const RUNS: usize = 5;
/// The goal: served ÷ local.
pub const SERVED_OVER_LOCAL_TARGET: f64 = 1.2;

/// The figures: seconds to the result of every run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DefaultSearchFigures {
    /// `cursus run --workers 1`.
    pub local: Vec<f64>,
    /// `cursus coordinator` + one `cursus worker`.
    pub served: Vec<f64>,
}

impl DefaultSearchFigures {
    /// Median of the local runs.
    pub fn local_median(&self) -> f64 {
        median(&self.local)
    }

    /// Median of the served runs.
    pub fn served_median(&self) -> f64 {
        median(&self.served)
    }

    /// Served median ÷ local median.
    pub fn served_over_local(&self) -> f64 {
        self.served_median() / self.local_median().max(f64::MIN_POSITIVE)
    }
}

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Why a run could not be timed.
#[derive(Debug, thiserror::Error)]
pub enum DefaultSearchError {
    /// A process could not be started or a scratch directory made.
    #[error("default search bench: {0}")]
    Io(#[from] std::io::Error),
    /// A process ended without printing its result.
    #[error("`cursus {command}` ended without printing `best curriculum:` ({status})")]
    NoResult {
        /// The subcommand.
        command: &'static str,
        /// Its exit status.
        status: std::process::ExitStatus,
    },
}

/// [`RUNS`] local and served runs, alternating.
pub fn time_default_search(
    cursus_binary: &Path,
) -> Result<DefaultSearchFigures, DefaultSearchError> {
    let mut figures = DefaultSearchFigures {
        local: Vec::with_capacity(RUNS),
        served: Vec::with_capacity(RUNS),
    };
    for _ in 0..RUNS {
        figures.local.push(local_run(cursus_binary)?);
        figures.served.push(served_run(cursus_binary)?);
    }
    Ok(figures)
}

/// Seconds from `started` to the `best curriculum:` line of `child` (its stdout piped); waits
/// for it to exit.
fn seconds_to_result(
    mut child: Child,
    name: &'static str,
    started: Instant,
) -> Result<f64, DefaultSearchError> {
    let stdout = child.stdout.take().expect("stdout is piped");
    let mut seconds = None;
    for line in BufReader::new(stdout).lines() {
        if line?.starts_with("best curriculum:") && seconds.is_none() {
            seconds = Some(started.elapsed().as_secs_f64());
        }
    }
    let status = child.wait()?;
    seconds.ok_or(DefaultSearchError::NoResult {
        command: name,
        status,
    })
}

/// `cursus SUBCOMMAND -q` with its cache and results file in `scratch`, stdout piped.
fn cursus(cursus_binary: &Path, subcommand: &str, scratch: &Path) -> Command {
    let mut command = Command::new(cursus_binary);
    command
        .args([subcommand, "-q", "--cache-dir"])
        .arg(scratch.join("cache"))
        .arg("--output")
        .arg(scratch.join("results.json"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null());
    command
}

fn local_run(cursus_binary: &Path) -> Result<f64, DefaultSearchError> {
    let scratch = tempfile::tempdir()?;
    let started = Instant::now();
    let child = cursus(cursus_binary, "run", scratch.path())
        .args(["--workers", "1"])
        .spawn()?;
    seconds_to_result(child, "run", started)
}

fn served_run(cursus_binary: &Path) -> Result<f64, DefaultSearchError> {
    let scratch = tempfile::tempdir()?;
    // A free port: bound, read, released (the coordinator binds it a moment later).
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let token = "bench-default-search-token-0123456789";
    let started = Instant::now();
    let coordinator = cursus(cursus_binary, "coordinator", scratch.path())
        .args(["--listen", &format!("127.0.0.1:{port}")])
        .env("CURSUS_TOKEN", token)
        .spawn()?;
    let mut worker = Command::new(cursus_binary)
        .args([
            "worker",
            "-q",
            "--coordinator",
            &format!("http://127.0.0.1:{port}"),
        ])
        .env("CURSUS_TOKEN", token)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()?;
    let seconds = seconds_to_result(coordinator, "coordinator", started);
    if seconds.is_err() {
        let _ = worker.kill();
    }
    worker.wait()?;
    seconds
}
