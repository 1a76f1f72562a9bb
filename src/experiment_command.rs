//! `cursus experiment`: flags → `cursus_lab::experiment::run_experiment` → the summary on
//! stdout. Progress logs (per seed and phase) go to stderr at info level; the driver's per-node lines
//! are kept at warn.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_common::config_file::{ConfigFile, Overlay};
use cursus_common::help_heading as heading;
use cursus_coordinator::run_config::RunOptions;
use cursus_lab::experiment::{run_experiment, ExperimentConfig, ExperimentOptions};

use crate::logging;
use crate::task_args::TaskArgs;

/// Options of `cursus experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// TOML configuration file of the run settings (as `cursus run --config`).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    problem: TaskArgs,
    /// Budget unit: steps or episodes [default: episodes for Block Dude, steps otherwise].
    #[arg(long, help_heading = heading::SEARCH)]
    budget_unit: Option<String>,
    /// Local evaluation threads (tree and test phase) [default: all cores, at most 256] [range: 1..=256].
    #[arg(long, help_heading = heading::EVALUATION)]
    workers: Option<usize>,
    /// Policy cache directory [default: .cursus/cache].
    #[arg(long, help_heading = heading::CACHE_AND_OUTPUT)]
    cache_dir: Option<PathBuf>,
    #[command(flatten)]
    experiment: ExperimentOptions,
}

impl ExperimentArgs {
    /// The run settings the experiment shares with `cursus run`, as the flags give them.
    fn run_options(&self) -> RunOptions {
        RunOptions {
            domain: self.problem.domain.clone(),
            tasks: self.problem.tasks.clone(),
            sources: self.problem.sources.clone(),
            budget_unit: self.budget_unit.clone(),
            max_length: self.problem.max_length,
            workers: self.workers,
            cache_dir: self.cache_dir.clone(),
            ..Default::default()
        }
    }
}

/// Runs `cursus experiment`.
pub fn experiment(args: ExperimentArgs, log_format: &str) -> ExitCode {
    logging::init(log_format, "warn,cursus_lab::experiment=info");
    let run_options = match &args.config {
        Some(path) => match RunOptions::from_file(path) {
            Ok(file) => file.overridden_by(args.run_options()),
            Err(error) => return fail(&error),
        },
        None => args.run_options(),
    };
    let config = match ExperimentConfig::resolve(run_options, args.experiment) {
        Ok(config) => config,
        Err(error) => return fail(&error),
    };
    let runtime = crate::runtime::new();
    match runtime.block_on(run_experiment(&config)) {
        Ok(report) => {
            print!("{report}");
            ExitCode::SUCCESS
        }
        Err(error) => fail(&error),
    }
}

fn fail(error: &dyn std::fmt::Display) -> ExitCode {
    eprintln!("error: {error}");
    ExitCode::from(2)
}
