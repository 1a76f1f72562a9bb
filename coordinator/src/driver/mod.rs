//! The driver: runs one generator's search against an evaluator (design.md §5 "Result", §6).
//!
//! It asks the pure [`Search`](cursus_search::Search) for nodes, gets each from the policy cache
//! or the evaluator, and commits the results to the search in the order it asked for them — the
//! order a one-worker search uses — charging the budget in that order. Evaluations stay in flight
//! continuously: a result is committed as soon as every node before it is, and idle workers may
//! evaluate the nodes the search will likely ask for next ([`speculation`]). A node whose cost
//! would take the cumulative cost past the budget ends the search and is not committed; its result
//! stays in the cache, as do speculated ones. So result, cost and anytime trace are the same for
//! any number of workers, any speculation, and after a crash and resume.
//!
//! Files: `search_run` the loop, `in_flight` the running evaluations, [`speculation`] the
//! setting, `batch` the cache access (and whole batches for the lab's full-tree evaluation).
//!
//! Durability is by group commit (see [`cursus_cache`]): stored results are flushed at most
//! [`FLUSH_INTERVAL`](cursus_cache::FLUSH_INTERVAL) after they are stored, and at the end of the
//! search. Each flush is logged ("cache flushed"); every node committed before that line is on
//! disk, so a coordinator killed after it does not train those nodes again. This deviates from
//! design.md §7's "flush before acknowledging" for results no one outside the process has been told
//! about: losing them costs recomputation, never a different result.

mod batch;
mod in_flight;
mod search_run;
pub mod speculation;

use cursus_common::curriculum::Curriculum;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use serde::Serialize;

use crate::evaluator::{Evaluator, EvaluatorError};
use cursus_cache::{CacheError, PolicyStore};
use cursus_common::node_result::{CostOverflow, NodeResult};
use cursus_search::AnytimeTrace;
use cursus_search::SearchSpec;

pub use batch::resolve_batch;
pub use speculation::{Speculation, SpeculationPolicy};

/// Everything the driver works with besides the spec.
pub struct SearchContext<'a, E> {
    /// The task set.
    pub task_set: &'a TaskSet,
    /// Protocol and agent settings.
    pub settings: &'a EvaluationSettings,
    /// The policy cache (the sled store, or its in-memory twin in tests).
    pub cache: &'a dyn PolicyStore,
    /// Runs the evaluations.
    pub evaluator: &'a E,
    /// A short id for log lines.
    pub run_id: &'a str,
}

/// One committed node, in commit order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommittedNode {
    /// The curriculum.
    #[serde(serialize_with = "crate::driver::serialize_tasks")]
    pub node: Curriculum,
    /// Its numbers.
    pub result: NodeResult,
    /// Its cost in the budget unit.
    pub cost: u64,
    /// Cost of all committed nodes so far, this one included.
    pub cumulative_cost: u64,
    /// True if it came from the cache rather than being trained in this run.
    pub from_cache: bool,
}

/// The end of a search.
#[derive(Debug, Clone)]
pub struct SearchOutcome {
    /// Committed nodes in commit order.
    pub committed: Vec<CommittedNode>,
    /// The anytime trace (cumulative cost, best so far) after each commit.
    pub trace: AnytimeTrace,
    /// True if the search stopped because the next node did not fit the budget.
    pub budget_exhausted: bool,
    /// Nodes trained in this run (cache misses), including ones evaluated past the budget.
    pub trained: usize,
    /// Nodes taken from the cache.
    pub cache_hits: usize,
}

impl SearchOutcome {
    /// Cumulative cost of the committed nodes.
    pub fn spent(&self) -> u64 {
        self.committed.last().map_or(0, |node| node.cumulative_cost)
    }
}

/// A progress report after each commit.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// The node just committed.
    pub node: &'a CommittedNode,
    /// Evaluations committed so far.
    pub evaluations: usize,
    /// The budget, if any.
    pub budget: Option<u64>,
    /// The best score so far.
    pub best_score: f64,
    /// The node that scored it.
    pub best_node: &'a Curriculum,
    /// Cost (budget unit) of the nodes trained in this run that are not committed yet: results
    /// waiting for an earlier node of their batch, and, with speculation, nodes started before
    /// the search asked for them.
    pub trained_uncommitted: u64,
}

/// What speculation did in one search.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpeculationReport {
    /// The policy it ran under.
    pub policy: SpeculationPolicy,
    /// Evaluations started before the search asked for their node.
    pub speculative_starts: usize,
    /// How many of those nodes the search committed later.
    pub speculative_committed: usize,
    /// Cost, in the budget unit, of the nodes trained in this run and not committed (speculated,
    /// or evaluated with the last batch past the budget): the compute spent beyond the budget.
    pub overhead: u64,
    /// How many such nodes.
    pub overhead_nodes: usize,
    /// The node the budget left out (evaluated, not committed), if the budget ended the search.
    pub left_out: Option<Curriculum>,
}

/// The end of a search, with what speculation cost.
#[derive(Debug, Clone)]
pub struct SearchReport {
    /// The outcome: the same for every speculation policy and worker count.
    pub outcome: SearchOutcome,
    /// What speculation did.
    pub speculation: SpeculationReport,
    /// Seconds from the start until the result was known (before the evaluations still running
    /// were waited for).
    pub result_seconds: f64,
}

/// Why a search failed.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The cache failed.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// The evaluator failed.
    #[error(transparent)]
    Evaluator(#[from] EvaluatorError),
    /// A parent was not in the cache when its child was dispatched (a bug, or the cache was changed under the run).
    #[error("the parent of node {0} is not in the policy cache")]
    ParentMissing(Curriculum),
    /// An evaluator returned numbers out of bounds (e.g. a synthetic table row with a policy
    /// change above 1); nothing was stored.
    #[error("node {node}: the evaluation returned an invalid result: {source}")]
    InvalidResult {
        /// The node.
        node: Curriculum,
        /// The field and why.
        source: cursus_common::node_result::InvalidResult,
    },
    /// An evaluator returned a child policy that does not belong to the task set (it does not
    /// decode, or is not one the domain's learner produces); nothing was stored.
    #[error("node {node}: the evaluation returned an invalid child policy: {source}")]
    InvalidPolicy {
        /// The node.
        node: Curriculum,
        /// What is wrong with it.
        source: cursus_common::domain::policy_check::ChildPolicyError,
    },
    /// A node's cost, or the cumulative cost, does not fit in 64 bits.
    #[error(transparent)]
    CostOverflow(#[from] CostOverflow),
}

/// Runs the search of `spec` to its end, speculating as `policy` allows; `on_commit` sees every
/// commit. The outcome is the same for every policy; the report says what speculation cost.
pub async fn run_search<E: Evaluator>(
    context: &SearchContext<'_, E>,
    spec: &SearchSpec,
    policy: SpeculationPolicy,
    on_commit: impl FnMut(Progress<'_>),
) -> Result<SearchReport, DriverError> {
    search_run::run(context, spec, policy, on_commit).await
}

pub(crate) fn serialize_tasks<S: serde::Serializer>(
    node: &Curriculum,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    serializer.collect_seq(node.tasks())
}
