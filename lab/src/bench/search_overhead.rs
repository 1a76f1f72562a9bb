//! Section 3: the search's own cost per node, in process, on the synthetic domain (the shipped
//! synthetic set, whose evaluations are instant), so what is timed is the coordinator: search,
//! cache reads and writes, flushes, dispatch to the evaluator's threads.
//!
//! For every one of the 25 generators, unlimited budget, L = 3:
//! - **fresh cache**: `run_search` with the `LocalEvaluator` (2 threads) and a new sled cache in a
//!   temporary directory — every node is a miss, evaluated, stored and flushed;
//! - **warm cache**: the same search again on that cache — every node is a hit;
//! - **fresh cache, speculating**: as the first, with `--speculation auto` (the lookahead runs at
//!   every completion while a thread is idle);
//! - **search alone**: the pure [`Search`] (`next_batch` / `commit`) fed precomputed values.
//!
//! Each figure is total wall time / nodes.

use std::time::{Duration, Instant};

use cursus_common::curriculum::Curriculum;
use cursus_common::registry::DomainKind;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_common::task_set_evaluation::{evaluate_node, fresh_policy};
use rustc_hash::FxHashMap;
use serde::Serialize;

use super::BenchError;
use crate::local_search::LocalSearch;
use crate::tree_evaluation::nodes_at_depth;
use cursus_cache::PolicyCache;
use cursus_common::node_result::BudgetUnit;
use cursus_coordinator::driver::{run_search, Speculation, SpeculationPolicy};
use cursus_search::SearchSpec;
use cursus_search::{Generator, NodeValue, Search};

/// Target: driver overhead per node, microseconds.
pub const TARGET_MICROSECONDS_PER_NODE: f64 = 50.0;
/// L of the measured searches.
pub const MAX_LENGTH: usize = 3;
/// Local evaluation threads of the driver runs.
pub const WORKERS: usize = 2;
const RUN_SEED: u64 = 1;

/// Nodes and the wall time they took.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PerNode {
    /// Nodes committed (summed over generators).
    pub nodes: u64,
    /// Wall seconds (summed over generators).
    pub seconds: f64,
    /// Microseconds per node.
    pub microseconds_per_node: f64,
}

impl PerNode {
    fn of(nodes: u64, elapsed: Duration) -> Self {
        let seconds = elapsed.as_secs_f64();
        Self {
            nodes,
            seconds,
            microseconds_per_node: seconds * 1e6 / nodes.max(1) as f64,
        }
    }
}

/// Section 3's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SearchOverheadReport {
    /// Generators run.
    pub generators: usize,
    /// Sources of the synthetic set.
    pub sources: usize,
    /// L.
    pub max_length: usize,
    /// The full driver, fresh cache (all misses).
    pub driver_fresh_cache: PerNode,
    /// The full driver, warm cache (all hits).
    pub driver_warm_cache: PerNode,
    /// The full driver, fresh cache, `--speculation auto`.
    pub driver_speculating: PerNode,
    /// The pure search, repeated until `pure_search` covers at least the requested time.
    pub search_alone: PerNode,
    /// The target, µs per node (for the fresh-cache figure).
    pub target_microseconds_per_node: f64,
}

/// Runs the driver over `generators` (fresh then warm cache each), and the pure search for at
/// least `pure_search_time`.
pub async fn measure_search_overhead(
    generators: &[Generator],
    pure_search_time: Duration,
) -> Result<SearchOverheadReport, BenchError> {
    let task_set = TaskSet::shipped(DomainKind::Synthetic);
    let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
    let local = LocalSearch::new(&task_set, &settings, WORKERS);
    let (mut fresh_nodes, mut fresh_time) = (0u64, Duration::ZERO);
    let (mut warm_nodes, mut warm_time) = (0u64, Duration::ZERO);
    let (mut speculating_nodes, mut speculating_time) = (0u64, Duration::ZERO);
    for &generator in generators {
        let directory = tempfile::tempdir().map_err(BenchError::TempDir)?;
        let cache = PolicyCache::open(directory.path())?;
        let context = local.context(&cache, "bench");
        let spec = SearchSpec {
            generator,
            max_length: MAX_LENGTH,
            budget: None,
            unit: BudgetUnit::Steps,
            run_seed: RUN_SEED,
        };
        for warm in [false, true] {
            let started = Instant::now();
            let outcome = run_search(&context, &spec, SpeculationPolicy::OFF, |_| {})
                .await?
                .outcome;
            let elapsed = started.elapsed();
            let nodes = outcome.committed.len() as u64;
            if warm {
                debug_assert_eq!(outcome.trained, 0);
                (warm_nodes, warm_time) = (warm_nodes + nodes, warm_time + elapsed);
            } else {
                (fresh_nodes, fresh_time) = (fresh_nodes + nodes, fresh_time + elapsed);
            }
        }
        let directory = tempfile::tempdir().map_err(BenchError::TempDir)?;
        let cache = PolicyCache::open(directory.path())?;
        let context = local.context(&cache, "bench");
        let auto = SpeculationPolicy {
            speculation: Speculation::Auto,
            cap: None,
        };
        let started = Instant::now();
        let report = run_search(&context, &spec, auto, |_| {}).await?;
        speculating_time += started.elapsed();
        speculating_nodes += report.outcome.committed.len() as u64;
    }
    let values = synthetic_values(&task_set, &settings)?;
    Ok(SearchOverheadReport {
        generators: generators.len(),
        sources: task_set.source_count(),
        max_length: MAX_LENGTH,
        driver_fresh_cache: PerNode::of(fresh_nodes, fresh_time),
        driver_warm_cache: PerNode::of(warm_nodes, warm_time),
        driver_speculating: PerNode::of(speculating_nodes, speculating_time),
        search_alone: time_search_alone(
            generators,
            task_set.source_count(),
            &values,
            pure_search_time,
        ),
        target_microseconds_per_node: TARGET_MICROSECONDS_PER_NODE,
    })
}

/// The value of every node of the synthetic tree (computed before any timing).
fn synthetic_values(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
) -> Result<FxHashMap<Curriculum, NodeValue>, BenchError> {
    let parent = fresh_policy(task_set);
    let mut values = FxHashMap::default();
    for depth in 0..=MAX_LENGTH {
        for node in nodes_at_depth(task_set.source_count(), depth) {
            let evaluation =
                evaluate_node(task_set, settings, &node, &parent, node.node_seed(RUN_SEED))?;
            let value = NodeValue {
                score: evaluation.result.score,
                policy_change: evaluation.result.policy_change,
            };
            values.insert(node, value);
        }
    }
    Ok(values)
}

/// Runs the pure search of every generator over and over until `at_least` has passed.
fn time_search_alone(
    generators: &[Generator],
    source_count: usize,
    values: &FxHashMap<Curriculum, NodeValue>,
    at_least: Duration,
) -> PerNode {
    let started = Instant::now();
    let mut nodes = 0u64;
    loop {
        for &generator in generators {
            let mut search = Search::new(generator, source_count, MAX_LENGTH);
            while let Some(batch) = search.next_batch() {
                for node in &batch {
                    search.commit(node, values[node]);
                }
                nodes += batch.len() as u64;
            }
        }
        if started.elapsed() >= at_least {
            return PerNode::of(nodes, started.elapsed());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::curriculum::tree_size;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn every_node_of_every_tree_is_counted_once_per_pass() {
        let generators: Vec<Generator> = ["RegretDFS", "SourceTaskUtilityLazyDFS"]
            .iter()
            .map(|name| name.parse().unwrap())
            .collect();
        let report = measure_search_overhead(&generators, Duration::from_millis(5))
            .await
            .unwrap();
        // Unlimited searches end when their traversal does; not every traversal visits every node.
        let pass = report.driver_fresh_cache.nodes;
        let tree = tree_size(report.sources, MAX_LENGTH) as u64;
        assert!(pass > 2 && pass <= 2 * tree, "{pass}");
        assert_eq!(report.driver_warm_cache.nodes, pass);
        assert_eq!(report.search_alone.nodes % pass, 0);
        assert!(report.search_alone.nodes >= pass);
        for figure in [
            report.driver_fresh_cache,
            report.driver_warm_cache,
            report.search_alone,
        ] {
            assert!(figure.microseconds_per_node > 0.0, "{figure:?}");
        }
    }
}
