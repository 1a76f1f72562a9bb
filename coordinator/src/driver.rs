//! The driver: runs one generator's search against an evaluator (design.md §5 "Result", §6).
//!
//! It asks the pure [`Search`] for batches, gets each node from the policy cache or the evaluator
//! (all of a batch at once, so workers run in parallel), then commits the results to the search in
//! batch order — the order a one-worker search would use — charging the budget in that order. A
//! node whose cost would take the cumulative cost past the budget ends the search and is not
//! committed; its result stays in the cache. So result, cost and anytime trace are the same for any
//! number of workers, and after a crash and resume.
//!
//! Durability is by group commit (see [`crate::cache`]): stored results are flushed at most
//! [`FLUSH_INTERVAL`](crate::cache::FLUSH_INTERVAL) after they are stored, and at the end of the
//! search. Each flush is logged ("cache flushed"); every node committed before that line is on
//! disk, so a coordinator killed after it does not train those nodes again. This deviates from
//! design.md §7's "flush before acknowledging" for results no one outside the process has been told
//! about: losing them costs recomputation, never a different result.

use std::sync::Arc;
use std::time::Instant;

use cursus_common::agent::codec::encode_policy;
use cursus_common::curriculum::Curriculum;
use cursus_common::evaluation::fresh_policy;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use serde::Serialize;
use tracing::{info, warn};

use crate::cache::{CacheError, Lookup, Namespace, PolicyCache};
use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError};
use crate::node_record::{BudgetUnit, CostOverflow, NodeRecord, NodeResult};
use crate::search::{AnytimeTrace, Generator, NodeValue, Search};

/// What one search is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SearchSpec {
    /// Heuristic × traversal.
    #[serde(serialize_with = "crate::driver::serialize_display")]
    pub generator: Generator,
    /// L: the longest curriculum.
    pub max_length: usize,
    /// δ, in `unit`; `None` runs until every reachable node is evaluated.
    pub budget: Option<u64>,
    /// What the budget counts.
    pub unit: BudgetUnit,
    /// The run seed every node seed derives from.
    pub run_seed: u64,
}

/// Everything the driver works with besides the spec.
pub struct SearchContext<'a, E> {
    /// The task set.
    pub task_set: &'a TaskSet,
    /// Protocol and agent settings.
    pub settings: &'a EvaluationSettings,
    /// The policy cache.
    pub cache: &'a PolicyCache,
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
    /// A node's cost, or the cumulative cost, does not fit in 64 bits.
    #[error(transparent)]
    CostOverflow(#[from] CostOverflow),
}

/// Runs the search of `spec` to its end; `on_commit` sees every commit (for progress display).
pub async fn run_search<E: Evaluator>(
    context: &SearchContext<'_, E>,
    spec: &SearchSpec,
    mut on_commit: impl FnMut(Progress<'_>),
) -> Result<SearchOutcome, DriverError> {
    let namespace = Namespace::of(context.task_set, context.settings, spec.run_seed);
    let mut search = Search::new(
        spec.generator,
        context.task_set.source_count(),
        spec.max_length,
    );
    let mut outcome = SearchOutcome {
        committed: Vec::new(),
        trace: AnytimeTrace::new(),
        budget_exhausted: false,
        trained: 0,
        cache_hits: 0,
    };
    let budget = spec.budget.unwrap_or(u64::MAX);
    'search: while let Some(batch) = search.next_batch() {
        let records =
            match resolve_batch(context, namespace, spec.run_seed, &batch, &mut outcome).await {
                Ok(records) => records,
                Err(error) => {
                    // A shutdown or a failed evaluation: what was stored stays stored.
                    flush(context, outcome.committed.len()).await?;
                    return Err(error);
                }
            };
        for (node, (record, from_cache)) in batch.iter().zip(records) {
            let cost = record.result.cost(spec.unit)?;
            let cumulative_cost = spec.unit.add(outcome.spent(), cost)?;
            if cumulative_cost > budget {
                outcome.budget_exhausted = true;
                info!(run = context.run_id, node = %context.task_set.label(node), cost, budget, spent = outcome.spent(), "budget spent: node left out");
                break 'search;
            }
            search.commit(
                node,
                NodeValue {
                    score: record.result.score,
                    policy_change: record.result.policy_change,
                },
            );
            let point = outcome
                .trace
                .record(node.clone(), record.result.score, cost);
            let best_score = point.best_score;
            let best_node = point.best_node.clone();
            info!(
                run = context.run_id,
                node = %context.task_set.label(node),
                score = record.result.score,
                cost,
                spent = cumulative_cost,
                budget_left = spec.budget.map(|budget| budget.saturating_sub(cumulative_cost)),
                best = best_score,
                from_cache,
                "node committed"
            );
            outcome.committed.push(CommittedNode {
                node: node.clone(),
                result: record.result,
                cost,
                cumulative_cost,
                from_cache,
            });
            on_commit(Progress {
                node: outcome.committed.last().expect("just pushed"),
                evaluations: outcome.committed.len(),
                budget: spec.budget,
                best_score,
                best_node: &best_node,
            });
        }
    }
    flush(context, outcome.committed.len()).await?;
    Ok(outcome)
}

/// Flushes the cache now, and logs the line that says the `committed` nodes so far are on disk.
async fn flush<E>(context: &SearchContext<'_, E>, committed: usize) -> Result<(), DriverError> {
    context.cache.flush().await?;
    log_flush(context.run_id, committed);
    Ok(())
}

/// The line that says every node committed so far is on disk.
fn log_flush(run_id: &str, committed: usize) {
    info!(run = run_id, committed, "cache flushed");
}

/// Gets every node of the batch from the cache or, for the misses, from the evaluator (all at
/// once); stores new results (flushing them when a flush is due) before returning them in batch
/// order. Public for the lab's full-tree evaluation (`cursus_lab::tree_evaluation`), which
/// evaluates whole tree levels as one batch.
pub async fn resolve_batch<E: Evaluator>(
    context: &SearchContext<'_, E>,
    namespace: Namespace,
    run_seed: u64,
    batch: &[Curriculum],
    outcome: &mut SearchOutcome,
) -> Result<Vec<(NodeRecord, bool)>, DriverError> {
    let mut found: Vec<Option<NodeRecord>> = Vec::with_capacity(batch.len());
    let mut jobs = Vec::new();
    for node in batch {
        match context.cache.get(namespace, node)? {
            Lookup::Hit(record) => {
                found.push(Some(record));
                continue;
            }
            Lookup::Miss => {}
            Lookup::Invalid(reason) => {
                warn!(run = context.run_id, node = %context.task_set.label(node), %reason, "invalid cache entry: recomputing")
            }
        }
        found.push(None);
        jobs.push(EvaluationJob {
            node: node.clone(),
            seed: node.node_seed(run_seed),
            parent_policy: parent_policy(context, namespace, node)?,
        });
    }
    outcome.cache_hits += found.iter().filter(|record| record.is_some()).count();
    outcome.trained += jobs.len();
    let started = Instant::now();
    let job_count = jobs.len();
    let mut evaluated = if jobs.is_empty() {
        Vec::new().into_iter()
    } else {
        let nodes: Vec<Curriculum> = jobs.iter().map(|job| job.node.clone()).collect();
        let records = context.evaluator.evaluate(jobs).await?;
        // Checked before anything is stored (the gRPC evaluator's records passed this already).
        for (node, record) in nodes.iter().zip(&records) {
            record
                .result
                .validate()
                .map_err(|source| DriverError::InvalidResult {
                    node: node.clone(),
                    source,
                })?;
        }
        for (node, record) in nodes.iter().zip(&records) {
            context.cache.put(namespace, node, record)?;
        }
        if context.cache.flush_if_due().await? {
            log_flush(context.run_id, outcome.committed.len());
        }
        records.into_iter()
    };
    if job_count > 0 {
        tracing::debug!(
            run = context.run_id,
            evaluations = job_count,
            seconds = started.elapsed().as_secs_f64(),
            "batch evaluated"
        );
    }
    Ok(found
        .into_iter()
        .map(|record| match record {
            Some(record) => (record, true),
            None => (evaluated.next().expect("one record per job"), false),
        })
        .collect())
}

/// The encoded policy a node starts from: its parent's child policy, or the fresh agent for the root.
fn parent_policy<E>(
    context: &SearchContext<'_, E>,
    namespace: Namespace,
    node: &Curriculum,
) -> Result<Arc<Vec<u8>>, DriverError> {
    let Some(parent) = node.parent() else {
        return Ok(Arc::new(encode_policy(&fresh_policy(context.task_set))));
    };
    match context.cache.get(namespace, &parent)? {
        Lookup::Hit(record) => Ok(record.policy),
        _ => Err(DriverError::ParentMissing(node.clone())),
    }
}

/// Serialises a value by its `Display` form (for `#[serde(serialize_with)]`; generators are named
/// this way in the results file and in the lab's reports).
pub fn serialize_display<S: serde::Serializer, T: std::fmt::Display>(
    value: &T,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    serializer.collect_str(value)
}

pub(crate) fn serialize_tasks<S: serde::Serializer>(
    node: &Curriculum,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    serializer.collect_seq(node.tasks())
}
