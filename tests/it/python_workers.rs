//! Python workers (the SDK in `python/`) with a real `cursus coordinator` on an external domain:
//! one or two workers give the same results; a worker killed mid-run is replaced without changing
//! them; a wrong token or another domain version is refused (exit 4), no coordinator is exit 3,
//! SIGTERM drains (exit 5); an exception in the user's code reaches the coordinator's log as a
//! traceback, is retried on the other worker and fails the run with it; a node that kills its
//! worker ends the run at its third death although the worker is restarted each time (a poison
//! pill); a hook that hangs is abandoned at the evaluation deadline, its worker restarts and the
//! run finishes on the other worker; a run failing on one task leaves its results marked failed
//! and its workers exiting 0; a worker that comes after a rerun from the cache printed its result
//! exits 0 at once; Rust and Python workers
//! on one coordinator each get only their own domain's jobs; the MiniGrid KeyCorridor example
//! runs a tiny sub-problem; the committed stubs match grpcio-tools and the SDK's unit tests pass;
//! every Python file of the repository passes the pinned ruff's lint and format checks;
//! README.md's "Your own environment" examples run as written and print what it shows.
//!
//! The workers run in a virtualenv the tests make themselves (`support::python`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::support::python::{example, python_worker, repo, run_python, sdk, venv};
use crate::support::tls::{self_signed, tls_flags};
use crate::support::{
    self, as_strs, assert_logged, coordinator, free_port, Process, CLOSED_PORT, MINUTE,
};

const FROZENLAKE: &str = "frozenlake_domain:FrozenLake";

/// A coordinator's options for an external run of `example`'s `tasks` with its `config`, cache
/// and results file in `dir`, then `extra`.
fn external_args(
    dir: &Path,
    example_dir: &Path,
    tasks: &str,
    config: &str,
    extra: &[&str],
) -> Vec<String> {
    let mut args: Vec<String> = [
        "--domain",
        "external",
        "--tasks",
        example_dir.join(tasks).to_str().unwrap(),
        "--config",
        example_dir.join(config).to_str().unwrap(),
        "--worker-timeout",
        "2",
        "--status-interval",
        "0.5",
    ]
    .map(String::from)
    .to_vec();
    args.extend(support::coordinator_args(dir, &[], extra));
    args
}

/// Starts a coordinator on the FrozenLake example's whole tree (16 nodes), files in `dir`.
fn frozenlake_coordinator(dir: &Path, extra: &[&str]) -> (Process, u16) {
    let args = external_args(dir, &example("frozenlake"), "tasks.toml", "run.toml", extra);
    coordinator(dir, &as_strs(&args))
}

/// A FrozenLake worker named `name` on `port`.
fn frozenlake_worker(dir: &Path, port: u16, name: &str, extra: &[&str]) -> Process {
    python_worker(
        dir,
        port,
        name,
        &[&example("frozenlake")],
        FROZENLAKE,
        extra,
        &[],
    )
}

/// The results file without what may differ between equal runs: the cache counts and each
/// evaluation's `from_cache`.
fn comparable(path: &Path) -> serde_json::Value {
    let mut results = support::results(path);
    let object = results.as_object_mut().unwrap();
    object.remove("trained");
    object.remove("cache_hits");
    for evaluation in object["evaluations"].as_array_mut().unwrap() {
        evaluation.as_object_mut().unwrap().remove("from_cache");
    }
    results
}

/// Waits for `worker` to exit; returns its exit code and log.
fn exit_code(worker: Process, timeout: Duration) -> (Option<i32>, Vec<String>) {
    let (status, _, log) = worker.wait_exit(timeout);
    (status.code(), log)
}

fn evaluations_of(log: &[String]) -> usize {
    log.iter()
        .filter(|line| line.contains("evaluation finished"))
        .count()
}

/// FrozenLake with policies of over 64 KiB (the coordinator sends those by FetchPolicy, not
/// inline): `serialize` appends 70 000 bytes drawn from the pickled table (incompressible, and
/// a pure function of the policy), `deserialize` drops them. Its results are FrozenLake's.
const BULKY: &str = "import pickle, random\n\nfrom frozenlake_domain import FrozenLake\n\n\
    class Bulky(FrozenLake):\n    \
        def serialize(self, policy):\n        \
            table = pickle.dumps(policy)\n        \
            return pickle.dumps((table, random.Random(table).randbytes(70_000)))\n\n    \
        def deserialize(self, data):\n        \
            return pickle.loads(pickle.loads(data)[0])\n";

/// One FrozenLake run with `workers` Python workers serving `class` (from `dir` or the example)
/// on a fresh cache in `dir`; the results path and the coordinator's log.
fn run_with(dir: &Path, workers: usize, class: &str) -> (PathBuf, Vec<String>) {
    run_with_args(dir, workers, class, &[])
}

/// [`run_with`] with more coordinator options.
fn run_with_args(
    dir: &Path,
    workers: usize,
    class: &str,
    extra: &[&str],
) -> (PathBuf, Vec<String>) {
    let (coordinator, port) = frozenlake_coordinator(dir, extra);
    let frozenlake = example("frozenlake");
    let started: Vec<Process> = (0..workers)
        .map(|index| {
            let name = format!("py-{index}");
            python_worker(dir, port, &name, &[dir, &frozenlake], class, &[], &[])
        })
        .collect();
    let (stdout, log) = coordinator.wait_success(MINUTE);
    assert!(stdout.contains("best curriculum:"), "{stdout}");
    for worker in started {
        let name = worker.name.clone();
        let (code, log) = exit_code(worker, Duration::from_secs(15));
        assert_eq!(
            code,
            Some(0),
            "worker {name} exits 0 when the run is finished:\n{}",
            log.join("\n")
        );
        assert!(
            evaluations_of(&log) > 0,
            "worker {name} evaluated nodes:\n{}",
            log.join("\n")
        );
    }
    (dir.join("distributed.json"), log)
}

/// One FrozenLake run with `workers` Python workers on a fresh cache in `dir`; the results path.
fn frozenlake_run(dir: &Path, workers: usize) -> PathBuf {
    run_with(dir, workers, FROZENLAKE).0
}

/// One run of a coordinator with `args` (files in `dir`) and one Python worker named `name`
/// serving `class` from `module_dirs`: checks that it printed a best curriculum and that the
/// worker exited 0 when it was over; returns the results file.
fn one_worker_run(
    dir: &Path,
    args: &[String],
    name: &str,
    module_dirs: &[&Path],
    class: &str,
) -> serde_json::Value {
    let (coordinator, port) = coordinator(dir, &as_strs(args));
    let worker = python_worker(dir, port, name, module_dirs, class, &[], &[]);
    let (stdout, _) = coordinator.wait_success(MINUTE);
    assert!(stdout.contains("best curriculum:"), "{stdout}");
    let (code, log) = exit_code(worker, Duration::from_secs(15));
    assert_eq!(code, Some(0), "{}", log.join("\n"));
    support::results(&dir.join("distributed.json"))
}

#[test]
fn one_and_two_python_workers_give_the_same_results() {
    let one = tempfile::tempdir().unwrap();
    let two = tempfile::tempdir().unwrap();
    let alone = comparable(&frozenlake_run(one.path(), 1));
    let pair = comparable(&frozenlake_run(two.path(), 2));
    assert_eq!(
        alone, pair,
        "the results do not depend on the number of workers"
    );
    // 3 sources, curricula of length <= 3: 1 + 3 + 6 + 6 nodes, all evaluated.
    let evaluations = alone["evaluations"].as_array().unwrap();
    assert_eq!(evaluations.len(), 16);
    // The root is scored only; every other node trained on its appended task.
    assert_eq!(evaluations[0]["curriculum"], serde_json::json!([]));
    assert_eq!(evaluations[0]["source_steps"], 0);
    assert!(evaluations[1..]
        .iter()
        .all(|evaluation| evaluation["source_steps"].as_u64().unwrap() > 0));
    assert_eq!(alone["settings"]["domain"], "external");
    assert!(
        alone["evaluations"][1]["policy_change"].as_f64().unwrap() > 0.0,
        "policy_change hook"
    );
    assert_eq!(
        alone["settings"]["external_domain"],
        serde_json::json!({"name": "frozenlake", "version": 1})
    );
}

#[test]
fn one_python_worker_with_two_slots_serves_as_two_workers_with_the_same_results() {
    let one = tempfile::tempdir().unwrap();
    let slotted = tempfile::tempdir().unwrap();
    let alone = comparable(&frozenlake_run(one.path(), 1));
    let (coordinator, port) = frozenlake_coordinator(slotted.path(), &[]);
    let worker = frozenlake_worker(slotted.path(), port, "slotted", &["--slots", "2"]);
    let (stdout, log) = coordinator.wait_success(MINUTE);
    assert!(stdout.contains("best curriculum:"), "{stdout}");
    let (code, worker_log) = exit_code(worker, Duration::from_secs(15));
    assert_eq!(code, Some(0), "{}", worker_log.join("\n"));
    // Each slot is a worker process of its own, named after the worker, and each evaluated.
    for name in ["slotted-1", "slotted-2"] {
        assert!(
            log.iter()
                .any(|line| line.contains("worker joined")
                    && line.contains(&format!("worker={name} "))),
            "{name} joined:\n{}",
            log.join("\n")
        );
    }
    assert!(
        evaluations_of(&worker_log) >= 16,
        "{}",
        worker_log.join("\n")
    );
    assert_eq!(
        comparable(&slotted.path().join("distributed.json")),
        alone,
        "two slots give the results of one"
    );
    // Out of range: refused at once, naming the flag.
    let refused = frozenlake_worker(slotted.path(), port, "too-many", &["--slots", "65"]);
    let (code, log) = exit_code(refused, Duration::from_secs(15));
    assert_eq!(code, Some(2), "{}", log.join("\n"));
    assert!(
        log.iter()
            .any(|line| line.contains("--slots 65 is out of range: expected 1 to 64")),
        "{}",
        log.join("\n")
    );
}

#[test]
fn two_scorings_in_python_workers_give_the_same_results_on_one_and_two_workers() {
    // design.md §5.1 over the SDK: the job carries score_seeds = 2, the SDK scores twice in it.
    let reference = tempfile::tempdir().unwrap();
    let once = comparable(&frozenlake_run(reference.path(), 1));
    let twice = ["--score-seeds", "2"];
    let one = tempfile::tempdir().unwrap();
    let two = tempfile::tempdir().unwrap();
    let alone = comparable(&run_with_args(one.path(), 1, FROZENLAKE, &twice).0);
    let pair = comparable(&run_with_args(two.path(), 2, FROZENLAKE, &twice).0);
    assert_eq!(
        alone, pair,
        "the results do not depend on the number of workers"
    );
    assert_eq!(alone["settings"]["evaluation"]["score_seeds"], 2);
    let csv = std::fs::read_to_string(one.path().join("distributed.evaluations.csv")).unwrap();
    assert!(
        csv.starts_with("index,curriculum,length,score,score_stderr,"),
        "{csv}"
    );
    // The whole tree both times (16 nodes); each node trained as with one scoring (its parent's
    // policy is the same), scored twice: twice the target episodes, scoring 0 being K = 1's, so
    // the standard error of the two is |mean - K = 1's score|.
    let single: std::collections::HashMap<String, &serde_json::Value> = once["evaluations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|evaluation| (evaluation["curriculum"].to_string(), evaluation))
        .collect();
    let evaluations = alone["evaluations"].as_array().unwrap();
    assert_eq!(evaluations.len(), 16);
    for evaluation in evaluations {
        let one_scoring = single[&evaluation["curriculum"].to_string()];
        assert_eq!(evaluation["source_steps"], one_scoring["source_steps"]);
        assert_eq!(
            evaluation["target_episodes"].as_u64().unwrap(),
            2 * one_scoring["target_episodes"].as_u64().unwrap()
        );
        let (mean, first) = (
            evaluation["score"].as_f64().unwrap(),
            one_scoring["score"].as_f64().unwrap(),
        );
        let stderr = evaluation["score_stderr"].as_f64().unwrap();
        assert!(
            (stderr - (mean - first).abs()).abs() <= 1e-9 * stderr.max(1.0),
            "{evaluation}: {first}"
        );
    }
    assert!(once["evaluations"][0].get("score_stderr").is_none());
}

#[test]
fn verification_in_python_workers_gives_the_same_answer_on_one_and_two_workers() {
    // design.md §5.2 over the SDK: each round job is the root's evaluation from a candidate's
    // child policy, which the SDK scores as it scores the root (its parent policy, not a fresh one).
    let verify = ["--verify-top", "2", "--verify-rounds", "3"];
    let one = tempfile::tempdir().unwrap();
    let two = tempfile::tempdir().unwrap();
    let alone = comparable(&run_with_args(one.path(), 1, FROZENLAKE, &verify).0);
    let pair = comparable(&run_with_args(two.path(), 2, FROZENLAKE, &verify).0);
    assert_eq!(
        alone, pair,
        "the verification does not depend on the number of workers"
    );
    // An unlimited budget: the whole tree (16 nodes), then every round.
    assert_eq!(alone["evaluations"].as_array().unwrap().len(), 16);
    let verification = &alone["verification"];
    assert_eq!(verification["rounds_kept"], 3, "{verification}");
    // The candidates: the 2 best by search score (ties to the earlier evaluation), then the root
    // if it is not among them.
    let mut ranked: Vec<&serde_json::Value> =
        alone["evaluations"].as_array().unwrap().iter().collect();
    ranked.sort_by(|a, b| {
        let score = |evaluation: &serde_json::Value| evaluation["score"].as_f64().unwrap();
        score(b).total_cmp(&score(a))
    });
    let mut expected: Vec<serde_json::Value> = ranked[..2]
        .iter()
        .map(|evaluation| evaluation["curriculum"].clone())
        .collect();
    if !expected.contains(&serde_json::json!([])) {
        expected.push(serde_json::json!([]));
    }
    let candidates = verification["candidates"].as_array().unwrap();
    let names: Vec<serde_json::Value> = candidates
        .iter()
        .map(|candidate| candidate["curriculum"].clone())
        .collect();
    assert_eq!(names, expected, "the top 2 and the root: {verification}");
    let mut distinct_policies = std::collections::HashSet::new();
    for candidate in candidates {
        let rounds: Vec<f64> = candidate["round_scores"]
            .as_array()
            .unwrap()
            .iter()
            .map(|score| score.as_f64().unwrap())
            .collect();
        assert_eq!(rounds.len(), 3, "{candidate}");
        let mean = rounds.iter().sum::<f64>() / 3.0;
        let verified = candidate["verified_mean"].as_f64().unwrap();
        assert!(
            (verified - mean).abs() <= 1e-9 * mean.abs().max(1.0),
            "{candidate}"
        );
        distinct_policies.insert(format!("{rounds:?}"));
    }
    // The SDK scored each candidate's own policy: on common round seeds a fresh policy for every
    // job would give every candidate the root's round scores. (Two trained candidates may still
    // tie, when a last task changes nothing the target reaches.)
    assert!(distinct_policies.len() >= 2, "{verification}");
    assert!(verification["answer"].is_array(), "{verification}");
    assert!(
        alone["spent"].as_u64().unwrap()
            > alone["evaluations"][15]["cumulative_cost"]
                .as_u64()
                .unwrap(),
        "spent includes the verification"
    );
}

#[test]
fn policies_over_64_kib_travel_by_fetch_policy_with_the_same_results() {
    let reference = tempfile::tempdir().unwrap();
    let expected = comparable(&frozenlake_run(reference.path(), 1));
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bulky.py"), BULKY).unwrap();
    let (results, log) = run_with(dir.path(), 2, "bulky:Bulky");
    assert_eq!(comparable(&results), expected);
    // Two workers: some parents were made by the other worker and fetched by digest.
    assert_logged(&log, &["policy sent"]);
}

#[test]
fn a_python_worker_rejoins_a_restarted_coordinator_and_the_result_is_unchanged() {
    let reference = tempfile::tempdir().unwrap();
    let expected = comparable(&frozenlake_run(reference.path(), 1));
    let dir = tempfile::tempdir().unwrap();
    let listen = format!("127.0.0.1:{}", free_port());
    let mut args = vec!["coordinator".to_string(), "--listen".into(), listen];
    let example_dir = example("frozenlake");
    args.extend(external_args(
        dir.path(),
        &example_dir,
        "tasks.toml",
        "run.toml",
        &[],
    ));
    let (first, port) = support::coordinator_at(dir.path(), &as_strs(&args));
    let worker = frozenlake_worker(dir.path(), port, "loyal", &[]);
    first.wait_for(&["node committed"], 5, MINUTE);
    first.signal(libc::SIGTERM);
    let (status, _, _) = first.wait_exit(Duration::from_secs(20));
    assert!(
        !status.success(),
        "a coordinator stopped before the end of its run fails"
    );
    let (second, _) = support::coordinator_at(dir.path(), &as_strs(&args));
    second.wait_success(MINUTE);
    let (code, log) = exit_code(worker, Duration::from_secs(15));
    assert_eq!(code, Some(0), "{}", log.join("\n"));
    assert!(
        log.iter()
            .filter(|line| line.contains("registered with the coordinator"))
            .count()
            >= 2,
        "the worker registered again with the restarted coordinator:\n{}",
        log.join("\n")
    );
    let results = comparable(&dir.path().join("distributed.json"));
    // The restarted coordinator took the first one's nodes from the cache: same evaluations.
    assert_eq!(results["evaluations"], expected["evaluations"]);
}

#[test]
fn a_python_worker_killed_mid_run_is_replaced_and_the_result_is_unchanged() {
    let reference_dir = tempfile::tempdir().unwrap();
    let reference = comparable(&frozenlake_run(reference_dir.path(), 1));

    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &[]);
    let first = frozenlake_worker(dir.path(), port, "first", &[]);
    first.wait_for(&["evaluation finished"], 3, MINUTE);
    first.signal(libc::SIGKILL);
    let (status, _, _) = first.wait_exit(Duration::from_secs(10));
    assert_eq!(
        status.code(),
        None,
        "SIGKILL ends the worker without an exit code"
    );
    let second = frozenlake_worker(dir.path(), port, "second", &[]);
    // Its heartbeats stop: after the 2 s worker timeout its job goes to the second worker.
    coordinator.wait_for(&["worker lost", "first"], 1, MINUTE);
    coordinator.wait_success(MINUTE);
    let (code, log) = exit_code(second, Duration::from_secs(15));
    assert_eq!(code, Some(0));
    assert!(evaluations_of(&log) > 0, "the replacement did the rest");
    assert_eq!(comparable(&dir.path().join("distributed.json")), reference);
}

#[test]
fn a_python_worker_over_tls_completes_a_run_and_an_untrusted_certificate_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (cert, key) = self_signed(dir.path(), "served");
    let (other_cert, _) = self_signed(dir.path(), "other");
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &tls_flags(&cert, &key));
    let url = format!("https://localhost:{port}");
    let tls_worker = |name: &str, ca: &Path| {
        python_worker(
            dir.path(),
            port,
            name,
            &[&example("frozenlake")],
            FROZENLAKE,
            &["--coordinator", &url, "--tls-ca", ca.to_str().unwrap()],
            &[],
        )
    };
    // A CA that did not sign the coordinator's certificate: refused for good.
    let (code, log) = exit_code(
        tls_worker("untrusting", &other_cert),
        Duration::from_secs(30),
    );
    assert_eq!(code, Some(4), "{}", log.join("\n"));
    let trusting = tls_worker("trusting", &cert);
    coordinator.wait_success(MINUTE);
    let (code, log) = exit_code(trusting, Duration::from_secs(15));
    assert_eq!(code, Some(0), "{}", log.join("\n"));
    assert!(evaluations_of(&log) > 0);
}

#[test]
fn wrong_tokens_and_other_domain_versions_are_refused_for_good() {
    let dir = tempfile::tempdir().unwrap();
    let (_coordinator, port) = frozenlake_coordinator(dir.path(), &[]);
    let intruder = python_worker(
        dir.path(),
        port,
        "intruder",
        &[&example("frozenlake")],
        FROZENLAKE,
        &[],
        &[("CURSUS_TOKEN", "not-the-token")],
    );
    let (code, log) = exit_code(intruder, Duration::from_secs(20));
    assert_eq!(code, Some(4), "{}", log.join("\n"));
    assert_logged(&log, &["refused"]);

    // The same class at domain version 2: the coordinator runs frozenlake version 1.
    std::fs::write(
        dir.path().join("frozenlake_v2.py"),
        "from frozenlake_domain import FrozenLake\n\nclass FrozenLakeV2(FrozenLake):\n    version = 2\n",
    )
    .unwrap();
    let newer = python_worker(
        dir.path(),
        port,
        "newer",
        &[dir.path(), &example("frozenlake")],
        "frozenlake_v2:FrozenLakeV2",
        &[],
        &[],
    );
    let (code, log) = exit_code(newer, Duration::from_secs(20));
    assert_eq!(code, Some(4), "{}", log.join("\n"));
    let log = log.join("\n");
    assert!(
        log.contains("version"),
        "the refusal names the versions: {log}"
    );
}

#[test]
fn without_a_coordinator_a_python_worker_gives_up_with_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    let worker = frozenlake_worker(dir.path(), CLOSED_PORT, "alone", &["--give-up-after", "1"]);
    let (code, log) = exit_code(worker, Duration::from_secs(20));
    assert_eq!(code, Some(3), "{}", log.join("\n"));
    assert_logged(&log, &["--give-up-after"]);
}

#[test]
fn sigterm_drains_a_python_worker_with_exit_5_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &[]);
    let leaving = frozenlake_worker(dir.path(), port, "leaving", &[]);
    leaving.wait_for(&["evaluation finished"], 2, MINUTE);
    leaving.signal(libc::SIGTERM);
    let (code, log) = exit_code(leaving, Duration::from_secs(20));
    assert_eq!(code, Some(5), "{}", log.join("\n"));
    assert_logged(&log, &["drained: left the coordinator"]);
    let _staying = frozenlake_worker(dir.path(), port, "staying", &[]);
    coordinator.wait_success(MINUTE);
    assert_eq!(
        support::results(&dir.path().join("distributed.json"))["evaluations"]
            .as_array()
            .unwrap()
            .len(),
        16
    );
}

#[test]
fn a_python_worker_past_its_drain_grace_hands_its_job_back_and_exits_5() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("sleepy.py"),
        "import sys, time\n\nfrom frozenlake_domain import FrozenLake\n\n\
         class Sleepy(FrozenLake):\n    \
             def train(self, policy, task, seed):\n        \
                 print(f\"training on {task}: sleeping\", file=sys.stderr, flush=True)\n        \
                 time.sleep(60)\n",
    )
    .unwrap();
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &[]);
    let frozenlake = example("frozenlake");
    let sleepy = python_worker(
        dir.path(),
        port,
        "sleepy",
        &[dir.path(), &frozenlake],
        "sleepy:Sleepy",
        &["--drain-grace", "1"],
        &[],
    );
    sleepy.wait_for(&["training on", "sleeping"], 1, MINUTE);
    let signalled = std::time::Instant::now();
    sleepy.signal(libc::SIGTERM);
    let (code, log) = exit_code(sleepy, Duration::from_secs(20));
    assert_eq!(code, Some(5), "{}", log.join("\n"));
    // 1 s of grace, then the job is handed back with Leave (60 s of sleep are not waited for).
    assert!(signalled.elapsed() < Duration::from_secs(10));
    assert_logged(&log, &["drain grace over: job handed back"]);
    coordinator.wait_for(&["worker left", "sleepy"], 1, MINUTE);
    let _healthy = frozenlake_worker(dir.path(), port, "healthy", &[]);
    coordinator.wait_success(MINUTE);
    let results = support::results(&dir.path().join("distributed.json"));
    assert_eq!(results["evaluations"].as_array().unwrap().len(), 16);
}

#[test]
fn a_user_exception_is_retried_on_the_other_worker_and_fails_the_run_with_its_traceback() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("cracking.py"),
        "import time\n\nfrom frozenlake_domain import FrozenLake\n\n\
         class Cracking(FrozenLake):\n    \
             def initial_policy(self):\n        \
                 time.sleep(2)\n        \
                 return super().initial_policy()\n\n    \
             def train(self, policy, task, seed):\n        \
                 raise RuntimeError(f\"the ice cracked under {task}\")\n",
    )
    .unwrap();
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &[]);
    let frozenlake = example("frozenlake");
    let path = [dir.path(), frozenlake.as_path()];
    let a = python_worker(dir.path(), port, "a", &path, "cracking:Cracking", &[], &[]);
    let b = python_worker(dir.path(), port, "b", &path, "cracking:Cracking", &[], &[]);
    let (status, _, log) = coordinator.wait_exit(MINUTE);
    assert!(!status.success(), "the run fails");
    let log = log.join("\n");
    // The root trains nothing and succeeds (its `initial_policy` takes 2 s, so that both workers
    // have joined when it is done); then LazyDFS sends the root's 3 children at once, one to
    // each worker, and each raises in `train`.
    assert!(log.contains("Traceback (most recent call last)"), "{log}");
    assert!(log.contains("RuntimeError: the ice cracked under"), "{log}");
    assert!(
        log.contains("in train"),
        "the traceback names the hook: {log}"
    );
    assert!(
        log.contains("evaluation failed on every attempt: the run fails"),
        "{log}"
    );
    let failed = |worker: Process| {
        worker.signal(libc::SIGTERM);
        let (_, _, log) = worker.wait_exit(Duration::from_secs(20));
        log.iter()
            .filter(|line| line.contains("evaluation failed"))
            .count()
    };
    let (failed_a, failed_b) = (failed(a), failed(b));
    // The job went to both workers before the run failed (3 attempts: one worker twice).
    assert!(
        failed_a >= 1 && failed_b >= 1,
        "a failed {failed_a}, b failed {failed_b}"
    );
}

#[test]
fn a_node_that_kills_its_worker_ends_the_run_at_its_third_death_under_a_restart_loop() {
    // The virtualenv first, so that the coordinator's no-worker grace does not run while pip
    // installs the SDK on a first run.
    venv();
    // A poison pill: training on holes-6x6 kills the process. The test restarts the worker each
    // time it dies, as Kubernetes restarts a pod's container (same name).
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("poison.py"),
        "import os\n\nfrom frozenlake_domain import FrozenLake\n\n\
         class Poison(FrozenLake):\n    \
             def train(self, policy, task, seed):\n        \
                 if task == \"holes-6x6\":\n            \
                     os._exit(1)\n        \
                 return super().train(policy, task, seed)\n",
    )
    .unwrap();
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &[]);
    let frozenlake = example("frozenlake");
    let path = [dir.path(), frozenlake.as_path()];
    let started = std::time::Instant::now();
    for death in 1..=3 {
        let pod = python_worker(dir.path(), port, "pod", &path, "poison:Poison", &[], &[]);
        let (code, log) = exit_code(pod, MINUTE);
        assert_eq!(code, Some(1), "death {death}: {}", log.join("\n"));
    }
    // The third death is noticed after the worker timeout (2 s); without counting deaths the
    // node would wait for a fourth pod, or fail 60 s later with "no live worker".
    let (status, _, log) = coordinator.wait_exit(Duration::from_secs(20));
    assert!(!status.success(), "the run fails");
    assert!(started.elapsed() < MINUTE, "{:?}", started.elapsed());
    let error = log
        .iter()
        .find(|line| line.starts_with("error: ") && line.contains("failed 3 times"))
        .unwrap_or_else(|| panic!("no final error; log:\n{}", log.join("\n")));
    let lost = "worker pod was lost holding it (silent for the worker timeout)";
    assert!(
        error.contains(&format!(
            "node [\"holes-6x6\"] failed 3 times: {lost}; {lost}; {lost}"
        )),
        "{error}"
    );
    assert_logged(
        &log,
        &["node failed on every attempt: the run fails", "holes-6x6"],
    );
}

#[test]
fn a_hook_that_hangs_is_abandoned_at_the_deadline_and_its_worker_restarts() {
    // The virtualenv first, so that the coordinator's no-worker grace does not run while pip
    // installs the SDK on a first run.
    venv();
    // The first worker to train holes-6x6 hangs there for ever (a marker file makes the hang
    // happen once); the coordinator gives the job to the other worker after the 10 s deadline
    // and tells the hung one to abandon it, which restarts its process.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("hang.py"),
        "import os, sys, time\n\nfrom frozenlake_domain import FrozenLake\n\n\
         class Hang(FrozenLake):\n    \
             def train(self, policy, task, seed):\n        \
                 if task == \"holes-6x6\" and not os.path.exists(\"hung\"):\n            \
                     open(\"hung\", \"w\").close()\n            \
                     print(\"hanging on holes-6x6\", file=sys.stderr, flush=True)\n            \
                     while True:\n                \
                         time.sleep(1)\n        \
                 return super().train(policy, task, seed)\n",
    )
    .unwrap();
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &["--evaluation-timeout", "10"]);
    let frozenlake = example("frozenlake");
    let path = [dir.path(), frozenlake.as_path()];
    let workers: Vec<Process> = ["a", "b"]
        .iter()
        .map(|name| python_worker(dir.path(), port, name, &path, "hang:Hang", &[], &[]))
        .collect();
    let started = std::time::Instant::now();
    let hung = loop {
        if let Some(hung) = workers
            .iter()
            .find(|worker| worker.count(&["hanging on holes-6x6"]) == 1)
        {
            break hung;
        }
        assert!(started.elapsed() < MINUTE, "no worker reached holes-6x6");
        std::thread::sleep(Duration::from_millis(100));
    };
    // Told at its first heartbeat after the 10 s deadline; the restarted process (same pid, same
    // log) registers again.
    hung.wait_for(
        &["ERROR", "job abandoned", "job="],
        1,
        Duration::from_secs(30),
    );
    hung.wait_for(
        &["registered with the coordinator"],
        2,
        Duration::from_secs(30),
    );
    let (_, log) = coordinator.wait_success(MINUTE);
    assert!(started.elapsed() < 2 * MINUTE, "{:?}", started.elapsed());
    let results = support::results(&dir.path().join("distributed.json"));
    assert_eq!(results["evaluations"].as_array().unwrap().len(), 16);
    assert_logged(
        &log,
        &["evaluation past its deadline", "holes-6x6", "attempts=1"],
    );
    let others = workers
        .iter()
        .filter(|worker| worker.count(&["hanging on"]) == 0);
    assert_eq!(others.count(), 1, "the other worker never hung");
}

#[test]
fn rust_and_python_workers_each_get_only_their_domains_jobs() {
    // An external run: the Rust worker serves only the built-in domains and gets nothing.
    let dir = tempfile::tempdir().unwrap();
    let (external, port) = frozenlake_coordinator(dir.path(), &[]);
    let rust = support::worker(dir.path(), port, "rust", &[]);
    let python = frozenlake_worker(dir.path(), port, "python", &[]);
    external.wait_success(MINUTE);
    let (code, log) = exit_code(python, Duration::from_secs(15));
    assert_eq!(code, Some(0));
    assert!(evaluations_of(&log) > 0);
    rust.signal(libc::SIGTERM);
    let (_, _, log) = rust.wait_exit(Duration::from_secs(15));
    assert_eq!(evaluations_of(&log), 0, "{}", log.join("\n"));

    // A synthetic run: the Python worker serves only frozenlake and gets nothing.
    let dir = tempfile::tempdir().unwrap();
    let run = ["--domain", "synthetic", "--budget", "30k"];
    let args = support::coordinator_args(dir.path(), &run, &["--worker-timeout", "2"]);
    let (synthetic, port) = coordinator(dir.path(), &as_strs(&args));
    let python = frozenlake_worker(dir.path(), port, "python", &[]);
    let rust = support::worker(dir.path(), port, "rust", &[]);
    synthetic.wait_success(MINUTE);
    let (code, _, log) = rust.wait_exit(Duration::from_secs(15));
    assert!(code.success());
    assert!(evaluations_of(&log) > 0);
    python.signal(libc::SIGTERM);
    let (_, log) = exit_code(python, Duration::from_secs(15));
    assert_eq!(evaluations_of(&log), 0, "{}", log.join("\n"));
}

#[test]
fn the_minigrid_keycorridor_example_runs_a_tiny_sub_problem() {
    let dir = tempfile::tempdir().unwrap();
    let keycorridor = example("minigrid_keycorridor");
    let args = external_args(
        dir.path(),
        &keycorridor,
        "tasks-ci.toml",
        "run-ci.toml",
        &[],
    );
    let results = one_worker_run(
        dir.path(),
        &args,
        "minigrid",
        &[&keycorridor],
        "keycorridor_domain:KeyCorridor",
    );
    let evaluations = results["evaluations"].as_array().unwrap();
    // 2 sources, curricula of length <= 2: the root, S3R1, S3R2, and each followed by the other.
    assert_eq!(evaluations.len(), 5);
    for evaluation in &evaluations[1..] {
        // Every trained node ran at least one convergence window (5 episodes) per layout.
        assert!(
            evaluation["source_episodes"].as_u64().unwrap() >= 5,
            "{evaluation}"
        );
    }
    // 20 scoring episodes of at most 100 steps on the one target layout.
    assert!(evaluations
        .iter()
        .all(|evaluation| evaluation["target_episodes"] == 20));
}

#[test]
fn the_committed_stubs_match_a_fresh_generation() {
    let (ok, stdout, stderr) = run_python(&sdk(), &["tools/generate_stubs.py", "--check"]);
    assert!(ok, "{stdout}{stderr}");
    assert!(
        stdout.contains("stubs match a fresh generation"),
        "{stdout}"
    );
}

#[test]
fn the_sdks_unit_tests_pass() {
    let (ok, stdout, stderr) = run_python(&sdk(), &["-m", "unittest", "discover", "-s", "tests"]);
    assert!(ok, "{stdout}{stderr}");
    let ran: usize = stderr
        .lines()
        .find_map(|line| {
            line.strip_prefix("Ran ")?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or(0);
    assert!(ran >= 20, "{stderr}");
}

/// STYLE.md's Python rules: every Python file of the repository passes `ruff check` and
/// `ruff format --check` under `ruff.toml`, with the ruff version pinned in the SDK's `dev` extra.
#[test]
fn every_python_file_passes_ruff_check_and_format() {
    let pyproject = std::fs::read_to_string(sdk().join("pyproject.toml")).unwrap();
    let pinned = pyproject
        .split("\"ruff==")
        .nth(1)
        .and_then(|rest| rest.split('"').next())
        .expect("python/pyproject.toml pins ruff (\"ruff==X.Y.Z\")");
    let (ok, stdout, stderr) = run_python(repo(), &["-m", "ruff", "--version"]);
    assert!(ok, "{stdout}{stderr}");
    assert_eq!(
        stdout.trim(),
        format!("ruff {pinned}"),
        "the pinned version"
    );
    let (ok, stdout, stderr) = run_python(repo(), &["-m", "ruff", "check", "--no-cache", "."]);
    assert!(ok, "ruff check:\n{stdout}{stderr}");
    let (ok, stdout, stderr) = run_python(
        repo(),
        &["-m", "ruff", "format", "--check", "--no-cache", "."],
    );
    assert!(ok, "ruff format --check:\n{stdout}{stderr}");
    let formatted: usize = stdout
        .split_whitespace()
        .next()
        .and_then(|count| count.parse().ok())
        .unwrap_or(0);
    // The SDK, its tests, tools, benchmarks and examples, and the scripts of bench/, deploy/, .ci/.
    assert!(formatted >= 25, "ruff read too few files: {stdout}");
}

/// The fenced blocks of README.md's "Your own environment" section, by language.
fn readme_blocks(language: &str) -> Vec<String> {
    let readme = std::fs::read_to_string(support::python::repo().join("README.md")).unwrap();
    let section = readme
        .split("\n## Your own environment\n")
        .nth(1)
        .and_then(|rest| rest.split("\n## ").next())
        .expect("README.md has a section \"Your own environment\"");
    section
        .split(&format!("```{language}\n"))
        .skip(1)
        .map(|block| block.split("```").next().unwrap().to_string())
        .collect()
}

#[test]
fn the_readme_examples_run_as_written() {
    // The FrozenLake example prints what the README shows.
    let dir = tempfile::tempdir().unwrap();
    let (frozenlake, port) = frozenlake_coordinator(dir.path(), &[]);
    let workers: Vec<Process> = (0..2)
        .map(|index| frozenlake_worker(dir.path(), port, &format!("py-{index}"), &[]))
        .collect();
    let (stdout, _) = frozenlake.wait_success(MINUTE);
    drop(workers);
    let shown = &readme_blocks("text")[0];
    for line in shown.lines().filter(|line| !line.starts_with("results:")) {
        assert!(
            stdout.contains(line),
            "README shows {line:?}; the run printed:\n{stdout}"
        );
    }

    // The domain of your own: the README's Python class and task file, with its flags.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("corridor.py"), &readme_blocks("python")[0]).unwrap();
    let tasks = dir.path().join("tasks.toml");
    std::fs::write(&tasks, &readme_blocks("toml")[0]).unwrap();
    let check = support::cursus(Path::new("."), &["tasks", "check", tasks.to_str().unwrap()]);
    assert!(check.status.success(), "{check:?}");
    let run = [
        "--domain",
        "external",
        "--tasks",
        tasks.to_str().unwrap(),
        "--budget",
        "200k",
    ];
    let args = support::coordinator_args(dir.path(), &run, &[]);
    let results = one_worker_run(
        dir.path(),
        &args,
        "corridor",
        &[dir.path()],
        "corridor:Corridor",
    );
    assert_eq!(results["settings"]["external_domain"]["name"], "corridor");
    assert!(
        results["evaluations"].as_array().unwrap().len() > 1,
        "{results}"
    );
}

#[test]
fn a_python_worker_started_after_a_rerun_from_the_cache_printed_its_result_exits_0_at_once() {
    let dir = tempfile::tempdir().unwrap();
    frozenlake_run(dir.path(), 1);
    // README's rerun in the same folder: every node is in the cache, so the run is over before
    // the worker comes; before the fix the worker retried for --give-up-after and exited 3.
    let (rerun, port) = frozenlake_coordinator(dir.path(), &[]);
    let stdout = rerun.wait_for_stdout("results:", MINUTE);
    assert!(stdout.contains("16 from cache"), "{stdout}");
    let started = std::time::Instant::now();
    let late = frozenlake_worker(dir.path(), port, "late", &["--give-up-after", "30"]);
    let (code, log) = exit_code(late, Duration::from_secs(20));
    assert_eq!(code, Some(0), "{}", log.join("\n"));
    assert_logged(&log, &["the coordinator says the run is finished"]);
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
    rerun.wait_success(Duration::from_secs(20));
}

#[test]
fn a_run_failing_on_one_task_leaves_its_results_marked_failed_and_its_workers_exit_0() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("thin_ice.py"),
        "from frozenlake_domain import FrozenLake\n\n\
         class ThinIce(FrozenLake):\n    \
             def train(self, policy, task, seed):\n        \
                 if task == \"holes-6x6\":\n            \
                     raise RuntimeError(\"the ice of holes-6x6 broke\")\n        \
                 return super().train(policy, task, seed)\n",
    )
    .unwrap();
    let (coordinator, port) = frozenlake_coordinator(dir.path(), &[]);
    let frozenlake = example("frozenlake");
    let path = [dir.path(), frozenlake.as_path()];
    let workers = ["a", "b"]
        .map(|name| python_worker(dir.path(), port, name, &path, "thin_ice:ThinIce", &[], &[]));
    let (status, stdout, log) = coordinator.wait_exit(MINUTE);
    assert_eq!(status.code(), Some(2), "{}", log.join("\n"));
    assert_logged(&log, &["evaluation failed on every attempt: the run fails"]);
    assert!(stdout.contains("marked failed"), "{stdout}");
    // The root, and the nodes committed before the first one that trains on holes-6x6.
    let file = support::assert_marked_failed(
        &dir.path().join("distributed.json"),
        "RuntimeError: the ice of holes-6x6 broke",
    );
    for evaluation in file["evaluations"].as_array().unwrap() {
        let curriculum = evaluation["curriculum"].as_array().unwrap();
        assert!(!curriculum.iter().any(|task| task == "holes-6x6"), "{file}");
    }
    // The run is over for its workers: they exit 0 (before the fix they reconnected for
    // --give-up-after, 300 s).
    for worker in workers {
        let name = worker.name.clone();
        let (code, log) = exit_code(worker, Duration::from_secs(15));
        assert_eq!(code, Some(0), "worker {name}:\n{}", log.join("\n"));
    }
}

/// `cursus experiment --domain external --listen` with `workers` FrozenLake workers on seeds 1-2:
/// its output directory (`study` in `dir`) once it is done.
fn frozenlake_study(dir: &Path, workers: usize) -> PathBuf {
    let frozenlake = example("frozenlake");
    let out = dir.join("study");
    let args: Vec<String> = [
        "experiment",
        "--domain",
        "external",
        "--tasks",
        frozenlake.join("tasks.toml").to_str().unwrap(),
        "--config",
        frozenlake.join("run.toml").to_str().unwrap(),
        "--seeds",
        "1-2",
        "--listen",
        "127.0.0.1:0",
        "--worker-timeout",
        "2",
        "--cache-dir",
        dir.join("cache").to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    let (experiment, port) = support::coordinator_at(dir, &as_strs(&args));
    let workers: Vec<Process> = (0..workers)
        .map(|index| frozenlake_worker(dir, port, &format!("py-{index}"), &[]))
        .collect();
    let (stdout, _) = experiment.wait_success(3 * MINUTE);
    assert!(stdout.contains("Table 6.1"), "{stdout}");
    for worker in workers {
        let (code, log) = exit_code(worker, Duration::from_secs(15));
        assert_eq!(code, Some(0), "{}", log.join("\n"));
    }
    out
}

#[test]
fn the_frozenlake_study_on_python_workers_writes_the_report_and_its_two_seed_verdicts_are_inconclusive(
) {
    let two = tempfile::tempdir().unwrap();
    let out = frozenlake_study(two.path(), 2);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for figure in ["figure_6_3", "figure_6_4", "figure_6_6"] {
        assert!(
            std::fs::read_dir(&out).unwrap().any(|entry| {
                let name = entry.unwrap().file_name().to_string_lossy().into_owned();
                name.starts_with(figure) && name.ends_with(".svg")
            }),
            "{figure} drawn"
        );
    }
    // Two seeds decide no comparison: every claim that rests on one is inconclusive; only the
    // claim that holds by construction (the best-so-far curve ends at the tree's best) is not.
    assert!(report.contains("**inconclusive**"), "{report}");
    for row in report.lines().filter(|line| line.starts_with("| §")) {
        assert!(
            row.ends_with("| **inconclusive** |")
                || row.ends_with("| **not testable here** |")
                || (row.ends_with("| **reproduced** |") && row.contains("by construction")),
            "two seeds decide nothing: {row}"
        );
    }
    // The summary names each group of identical top generators once (it listed this study's
    // group of four once per member).
    let ties = report
        .lines()
        .find_map(|line| {
            line.strip_prefix("  ties (identical on every seed; list order breaks them above): ")
        })
        .expect("the study's top generators tie");
    let mut groups: Vec<Vec<&str>> = ties
        .split("; ")
        .map(|group| {
            let mut members: Vec<&str> = group.split(" = ").collect();
            members.sort_unstable();
            members
        })
        .collect();
    let listed = groups.len();
    groups.dedup();
    assert_eq!(groups.len(), listed, "{ties}");
    // The test phase ran on the workers: every node has a test score.
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("experiment.json")).unwrap()).unwrap();
    for seed in json["seeds"].as_array().unwrap() {
        assert_eq!(seed["tested"], 16, "{seed}");
    }
    // One worker writes the same tables and figures.
    let one = tempfile::tempdir().unwrap();
    assert_eq!(
        support::experiment_outputs(&frozenlake_study(one.path(), 1)),
        support::experiment_outputs(&out)
    );
}
