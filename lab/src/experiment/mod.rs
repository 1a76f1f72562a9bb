//! `cursus experiment`: the dissertation's chapter-6 experiments as design.md §8 fixes them.
//!
//! For each run seed: evaluate the whole tree once (cached in sled, so a rerun or a resumed run
//! trains nothing), replay every generator against the cache with an unlimited budget (its anytime
//! trace answers every budget, design.md §5 "Result"), and run the test phase of every node once.
//! Then read the figures' numbers off each seed at every budget of the grid and aggregate them over
//! seeds (mean ± std), with paired comparisons that tell a difference from noise. The output
//! directory holds one JSON file with everything, one CSV per figure or table
//! (`docs/experiments.md` documents the columns), the figures as SVG and `report.md`.
//!
//! Layout:
//! - [`config`]: options, defaults and validation.
//! - [`seed_runner`]: one seed's tree, replays, test phase and verification, giving its
//!   [`seed_run`]; [`test_phase`]: the test phase;
//!   [`test_store`]: the test phase kept per (tree namespace, prefix) like the tree.
//! - The verified test scores (`--verify-seeds K`, design.md §8): [`seed_verification`]: one
//!   seed's candidates re-tested and re-scored with fresh seeds, its B and T; [`verification`]:
//!   selecting and verifying them; [`verification_aggregate`]: over seeds, the share of the
//!   achievable gain and its gap split; [`reference_noise`]: the held-out reference and the noise
//!   floor of those scores (K ≥ 2);
//!   [`selection_rule`]: the budget-aware selection rules of `--rules` (design.md §5.2, §8);
//!   [`rule_comparison`]: each rule's answer compared with SourceTaskUtilityLazyDFS's.
//! - [`seed_report`](mod@seed_report): one seed's numbers per budget, references, source utility, curves.
//! - [`aggregate`](mod@aggregate): over seeds; [`statistics`]: mean ± std; [`paired_statistics`]: paired
//!   bootstrap comparisons and rankings with ties.
//! - [`dissertation`]: the dissertation's Table 6.1; [`claims`]: its chapter-6 claims and verdicts.
//! - [`output`]: the JSON and CSV files; [`figures`]: the SVG figures; [`report`]: `report.md`;
//!   [`summary`]: the printed summary (the report's first section).
//! - [`served`]: the experiment served to workers over gRPC (`cursus experiment --listen`).

pub mod aggregate;
pub mod claims;
pub mod config;
pub mod dissertation;
pub mod error;
pub mod figures;
pub mod output;
pub mod paired_statistics;
pub mod reference_noise;
pub mod report;
pub mod rule_comparison;
pub mod seed_report;
pub mod seed_run;
pub mod seed_runner;
pub mod seed_verification;
pub mod selection_rule;
pub mod served;
pub mod statistics;
pub mod summary;
pub mod test_phase;
pub mod test_store;
pub mod verification;
pub mod verification_aggregate;

use std::path::PathBuf;
use std::time::Instant;

use cursus_common::curriculum::tree_size;
use cursus_common::entry_future::LocalEntryFuture;
use tracing::info;

pub use aggregate::Aggregates;
pub use config::{ExperimentConfig, ExperimentOptions};
pub use error::ExperimentError;
pub use seed_report::SeedReport;

use std::sync::Arc;

use cursus_coordinator::any_evaluator::AnyEvaluator;
use cursus_coordinator::driver::SearchContext;
use cursus_coordinator::evaluator::Evaluator;
use cursus_coordinator::local_evaluator::LocalEvaluator;

use crate::cpu_time::process_cpu_time;
use aggregate::{aggregate, AggregationInput};
use cursus_cache::PolicyCache;
use futures_util::{StreamExt, TryStreamExt};
use seed_report::seed_report;
use seed_run::SeedRun;
use seed_runner::{run_seed, SeedPlan};
use test_phase::has_test_phase;
use test_store::TestStore;

/// A finished experiment.
#[derive(Debug, Clone)]
pub struct ExperimentReport {
    /// The configuration.
    pub config: ExperimentConfig,
    /// Each seed's numbers.
    pub seeds: Vec<SeedReport>,
    /// Over seeds.
    pub aggregates: Aggregates,
    /// Wall time of the whole experiment, seconds.
    pub seconds: f64,
    /// CPU time this process used during the experiment, every thread summed (its local
    /// evaluation threads included), seconds; `None` if the OS refuses the clock.
    pub cpu_seconds: Option<f64>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

impl ExperimentReport {
    /// Nodes trained by this run over all seeds (0 when every tree was cached).
    pub fn trained(&self) -> usize {
        self.seeds.iter().map(|seed| seed.trained).sum()
    }
}

/// Runs the experiment on local threads (`config.run.workers` of them) and writes the output
/// directory. Boxed, so that the experiment is compiled here ([`LocalEntryFuture`]).
pub fn run_experiment(
    config: &ExperimentConfig,
) -> LocalEntryFuture<'_, Result<ExperimentReport, ExperimentError>> {
    Box::pin(async move {
        let run = &config.run;
        let evaluator = LocalEvaluator::new(
            Arc::new(run.task_set.clone()),
            run.settings.clone(),
            run.workers,
        );
        run_experiment_on(config, &evaluator).await
    })
}

/// The run id workers see for the experiment (`experiment-<id>`).
pub fn experiment_run_id(config: &ExperimentConfig) -> String {
    format!("experiment-{}", config.id)
}

/// Runs the experiment with every evaluation and test on `evaluator` and writes the output
/// directory. Its outputs do not depend on the evaluator (design.md §8, "Experiments served to
/// workers"): [`run_experiment`] uses local threads, [`served::serve_experiment`] the workers of
/// a cluster.
pub async fn run_experiment_on<E: Evaluator>(
    config: &ExperimentConfig,
    evaluator: &E,
) -> Result<ExperimentReport, ExperimentError> {
    experiment_on(config, &AnyEvaluator::new(evaluator)).await
}

/// [`run_experiment_on`] for every evaluator: compiled once ([`AnyEvaluator`]).
async fn experiment_on(
    config: &ExperimentConfig,
    evaluator: &AnyEvaluator<'_>,
) -> Result<ExperimentReport, ExperimentError> {
    let started = Instant::now();
    let cpu_started = process_cpu_time();
    let run = &config.run;
    let cache = PolicyCache::open(&run.cache_dir)?;
    let test_store = TestStore::open(&run.cache_dir).map_err(ExperimentError::TestStoreOpen)?;
    let run_id = experiment_run_id(config);
    let context = SearchContext {
        task_set: &run.task_set,
        settings: &run.settings,
        cache: &cache,
        evaluator,
        run_id: &run_id,
    };
    info!(
        experiment = %config.id,
        domain = run.task_set.kind.name(),
        sources = run.task_set.source_count(),
        seeds = config.seeds.len(),
        generators = config.generators.len(),
        unit = run.unit.name(),
        parallelism = evaluator.parallelism(),
        seeds_in_flight = config.seeds_in_flight,
        test_phase = has_test_phase(run.task_set.kind),
        cache = %run.cache_dir.display(),
        "experiment started"
    );
    // Seeds are independent (design.md §8): up to `seeds_in_flight` run at once, their jobs
    // sharing the evaluator, and their runs are taken in the order of `config.seeds`.
    let plans: Vec<SeedPlan<'_>> = config
        .seeds
        .iter()
        .map(|&seed| SeedPlan {
            seed,
            max_length: run.max_length,
            unit: run.unit,
            generators: &config.generators,
            compared: &config.compared,
            fixed_budget: config.fixed_budget,
            local_threads: run.workers,
            test_store: &test_store,
            jumpstart_episodes: config.jumpstart_episodes,
            verify: config.verify,
            rules: &config.rules,
        })
        .collect();
    let context = &context;
    let runs: Vec<SeedRun> = futures_util::stream::iter(&plans)
        .map(|plan| async move {
            let seed_run = run_seed(context, plan).await?;
            info!(
                seed = plan.seed,
                tree_cost = seed_run.total_cost(),
                trained = seed_run.trained,
                tested = seed_run.tested,
                "seed done"
            );
            Ok::<_, ExperimentError>(seed_run)
        })
        .buffered(config.seeds_in_flight)
        .try_collect()
        .await?;
    let largest_tree_cost = runs.iter().map(|run| run.total_cost()).max().unwrap_or(0);
    let grid_budgets = config.grid.budgets(largest_tree_cost);
    let mut budgets = grid_budgets.clone();
    budgets.push(config.fixed_budget);
    budgets.sort_unstable();
    budgets.dedup();
    let source_count = run.task_set.source_count();
    let configurations_of = |node: &cursus_common::curriculum::Curriculum| {
        node.last()
            .map_or(0, |task| run.task_set.tasks.configuration_count(task))
    };
    let seeds: Vec<SeedReport> = runs
        .iter()
        .map(|seed_run| {
            seed_report(
                seed_run,
                &budgets,
                &config.compared,
                config.fixed_budget,
                source_count,
                &configurations_of,
            )
        })
        .collect();
    let aggregates = aggregate(
        &seeds,
        &AggregationInput {
            domain: run.task_set.kind,
            source_names: &run.task_set.source_names,
            grid_budgets: &grid_budgets,
            fixed_budget: config.fixed_budget,
            generators: &config.generators,
            compared: &config.compared,
            tree_size: tree_size(source_count, run.max_length),
            verify: config.verify,
        },
    );
    let mut report = ExperimentReport {
        config: config.clone(),
        seeds,
        aggregates,
        seconds: started.elapsed().as_secs_f64(),
        cpu_seconds: cpu_started
            .zip(process_cpu_time())
            .map(|(start, end)| end.saturating_sub(start).as_secs_f64()),
        files: Vec::new(),
    };
    report.files = output::write_output(&report)?;
    info!(experiment = %config.id, seconds = report.seconds, cpu_seconds = report.cpu_seconds, output = %config.output_dir.display(), "experiment finished");
    Ok(report)
}
