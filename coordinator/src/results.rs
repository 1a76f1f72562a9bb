//! The results file of a run: settings, the best curriculum, and every committed node in commit
//! order with its score, step cost and cumulative cost (the anytime trace), as JSON. It records
//! only what the search depends on, so it is byte for byte the same for any number of workers,
//! local or remote (the worker count is in the `run started` log line instead).
//!
//! With speculation on (`--speculation auto|N`), a `speculation` object says what it cost: the
//! setting, the cost and count of the nodes trained but not committed (`overhead`,
//! `overhead_nodes`), and how many evaluations were started speculatively and how many of those
//! were committed later. With speculation off it is left out, so the file is what it was before
//! speculation existed.
//!
//! Beside it go the evaluations as CSV ([`csv_path`], [`crate::evaluations_csv`]) and the anytime
//! trace as SVG ([`figure_path`], [`crate::trace_figure`]). The target is checked before the
//! search ([`check_writable`]); each file is written atomically through `<file>.tmp`, which is
//! removed again if the write fails.

use std::path::{Path, PathBuf};

use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use serde::Serialize;

use crate::driver::{SearchOutcome, SearchSpec, Speculation, SpeculationReport};
use crate::node_record::NodeResult;

/// The domain an external task file names (`docs/external-tasks.md`).
#[derive(Debug, Serialize)]
pub struct ExternalDomainRecord {
    /// Its name.
    pub name: String,
    /// Its version.
    pub version: u32,
}

/// The settings block of a results file.
#[derive(Debug, Serialize)]
pub struct RunSettingsRecord<'a> {
    /// Domain name.
    pub domain: &'static str,
    /// For an external domain: the domain its task file names, which its workers serve.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub external_domain: Option<ExternalDomainRecord>,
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
}

/// One evaluation line of the results file.
#[derive(Debug, Serialize)]
pub struct EvaluationRecord {
    /// Commit index, from 0.
    pub index: usize,
    /// Task names in training order.
    pub curriculum: Vec<String>,
    /// Score, policy change, steps and episodes, capped configurations (written as fields of the
    /// line itself, in that order).
    #[serde(flatten)]
    pub result: NodeResult,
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
    /// What speculation cost (absent with speculation off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speculation: Option<SpeculationRecord>,
    /// Every committed node, in commit order.
    pub evaluations: Vec<EvaluationRecord>,
}

/// The speculation block of a results file: what the compute beyond the budget bought.
#[derive(Debug, Serialize)]
pub struct SpeculationRecord {
    /// `auto` or the most speculative evaluations at once.
    pub setting: String,
    /// The cap on the overhead as a share of the budget, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cap: Option<f64>,
    /// Cost (budget unit) of the nodes trained in this run and not committed.
    pub overhead: u64,
    /// How many nodes that is.
    pub overhead_nodes: usize,
    /// Evaluations started before the search asked for their node.
    pub speculative_starts: usize,
    /// How many of those the search committed.
    pub speculative_committed: usize,
}

impl SpeculationRecord {
    /// The block for `report`, `None` with speculation off.
    pub fn of(report: &SpeculationReport) -> Option<SpeculationRecord> {
        (report.policy.speculation != Speculation::Off).then(|| SpeculationRecord {
            setting: report.policy.speculation.to_string(),
            cap: report.policy.cap,
            overhead: report.overhead,
            overhead_nodes: report.overhead_nodes,
            speculative_starts: report.speculative_starts,
            speculative_committed: report.speculative_committed,
        })
    }
}

/// Builds the results file contents.
pub fn results_file<'a>(
    run_id: &'a str,
    task_set: &'a TaskSet,
    spec: &'a SearchSpec,
    settings: &'a EvaluationSettings,
    outcome: &SearchOutcome,
    speculation: &SpeculationReport,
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
            result: node.result,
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
            external_domain: task_set
                .tasks
                .served_domain()
                .map(|served| ExternalDomainRecord {
                    name: served.name,
                    version: served.version,
                }),
            task_set: &task_set.origin,
            task_set_digest: &task_set.digest,
            sources: &task_set.source_names,
            target: &task_set.target_name,
            search: spec,
            evaluation: settings,
        },
        best,
        spent: outcome.spent(),
        budget_exhausted: outcome.budget_exhausted,
        trained: outcome.trained,
        cache_hits: outcome.cache_hits,
        speculation: SpeculationRecord::of(speculation),
        evaluations,
    }
}

/// The temporary file a results file is written through: `<file>.tmp`, beside it.
fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Checks, before a search, that [`write_results`] will be able to write `path`: creates its
/// directory, then creates and removes its temporary file, and refuses a directory as the target.
pub fn check_writable(path: &Path) -> std::io::Result<()> {
    if path.file_name().is_none() || path.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "the path is a directory, not a file",
        ));
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let temporary = temporary_path(path);
    std::fs::write(&temporary, b"")?;
    std::fs::remove_file(&temporary)
}

/// Writes the file (creating its directory), atomically via a temporary file and a rename; on
/// failure the temporary file is removed.
pub fn write_results(path: &Path, file: &ResultsFile<'_>) -> std::io::Result<PathBuf> {
    let json = serde_json::to_vec_pretty(file).map_err(std::io::Error::other)?;
    write_atomically(path, &json)?;
    Ok(path.to_path_buf())
}

/// The CSV file of the evaluations beside results file `path`: `<stem>.evaluations.csv`.
pub fn csv_path(path: &Path) -> PathBuf {
    path.with_extension("evaluations.csv")
}

/// The SVG figure of the anytime trace beside results file `path`: `<stem>.trace.svg`.
pub fn figure_path(path: &Path) -> PathBuf {
    path.with_extension("trace.svg")
}

/// Writes `bytes` to `path` (creating its directory) through `<path>.tmp` and a rename; on failure
/// the temporary file is removed.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let temporary = temporary_path(path);
    let written =
        std::fs::write(&temporary, bytes).and_then(|()| std::fs::rename(&temporary, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_csv_and_the_figure_sit_beside_the_results_file() {
        let results = Path::new(".cursus/results/767337e6b363.json");
        assert_eq!(
            csv_path(results),
            Path::new(".cursus/results/767337e6b363.evaluations.csv")
        );
        assert_eq!(
            figure_path(results),
            Path::new(".cursus/results/767337e6b363.trace.svg")
        );
        assert_eq!(csv_path(Path::new("out")), Path::new("out.evaluations.csv"));
    }

    #[test]
    fn an_unwritable_target_is_refused_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("blocker");
        std::fs::write(&blocker, "a file, not a directory").unwrap();
        assert!(check_writable(&blocker.join("results.json")).is_err());
        let directory = dir.path().join("a-directory");
        std::fs::create_dir(&directory).unwrap();
        let error = check_writable(&directory).unwrap_err();
        assert!(error.to_string().contains("is a directory"), "{error}");
        let fine = dir.path().join("new/sub/results.json");
        check_writable(&fine).unwrap();
        let mut left: Vec<_> = std::fs::read_dir(dir.path().join("new/sub"))
            .unwrap()
            .map(|entry| entry.unwrap().file_name())
            .collect();
        left.extend(
            std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().file_name()),
        );
        left.sort();
        assert_eq!(
            left,
            ["a-directory", "blocker", "new"],
            "no probe file is left"
        );
    }
}
