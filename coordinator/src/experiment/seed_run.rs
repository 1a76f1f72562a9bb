//! One run seed of the experiment: (1) the whole tree evaluated once, depth by depth (cached in
//! sled, so a rerun trains nothing); (2) every generator replayed against the warm cache with an
//! unlimited budget, giving its anytime trace (it is charged only the nodes it asked for); (3) the
//! test phase of every node, shared by all generators. Learning curves are kept only for the nodes
//! the figures 6.6/6.8 need (the empty curriculum, the worst test-phase curriculum, and each
//! compared generator's result at the fixed budget).

use std::sync::Arc;
use std::time::Instant;

use cursus_common::curriculum::Curriculum;
use rustc_hash::FxHashMap;
use tracing::info;

use super::error::ExperimentError;
use super::test_phase::{has_test_phase, test_nodes, NodeTest};
use crate::cache::{Lookup, Namespace};
use crate::driver::{run_search, SearchContext, SearchSpec};
use crate::evaluator::Evaluator;
use crate::node_record::{BudgetUnit, NodeResult};
use crate::search::{AnytimeTrace, Generator};
use crate::tree_evaluation::evaluate_tree_by_depth;

/// One node of the tree with its train and test results.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeNode {
    /// The curriculum.
    pub node: Curriculum,
    /// The training-phase result (score, costs).
    pub result: NodeResult,
    /// The cost in the experiment's budget unit.
    pub cost: u64,
    /// The test-phase score; `None` when the domain has no test phase.
    pub test_score: Option<f64>,
    /// Steps of the test phase (0 without one).
    pub test_steps: u64,
}

/// Wall time of each phase of one seed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PhaseSeconds {
    /// Evaluating the tree (≈ 0 when it was cached).
    pub tree: f64,
    /// Replaying every generator.
    pub replay: f64,
    /// The test phase.
    pub test: f64,
}

/// Everything one seed produced.
#[derive(Debug, Clone)]
pub struct SeedRun {
    /// The run seed.
    pub seed: u64,
    /// The cache namespace of the seed's tree.
    pub namespace: String,
    /// Every node, depth by depth, each depth in lexicographic order.
    pub nodes: Vec<TreeNode>,
    /// Nodes trained by this run (0 when the tree was cached).
    pub trained: usize,
    /// Nodes taken from the cache by the full-tree pass.
    pub cache_hits: usize,
    /// Each replayed generator's anytime trace (unlimited budget).
    pub traces: Vec<(Generator, AnytimeTrace)>,
    /// Test-phase learning curves of the nodes the figures need.
    pub curves: FxHashMap<Curriculum, Vec<f64>>,
    /// Wall times.
    pub seconds: PhaseSeconds,
}

impl SeedRun {
    /// The sum of every node's cost: what each generator has spent when its trace ends.
    pub fn total_cost(&self) -> u64 {
        self.nodes.iter().map(|node| node.cost).sum()
    }

    /// The node of the given curriculum.
    pub fn node(&self, node: &Curriculum) -> Option<&TreeNode> {
        self.nodes.iter().find(|tree_node| &tree_node.node == node)
    }

    /// The first node (tree order) with the lowest test score, if there is a test phase.
    pub fn worst_test_node(&self) -> Option<&TreeNode> {
        self.nodes
            .iter()
            .filter(|node| node.test_score.is_some())
            .fold(None, |worst: Option<&TreeNode>, node| match worst {
                Some(worst) if worst.test_score <= node.test_score => Some(worst),
                _ => Some(node),
            })
    }
}

/// What a seed run needs besides the search context.
#[derive(Debug, Clone)]
pub struct SeedPlan<'a> {
    /// The run seed.
    pub seed: u64,
    /// L.
    pub max_length: usize,
    /// The budget unit.
    pub unit: BudgetUnit,
    /// The generators to replay.
    pub generators: &'a [Generator],
    /// The generators whose fixed-budget curricula get learning curves.
    pub compared: &'a [Generator],
    /// The fixed budget.
    pub fixed_budget: u64,
    /// Threads of the test phase.
    pub test_threads: usize,
}

/// Runs one seed: tree, replays, test phase.
pub async fn run_seed<E: Evaluator>(
    context: &SearchContext<'_, E>,
    plan: &SeedPlan<'_>,
) -> Result<SeedRun, ExperimentError> {
    let seed = plan.seed;
    let namespace = Namespace::of(context.task_set, context.settings, seed);
    info!(seed, namespace = %namespace, "tree evaluation started");
    let started = Instant::now();
    let tree = evaluate_tree_by_depth(context, plan.max_length, seed).await?;
    context.cache.flush().await?;
    let tree_seconds = started.elapsed().as_secs_f64();
    info!(
        seed,
        nodes = tree.nodes.len(),
        trained = tree.trained,
        cache_hits = tree.cache_hits,
        seconds = tree_seconds,
        "tree evaluated"
    );

    let started = Instant::now();
    let mut traces = Vec::with_capacity(plan.generators.len());
    for &generator in plan.generators {
        let spec = SearchSpec {
            generator,
            max_length: plan.max_length,
            budget: None,
            unit: plan.unit,
            run_seed: seed,
        };
        let outcome = run_search(context, &spec, |_| {}).await?;
        if outcome.trained > 0 {
            return Err(ExperimentError::ReplayTrained {
                seed,
                generator: generator.to_string(),
                trained: outcome.trained,
            });
        }
        traces.push((generator, outcome.trace));
    }
    let replay_seconds = started.elapsed().as_secs_f64();
    info!(
        seed,
        generators = traces.len(),
        seconds = replay_seconds,
        "generators replayed"
    );

    let started = Instant::now();
    let tests = if has_test_phase(context.task_set.kind) {
        let mut policies = Vec::with_capacity(tree.nodes.len());
        for (node, _) in &tree.nodes {
            match context.cache.get(namespace, node)? {
                Lookup::Hit(record) => policies.push((node.clone(), record.policy)),
                _ => {
                    return Err(ExperimentError::NodeMissing {
                        seed,
                        node: node.clone(),
                    })
                }
            }
        }
        let task_set = Arc::new(context.task_set.clone());
        let settings = *context.settings;
        let threads = plan.test_threads;
        let tests = tokio::task::spawn_blocking(move || {
            test_nodes(&task_set, &settings, seed, &policies, threads)
        })
        .await
        .map_err(|_| ExperimentError::TestThreadPanicked { seed })??;
        Some(tests)
    } else {
        info!(
            seed,
            domain = context.task_set.kind.name(),
            "no test phase: the domain has no target test tasks"
        );
        None
    };
    let test_seconds = started.elapsed().as_secs_f64();
    if tests.is_some() {
        info!(
            seed,
            nodes = tree.nodes.len(),
            threads = plan.test_threads,
            seconds = test_seconds,
            "test phase done"
        );
    }

    let mut tests: Vec<Option<NodeTest>> = match tests {
        Some(tests) => tests.into_iter().map(Some).collect(),
        None => vec![None; tree.nodes.len()],
    };
    let nodes: Vec<TreeNode> = tree
        .nodes
        .iter()
        .zip(&tests)
        .map(|((node, result), test)| TreeNode {
            node: node.clone(),
            result: *result,
            cost: result.cost(plan.unit),
            test_score: test.as_ref().map(|test| test.score),
            test_steps: test.as_ref().map_or(0, |test| test.steps),
        })
        .collect();
    let mut run = SeedRun {
        seed,
        namespace: namespace.to_string(),
        nodes,
        trained: tree.trained,
        cache_hits: tree.cache_hits,
        traces,
        curves: FxHashMap::default(),
        seconds: PhaseSeconds {
            tree: tree_seconds,
            replay: replay_seconds,
            test: test_seconds,
        },
    };
    let mut wanted = vec![Curriculum::root()];
    wanted.extend(run.worst_test_node().map(|node| node.node.clone()));
    for (generator, trace) in &run.traces {
        if plan.compared.contains(generator) {
            wanted.extend(
                trace
                    .best_within(plan.fixed_budget)
                    .map(|point| point.node.clone()),
            );
        }
    }
    for (index, (node, _)) in tree.nodes.iter().enumerate() {
        if wanted.contains(node) {
            if let Some(test) = tests[index].take() {
                run.curves.insert(node.clone(), test.curve);
            }
        }
    }
    Ok(run)
}
