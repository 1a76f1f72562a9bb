//! The results file of a run: settings, the best curriculum, and every committed node in commit
//! order with its score, step cost and cumulative cost (the anytime trace), as JSON
//! (`docs/results.md` documents every field). It records only what the search depends on, so it
//! is byte for byte the same for any number of workers, local or remote (the worker count is in
//! the `run started` log line instead).
//!
//! With speculation on (`--speculation auto|N`), a `speculation` object says what it cost: the
//! setting, the cost and count of the nodes trained but not committed (`overhead`,
//! `overhead_nodes`), and how many evaluations were started speculatively and how many of those
//! were committed later. With speculation off it is left out, so the file is what it was before
//! speculation existed.
//!
//! With verification on (`--verify-top N`, design.md §5.2), a `verification` object gives its
//! settings, every candidate's search score and verified scores, the rounds kept, their cost, the
//! verified answer and its paired comparisons with the runner-up and the empty curriculum. `spent`
//! then includes the verification's cost, while `best` stays the search's best (the anytime
//! trace's end). With verification off it is left out, so the file is what it was before.
//!
//! A run that fails after its search started (a node failed on every attempt, the cache failed)
//! still writes its file, with two more fields after `run_id`: `"status": "failed"` and `error`
//! (the run's error), and every node committed before the failure. A finished run's file has
//! neither field, so it is byte for byte what it was before failed runs wrote one.

use cursus_common::node_result::NodeResult;
use cursus_common::settings::EvaluationSettings;
use cursus_search::SearchSpec;
use serde::Serialize;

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
    /// `failed` for a run that failed after its search started; absent for a finished run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub status: Option<RunStatus>,
    /// Why the run failed (absent for a finished run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Settings.
    pub settings: RunSettingsRecord<'a>,
    /// Best curriculum (absent if not even the root fit the budget).
    pub best: Option<BestRecord>,
    /// Cost spent: the search's, plus the verification's when there is one.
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
    /// The verification at the end of the run (absent with `--verify-top 0`, the default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verification: Option<VerificationRecord>,
    /// Every committed node, in commit order.
    pub evaluations: Vec<EvaluationRecord>,
}

/// How a run whose file says so ended (the `status` field, written only for a failed run).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// The run failed after its search started: the file holds the nodes committed before.
    Failed,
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

/// The verification block of a results file (design.md §5.2).
#[derive(Debug, Serialize)]
pub struct VerificationRecord {
    /// N, `--verify-top`.
    pub top: usize,
    /// F, `--verify-share`.
    pub share: f64,
    /// R, `--verify-rounds`: the most rounds.
    pub rounds: usize,
    /// `--verify-horizon` when it is not `search` (design.md §5.2.7): `"test"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub horizon: Option<&'static str>,
    /// ⌈F·δ⌉, the budget the search left at least for the verification (absent for an unlimited
    /// budget).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reserved: Option<u64>,
    /// Every candidate, in candidate order: the top N by search score, then the root.
    pub candidates: Vec<VerifiedCandidateRecord>,
    /// How many rounds were kept.
    pub rounds_kept: usize,
    /// Their cost, in the budget unit (included in the file's `spent`).
    pub spent: u64,
    /// The answer's curriculum: the highest verified mean, or the search's best without a kept
    /// round (null if nothing was committed).
    pub answer: Option<Vec<String>>,
    /// The answer against the runner-up (absent with fewer than two candidates or no kept round).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub versus_runner_up: Option<ComparisonRecord>,
    /// The answer against the empty curriculum (absent when the answer is the empty curriculum,
    /// or without a kept round).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub versus_empty: Option<ComparisonRecord>,
}

/// One candidate of a verification.
#[derive(Debug, Serialize)]
pub struct VerifiedCandidateRecord {
    /// Task names.
    pub curriculum: Vec<String>,
    /// Its score in the search (not part of its verified mean).
    pub search_score: f64,
    /// Its rank by search score among all committed nodes, from 1.
    pub search_rank: usize,
    /// Its score in each kept round, in round order.
    pub round_scores: Vec<f64>,
    /// The mean of the round scores (null without a kept round).
    pub verified_mean: Option<f64>,
    /// Its 95 % Student-t interval, `[low, high]` (absent with fewer than two kept rounds).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interval: Option<[f64; 2]>,
    /// Target steps of its kept rounds.
    pub steps: u64,
    /// Target episodes of its kept rounds.
    pub episodes: u64,
    /// Their cost in the budget unit.
    pub cost: u64,
}

/// A paired comparison of the answer with another candidate over the kept rounds.
#[derive(Debug, Serialize)]
pub struct ComparisonRecord {
    /// The other candidate's task names.
    pub curriculum: Vec<String>,
    /// The mean over the kept rounds of the answer's score minus the other's.
    pub mean_difference: f64,
    /// Its 95 % Student-t interval, `[low, high]` (absent with fewer than two kept rounds).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interval: Option<[f64; 2]>,
    /// True if the interval excludes 0.
    pub distinguishable: bool,
}
