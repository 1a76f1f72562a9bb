//! `cursus bench`: flags → `cursus_lab::bench::run_bench` → the report, as text or one
//! JSON object on stdout. Progress goes to stderr as each section starts.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_lab::bench::{run_bench, BenchOptions, BenchSection};

use crate::logging;

/// Options of `cursus bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Run one section only: learning, python, search, tree, cache, grpc, cluster or study.
    #[arg(long)]
    only: Option<BenchSection>,
    /// Seconds of each timed measurement (each learner, the Python peer); the tree sections are fixed work [range: 0.001..=3600].
    #[arg(long, default_value_t = 5.0, value_parser = measurement_seconds)]
    seconds: f64,
    /// Virtualenv of the Python peer (created with `python3 -m venv` if absent).
    #[arg(long, default_value = ".cursus/bench-venv")]
    venv: PathBuf,
    /// Directory holding minigrid_peer.py and requirements.txt [default: ./bench, or bench/ beside an
    /// ancestor of the current directory or of the executable, or the checkout built from].
    #[arg(long)]
    bench_dir: Option<PathBuf>,
    /// Worker counts of the tree section, comma separated (the first is the speed-up base) [range: 1..=256 each].
    #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = tree_worker_count)]
    tree_workers: Vec<usize>,
    /// Where the cluster section keeps the recorded Block Dude and KeyCorridor trees (evaluated once, then reused).
    #[arg(long, default_value = ".cursus/bench")]
    recorded_dir: PathBuf,
    /// The recorded study the study section replays: a nodes.csv of `cursus experiment` [default: keycorridor-50-nodes.csv in the bench directory].
    #[arg(long)]
    recorded_study: Option<PathBuf>,
}

/// Longest accepted `--seconds`: one hour.
const MAX_MEASUREMENT_SECONDS: f64 = 3600.0;

/// `--seconds`: a number of seconds in 0.001..=3600.
fn measurement_seconds(text: &str) -> Result<f64, String> {
    let seconds: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    if (0.001..=MAX_MEASUREMENT_SECONDS).contains(&seconds) {
        Ok(seconds)
    } else {
        Err(format!(
            "{seconds} is out of range: expected seconds in 0.001..={MAX_MEASUREMENT_SECONDS}"
        ))
    }
}

/// One `--tree-workers` count: a whole number in 1..=256.
fn tree_worker_count(text: &str) -> Result<usize, String> {
    let max = cursus_common::evaluation_threads::MAX_THREADS;
    match text.trim().parse::<usize>() {
        Ok(count) if (1..=max).contains(&count) => Ok(count),
        _ => Err(format!(
            "`{text}` is out of range: expected a whole number in 1..={max}"
        )),
    }
}

/// Runs `cursus bench`.
pub fn bench(args: BenchArgs, log_format: &str) -> ExitCode {
    logging::init(log_format, "warn");
    let options = BenchOptions {
        seconds: args.seconds,
        only: args.only,
        venv_dir: args.venv,
        bench_dir: args.bench_dir,
        tree_workers: args.tree_workers,
        cursus_binary: std::env::current_exe().ok(),
        recorded_dir: args.recorded_dir,
        recorded_study: args.recorded_study,
    };
    let runtime = crate::runtime::new();
    let mut on_section = |section: BenchSection| eprintln!("cursus bench: {} …", section.name());
    match runtime.block_on(run_bench(&options, &mut on_section)) {
        Ok(report) if args.json => {
            println!("{}", serde_json::to_string(&report).expect("plain data"));
            ExitCode::SUCCESS
        }
        Ok(report) => {
            print!("{report}");
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::from(2)
        }
    }
}
