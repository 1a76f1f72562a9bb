//! One search, driven to its end with evaluations in flight continuously (design.md §6).
//!
//! The loop, one step per finished evaluation:
//! 1. **Commit** every known result the search is waiting for, in its order (the one-worker
//!    order), charging the budget in that order; ask for the next batch when one is fully
//!    committed. The first node that does not fit the budget ends the search.
//! 2. **Start** every node of the current batch that is neither known nor running (a cache hit is
//!    known at once).
//! 3. **Speculate**: give the idle workers the next nodes the lookahead predicts
//!    ([`cursus_search::lookahead`]) whose parent is evaluated, as the [`SpeculationPolicy`]
//!    allows.
//! 4. **Wait** for one evaluation to finish; store its result in the cache, and in the known
//!    results until the search commits it.
//!
//! Results, cost and trace depend only on what is committed, in an order fixed by the search, so
//! they are the same for any number of workers and any speculation. When the search ends, the
//! evaluations still running are waited for and stored, so nodes evaluated past the budget stay in
//! the cache; the steps trained in this run but not committed are the cost trained past the
//! budget (`trained_past_budget`; with speculation, the speculative overhead).

use std::time::Instant;

use cursus_common::curriculum::Curriculum;
use rustc_hash::{FxHashMap, FxHashSet};
use tracing::{debug, info, warn};

use super::batch::{cached, check, flush, flush_if_due, job};
use super::in_flight::InFlight;
use super::speculation::SpeculationPolicy;
use super::{
    CommittedNode, DriverError, Progress, SearchContext, SearchOutcome, SearchReport, SearchSpec,
    SpeculationReport,
};
use crate::evaluator::Evaluator;
use cursus_cache::Namespace;
use cursus_common::node_result::NodeRecord;
use cursus_search::lookahead::{predicted_nodes, KnownNode, LookaheadLimits};
use cursus_search::{AnytimeTrace, NodeValue, Search};

/// How far the lookahead plays the search forward for `workers` evaluation slots: 16 nodes, plus
/// 8 per slot. Few workers need only the next few nodes, and share their cores with the driver;
/// many workers need nodes further ahead, and the driver's cost per node matters less.
fn lookahead_horizon(workers: usize) -> usize {
    16 + 8 * workers
}

/// A result known but not yet committed.
struct Known {
    record: NodeRecord,
    from_cache: bool,
    /// Its cost in the budget unit.
    cost: u64,
}

/// The state of one search in progress.
struct SearchRun<'c, 'e, E> {
    context: &'c SearchContext<'e, E>,
    spec: &'c SearchSpec,
    policy: SpeculationPolicy,
    namespace: Namespace,
    search: Search,
    outcome: SearchOutcome,
    known: FxHashMap<Curriculum, Known>,
    in_flight: InFlight<'e>,
    /// Nodes started before the search asked for them, not yet committed.
    speculative: FxHashSet<Curriculum>,
    /// Cost of the known results trained in this run (not from the cache).
    trained_uncommitted: u64,
    report: SpeculationReport,
    finished: bool,
    /// When the current batch was handed out, and its size (for the per-batch DEBUG line).
    batch_started: (Instant, usize),
    /// When the result was known (the search ended), for [`SearchReport::result_seconds`].
    result_at: Option<Instant>,
}

/// Runs the search of `spec` to its end under `policy`; `on_commit` sees every commit.
pub async fn run<E: Evaluator>(
    context: &SearchContext<'_, E>,
    spec: &SearchSpec,
    policy: SpeculationPolicy,
    mut on_commit: impl FnMut(Progress<'_>),
) -> Result<SearchReport, DriverError> {
    let started = Instant::now();
    let mut run = SearchRun {
        context,
        spec,
        policy,
        namespace: Namespace::of(context.task_set, context.settings, spec.run_seed),
        search: Search::new(
            spec.generator,
            context.task_set.source_count(),
            spec.max_length,
        ),
        outcome: SearchOutcome {
            committed: Vec::new(),
            trace: AnytimeTrace::new(),
            budget_exhausted: false,
            trained: 0,
            cache_hits: 0,
        },
        known: FxHashMap::default(),
        in_flight: InFlight::new(),
        speculative: FxHashSet::default(),
        trained_uncommitted: 0,
        report: SpeculationReport {
            policy,
            ..SpeculationReport::default()
        },
        finished: false,
        batch_started: (Instant::now(), 0),
        result_at: None,
    };
    if let Err(error) = run.drive(&mut on_commit).await {
        // A shutdown or a failed evaluation: what was stored stays stored.
        flush(context, run.outcome.committed.len()).await?;
        return Err(error);
    }
    run.drain().await?;
    flush(context, run.outcome.committed.len()).await?;
    let result_seconds = run
        .result_at
        .map_or(0.0, |at| at.duration_since(started).as_secs_f64());
    Ok(run.finish(result_seconds))
}

impl<'c, 'e, E: Evaluator> SearchRun<'c, 'e, E> {
    /// Steps 1–4 until the search has ended.
    async fn drive(&mut self, on_commit: &mut impl FnMut(Progress<'_>)) -> Result<(), DriverError> {
        loop {
            self.commit_known(on_commit)?;
            if self.finished {
                self.result_at = Some(Instant::now());
                return Ok(());
            }
            if self.start_pending()? || self.speculate()? {
                continue; // a cache hit made a pending node known
            }
            let (node, result) = self
                .in_flight
                .next()
                .await
                .expect("a pending node that is not known is running");
            self.store(node, result?).await?;
        }
    }

    /// Step 1: commits the known results the search waits for, in its order.
    fn commit_known(
        &mut self,
        on_commit: &mut impl FnMut(Progress<'_>),
    ) -> Result<(), DriverError> {
        let budget = self.spec.budget.unwrap_or(u64::MAX);
        loop {
            let Some(node) = self.search.pending().first().cloned() else {
                self.log_batch();
                let Some(batch) = self.search.next_batch() else {
                    self.finished = true;
                    return Ok(());
                };
                self.batch_started = (Instant::now(), batch.len());
                continue;
            };
            let Some(known) = self.known.get(&node) else {
                return Ok(());
            };
            let cost = known.cost;
            let cumulative_cost = self.spec.unit.add(self.outcome.spent(), cost)?;
            if cumulative_cost > budget {
                self.outcome.budget_exhausted = true;
                self.finished = true;
                info!(run = self.context.run_id, node = %self.context.task_set.label(&node), cost, budget, spent = self.outcome.spent(), "budget spent: node left out");
                return Ok(());
            }
            let known = self.known.remove(&node).expect("looked up above");
            self.commit(node, known, cumulative_cost, on_commit);
        }
    }

    /// The DEBUG line of a fully committed batch: its size and the seconds from handing it out to
    /// its last commit.
    fn log_batch(&self) {
        let (started, evaluations) = self.batch_started;
        if evaluations > 0 {
            debug!(
                run = self.context.run_id,
                evaluations,
                seconds = started.elapsed().as_secs_f64(),
                "batch evaluated"
            );
        }
    }

    /// Commits one node to the search and the trace, logs it and reports it.
    fn commit(
        &mut self,
        node: Curriculum,
        known: Known,
        cumulative_cost: u64,
        on_commit: &mut impl FnMut(Progress<'_>),
    ) {
        let Known {
            record,
            from_cache,
            cost,
        } = known;
        if !from_cache {
            self.trained_uncommitted -= cost;
        }
        if self.speculative.remove(&node) {
            self.report.speculative_committed += 1;
        }
        self.search.commit(
            &node,
            NodeValue {
                score: record.result.score,
                policy_change: record.result.policy_change,
            },
        );
        let point = self
            .outcome
            .trace
            .record(node.clone(), record.result.score, cost);
        let (best_score, best_node) = (point.best_score, point.best_node.clone());
        info!(
            run = self.context.run_id,
            node = %self.context.task_set.label(&node),
            score = record.result.score,
            score_stderr = record.result.score_stderr,
            cost,
            spent = cumulative_cost,
            budget_left = self.spec.budget.map(|budget| budget.saturating_sub(cumulative_cost)),
            best = best_score,
            from_cache,
            "node committed"
        );
        self.outcome.committed.push(CommittedNode {
            node,
            result: record.result,
            cost,
            cumulative_cost,
            from_cache,
        });
        on_commit(Progress {
            node: self.outcome.committed.last().expect("just pushed"),
            evaluations: self.outcome.committed.len(),
            budget: self.spec.budget,
            best_score,
            best_node: &best_node,
            trained_uncommitted: self.trained_uncommitted,
        });
    }

    /// Step 2: starts the current batch's nodes that are neither known nor running; true if a
    /// cache hit made one known.
    fn start_pending(&mut self) -> Result<bool, DriverError> {
        let pending: Vec<Curriculum> = self
            .search
            .pending()
            .iter()
            .filter(|node| !self.known.contains_key(*node) && !self.in_flight.contains(node))
            .cloned()
            .collect();
        let mut hit = false;
        for node in pending {
            hit |= self.start(node)?;
        }
        Ok(hit)
    }

    /// Step 3: starts the predicted nodes the policy allows on idle workers; true if a cache hit
    /// made one known.
    fn speculate(&mut self) -> Result<bool, DriverError> {
        let idle = self
            .context
            .evaluator
            .parallelism()
            .saturating_sub(self.in_flight.len());
        let running = self
            .in_flight
            .nodes()
            .filter(|node| self.speculative.contains(*node))
            .count();
        let wanted = self.policy.speculation.allowance(idle, running);
        if wanted == 0
            || !self
                .policy
                .below_cap(self.trained_uncommitted, self.spec.budget)
        {
            return Ok(false);
        }
        let budget = self.spec.budget.unwrap_or(u64::MAX);
        let limits = LookaheadLimits {
            wanted,
            budget_left: budget.saturating_sub(self.outcome.spent()),
            guessed_cost: self.mean_cost(),
            horizon: lookahead_horizon(self.context.evaluator.parallelism()),
        };
        let (search, known, in_flight) = (&self.search, &self.known, &self.in_flight);
        let predicted = predicted_nodes(
            search,
            |node| {
                known.get(node).map(|known| KnownNode {
                    value: NodeValue {
                        score: known.record.result.score,
                        policy_change: known.record.result.policy_change,
                    },
                    cost: known.cost,
                })
            },
            |node| {
                !in_flight.contains(node)
                    && node.parent().is_some_and(|parent| {
                        search.value(&parent).is_some() || known.contains_key(&parent)
                    })
            },
            limits,
        );
        let mut hit = false;
        for node in predicted {
            self.speculative.insert(node.clone());
            self.report.speculative_starts += 1;
            hit |= self.start(node)?;
        }
        Ok(hit)
    }

    /// The mean cost of the nodes known so far (committed or not), the lookahead's guess.
    fn mean_cost(&self) -> u64 {
        let committed = self.outcome.committed.iter().map(|node| node.cost);
        let known = self.known.values().map(|known| known.cost);
        let (count, total) = committed
            .chain(known)
            .fold((0u64, 0u128), |(count, total), cost| {
                (count + 1, total + u128::from(cost))
            });
        if count == 0 {
            return 0;
        }
        u64::try_from(total / u128::from(count)).expect("a mean of u64 values fits")
    }

    /// Looks `node` up in the cache (a hit is known at once: returns true) or starts evaluating it.
    fn start(&mut self, node: Curriculum) -> Result<bool, DriverError> {
        if let Some(record) = cached(self.context, self.namespace, &node)? {
            self.outcome.cache_hits += 1;
            let cost = record.result.cost(self.spec.unit)?;
            self.known.insert(
                node,
                Known {
                    record,
                    from_cache: true,
                    cost,
                },
            );
            return Ok(true);
        }
        let job = job(self.context, self.namespace, self.spec.run_seed, &node)?;
        self.outcome.trained += 1;
        self.in_flight.start(self.context.evaluator, job);
        Ok(false)
    }

    /// Step 4's second half: checks and stores a finished evaluation.
    async fn store(&mut self, node: Curriculum, record: NodeRecord) -> Result<(), DriverError> {
        check(self.context, &node, &record)?;
        self.context
            .cache
            .put(&self.namespace.key(&node), &record, self.context.task_set)?;
        flush_if_due(self.context, self.outcome.committed.len()).await?;
        let cost = record.result.cost(self.spec.unit)?;
        debug!(run = self.context.run_id, node = %self.context.task_set.label(&node), cost, speculative = self.speculative.contains(&node), "node evaluated");
        self.trained_uncommitted += cost;
        self.known.insert(
            node,
            Known {
                record,
                from_cache: false,
                cost,
            },
        );
        Ok(())
    }

    /// After the search: waits for the evaluations still running and stores their results (they
    /// are not committed). A failure here cannot change the result, so it is logged, not returned.
    async fn drain(&mut self) -> Result<(), DriverError> {
        while let Some((node, result)) = self.in_flight.next().await {
            match result {
                Ok(record) => self.store(node, record).await?,
                Err(error) => {
                    warn!(run = self.context.run_id, node = %self.context.task_set.label(&node), %error, "evaluation after the end of the search failed: not stored");
                }
            }
        }
        Ok(())
    }

    /// The outcome and the speculation figures.
    fn finish(self, result_seconds: f64) -> SearchReport {
        let mut report = self.report;
        report.overhead = self.trained_uncommitted;
        report.overhead_nodes = self
            .known
            .values()
            .filter(|known| !known.from_cache)
            .count();
        report.left_out = self
            .outcome
            .budget_exhausted
            .then(|| self.search.pending().first().cloned())
            .flatten();
        SearchReport {
            outcome: self.outcome,
            speculation: report,
            result_seconds,
        }
    }
}
