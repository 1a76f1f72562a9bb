//! One batch of nodes resolved at once, from the cache or the evaluator: what the lab's full-tree
//! evaluation (`cursus_lab::tree_evaluation`) does for each tree level. A search does not use it
//! (it keeps evaluations in flight continuously, [`super::search_run`]); both share the cache
//! access below.

use std::sync::Arc;
use std::time::Instant;

use cursus_common::agent::codec::encode_policy;
use cursus_common::curriculum::Curriculum;
use cursus_common::domain::policy_check::check_child_policy;
use cursus_common::task_set_evaluation::fresh_policy;
use tracing::warn;

use super::{DriverError, SearchContext, SearchOutcome};
use crate::evaluator::{EvaluationJob, Evaluator};
use cursus_cache::{Lookup, Namespace};
use cursus_common::node_result::NodeRecord;

/// Gets every node of the batch from the cache or, for the misses, from the evaluator (all at
/// once); stores new results (flushing them when a flush is due) before returning them in batch
/// order, each with whether it came from the cache.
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
        if let Some(record) = cached(context, namespace, node)? {
            found.push(Some(record));
            continue;
        }
        found.push(None);
        jobs.push(job(context, namespace, run_seed, node)?);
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
        for (node, record) in nodes.iter().zip(&records) {
            check(context, node, record)?;
        }
        for (node, record) in nodes.iter().zip(&records) {
            context
                .cache
                .put(&namespace.key(node), record, context.task_set)?;
        }
        flush_if_due(context, outcome.committed.len()).await?;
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

/// The node's valid cache entry, if any: its numbers valid (with a score standard error exactly
/// when the run scores K ≥ 2 times, design.md §5.1) and its child policy one of the task set's
/// (an invalid one is logged, in one WARN line, and treated as a miss: the node is evaluated
/// again and its entry replaced).
pub(super) fn cached<E>(
    context: &SearchContext<'_, E>,
    namespace: Namespace,
    node: &Curriculum,
) -> Result<Option<NodeRecord>, DriverError> {
    match context.cache.get(&namespace.key(node), context.task_set)? {
        Lookup::Hit(record) => match record
            .result
            .check_score_seeds(context.settings.score_seeds)
        {
            Ok(()) => Ok(Some(record)),
            Err(reason) => {
                warn!(run = context.run_id, node = %context.task_set.label(node), %reason, "invalid cache entry: recomputing");
                Ok(None)
            }
        },
        Lookup::Miss => Ok(None),
        Lookup::Invalid(reason) => {
            warn!(run = context.run_id, node = %context.task_set.label(node), %reason, "invalid cache entry: recomputing");
            Ok(None)
        }
    }
}

/// The evaluation job of `node`: its seed and its parent's child policy from the cache.
pub(super) fn job<E>(
    context: &SearchContext<'_, E>,
    namespace: Namespace,
    run_seed: u64,
    node: &Curriculum,
) -> Result<EvaluationJob, DriverError> {
    Ok(EvaluationJob {
        node: node.clone(),
        seed: node.node_seed(run_seed),
        parent_policy: parent_policy(context, namespace, node)?,
        settings: None,
    })
}

/// Checks an evaluator's record before anything is stored: its numbers (a score standard error
/// exactly for K ≥ 2 scorings, design.md §5.1), and that its child policy
/// belongs to the task set (the gRPC evaluator's records passed both already; a synthetic table
/// row may not pass the first).
pub(super) fn check<E>(
    context: &SearchContext<'_, E>,
    node: &Curriculum,
    record: &NodeRecord,
) -> Result<(), DriverError> {
    record
        .result
        .validate()
        .and_then(|()| {
            record
                .result
                .check_score_seeds(context.settings.score_seeds)
        })
        .map_err(|source| DriverError::InvalidResult {
            node: node.clone(),
            source,
        })?;
    check_child_policy(&*context.task_set.tasks, &record.policy).map_err(|source| {
        DriverError::InvalidPolicy {
            node: node.clone(),
            source,
        }
    })?;
    Ok(())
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
    match context
        .cache
        .get(&namespace.key(&parent), context.task_set)?
    {
        Lookup::Hit(record) => Ok(record.policy),
        _ => Err(DriverError::ParentMissing(node.clone())),
    }
}

/// Flushes the cache if a flush is due, logging it.
pub(super) async fn flush_if_due<E>(
    context: &SearchContext<'_, E>,
    committed: usize,
) -> Result<(), DriverError> {
    if context.cache.flush_if_due().await? {
        log_flush(context.run_id, committed);
    }
    Ok(())
}

/// Flushes the cache now, and logs the line that says the `committed` nodes so far are on disk.
pub(super) async fn flush<E>(
    context: &SearchContext<'_, E>,
    committed: usize,
) -> Result<(), DriverError> {
    context.cache.flush().await?;
    log_flush(context.run_id, committed);
    Ok(())
}

/// The line that says every node committed so far is on disk.
fn log_flush(run_id: &str, committed: usize) {
    tracing::info!(run = run_id, committed, "cache flushed");
}
