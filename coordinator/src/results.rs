//! The results file of a run: settings, the best curriculum, and every committed node in commit
//! order with its score, step cost and cumulative cost (the anytime trace), as JSON.

use std::path::{Path, PathBuf};

use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use serde::Serialize;

use crate::driver::{SearchOutcome, SearchSpec};

/// The settings block of a results file.
#[derive(Debug, Serialize)]
pub struct RunSettingsRecord<'a> {
    /// Domain name.
    pub domain: &'static str,
    /// Where the task set came from.
    pub task_set: &'a str,
    /// Its digest.
    pub task_set_digest: &'a str,
    /// Source names in index order.
    pub sources: &'a [String],
    /// Target class name.
    pub target: &'a str,
    /// Search spec (generator, L, budget, unit, seed).
    pub search: &'a SearchSpec,
    /// Evaluation settings.
    pub evaluation: &'a EvaluationSettings,
    /// Parallel evaluations.
    pub workers: usize,
}

/// One evaluation line of the results file.
#[derive(Debug, Serialize)]
pub struct EvaluationRecord {
    /// Commit index, from 0.
    pub index: usize,
    /// Task names in training order.
    pub curriculum: Vec<String>,
    /// Node score.
    pub score: f64,
    /// PolicyChange value.
    pub policy_change: f64,
    /// Source steps.
    pub source_steps: u64,
    /// Source episodes.
    pub source_episodes: u64,
    /// Target steps.
    pub target_steps: u64,
    /// Target episodes.
    pub target_episodes: u64,
    /// Configurations that hit the episode cap.
    pub capped_configurations: u32,
    /// Cost in the budget unit.
    pub cost: u64,
    /// Cumulative cost.
    pub cumulative_cost: u64,
    /// Best score among committed nodes so far.
    pub best_score_so_far: f64,
    /// Whether the node was read from the cache.
    pub from_cache: bool,
}

/// The best curriculum found.
#[derive(Debug, Serialize)]
pub struct BestRecord {
    /// Task names.
    pub curriculum: Vec<String>,
    /// Its score.
    pub score: f64,
    /// 1-based evaluation count at which it was found.
    pub found_at_evaluation: usize,
}

/// The whole file.
#[derive(Debug, Serialize)]
pub struct ResultsFile<'a> {
    /// Cursus version.
    pub cursus_version: &'static str,
    /// The run id.
    pub run_id: &'a str,
    /// Settings.
    pub settings: RunSettingsRecord<'a>,
    /// Best curriculum (absent if not even the root fit the budget).
    pub best: Option<BestRecord>,
    /// Cost spent.
    pub spent: u64,
    /// True if the budget stopped the search.
    pub budget_exhausted: bool,
    /// Nodes trained in this run.
    pub trained: usize,
    /// Nodes read from the cache.
    pub cache_hits: usize,
    /// Every committed node, in commit order.
    pub evaluations: Vec<EvaluationRecord>,
}

/// Builds the results file contents.
pub fn results_file<'a>(
    run_id: &'a str,
    task_set: &'a TaskSet,
    spec: &'a SearchSpec,
    settings: &'a EvaluationSettings,
    workers: usize,
    outcome: &SearchOutcome,
) -> ResultsFile<'a> {
    let points = outcome.trace.points();
    let evaluations = outcome
        .committed
        .iter()
        .zip(points)
        .enumerate()
        .map(|(index, (node, point))| EvaluationRecord {
            index,
            curriculum: task_set.names_of(&node.node),
            score: node.result.score,
            policy_change: node.result.policy_change,
            source_steps: node.result.source_steps,
            source_episodes: node.result.source_episodes,
            target_steps: node.result.target_steps,
            target_episodes: node.result.target_episodes,
            capped_configurations: node.result.capped_configurations,
            cost: node.cost,
            cumulative_cost: node.cumulative_cost,
            best_score_so_far: point.best_score,
            from_cache: node.from_cache,
        })
        .collect();
    let best = outcome.trace.best_within(u64::MAX).map(|point| BestRecord {
        curriculum: task_set.names_of(&point.best_node),
        score: point.best_score,
        found_at_evaluation: outcome.trace.evaluations_until_best(u64::MAX).unwrap_or(0),
    });
    ResultsFile {
        cursus_version: env!("CARGO_PKG_VERSION"),
        run_id,
        settings: RunSettingsRecord {
            domain: task_set.kind.name(),
            task_set: &task_set.origin,
            task_set_digest: &task_set.digest,
            sources: &task_set.source_names,
            target: &task_set.target_name,
            search: spec,
            evaluation: settings,
            workers,
        },
        best,
        spent: outcome.spent(),
        budget_exhausted: outcome.budget_exhausted,
        trained: outcome.trained,
        cache_hits: outcome.cache_hits,
        evaluations,
    }
}

/// Writes the file (creating its directory), atomically via a temporary file and a rename.
pub fn write_results(path: &Path, file: &ResultsFile<'_>) -> std::io::Result<PathBuf> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let temporary = path.with_extension("json.tmp");
    let json = serde_json::to_vec_pretty(file).map_err(std::io::Error::other)?;
    std::fs::write(&temporary, json)?;
    std::fs::rename(&temporary, path)?;
    Ok(path.to_path_buf())
}
