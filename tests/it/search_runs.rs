//! The search as a user runs it (issue 3): determinism over worker counts, the sled cache reused
//! and validated, the synthetic domain's exact evaluation order through the whole driver.

use cursus_cache::{Namespace, PolicyCache, PolicyStore};
use cursus_common::curriculum::Curriculum;
use cursus_coordinator::driver::SpeculationPolicy;
use cursus_coordinator::local_evaluator::LocalEvaluator;
use cursus_coordinator::run::{run as run_with, RunReport};
use cursus_coordinator::run_config::{RunConfig, RunOptions};
use serde_json::Value;

fn options(cache: &std::path::Path, output: &std::path::Path) -> RunOptions {
    RunOptions {
        cache_dir: Some(cache.to_path_buf()),
        output: Some(output.to_path_buf()),
        ..Default::default()
    }
}

async fn run(options: RunOptions) -> (RunReport, Value) {
    let config = RunConfig::resolve(options).expect("valid options");
    let evaluator = LocalEvaluator::for_run(&config);
    let open_cache = || PolicyCache::open(&config.cache_dir);
    let report = run_with(
        &config,
        open_cache,
        &evaluator,
        SpeculationPolicy::OFF,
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

/// The parts of a results file that must not depend on workers or cache state.
fn comparable(results: &Value) -> String {
    let mut evaluations = results["evaluations"].clone();
    for evaluation in evaluations.as_array_mut().unwrap() {
        evaluation.as_object_mut().unwrap().remove("from_cache");
    }
    serde_json::to_string(&(
        &results["best"],
        &results["spent"],
        &results["budget_exhausted"],
        evaluations,
    ))
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn result_cost_and_trace_are_identical_for_1_2_and_8_workers() {
    for (domain, generator, budget) in [
        ("blockdude", "SourceTaskUtilityLazyDFS", "600k"),
        ("blockdude", "RegretAStar", "400k"),
        ("synthetic", "PolicyChangeDFS", "60k"),
    ] {
        let mut reference = None;
        for workers in [1, 2, 8] {
            let dir = tempfile::tempdir().unwrap();
            let (report, results) = run(RunOptions {
                domain: Some(domain.into()),
                generator: Some(generator.into()),
                budget: Some(budget.into()),
                workers: Some(workers),
                ..options(&dir.path().join("cache"), &dir.path().join("results.json"))
            })
            .await;
            assert!(
                report.outcome.budget_exhausted,
                "{domain}: the budget should bind"
            );
            assert!(
                results["settings"].get("workers").is_none(),
                "not part of the search"
            );
            let trace = comparable(&results);
            match &reference {
                None => reference = Some(trace),
                Some(expected) => assert_eq!(
                    &trace, expected,
                    "{domain} {generator}: {workers} workers differ from 1"
                ),
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_run_reuses_every_cached_node_and_trains_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let base = RunOptions {
        budget: Some("500k".into()),
        ..options(&dir.path().join("cache"), &dir.path().join("first.json"))
    };
    let (first, first_results) = run(base.clone()).await;
    assert!(first.outcome.trained >= first.outcome.committed.len());
    assert_eq!(first.outcome.cache_hits, 0);
    let (second, second_results) = run(RunOptions {
        output: Some(dir.path().join("second.json")),
        ..base.clone()
    })
    .await;
    assert_eq!(
        second.outcome.trained, 0,
        "no training steps in the second run"
    );
    assert_eq!(
        second.outcome.cache_hits,
        second.outcome.committed.len() + 1
    );
    assert!(second_results["evaluations"]
        .as_array()
        .unwrap()
        .iter()
        .all(|e| e["from_cache"] == true));
    assert_eq!(comparable(&first_results), comparable(&second_results));
    // Another seed is another namespace: nothing is reused.
    let (third, _) = run(RunOptions {
        seed: Some(2),
        output: Some(dir.path().join("third.json")),
        ..base
    })
    .await;
    assert_eq!(third.outcome.cache_hits, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_corrupt_cache_entry_is_detected_and_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let cache_dir = dir.path().join("cache");
    let base = RunOptions {
        budget: Some("300k".into()),
        ..options(&cache_dir, &dir.path().join("first.json"))
    };
    let (_, first_results) = run(base.clone()).await;
    {
        let config = RunConfig::resolve(base.clone()).unwrap();
        let cache = PolicyCache::open(&cache_dir).unwrap();
        let namespace = Namespace::of(&config.task_set, &config.settings, config.seed);
        let node = Curriculum::from_tasks(vec![first_results["evaluations"][1]["curriculum"][0]
            .as_str()
            .and_then(|name| config.task_set.source_index(name))
            .unwrap()])
        .unwrap();
        cache
            .overwrite_raw(namespace, &node, b"CRSN\x01\x00garbage-bytes")
            .unwrap();
        cache.flush().await.unwrap();
    }
    let (second, second_results) = run(RunOptions {
        output: Some(dir.path().join("second.json")),
        ..base
    })
    .await;
    assert_eq!(
        second.outcome.trained, 1,
        "exactly the corrupt node is recomputed"
    );
    assert_eq!(comparable(&first_results), comparable(&second_results));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn synthetic_table_gives_the_exact_lazy_dfs_order_through_the_driver() {
    // Three sources, L = 2, Regret (value = score; an unevaluated node is estimated by the mean
    // score of the shallowest evaluated nodes with the same last task, +∞ if none). LazyDFS:
    // expand the root: its children are all +∞, ties by task index -> a, b, c. Push the best
    // unexpanded child: b (5). Expand b: [b,c] is estimated by [c] = 3, [b,a] by [a] = 1 -> b,c then
    // b,a. Depth 2 = L: nothing to push, pop b. Push c (3), expand: [c,b] ~ [b] = 5, [c,a] ~ 1.
    // Pop c, push a, expand: [a,b] ~ 5, [a,c] ~ 3.
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("table.txt");
    std::fs::write(
        &table,
        "sources a b c\n\
         node - score=0 target-steps=10\n\
         node a score=1 source-steps=5 target-steps=10\n\
         node b score=5 source-steps=5 target-steps=10\n\
         node c score=3 source-steps=5 target-steps=10\n\
         node a,b score=2 source-steps=5 target-steps=10\n\
         node a,c score=9 source-steps=5 target-steps=10\n\
         node b,a score=4 source-steps=5 target-steps=10\n\
         node b,c score=6 source-steps=5 target-steps=10\n\
         node c,a score=7 source-steps=5 target-steps=10\n\
         node c,b score=8 source-steps=5 target-steps=10\n",
    )
    .unwrap();
    let (report, results) = run(RunOptions {
        domain: Some("synthetic".into()),
        tasks: Some(table),
        generator: Some("RegretLazyDFS".into()),
        budget: Some("unlimited".into()),
        max_length: Some(2),
        ..options(&dir.path().join("cache"), &dir.path().join("results.json"))
    })
    .await;
    let order: Vec<String> = results["evaluations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            e["curriculum"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| t.as_str().unwrap())
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    assert_eq!(
        order,
        ["", "a", "b", "c", "b,c", "b,a", "c,b", "c,a", "a,b", "a,c"]
    );
    assert_eq!(results["best"]["curriculum"], serde_json::json!(["a", "c"]));
    assert_eq!(report.outcome.spent(), 10 + 9 * 15);
    // With a budget of 70 the last node that fits is the 5th (10 + 4 × 15 = 70): [b,c] (6) is best.
    let (bounded, bounded_results) = run(RunOptions {
        domain: Some("synthetic".into()),
        tasks: Some(dir.path().join("table.txt")),
        generator: Some("RegretLazyDFS".into()),
        budget: Some("70".into()),
        max_length: Some(2),
        ..options(&dir.path().join("cache"), &dir.path().join("bounded.json"))
    })
    .await;
    assert_eq!(bounded.outcome.committed.len(), 5);
    assert_eq!(
        bounded_results["best"]["curriculum"],
        serde_json::json!(["b", "c"])
    );
}
