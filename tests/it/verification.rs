//! Verification at the end of a run (`--verify-top N`, design.md §5.2), as a user runs it: off by
//! default (the summary and results file of `cursus run` unchanged); on, a results file with a
//! `verification` object that is the same on every run, with 1 or 2 local threads, resumed from
//! the cache, and through real gRPC workers (1 or 2); the spend stays within the budget, the
//! empty curriculum is always a candidate, and a round that does not fit is dropped. The summary
//! (text and JSON) says the verified answer; the run id changes only when verification is on; the
//! synthetic domain refuses it, naming the flag; a failed verification leaves the search's file
//! marked failed.

use std::path::Path;
use std::sync::Arc;

use cursus_cache::MemoryPolicyStore;
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::NodeRecord;
use cursus_coordinator::driver::SpeculationPolicy;
use cursus_coordinator::evaluator::{EvaluationJob, Evaluator, EvaluatorError, TestJob};
use cursus_coordinator::local_evaluator::LocalEvaluator;
use cursus_coordinator::run::{run as run_with, RunError, RunFailure};
use cursus_coordinator::run_config::{RunConfig, RunOptions};
use cursus_coordinator::verification::round_seed;
use serde_json::Value;

use crate::support::golden::KEYCORRIDOR_SUB_PROBLEM;
use crate::support::{self, as_strs, assert_logged, coordinator, cursus, text, worker, MINUTE};

/// Runs `cursus run ARGS` with its cache and results file in `dir`; returns stdout, stderr and the
/// results file's text.
fn run(dir: &Path, args: &[&str]) -> (String, String, String) {
    let output_path = dir.join("results.json");
    let cache = dir.join("cache");
    let mut all = vec![
        "run",
        "--cache-dir",
        cache.to_str().unwrap(),
        "--output",
        output_path.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let output = cursus(dir, &all);
    assert!(
        output.status.success(),
        "cursus {all:?} failed: {}",
        text(&output.stderr)
    );
    let results = std::fs::read_to_string(&output_path).expect("results written");
    (text(&output.stdout), text(&output.stderr), results)
}

fn json(text: &str) -> Value {
    serde_json::from_str(text).expect("results file is JSON")
}

/// The file without what says how each node was obtained (`trained`, `cache_hits`, `from_cache`).
fn without_provenance(mut results: Value) -> Value {
    let top = results.as_object_mut().unwrap();
    top.remove("trained");
    top.remove("cache_hits");
    for evaluation in top["evaluations"].as_array_mut().unwrap() {
        evaluation.as_object_mut().unwrap().remove("from_cache");
    }
    results
}

/// Checks what §5.2 promises of a results file with a verification object, for a run of
/// `budget` (`None`: unlimited) with `top` candidates and `rounds` rounds; returns the object.
fn check_verification(results: &Value, budget: Option<u64>, top: usize, rounds: u64) -> Value {
    let verification = results["verification"].clone();
    assert!(verification.is_object(), "a verification object: {results}");
    assert_eq!(verification["top"], top);
    assert_eq!(verification["rounds"], rounds);
    let candidates = verification["candidates"].as_array().unwrap();
    let roots = candidates
        .iter()
        .filter(|candidate| candidate["curriculum"] == serde_json::json!([]))
        .count();
    assert_eq!(
        roots, 1,
        "the empty curriculum is a candidate: {verification}"
    );
    assert!(candidates.len() == top + 1 || candidates.len() == top);
    // The first `top` are the best by search score, in order.
    let scores: Vec<f64> = candidates[..top]
        .iter()
        .map(|candidate| candidate["search_score"].as_f64().unwrap())
        .collect();
    assert!(
        scores.windows(2).all(|pair| pair[0] >= pair[1]),
        "{scores:?}"
    );
    assert_eq!(
        results["best"]["curriculum"], candidates[0]["curriculum"],
        "`best` stays the search's best, the first candidate"
    );
    let kept = verification["rounds_kept"].as_u64().unwrap();
    assert!((1..=rounds).contains(&kept), "{verification}");
    if budget.is_none() {
        assert_eq!(kept, rounds, "an unlimited budget runs every round");
    }
    let mut cost = 0;
    for candidate in candidates {
        assert_eq!(
            candidate["round_scores"].as_array().unwrap().len() as u64,
            kept
        );
        assert!(candidate["verified_mean"].is_number());
        assert_eq!(candidate["interval"].is_array(), kept >= 2);
        cost += candidate["cost"].as_u64().unwrap();
    }
    assert_eq!(verification["spent"].as_u64().unwrap(), cost);
    // The answer is the highest verified mean.
    let best_mean = candidates
        .iter()
        .map(|candidate| candidate["verified_mean"].as_f64().unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    let answer = candidates
        .iter()
        .find(|candidate| candidate["curriculum"] == verification["answer"])
        .expect("the answer is a candidate");
    assert_eq!(answer["verified_mean"].as_f64().unwrap(), best_mean);
    assert!(verification["versus_runner_up"]["distinguishable"].is_boolean());
    if verification["answer"] != serde_json::json!([]) {
        assert!(verification["versus_empty"]["distinguishable"].is_boolean());
    }
    // `spent` is the search's plus the verification's, within the budget.
    let searched = results["evaluations"].as_array().unwrap().last().unwrap()["cumulative_cost"]
        .as_u64()
        .unwrap();
    assert_eq!(results["spent"].as_u64().unwrap(), searched + cost);
    if let Some(budget) = budget {
        let reserved = verification["reserved"].as_u64().unwrap();
        assert!(searched <= budget - reserved, "the search left the reserve");
        assert!(results["spent"].as_u64().unwrap() <= budget);
        assert_eq!(results["settings"]["search"]["budget"], budget);
    } else {
        assert!(verification.get("reserved").is_none());
    }
    verification
}

#[test]
fn without_verification_the_default_run_is_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let (stdout, stderr, results) = run(dir.path(), &["--verify-top", "0"]);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "best curriculum: 4 -> step_min -> 1_L");
    assert_eq!(lines[1], "score:           13057.000");
    assert!(lines[2].starts_with("spent:           ") && lines[2].contains(" from cache"));
    assert!(lines[3].starts_with("results:         "));
    assert_eq!(lines.len(), 4, "{stdout}");
    assert!(!results.contains("verification"), "no verification object");
    assert!(
        !stderr.contains("verification"),
        "no verification line: {stderr}"
    );
}

#[test]
fn verify_top_3_is_the_same_on_every_run_and_with_1_or_2_threads() {
    let args = ["--budget", "1M", "--verify-top", "3"];
    let one = tempfile::tempdir().unwrap();
    let (stdout, stderr, first) = run(one.path(), &[&args[..], &["--workers", "1"]].concat());
    let two = tempfile::tempdir().unwrap();
    let (_, _, second) = run(two.path(), &[&args[..], &["--workers", "2"]].concat());
    assert_eq!(first, second, "the same results file, byte for byte");
    let results = json(&first);
    let verification = check_verification(&results, Some(1_000_000), 3, 4);
    assert_eq!(verification["reserved"], 200_000);
    assert_eq!(verification["share"], 0.2);
    // The summary a user reads.
    for needle in [
        "best curriculum: ",
        "(the search's own score, before verification)",
        "verified answer: ",
        "verified mean ",
        "vs runner-up:    ",
        "vs empty:        ",
        "distinguishable from",
        ": the search ",
        ", the verification ",
    ] {
        assert!(stdout.contains(needle), "{needle:?} in\n{stdout}");
    }
    let log: Vec<String> = stderr.lines().map(String::from).collect();
    assert_logged(
        &log,
        &["verification round", "round=1", "cost=", "kept=true"],
    );
    assert_logged(
        &log,
        &["verification finished", "answer=", "mean=", "rounds="],
    );
    assert_logged(
        &log,
        &["run finished", "verified_curriculum=", "verified_mean="],
    );
    // Resumed from the cache: the search is read back, the verification recomputed identically.
    let (_, _, again) = run(two.path(), &[&args[..], &["--workers", "2"]].concat());
    let again = json(&again);
    assert_eq!(again["verification"], results["verification"]);
    assert_eq!(without_provenance(again), without_provenance(results));
}

#[test]
fn the_status_line_names_the_verification_round_once_the_search_is_over() {
    // Off a terminal `cursus run` logs the status line every --status-interval; once the search
    // is over it names the last verification round that ended (R = 4 rounds here, each longer
    // than the 1 ms interval).
    let dir = tempfile::tempdir().unwrap();
    let (_, stderr, _) = run(
        dir.path(),
        &[
            "--budget",
            "1M",
            "--verify-top",
            "3",
            "--status-interval",
            "0.001",
            "--workers",
            "1",
        ],
    );
    let log: Vec<String> = stderr.lines().map(String::from).collect();
    assert_logged(
        &log,
        &["status", "verification_round=1", "verification_rounds=4"],
    );
    let searching = log
        .iter()
        .find(|line| line.contains(" status ") || line.contains("status run="))
        .expect("a status line");
    assert!(
        !searching.contains("verification_round"),
        "the search's status lines name no round: {searching}"
    );
}

#[test]
fn verification_settings_are_part_of_the_run_id_only_when_on() {
    let dir = tempfile::tempdir().unwrap();
    let id = |args: &[&str]| {
        let mut all = vec!["run", "--budget", "20k", "--max-length", "1"];
        all.extend_from_slice(args);
        let output = cursus(dir.path(), &all);
        assert!(output.status.success(), "{}", text(&output.stderr));
        let stdout = text(&output.stdout);
        let path = stdout
            .lines()
            .find_map(|line| line.strip_prefix("results:         "))
            .unwrap()
            .to_string();
        let results = json(&std::fs::read_to_string(dir.path().join(&path)).unwrap());
        results["run_id"].as_str().unwrap().to_string()
    };
    let off = id(&[]);
    assert_eq!(id(&["--verify-top", "0", "--verify-rounds", "9"]), off);
    let on = id(&["--verify-top", "1", "--verify-rounds", "2"]);
    assert_ne!(on, off);
    assert_ne!(id(&["--verify-top", "1", "--verify-rounds", "3"]), on);
}

#[test]
fn bad_verification_settings_fail_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (
            &["--domain", "synthetic", "--verify-top", "1"][..],
            "verify-top: the synthetic domain has no scoring to repeat",
        ),
        (
            &["--verify-top", "1", "--verify-share", "1"][..],
            "verify-share: 1 is out of range",
        ),
        (
            &["--verify-rounds", "0"][..],
            "verify-rounds: 0 is out of range",
        ),
    ] {
        let output = cursus(dir.path(), &[&["run"][..], args].concat());
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        let stderr = text(&output.stderr);
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
}

/// Runs a coordinator for `run` with `workers` workers in `dir`; returns its results file.
fn distributed(dir: &Path, run: &[&str], workers: usize) -> Value {
    let args = support::coordinator_args(dir, run, &["--worker-timeout", "5"]);
    let (coordinator, port) = coordinator(dir, &as_strs(&args));
    let _workers: Vec<_> = (0..workers)
        .map(|index| worker(dir, port, &format!("w{index}"), &[]))
        .collect();
    let (stdout, log) = coordinator.wait_success(MINUTE * 3);
    assert!(stdout.contains("verified answer: "), "{stdout}");
    assert_logged(&log, &["verification finished"]);
    support::results(&dir.join("distributed.json"))
}

#[test]
fn grpc_workers_give_the_local_verification_with_1_or_2_workers() {
    let run_args = [
        "--budget",
        "300k",
        "--verify-top",
        "2",
        "--verify-rounds",
        "3",
    ];
    let one = tempfile::tempdir().unwrap();
    let with_one = distributed(one.path(), &run_args, 1);
    let two = tempfile::tempdir().unwrap();
    let with_two = distributed(two.path(), &run_args, 2);
    check_verification(&with_one, Some(300_000), 2, 3);
    assert_eq!(
        without_provenance(with_one.clone()),
        without_provenance(with_two)
    );
    let local = tempfile::tempdir().unwrap();
    let (_, _, local) = run(local.path(), &[&run_args[..], &["--workers", "2"]].concat());
    assert_eq!(
        without_provenance(json(&local)),
        without_provenance(with_one)
    );
}

/// Each candidate's `episodes` over the kept rounds, per round.
fn episodes_per_round(verification: &Value) -> Vec<u64> {
    let kept = verification["rounds_kept"].as_u64().unwrap();
    verification["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|candidate| candidate["episodes"].as_u64().unwrap() / kept)
        .collect()
}

#[test]
fn the_test_horizon_scores_every_round_with_e_test_episodes_locally_and_over_grpc() {
    // design.md §5.2.7: at the test horizon a round scores each candidate with E_test learning
    // episodes on the target training task (Block Dude: 1 400 instead of 400), the same locally
    // and through a gRPC worker, which scores with the job's settings, not the run's.
    let settings = cursus_common::settings::EvaluationSettings::default_for(
        cursus_common::registry::DomainKind::BlockDude,
    );
    // Half of the budget reserved, so that both rounds fit at the test horizon's cost.
    let run_args = [
        "--budget",
        "300k",
        "--verify-share",
        "0.5",
        "--verify-top",
        "2",
        "--verify-rounds",
        "2",
    ];
    let horizon_args = [&run_args[..], &["--verify-horizon", "test"]].concat();
    let search = tempfile::tempdir().unwrap();
    let (_, _, at_search) = run(
        search.path(),
        &[&run_args[..], &["--workers", "2"]].concat(),
    );
    let at_search = json(&at_search);
    let local = tempfile::tempdir().unwrap();
    let (stdout, stderr, at_test) = run(
        local.path(),
        &[&horizon_args[..], &["--workers", "2"]].concat(),
    );
    let at_test = json(&at_test);
    let verification = check_verification(&at_test, Some(300_000), 2, 2);
    assert_eq!(verification["horizon"], "test");
    assert!(at_search["verification"].get("horizon").is_none());
    assert!(
        episodes_per_round(&verification)
            .iter()
            .all(|&episodes| episodes == settings.test_episodes),
        "{verification}"
    );
    assert!(
        episodes_per_round(&at_search["verification"])
            .iter()
            .all(|&episodes| episodes == settings.target_episodes),
        "{}",
        at_search["verification"]
    );
    // The search itself is the same; its budget, the run's settings and so its nodes too.
    assert_eq!(at_test["evaluations"], at_search["evaluations"]);
    assert_ne!(at_test["run_id"], at_search["run_id"]);
    assert!(stdout.contains("at the test horizon"), "{stdout}");
    assert_logged(
        &stderr.lines().map(String::from).collect::<Vec<_>>(),
        &["verification started", "horizon=\"test\""],
    );
    let remote = tempfile::tempdir().unwrap();
    let over_grpc = distributed(remote.path(), &horizon_args, 1);
    assert_eq!(without_provenance(over_grpc), without_provenance(at_test));
}

#[test]
fn a_keycorridor_run_verifies_its_whole_small_tree() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        &KEYCORRIDOR_SUB_PROBLEM[..],
        &[
            "--verify-top",
            "2",
            "--verify-rounds",
            "2",
            "--workers",
            "2",
        ],
    ]
    .concat();
    let (stdout, _, results) = run(dir.path(), &args);
    let results = json(&results);
    let verification = check_verification(&results, None, 2, 2);
    assert_eq!(verification["candidates"].as_array().unwrap().len(), 3);
    assert!(stdout.contains("verified answer: "), "{stdout}");
}

#[test]
fn the_rounds_that_do_not_fit_the_budget_are_not_run() {
    let dir = tempfile::tempdir().unwrap();
    // A 60k reserve holds about two rounds of four candidates (about 30k each) out of ten.
    let args = [
        "--budget",
        "300k",
        "--verify-top",
        "3",
        "--verify-rounds",
        "10",
    ];
    let (_, stderr, results) = run(dir.path(), &args);
    let results = json(&results);
    let verification = check_verification(&results, Some(300_000), 3, 10);
    assert!(verification["rounds_kept"].as_u64().unwrap() < 10);
    // Here round 2 was expected to fit (its candidates' search-time target costs do) but cost
    // more than was left: it is dropped, not charged, and ends the verification.
    let log: Vec<String> = stderr.lines().map(String::from).collect();
    assert_logged(&log, &["verification round", "round=2", "kept=false"]);
    assert_eq!(verification["rounds_kept"], 1);
    // A 15k reserve holds none: the answer is the search's best, unverified and not compared.
    let (stdout, _, results) = run(
        dir.path(),
        &[&args[..], &["--verify-share", "0.05"]].concat(),
    );
    let results = json(&results);
    let verification = &results["verification"];
    assert_eq!(verification["rounds_kept"], 0);
    assert_eq!(verification["spent"], 0);
    assert_eq!(verification["answer"], results["best"]["curriculum"]);
    assert!(verification.get("versus_runner_up").is_none());
    assert!(verification.get("versus_empty").is_none());
    assert!(verification["candidates"][0]["verified_mean"].is_null());
    assert!(results["spent"].as_u64().unwrap() <= 300_000);
    assert!(
        stdout.contains("no verification round fitted the budget"),
        "{stdout}"
    );
}

#[test]
fn the_json_summary_has_the_verification() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(
        dir.path(),
        &[
            "--log-format",
            "json",
            "run",
            "--budget",
            "300k",
            "--verify-top",
            "2",
            "--output",
            "results.json",
        ],
    );
    assert!(output.status.success(), "{}", text(&output.stderr));
    let summary = json(text(&output.stdout).lines().last().unwrap());
    let results = json(&std::fs::read_to_string(dir.path().join("results.json")).unwrap());
    assert_eq!(summary["message"], "summary");
    assert_eq!(summary["spent"], results["spent"]);
    let verification = &summary["verification"];
    assert_eq!(verification["answer"], results["verification"]["answer"]);
    assert_eq!(
        verification["rounds_kept"],
        results["verification"]["rounds_kept"]
    );
    assert!(verification["verified_mean"].is_number());
    assert!(verification["versus_runner_up"]["distinguishable"].is_boolean());
}

/// Local threads that fail every job of the first verification round of run seed 1.
struct FailingFirstRound(LocalEvaluator);

impl Evaluator for FailingFirstRound {
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        if jobs.iter().any(|job| job.seed == round_seed(1, 1)) {
            return Err(EvaluatorError::Panicked("the first round fails".into()));
        }
        self.0.evaluate(jobs).await
    }

    async fn test(&self, jobs: Vec<TestJob>) -> Result<Vec<TestOutcome>, EvaluatorError> {
        self.0.test(jobs).await
    }

    fn parallelism(&self) -> usize {
        self.0.parallelism()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_verification_leaves_the_whole_search_in_a_file_marked_failed() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("results.json");
    let config = RunConfig::resolve(RunOptions {
        budget: Some("300k".into()),
        verify_top: Some(2),
        workers: Some(2),
        cache_dir: Some(dir.path().join("cache")),
        output: Some(output.clone()),
        ..Default::default()
    })
    .unwrap();
    let threads = || {
        LocalEvaluator::new(
            Arc::new(config.task_set.clone()),
            config.settings.clone(),
            2,
        )
    };
    let cache = MemoryPolicyStore::new();
    let error = run_with(
        &config,
        || Ok(cache.clone()),
        &FailingFirstRound(threads()),
        SpeculationPolicy::OFF,
        |_| {},
    )
    .await
    .unwrap_err();
    let RunError::Failed(failed) = &error else {
        panic!("a failed run with its files: {error}")
    };
    assert!(matches!(failed.error, RunFailure::Verification(_)));
    assert_eq!(
        error.to_string(),
        "verification: an evaluation panicked: the first round fails"
    );
    let marked = support::results(&output);
    assert_eq!(marked["status"], "failed");
    assert!(marked.get("verification").is_none());
    let searched = support::evaluations(&output);
    // The same command again: the search from the cache, the verification anew.
    let open_cache = || Ok(cache.clone());
    let report = run_with(
        &config,
        open_cache,
        &threads(),
        SpeculationPolicy::OFF,
        |_| {},
    )
    .await
    .unwrap();
    assert!(report.verification.is_some());
    assert_eq!(
        support::evaluations(&output),
        searched,
        "the whole search was in it"
    );
    assert_eq!(marked["spent"], report.outcome.spent());
}
