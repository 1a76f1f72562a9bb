//! `cursus experiment --listen` (design.md §8, "Experiments served to workers"): the experiment's
//! tree nodes, test phases and verification re-tests and re-scorings go to `cursus worker`
//! processes over gRPC, and its outputs equal the same experiment's on local threads byte for
//! byte — with both seeds in flight at once, and when a worker is killed in the middle and
//! another one finishes the work.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::support::{self, cursus, experiment_outputs, text, worker, Process, MINUTE, TOKEN};

/// Block Dude with three sources (a 16-node tree) and short learning and test phases: the run
/// file of every experiment here.
const RUN_FILE: &str = r#"version = 1
domain = "blockdude"
sources = ["4", "pit_min", "step"]
[evaluation]
target_episodes = 30
test_episodes = 40
"#;

/// The experiment's own flags: two seeds, two verification re-tests, a 2k-episode fixed budget.
const EXPERIMENT: &[&str] = &[
    "--seeds",
    "1-2",
    "--verify-seeds",
    "2",
    "--fixed-budget",
    "2k",
];

/// Asserts that two output directories hold the same timing-free files, naming those that differ.
fn assert_same_outputs(got: &Path, expected: &Path, except: &[&str]) {
    let keep = |files: Vec<(String, Vec<u8>)>| -> Vec<(String, Vec<u8>)> {
        files
            .into_iter()
            .filter(|(name, _)| !except.contains(&name.as_str()))
            .collect()
    };
    let (got, expected) = (
        keep(experiment_outputs(got)),
        keep(experiment_outputs(expected)),
    );
    let names = |files: &[(String, Vec<u8>)]| -> Vec<String> {
        files.iter().map(|(name, _)| name.clone()).collect()
    };
    assert_eq!(names(&got), names(&expected));
    let differing: Vec<&String> = got
        .iter()
        .zip(&expected)
        .filter(|(a, b)| a.1 != b.1)
        .map(|(a, _)| &a.0)
        .collect();
    assert!(differing.is_empty(), "these files differ: {differing:?}");
}

fn experiment_args(dir: &Path, name: &str) -> Vec<String> {
    let mut args: Vec<String> = vec!["experiment".into(), "--config".into()];
    args.push(dir.join("run.toml").to_string_lossy().into_owned());
    args.extend(EXPERIMENT.iter().map(|arg| arg.to_string()));
    for (flag, path) in [("--cache-dir", "cache"), ("--output", "out")] {
        args.push(flag.into());
        args.push(
            dir.join(format!("{name}-{path}"))
                .to_string_lossy()
                .into_owned(),
        );
    }
    args
}

/// Runs the experiment on local threads; returns its output directory.
fn local_experiment(dir: &Path) -> PathBuf {
    let args = experiment_args(dir, "local");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = cursus(dir, &args);
    assert!(output.status.success(), "{}", text(&output.stderr));
    dir.join("local-out")
}

/// Starts the experiment served on a free port; returns it and the port.
fn served_experiment(dir: &Path, name: &str, extra: &[&str]) -> (Process, u16) {
    let mut args = experiment_args(dir, name);
    args.extend(["--listen", "127.0.0.1:0"].map(String::from));
    args.extend(extra.iter().map(|arg| arg.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let process = Process::spawn(name, dir, &args);
    let line = process.wait_for(&["listening", "address="], 1, Duration::from_secs(20));
    let port = support::field_value(&line, "address")
        .and_then(|address| address.rsplit(':').next())
        .and_then(|port| port.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line}"));
    (process, port)
}

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("run.toml"), RUN_FILE).unwrap();
    dir
}

#[test]
fn an_experiment_served_to_two_workers_writes_the_local_experiments_tables_and_figures() {
    let dir = setup();
    let local = local_experiment(dir.path());
    // Both seeds at once: their jobs share the two workers.
    let (experiment, port) = served_experiment(dir.path(), "served", &["--seeds-in-flight", "2"]);
    let workers = [
        worker(dir.path(), port, "w1", &[]),
        worker(dir.path(), port, "w2", &[]),
    ];
    let (summary, log) = experiment.wait_success(5 * MINUTE);
    for worker in workers {
        worker.wait_success(MINUTE);
    }
    assert!(summary.contains("Table 6.1"), "{summary}");
    let served = experiment_outputs(&dir.path().join("served-out"));
    assert!(
        served.iter().any(|(name, _)| name == "table_6_1.csv")
            && served
                .iter()
                .any(|(name, _)| name == "paired_comparisons.csv")
            && served.iter().any(|(name, _)| name.ends_with(".svg")),
        "{:?}",
        served.iter().map(|(name, _)| name).collect::<Vec<_>>()
    );
    // Every CSV and figure equals the local experiment's.
    assert_same_outputs(&dir.path().join("served-out"), &local, &[]);
    // Both kinds of job went over the wire: the tree's evaluations and the test phases.
    let tests = log
        .iter()
        .filter(|line| line.contains("node=test ["))
        .count();
    assert!(tests >= 2 * 16, "{tests} test jobs in the log");
}

#[test]
fn a_worker_killed_in_the_middle_loses_nothing_and_a_rerun_trains_nothing() {
    let dir = setup();
    let local = local_experiment(dir.path());
    let (experiment, port) = served_experiment(dir.path(), "served", &["--worker-timeout", "2"]);
    let first = worker(dir.path(), port, "w1", &[]);
    // Killed once it has finished a few jobs: what it held is reassigned.
    first.wait_for(&["evaluation finished"], 3, MINUTE);
    first.signal(libc::SIGKILL);
    let second = worker(dir.path(), port, "w2", &[]);
    let (_, log) = experiment.wait_success(5 * MINUTE);
    second.wait_success(MINUTE);
    assert!(
        log.iter().any(|line| line.contains("worker lost")),
        "the killed worker was declared lost"
    );
    let served = dir.path().join("served-out");
    assert_same_outputs(&served, &local, &[]);

    // The same command again: everything from the cache and the test-phase store; no worker
    // needed, nothing trained or tested.
    let mut args = experiment_args(dir.path(), "served");
    args.extend(
        [
            "--listen",
            "127.0.0.1:0",
            "--finish-linger",
            "0",
            "--token",
            TOKEN,
        ]
        .map(String::from),
    );
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = cursus(dir.path(), &args);
    assert!(output.status.success(), "{}", text(&output.stderr));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(served.join("experiment.json")).unwrap()).unwrap();
    for seed in json["seeds"].as_array().unwrap() {
        assert_eq!(seed["trained"], 0, "{seed}");
        assert_eq!(seed["tested"], 0, "{seed}");
    }
    // The same tables and figures; capped_trainings.csv counts the tests read from the store.
    assert_same_outputs(&served, &local, &["capped_trainings.csv"]);
}
