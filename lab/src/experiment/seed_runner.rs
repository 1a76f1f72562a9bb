//! Running one seed of the experiment, giving its [`SeedRun`]: (1) the whole tree evaluated once,
//! depth by depth (cached in sled, so a rerun trains nothing); (2) every generator replayed against
//! the warm cache with an unlimited budget, giving its anytime trace (it is charged only the nodes
//! it asked for); (3) the test phase of every node, shared by all generators. Learning curves are
//! kept only for the nodes the figures 6.6/6.8 need (the empty curriculum, the worst test-phase
//! curriculum, and each compared generator's result at the fixed budget). The test phase is kept in
//! the test-phase store ([`super::test_store`]): a node tested before (same tree namespace) is
//! read, not recomputed. With `--verify-seeds K` (design.md §8), (4) the candidates are verified
//! ([`super::verification`]), with the answers of the selection rules of `--rules`
//! ([`super::selection_rule`]) among them.

use std::time::Instant;

use cursus_common::curriculum::Curriculum;
use rustc_hash::FxHashMap;
use tracing::{info, warn};

use super::config::VerifySettings;
use super::error::ExperimentError;
use super::seed_run::{PhaseSeconds, SeedRun, TreeNode};
use super::selection_rule::{rule_answer, RuleSpec, SelectionRule};
use super::test_phase::{has_test_phase, jumpstart, test_seed};
use super::test_store::{StoredTest, TestLookup, TestStore};
use super::verification::{verify_seed, VerifyPlan};
use crate::tree_evaluation::evaluate_tree_by_depth;
use cursus_cache::{Lookup, Namespace};
use cursus_common::node_result::BudgetUnit;
use cursus_coordinator::driver::{run_search, DriverError, SearchContext, SpeculationPolicy};
use cursus_coordinator::evaluator::{Evaluator, TestJob};
use cursus_search::Generator;
use cursus_search::SearchSpec;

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
    /// Local threads for what runs on this machine whatever the evaluator: the rounds of
    /// `verified-fresh-targets`, whose task set the workers do not serve.
    pub local_threads: usize,
    /// The test-phase store.
    pub test_store: &'a TestStore,
    /// N of the jumpstart metric (first N test episodes).
    pub jumpstart_episodes: u32,
    /// K and M of the verified test scores; `None`: off.
    pub verify: Option<VerifySettings>,
    /// The selection rules of `--rules` (their answers join the verified candidates).
    pub rules: &'a [SelectionRule],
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
        let outcome = run_search(context, &spec, SpeculationPolicy::OFF, |_| {})
            .await?
            .outcome;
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
    let namespace_hex = namespace.to_string();
    let nodes: Vec<TreeNode> = tree
        .nodes
        .iter()
        .map(|(node, result)| {
            Ok(TreeNode {
                node: node.clone(),
                result: *result,
                cost: result.cost(plan.unit).map_err(DriverError::from)?,
                test_score: None,
                test_steps: 0,
                test_jumpstart: None,
            })
        })
        .collect::<Result<_, ExperimentError>>()?;
    // Checked once here, so that `total_cost` and every trace over these nodes cannot overflow.
    nodes.iter().try_fold(0u64, |sum, node| {
        plan.unit.add(sum, node.cost).map_err(DriverError::from)
    })?;
    let mut run = SeedRun {
        seed,
        namespace: namespace_hex,
        nodes,
        trained: tree.trained,
        cache_hits: tree.cache_hits,
        tested: 0,
        test_hits: 0,
        traces,
        curves: FxHashMap::default(),
        seconds: PhaseSeconds {
            tree: tree_seconds,
            replay: replay_seconds,
            test: 0.0,
        },
        verification: None,
    };
    if !has_test_phase(context.task_set.kind) {
        info!(
            seed,
            domain = context.task_set.kind.name(),
            "no test phase: the domain has no target test tasks"
        );
        return Ok(run);
    }
    let store = plan.test_store;
    let window = plan.jumpstart_episodes;
    let mut tests: Vec<Option<StoredTest>> = Vec::with_capacity(run.nodes.len());
    for tree_node in &run.nodes {
        tests.push(
            match store.get(namespace, window, &tree_node.node).map_err(
                |source| ExperimentError::TestStore { seed, source },
            )? {
                TestLookup::Hit(test) => Some(test),
                TestLookup::Miss => None,
                TestLookup::Invalid(reason) => {
                    warn!(seed, node = %tree_node.node, reason, "invalid test-phase entry recomputed");
                    None
                }
            },
        );
    }
    run.test_hits = tests.iter().filter(|test| test.is_some()).count();
    let missing: Vec<usize> = (0..tests.len()).filter(|&i| tests[i].is_none()).collect();
    let computed = test_indices(context, plan, namespace, &run.nodes, &missing).await?;
    let mut fresh = vec![false; tests.len()];
    for (index, test) in missing.iter().zip(computed) {
        fresh[*index] = true;
        tests[*index] = Some(test);
    }
    for (tree_node, test) in run.nodes.iter_mut().zip(&tests) {
        let test = test.as_ref().expect("every node tested");
        tree_node.test_score = Some(test.score);
        tree_node.test_steps = test.steps;
        tree_node.test_jumpstart = Some(test.jumpstart);
    }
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
    let wanted_flags: Vec<bool> = run
        .nodes
        .iter()
        .map(|tree_node| wanted.contains(&tree_node.node))
        .collect();
    let is_wanted = |index: usize| wanted_flags[index];
    // Stored without its curve, but a figure needs it now: test it again (same numbers).
    let curveless: Vec<usize> = (0..tests.len())
        .filter(|&i| is_wanted(i) && tests[i].as_ref().is_some_and(|t| t.curve.is_none()))
        .collect();
    let retested = test_indices(context, plan, namespace, &run.nodes, &curveless).await?;
    for (index, test) in curveless.iter().zip(retested) {
        fresh[*index] = true;
        tests[*index] = Some(test);
    }
    run.tested = fresh.iter().filter(|&&fresh| fresh).count();
    for index in 0..tests.len() {
        let test = tests[index].as_mut().expect("every node tested");
        if fresh[index] {
            let stored = StoredTest {
                curve: if is_wanted(index) {
                    test.curve.clone()
                } else {
                    None
                },
                ..test.clone()
            };
            store
                .put(namespace, window, &run.nodes[index].node, &stored)
                .map_err(|source| ExperimentError::TestStore { seed, source })?;
        }
        if is_wanted(index) {
            if let Some(curve) = test.curve.take() {
                run.curves.insert(run.nodes[index].node.clone(), curve);
            }
        }
    }
    store
        .flush()
        .map_err(|source| ExperimentError::TestStore { seed, source })?;
    run.seconds.test = started.elapsed().as_secs_f64();
    info!(
        seed,
        nodes = run.nodes.len(),
        tested = run.tested,
        from_store = run.test_hits,
        parallelism = context.evaluator.parallelism(),
        seconds = run.seconds.test,
        "test phase done"
    );
    if let Some(settings) = plan.verify {
        let mut rules = Vec::with_capacity(plan.rules.len());
        for &rule in plan.rules {
            let spec = RuleSpec {
                seed,
                max_length: plan.max_length,
                unit: plan.unit,
                budget: plan.fixed_budget,
                workers: plan.local_threads,
            };
            rules.extend(rule_answer(context, rule, spec).await?);
        }
        let verify = VerifyPlan {
            rules: &rules,
            settings,
            compared: plan.compared,
            fixed_budget: plan.fixed_budget,
            store,
        };
        run.verification = Some(verify_seed(context, &run, &verify).await?);
    }
    Ok(run)
}

/// Runs the test phase of the nodes at `indices` (their policies from the cache, tested by the
/// context's evaluator: on local threads, or on the workers of `cursus experiment --listen`), in
/// that order.
async fn test_indices<E: Evaluator>(
    context: &SearchContext<'_, E>,
    plan: &SeedPlan<'_>,
    namespace: Namespace,
    nodes: &[TreeNode],
    indices: &[usize],
) -> Result<Vec<StoredTest>, ExperimentError> {
    if indices.is_empty() {
        return Ok(Vec::new());
    }
    let seed = plan.seed;
    let mut jobs = Vec::with_capacity(indices.len());
    for &index in indices {
        let node = &nodes[index].node;
        match context.cache.get(&namespace.key(node), context.task_set)? {
            Lookup::Hit(record) => jobs.push(TestJob {
                node: node.clone(),
                seed: test_seed(node, seed),
                policy: record.policy,
            }),
            _ => {
                return Err(ExperimentError::NodeMissing {
                    seed,
                    node: node.clone(),
                })
            }
        }
    }
    let window = plan.jumpstart_episodes as usize;
    let tests = context
        .evaluator
        .test(jobs)
        .await
        .map_err(|source| ExperimentError::TestPhase { seed, source })?;
    Ok(tests
        .into_iter()
        .map(|test| StoredTest {
            score: test.score,
            steps: test.steps,
            jumpstart: jumpstart(&test.curve, window),
            curve: Some(test.curve),
        })
        .collect())
}
