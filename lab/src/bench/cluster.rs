//! Section 7: the cluster simulator. Every generator searches each domain's default problem with
//! its default budget on W = 1, 2, 4, 8, 16, 64 and 256 simulated workers
//! ([`SimulatedCluster`]: virtual time, no sleeping), through the real driver with
//! `--speculation auto`.
//!
//! The tree is a recorded real one: every node of Block Dude (586) and KeyCorridor (86) evaluated
//! once for real (`evaluate_tree_by_depth`, cached under `.cursus/bench/recorded-<domain>`, so later
//! runs reuse it), and each node's duration is its step cost ÷ the learner's measured rate (steps
//! per CPU second, section 1's figure or a 1 s measurement).
//!
//! For each run: the virtual time until the result is known (the last committed node, or the one
//! the budget left out, finished), the speed-up over W = 1, the critical-path bound (unlimited
//! workers and perfect foresight: the longest root-to-node chain of durations among the committed
//! nodes) and the compute spent ÷ the budget spent (overhead included).

use std::path::Path;
use std::sync::Arc;

use cursus_cache::{MemoryPolicyStore, PolicyCache, PolicyStore};
use cursus_common::curriculum::Curriculum;
use cursus_common::node_result::BudgetUnit;
use cursus_common::registry::DomainKind;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_coordinator::driver::{run_search, SearchContext, Speculation, SpeculationPolicy};
use cursus_coordinator::run_config::default_budget;
use cursus_search::Generator;
use cursus_search::SearchSpec;
use rustc_hash::FxHashMap;
use serde::Serialize;

use super::simulated_cluster::{root_child_policy, RecordedNode, SimulatedCluster};
use super::BenchError;
use crate::local_search::LocalSearch;
use crate::tree_evaluation::evaluate_tree_by_depth;

/// The simulated worker counts; the first is the speed-up base.
pub const WORKER_COUNTS: [usize; 7] = [1, 2, 4, 8, 16, 64, 256];
/// L of both trees.
pub const MAX_LENGTH: usize = 3;
/// The run seed of the recorded trees.
pub const RUN_SEED: u64 = 1;

/// One simulated search.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulatedRun {
    /// The generator.
    pub generator: Generator,
    /// W.
    pub workers: usize,
    /// Virtual seconds until the result is known.
    pub seconds: f64,
    /// Seconds at W = 1 ÷ `seconds`.
    pub speedup: f64,
    /// The critical-path bound, in seconds.
    pub bound_seconds: f64,
    /// `seconds` ÷ `bound_seconds`.
    pub over_bound: f64,
    /// Steps trained (committed and not) ÷ steps committed.
    pub compute_per_budget: f64,
    /// Committed evaluations (the same for every W).
    pub evaluations: usize,
}

/// One domain's simulations.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulatedDomain {
    /// The domain.
    pub domain: &'static str,
    /// Nodes of the recorded tree.
    pub nodes: usize,
    /// The default budget, in steps.
    pub budget: u64,
    /// The learner's rate the durations assume, steps per second.
    pub steps_per_second: f64,
    /// Every generator × W.
    pub runs: Vec<SimulatedRun>,
}

/// Section 7's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClusterReport {
    /// Block Dude, then KeyCorridor.
    pub domains: Vec<SimulatedDomain>,
}

/// Simulates both domains; `rates` are the learners' steps per CPU second (Block Dude,
/// KeyCorridor), `recorded_dir` holds the recorded trees' caches.
pub async fn simulate_clusters(
    rates: (f64, f64),
    recorded_dir: &Path,
) -> Result<ClusterReport, BenchError> {
    let mut domains = Vec::new();
    for (kind, rate) in [
        (DomainKind::BlockDude, rates.0),
        (DomainKind::KeyCorridor, rates.1),
    ] {
        let task_set = TaskSet::shipped(kind);
        let settings = EvaluationSettings::default_for(kind);
        let directory = recorded_dir.join(format!("recorded-{}", kind.name()));
        let tree = Arc::new(record_tree(&task_set, &settings, &directory, rate).await?);
        let budget = default_budget(kind);
        domains.push(SimulatedDomain {
            domain: kind.name(),
            nodes: tree.len(),
            budget,
            steps_per_second: rate,
            runs: simulate_domain(&task_set, &settings, &tree, budget, &Generator::all()).await?,
        });
    }
    Ok(ClusterReport { domains })
}

/// Every node of the tree with its recorded result and a duration of its step cost ÷ `rate`,
/// evaluated for real into the cache in `directory` (or read from it).
pub async fn record_tree(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    directory: &Path,
    rate: f64,
) -> Result<FxHashMap<Curriculum, RecordedNode>, BenchError> {
    let cache = PolicyCache::open(directory)?;
    let workers = std::thread::available_parallelism().map_or(1, |cores| cores.get());
    let local = LocalSearch::new(task_set, settings, workers);
    let context = local.context(&cache, "recorded-tree");
    let tree = evaluate_tree_by_depth(&context, MAX_LENGTH, RUN_SEED).await?;
    Ok(tree
        .nodes
        .into_iter()
        .map(|(node, result)| {
            let steps = result.source_steps + result.target_steps;
            let seconds = steps as f64 / rate.max(1.0);
            (node, RecordedNode { result, seconds })
        })
        .collect())
}

/// Every generator of `generators` on every W of [`WORKER_COUNTS`] over `tree` with `budget`
/// steps, speculating on every idle worker.
pub async fn simulate_domain(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    tree: &Arc<FxHashMap<Curriculum, RecordedNode>>,
    budget: u64,
    generators: &[Generator],
) -> Result<Vec<SimulatedRun>, BenchError> {
    // One cache for every simulation, each in its own namespace (run seed): nothing is shared,
    // and nothing is kept.
    let cache = MemoryPolicyStore::new();
    let mut runs = Vec::new();
    let mut namespace = 1_000;
    for &generator in generators {
        let mut base = None;
        for workers in WORKER_COUNTS {
            namespace += 1;
            let spec = SearchSpec {
                generator,
                max_length: MAX_LENGTH,
                budget: Some(budget),
                unit: BudgetUnit::Steps,
                run_seed: namespace,
            };
            let run = simulate(task_set, settings, &cache, tree, &spec, workers).await?;
            let base_seconds = *base.get_or_insert(run.seconds);
            runs.push(SimulatedRun {
                speedup: base_seconds / run.seconds.max(f64::MIN_POSITIVE),
                ..run
            });
        }
    }
    Ok(runs)
}

/// One search of `spec` on `workers` simulated workers (speed-up left at 1).
pub async fn simulate(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    cache: &dyn PolicyStore,
    tree: &Arc<FxHashMap<Curriculum, RecordedNode>>,
    spec: &SearchSpec,
    workers: usize,
) -> Result<SimulatedRun, BenchError> {
    let policy = root_child_policy(task_set, settings)?;
    let cluster = SimulatedCluster::new(workers, Arc::clone(tree), policy);
    let context = SearchContext {
        task_set,
        settings,
        cache,
        evaluator: &cluster,
        run_id: "simulated",
    };
    let policy = SpeculationPolicy {
        speculation: Speculation::Auto,
        cap: None,
    };
    let report = run_search(&context, spec, policy, |_| {}).await?;
    let clock = cluster.clock();
    let committed = &report.outcome.committed;
    let needed = committed
        .iter()
        .map(|node| &node.node)
        .chain(report.speculation.left_out.as_ref());
    let seconds = needed
        .filter_map(|node| clock.finished_at.get(node))
        .fold(0.0, |latest: f64, &at| latest.max(at));
    let duration = |node: &Curriculum| tree.get(node).map_or(0.0, |recorded| recorded.seconds);
    let bound_seconds = committed
        .iter()
        .map(|committed| {
            let mut chain = duration(&committed.node);
            let mut node = committed.node.parent();
            while let Some(ancestor) = node {
                chain += duration(&ancestor);
                node = ancestor.parent();
            }
            chain
        })
        .fold(0.0, f64::max);
    let spent = report.outcome.spent();
    Ok(SimulatedRun {
        generator: spec.generator,
        workers,
        seconds,
        speedup: 1.0,
        bound_seconds,
        over_bound: seconds / bound_seconds.max(f64::MIN_POSITIVE),
        compute_per_budget: (spent + report.speculation.overhead) as f64 / spent.max(1) as f64,
        evaluations: committed.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::node_result::NodeResult;

    /// Three synthetic sources, L = 2 (10 nodes). Durations: the root 1 s, [t] t + 1 s, [a, b]
    /// 10·(a + 1) + b s; each node costs as many steps as its seconds (rate 1 step/s) and scores
    /// its last task (so every generator has a fixed order).
    fn tree() -> (TaskSet, Arc<FxHashMap<Curriculum, RecordedNode>>) {
        let task_set = TaskSet::shipped(DomainKind::Synthetic)
            .restricted_to(&["a".to_string(), "b".to_string(), "c".to_string()])
            .unwrap();
        let mut tree = FxHashMap::default();
        for depth in 0..=2 {
            for node in crate::tree_evaluation::nodes_at_depth(3, depth) {
                let seconds = match node.tasks() {
                    [] => 1.0,
                    [t] => f64::from(*t) + 1.0,
                    [a, b] => 10.0 * (f64::from(*a) + 1.0) + f64::from(*b),
                    _ => unreachable!("L = 2"),
                };
                let result = NodeResult {
                    score: node.last().map_or(0.0, f64::from),
                    score_stderr: None,
                    policy_change: 0.5,
                    source_steps: 0,
                    source_episodes: 0,
                    target_steps: seconds as u64,
                    target_episodes: 1,
                    capped_configurations: 0,
                };
                tree.insert(node, RecordedNode { result, seconds });
            }
        }
        (task_set, Arc::new(tree))
    }

    #[tokio::test]
    async fn virtual_times_match_the_tree_exactly() {
        let (task_set, tree) = tree();
        let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
        let cache = MemoryPolicyStore::new();
        let generator: Generator = "SourceTaskUtilityLazyDFS".parse().unwrap();
        let spec = |run_seed, budget| SearchSpec {
            generator,
            max_length: 2,
            budget,
            unit: BudgetUnit::Steps,
            run_seed,
        };
        // The whole tree. One worker runs every node in turn: 1 + (1 + 2 + 3) + (11 + 12) +
        // (20 + 22) + (30 + 31) = 133 s. 64 workers speculate every node as soon as its parent is
        // done, so the result comes with the longest chain: root 1 + [2] 3 + [2,1] 31 = 35 s, the
        // bound for both.
        let one = simulate(&task_set, &settings, &cache, &tree, &spec(1, None), 1)
            .await
            .unwrap();
        assert_eq!((one.seconds, one.bound_seconds), (133.0, 35.0));
        assert_eq!((one.evaluations, one.compute_per_budget), (10, 1.0));
        let many = simulate(&task_set, &settings, &cache, &tree, &spec(2, None), 64)
            .await
            .unwrap();
        assert_eq!((many.seconds, many.bound_seconds), (35.0, 35.0));
        assert_eq!(
            many.compute_per_budget, 1.0,
            "the whole tree: nothing is wasted"
        );
        // A budget of 50 steps: root 1, then the children [2] 3, [1] 2, [0] 1 (scores 2, 1, 0:
        // expanded in that order), then [2]'s children ([2,1] 31, [2,0] 30): 1 + 6 + 31 = 38 fit,
        // [2,0] would make 68. One worker: the root, the 3 children and [2,1] and [2,0] in turn,
        // 1 + 6 + 31 + 30 = 68 s, the last one being the node left out. 64 workers: [2,0] starts
        // when [2] is done at 4 s and ends at 34 s, [2,1] at 35 s.
        let one = simulate(&task_set, &settings, &cache, &tree, &spec(3, Some(50)), 1)
            .await
            .unwrap();
        assert_eq!((one.seconds, one.evaluations), (68.0, 5));
        assert_eq!(one.bound_seconds, 35.0);
        let many = simulate(&task_set, &settings, &cache, &tree, &spec(4, Some(50)), 64)
            .await
            .unwrap();
        assert_eq!((many.seconds, many.evaluations), (35.0, 5));
        assert!(many.compute_per_budget > 1.0, "speculated past the budget");
    }
}
