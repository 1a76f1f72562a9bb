//! `cursus experiment`: flags → `cursus_lab::experiment::run_experiment` → the summary on
//! stdout. Progress logs (per seed and phase) go to stderr at info level; the driver's per-node lines
//! are kept at warn.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_common::config_file::{ConfigFile, Overlay};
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
    /// Run seeds: `1-10`, `1,2,3` or a mix [default: 1-5].
    #[arg(long)]
    seeds: Option<String>,
    /// `all` or comma-separated generator names [default: all].
    #[arg(long)]
    generators: Option<String>,
    /// Generators of figures 6.5–6.8 and Table 6.1 [default: SourceTaskUtilityLazyDFS,RegretBeamSearch,PolicyChangeDFS].
    #[arg(long)]
    compare: Option<String>,
    /// Budget unit: steps or episodes [default: episodes for Block Dude, steps otherwise].
    #[arg(long)]
    budget_unit: Option<String>,
    /// Budget grid, comma separated (suffix k, M, G allowed) [default: 20 points up to the tree's cost].
    #[arg(long)]
    budgets: Option<String>,
    /// Fixed budget of the learning curves [default: Block Dude 200k, KeyCorridor 80M].
    #[arg(long)]
    fixed_budget: Option<String>,
    /// Local evaluation threads (tree and test phase) [default: all cores, at most 256] [range: 1..=256].
    #[arg(long)]
    workers: Option<usize>,
    /// Policy cache directory [default: .cursus/cache].
    #[arg(long)]
    cache_dir: Option<PathBuf>,
    /// Output directory [default: .cursus/experiments/<domain>-<id>].
    #[arg(long)]
    output: Option<PathBuf>,
    /// N of the jumpstart metric (mean return of the first N test episodes) [default: 10].
    #[arg(long)]
    jumpstart_episodes: Option<u32>,
}

impl ExperimentArgs {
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

    fn experiment_options(&self) -> ExperimentOptions {
        ExperimentOptions {
            seeds: self.seeds.clone(),
            generators: self.generators.clone(),
            budgets: self.budgets.clone(),
            fixed_budget: self.fixed_budget.clone(),
            compare: self.compare.clone(),
            output: self.output.clone(),
            jumpstart_episodes: self.jumpstart_episodes,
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
    let config = match ExperimentConfig::resolve(run_options, args.experiment_options()) {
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
