//! Speculation (issue 11, design.md §6): the asynchronous driver commits in the one-worker order,
//! so result, cost and anytime trace are the same for 1, 2, 8 and 64 local workers, with and
//! without speculation, and when a run resumes from a cache that holds speculated nodes. The
//! overhead (cost trained but not committed) is reported, and the cap bounds it.

use cursus_cache::MemoryPolicyStore;
use cursus_coordinator::driver::{Speculation, SpeculationPolicy};
use cursus_coordinator::local_evaluator::LocalEvaluator;
use cursus_coordinator::run::{run as run_with, RunReport};
use cursus_coordinator::run_config::{RunConfig, RunOptions};
use cursus_search::Generator;
use serde_json::Value;

const AUTO: SpeculationPolicy = SpeculationPolicy {
    speculation: Speculation::Auto,
    cap: None,
};

/// Runs `options` against `cache` (the tests here do not test sled: the in-memory store).
async fn run(
    options: RunOptions,
    speculation: SpeculationPolicy,
    cache: &MemoryPolicyStore,
) -> (RunReport, Value) {
    let config = RunConfig::resolve(options).expect("valid options");
    let evaluator = LocalEvaluator::for_run(&config);
    let report = run_with(
        &config,
        || Ok(cache.clone()),
        &evaluator,
        speculation,
        |_| {},
    )
    .await
    .expect("the run succeeds");
    let text = std::fs::read_to_string(&report.results_path).expect("results file written");
    (
        report,
        serde_json::from_str(&text).expect("results file is JSON"),
    )
}

fn synthetic(
    dir: &std::path::Path,
    generator: Generator,
    budget: &str,
    workers: usize,
) -> RunOptions {
    RunOptions {
        domain: Some("synthetic".into()),
        generator: Some(generator.to_string()),
        budget: Some(budget.into()),
        workers: Some(workers),
        cache_dir: Some(dir.join("cache")),
        output: Some(dir.join("results.json")),
        ..Default::default()
    }
}

/// Everything in the results file that belongs to the search: all but the version, how nodes were
/// obtained (`trained`, `cache_hits`, `from_cache`) and what speculation cost.
fn search_part(results: &Value) -> Value {
    let mut results = results.clone();
    let top = results.as_object_mut().unwrap();
    for field in ["cursus_version", "trained", "cache_hits", "speculation"] {
        top.remove(field);
    }
    for evaluation in top["evaluations"].as_array_mut().unwrap() {
        evaluation.as_object_mut().unwrap().remove("from_cache");
    }
    results
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_generator_gives_the_same_results_for_any_workers_and_speculation() {
    // The synthetic tree (5 sources, L = 3: 86 nodes of 5 000 to 7 000 steps): a budget of 150k
    // binds every generator after about 25 nodes; `unlimited` evaluates the whole tree.
    let policies = [
        SpeculationPolicy::OFF,
        AUTO,
        SpeculationPolicy {
            speculation: Speculation::AtMost(3),
            cap: None,
        },
    ];
    for generator in Generator::all() {
        for budget in ["150k", "unlimited"] {
            let mut reference: Option<Value> = None;
            for workers in [1, 2, 8, 64] {
                for policy in policies {
                    let dir = tempfile::tempdir().unwrap();
                    let (report, results) = run(
                        synthetic(dir.path(), generator, budget, workers),
                        policy,
                        &MemoryPolicyStore::new(),
                    )
                    .await;
                    assert_eq!(report.outcome.budget_exhausted, budget == "150k");
                    let speculated = results.get("speculation");
                    assert_eq!(
                        speculated.is_some(),
                        policy != SpeculationPolicy::OFF,
                        "the speculation block is there exactly when speculation is on"
                    );
                    if let Some(speculated) = speculated {
                        assert_eq!(speculated["overhead"], report.speculation.overhead);
                    }
                    // Trained = committed (all trained here) + trained but not committed.
                    assert_eq!(
                        report.outcome.trained,
                        report.outcome.committed.len() + report.speculation.overhead_nodes,
                        "{generator} {budget} {workers} {}",
                        policy.speculation
                    );
                    if budget == "unlimited" {
                        assert_eq!(report.outcome.committed.len(), 86, "the whole tree");
                        assert_eq!(report.speculation.overhead, 0, "nothing is left out");
                    }
                    let part = search_part(&results);
                    match &reference {
                        None => reference = Some(part),
                        Some(expected) => assert_eq!(
                            &part, expected,
                            "{generator} {budget}: {workers} workers, speculation {} differ",
                            policy.speculation
                        ),
                    }
                }
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_speculation_off_only_the_last_batch_is_trained_past_the_budget() {
    // SourceTaskUtilityLazyDFS with one worker and no speculation evaluates whole expansions:
    // the nodes trained but not committed are the rest of the expansion the budget cut, at most
    // the 5 children of the root (the largest expansion), and none are speculative.
    let dir = tempfile::tempdir().unwrap();
    let generator: Generator = "SourceTaskUtilityLazyDFS".parse().unwrap();
    let (report, _) = run(
        synthetic(dir.path(), generator, "150k", 1),
        SpeculationPolicy::OFF,
        &MemoryPolicyStore::new(),
    )
    .await;
    assert_eq!(report.speculation.speculative_starts, 0);
    assert!(report.speculation.overhead_nodes <= 5);
    assert!(report.speculation.left_out.is_some());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_resumed_on_a_cache_with_speculated_nodes_gets_the_same_results() {
    // A first run with a small budget speculates on 8 workers past its end (nodes in the cache,
    // not in its results); a second run with the full budget on the same cache, as after a crash
    // and a restart, must equal a fresh run with the full budget, and train fewer nodes.
    let generator: Generator = "SourceTaskUtilityLazyDFS".parse().unwrap();
    let shared = tempfile::tempdir().unwrap();
    let cache = MemoryPolicyStore::new();
    let (first, _) = run(synthetic(shared.path(), generator, "60k", 8), AUTO, &cache).await;
    assert!(first.outcome.budget_exhausted);
    let (resumed, resumed_results) =
        run(synthetic(shared.path(), generator, "150k", 8), AUTO, &cache).await;
    let fresh_dir = tempfile::tempdir().unwrap();
    let (fresh, fresh_results) = run(
        synthetic(fresh_dir.path(), generator, "150k", 1),
        SpeculationPolicy::OFF,
        &MemoryPolicyStore::new(),
    )
    .await;
    assert_eq!(search_part(&resumed_results), search_part(&fresh_results));
    assert!(
        resumed.outcome.cache_hits >= first.outcome.committed.len(),
        "every node the first run committed is reused"
    );
    assert!(resumed.outcome.trained < fresh.outcome.trained);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_cap_bounds_the_speculative_overhead() {
    // With a cap of 0, no speculative evaluation ever starts: the run is the one without
    // speculation, node for node.
    let generator: Generator = "PolicyChangeDFS".parse().unwrap();
    let capped = tempfile::tempdir().unwrap();
    let (report, results) = run(
        synthetic(capped.path(), generator, "150k", 8),
        SpeculationPolicy {
            speculation: Speculation::Auto,
            cap: Some(0.0),
        },
        &MemoryPolicyStore::new(),
    )
    .await;
    assert_eq!(report.speculation.speculative_starts, 0);
    assert_eq!(results["speculation"]["cap"], 0.0);
    let open = tempfile::tempdir().unwrap();
    let (uncapped, uncapped_results) = run(
        synthetic(open.path(), generator, "150k", 8),
        AUTO,
        &MemoryPolicyStore::new(),
    )
    .await;
    assert_eq!(search_part(&results), search_part(&uncapped_results));
    // DFS asks for one node at a time, so 8 workers speculate on 7 while it waits.
    assert!(uncapped.speculation.speculative_starts > 0);
}
