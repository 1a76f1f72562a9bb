//! `cursus run`: flags, progress display and the final summary around `cursus_coordinator::run`.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_coordinator::run::{run_local, RunReport};
use cursus_coordinator::run_config::{ConfigError, RunConfig, RunOptions};
use indicatif::{ProgressBar, ProgressStyle};

use crate::logging;
use crate::task_args::TaskArgs;

/// Options of `cursus run` (each overrides the same field of `--config`).
#[derive(Debug, Args)]
pub struct RunArgs {
    /// TOML configuration file (fields as the flags, plus `version = 1` and `[evaluation]`).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    problem: TaskArgs,
    /// Generator, e.g. SourceTaskUtilityLazyDFS, RegretBeamSearch, PolicyChangeDFS [default: SourceTaskUtilityLazyDFS].
    #[arg(long)]
    generator: Option<String>,
    /// Budget δ: a whole number (suffix k, M, G allowed) or `unlimited` [default: per domain, 2M steps for Block Dude] [range: 0..=18446744073709551615].
    #[arg(long, allow_hyphen_values = true)]
    budget: Option<String>,
    /// Budget unit: steps or episodes [default: steps].
    #[arg(long)]
    budget_unit: Option<String>,
    /// Run seed [default: 1] [range: 0..=18446744073709551615].
    #[arg(long)]
    seed: Option<u64>,
    /// Local evaluation threads; results do not depend on them [default: all cores, at most 256] [range: 1..=256].
    #[arg(long)]
    workers: Option<usize>,
    /// Policy cache directory [default: .cursus/cache].
    #[arg(long)]
    cache_dir: Option<PathBuf>,
    /// Results file [default: .cursus/results/<run id>.json].
    #[arg(long)]
    output: Option<PathBuf>,
}

impl RunArgs {
    /// The validated run configuration of these flags over `--config` (also used by `cursus coordinator`).
    pub(crate) fn run_config(&self) -> Result<RunConfig, ConfigError> {
        let options = match &self.config {
            Some(path) => RunOptions::from_file(path)?.overridden_by(self.options()),
            None => self.options(),
        };
        RunConfig::resolve(options)
    }

    fn options(&self) -> RunOptions {
        RunOptions {
            version: None,
            domain: self.problem.domain.clone(),
            tasks: self.problem.tasks.clone(),
            sources: self.problem.sources.clone(),
            generator: self.generator.clone(),
            budget: self.budget.clone(),
            budget_unit: self.budget_unit.clone(),
            max_length: self.problem.max_length,
            seed: self.seed,
            workers: self.workers,
            cache_dir: self.cache_dir.clone(),
            output: self.output.clone(),
            evaluation: None,
        }
    }
}

/// Runs `cursus run`.
pub fn run(args: RunArgs, log_format: &str) -> ExitCode {
    let interactive = std::io::stderr().is_terminal() && log_format == "text";
    logging::init(log_format, if interactive { "warn" } else { "info" });
    let config = match args.run_config() {
        Ok(config) => config,
        Err(error) => return fail(&error),
    };
    let bar = interactive.then(|| progress_bar(config.budget));
    let runtime = crate::runtime::new();
    let result = runtime.block_on(run_local(&config, |progress| {
        if let Some(bar) = &bar {
            bar.set_position(
                progress
                    .node
                    .cumulative_cost
                    .min(progress.budget.unwrap_or(u64::MAX)),
            );
            bar.set_message(format!(
                "{} evaluations, best {:.2}",
                progress.evaluations, progress.best_score
            ));
        }
    }));
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    match result {
        Ok(report) => {
            print_summary(&config, &report);
            ExitCode::SUCCESS
        }
        Err(error) => fail(&error),
    }
}

/// Prints the end-of-run summary (best curriculum, score, spend, results file) on stdout.
pub(crate) fn print_summary(config: &RunConfig, report: &RunReport) {
    let outcome = &report.outcome;
    let unit = config.unit.name();
    match outcome.trace.best_within(u64::MAX) {
        Some(point) => {
            let names = config.task_set.names_of(&point.best_node);
            let curriculum = if names.is_empty() {
                "(none: train on the target directly)".to_string()
            } else {
                names.join(" -> ")
            };
            println!("best curriculum: {curriculum}");
            println!("score:           {:.3}", point.best_score);
        }
        None => println!("best curriculum: none (the budget does not cover evaluating the root)"),
    }
    let budget = config
        .budget
        .map_or("unlimited".to_string(), |b| b.to_string());
    println!(
        "spent:           {} of {budget} {unit} in {} evaluations ({} trained, {} from cache)",
        outcome.spent(),
        outcome.committed.len(),
        outcome.trained,
        outcome.cache_hits
    );
    println!("results:         {}", report.results_path.display());
}

fn progress_bar(budget: Option<u64>) -> ProgressBar {
    let bar = ProgressBar::new(budget.unwrap_or(0));
    let template = if budget.is_some() {
        "{elapsed_precise} [{bar:30}] {pos}/{len} spent  {msg}"
    } else {
        "{elapsed_precise} {pos} spent  {msg}"
    };
    bar.set_style(
        ProgressStyle::with_template(template)
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}

pub(crate) fn fail(error: &dyn std::fmt::Display) -> ExitCode {
    eprintln!("error: {error}");
    ExitCode::from(2)
}
