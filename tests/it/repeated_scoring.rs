//! Repeated scoring, `--score-seeds K` (design.md §5.1), with real `cursus` processes: a K = 2 run
//! gives every node a `score_stderr` (in the JSON and in a CSV column), charges both scorings (each
//! node's source cost is K = 1's, from the golden results, and its target episodes twice K = 1's),
//! and is deterministic: two runs, with 1 and 2 local threads, write byte-identical files, and a
//! coordinator with two `cursus worker` processes gives the local result. K = 0 and K ≥ 2 on the
//! synthetic domain are refused at start naming the flag, and a coordinator refuses a worker's
//! result whose standard error does not fit the run's K (INVALID_ARGUMENT).

use std::collections::HashMap;
use std::path::Path;

use cursus_common::agent::codec::{encode_policy, Policy, PolicyKind};
use cursus_common::domain::blockdude::TileWeights;
use cursus_common::node_result::NodeResult;
use cursus_proto::convert::{policy_ref, result_header};
use serde_json::Value;
use tonic::Code;

use crate::support::golden::{golden, KEYCORRIDOR_SUB_PROBLEM};
use crate::support::raw::{self, poll};
use crate::support::{
    self, as_strs, assert_same_as_local, coordinator, coordinator_args, worker, MINUTE,
};

/// Runs `cursus run ARGS` in `dir` with its cache and results there (`<name>.json`); returns the
/// results file's and the evaluations CSV's text.
fn run(dir: &Path, name: &str, args: &[&str]) -> (String, String) {
    let output = dir.join(format!("{name}.json"));
    let cache = dir.join(format!("{name}-cache"));
    let mut all = vec![
        "run",
        "--cache-dir",
        cache.to_str().unwrap(),
        "--output",
        output.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let result = support::cursus_command(dir, &all)
        .env("RUST_LOG", "warn")
        .output()
        .expect("cursus starts");
    assert!(
        result.status.success(),
        "cursus {all:?} failed: {}",
        support::text(&result.stderr)
    );
    let csv = std::fs::read_to_string(output.with_extension("evaluations.csv")).unwrap();
    (std::fs::read_to_string(&output).unwrap(), csv)
}

/// The evaluations of a results file by curriculum (task names joined by `,`).
fn by_curriculum(results: &Value) -> HashMap<String, Value> {
    results["evaluations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|evaluation| {
            let names: Vec<&str> = evaluation["curriculum"]
                .as_array()
                .unwrap()
                .iter()
                .map(|name| name.as_str().unwrap())
                .collect();
            (names.join(","), evaluation.clone())
        })
        .collect()
}

/// Checks a K = 2 results file against the K = 1 golden `once`: every node has a standard error
/// ≥ 0 and its CSV column; each node also in `once` has the same source steps and episodes (the
/// child policy is trained once, whatever K) and twice the target episodes (both scorings are
/// charged), with target steps about doubled (in 1.5..2.5 × K = 1's; they are random), a cost
/// that is source plus target, and the mean and standard error of K = 1's score and one more.
/// Returns how many nodes were compared.
fn assert_two_scorings(results: &Value, csv: &str, once: &Value) -> usize {
    assert_eq!(results["settings"]["evaluation"]["score_seeds"], 2);
    assert!(once["settings"]["evaluation"].get("score_seeds").is_none());
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("index,curriculum,length,score,score_stderr,policy_change,"),
        "{header}"
    );
    let evaluations = results["evaluations"].as_array().unwrap();
    assert!(!evaluations.is_empty());
    for evaluation in evaluations {
        let stderr = evaluation["score_stderr"].as_f64();
        assert!(stderr.is_some_and(|stderr| stderr >= 0.0), "{evaluation}");
    }
    let once = by_curriculum(once);
    let mut compared = 0;
    for (curriculum, twice) in by_curriculum(results) {
        let Some(single) = once.get(&curriculum) else {
            continue;
        };
        compared += 1;
        for field in ["source_steps", "source_episodes", "capped_configurations"] {
            assert_eq!(twice[field], single[field], "{curriculum}: {field}");
        }
        let count = |value: &Value, field: &str| value[field].as_u64().unwrap();
        assert_eq!(
            count(&twice, "target_episodes"),
            2 * count(single, "target_episodes"),
            "{curriculum}"
        );
        let ratio = count(&twice, "target_steps") as f64 / count(single, "target_steps") as f64;
        assert!((1.5..2.5).contains(&ratio), "{curriculum}: {ratio}");
        assert_eq!(
            count(&twice, "cost"),
            count(&twice, "source_steps") + count(&twice, "target_steps")
        );
        // Scoring 0 is K = 1's scoring (same seeds), so with scores a (K = 1's) and b, the mean
        // is (a + b) / 2 and the standard error |a − b| / 2 = |mean − a|.
        let number = |value: &Value, field: &str| value[field].as_f64().unwrap();
        let (mean, single_score) = (number(&twice, "score"), number(single, "score"));
        let expected = (mean - single_score).abs();
        let stderr = number(&twice, "score_stderr");
        assert!(
            (stderr - expected).abs() <= 1e-9 * expected.max(1.0),
            "{curriculum}: stderr {stderr}, |{mean} - {single_score}| = {expected}"
        );
    }
    compared
}

#[test]
fn two_scorings_of_block_dude_are_the_same_on_1_and_2_threads_with_a_stderr_per_node() {
    let dir = tempfile::tempdir().unwrap();
    let run_args = ["--budget", "1M", "--score-seeds", "2"];
    let (one_thread, one_csv) = run(
        dir.path(),
        "one",
        &[&run_args[..], &["--workers", "1"]].concat(),
    );
    let (two_threads, two_csv) = run(
        dir.path(),
        "two",
        &[&run_args[..], &["--workers", "2"]].concat(),
    );
    // Byte for byte: the files do not record the thread count.
    assert_eq!(one_thread, two_threads);
    assert_eq!(one_csv, two_csv);
    let results: Value = serde_json::from_str(&one_thread).unwrap();
    let compared = assert_two_scorings(&results, &one_csv, &golden("blockdude-default.json"));
    // The root and the first nodes of the default search are the golden run's too.
    assert!(compared >= 10, "{compared} nodes compared");
    // The root scores differently: its K = 2 score is a mean over other draws.
    let root = &results["evaluations"][0];
    let golden_root = &golden("blockdude-default.json")["evaluations"][0];
    assert_ne!(root["score"], golden_root["score"]);
}

#[test]
fn two_scorings_of_the_keycorridor_sub_problem_charge_both_and_train_once() {
    let dir = tempfile::tempdir().unwrap();
    let args = [&KEYCORRIDOR_SUB_PROBLEM[..], &["--score-seeds", "2"]].concat();
    let (text, csv) = run(dir.path(), "keycorridor", &args);
    let results: Value = serde_json::from_str(&text).unwrap();
    let once = golden("keycorridor-sources-S3R1-S3R2-L2.json");
    // The whole 5-node tree, each node compared.
    assert_eq!(assert_two_scorings(&results, &csv, &once), 5);
    assert_eq!(results["evaluations"].as_array().unwrap().len(), 5);
}

#[test]
fn a_coordinator_with_two_workers_gives_the_local_result_of_two_scorings() {
    let dir = tempfile::tempdir().unwrap();
    let run = ["--budget", "1M", "--score-seeds", "2"];
    let args = coordinator_args(dir.path(), &run, &["--worker-timeout", "5"]);
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let _a = worker(dir.path(), port, "a", &[]);
    let _b = worker(dir.path(), port, "b", &["--slots", "2"]);
    coordinator.wait_success(MINUTE * 3);
    let distributed = assert_same_as_local(dir.path(), &run);
    assert!(distributed.len() > 10);
    assert!(distributed
        .iter()
        .all(|evaluation| evaluation["score_stderr"].as_f64().is_some()));
}

#[test]
fn zero_scorings_and_repeated_synthetic_scorings_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (
            vec!["run", "--score-seeds", "0"],
            "score-seeds: 0 is out of range: expected a whole number in 1..=1000",
        ),
        (
            vec!["run", "--score-seeds", "1001"],
            "score-seeds: 1001 is out of range",
        ),
        (
            vec!["run", "--domain", "synthetic", "--score-seeds", "2"],
            "score-seeds: 2 scorings asked for (--score-seeds), but the synthetic domain has no scoring to repeat",
        ),
        (
            vec!["coordinator", "--domain", "synthetic", "--score-seeds", "3"],
            "score-seeds: 3 scorings asked for (--score-seeds), but the synthetic domain",
        ),
    ] {
        let output = support::cursus_command(dir.path(), &args)
            .env("CURSUS_TOKEN", support::TOKEN)
            .output()
            .unwrap();
        let stderr = support::text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
}

/// A Block Dude run of 3 nodes (two sources, L = 1), with `score_seeds`.
fn small_block_dude(score_seeds: &str) -> [&str; 8] {
    [
        "--sources",
        "4,step_min",
        "--max-length",
        "1",
        "--budget",
        "unlimited",
        "--score-seeds",
        score_seeds,
    ]
}

/// A result for the Block Dude root: plausible numbers (with `score_stderr`) and the fresh policy.
async fn submit_root(
    port: u16,
    name: &str,
    score_stderr: Option<f64>,
) -> Result<cursus_proto::v1::SubmitResultReply, tonic::Status> {
    let (mut client, id) = raw::registered(port, name, &[]).await.unwrap();
    let deadline = std::time::Instant::now() + MINUTE;
    let job = loop {
        if let Some(job) = poll(&mut client, &id, 2000).await.unwrap().assignment {
            break job;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "no job within a minute"
        );
    };
    let numbers = NodeResult {
        score_stderr,
        target_steps: 4000,
        target_episodes: 800,
        ..NodeResult::default()
    };
    let policy = encode_policy(&Policy::new(
        PolicyKind::TILE_WEIGHTS,
        TileWeights::new().to_payload(),
    ));
    let header = result_header(&numbers, &id, &job.job_id, policy_ref(&policy));
    raw::submit(&mut client, header, policy).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_result_whose_standard_error_does_not_fit_the_runs_k_is_refused() {
    for (score_seeds, sent, reason) in [
        ("2", None, "absent, but the run scores every node 2 times"),
        ("1", Some(0.5), "given, but the run scores every node once"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let run = small_block_dude(score_seeds);
        let args = coordinator_args(dir.path(), &run, &["--worker-timeout", "60"]);
        let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
        let status = submit_root(port, "forger", sent).await.unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
        assert!(
            status.message().contains("`score_stderr`") && status.message().contains(reason),
            "{}",
            status.message()
        );
        // A real worker does the job; the result is the local one.
        let _honest = worker(dir.path(), port, "honest", &[]);
        tokio::task::spawn_blocking(move || coordinator.wait_success(MINUTE))
            .await
            .unwrap();
        assert_same_as_local(dir.path(), &run);
    }
}
