//! Eight `cursus worker` processes against one coordinator, on the synthetic domain with a real
//! delay per node (`duration-ms`): the search finishes several times sooner than on one worker,
//! with the same results (issue 11, "real processes too").

use std::path::Path;
use std::time::Duration;

use crate::support::{coordinator, evaluations, worker, Process};

const MINUTE: Duration = Duration::from_secs(60);
/// Each evaluation sleeps this long: long enough to dominate the per-node overhead of a loaded
/// machine, short enough for a 1-worker run of the 86-node tree to take about 7 s.
const DURATION_MS: u64 = 80;

/// Seconds since midnight of a log line's timestamp (`2026-12-15T14:03:08.103285Z  INFO …`).
fn seconds_of_day(line: &str) -> f64 {
    let time = line
        .split_whitespace()
        .next()
        .and_then(|stamp| stamp.split('T').nth(1))
        .map(|time| time.trim_end_matches('Z'))
        .unwrap_or_else(|| panic!("no timestamp in {line:?}"));
    let mut parts = time.split(':');
    let mut next = || {
        parts
            .next()
            .and_then(|part| part.parse::<f64>().ok())
            .unwrap()
    };
    next() * 3600.0 + next() * 60.0 + next()
}

/// Runs the whole synthetic tree (RegretBFS, unlimited) on `workers` worker processes; returns the
/// seconds from the root's commit to the last commit, and the results file's evaluations.
fn run(dir: &Path, task_file: &Path, workers: usize) -> (f64, Vec<serde_json::Value>) {
    let output = dir.join(format!("results-{workers}.json"));
    let cache = dir.join(format!("cache-{workers}"));
    let (coordinator, port) = coordinator(
        dir,
        &[
            "--domain",
            "synthetic",
            "--tasks",
            task_file.to_str().unwrap(),
            "--generator",
            "RegretBFS",
            "--budget",
            "unlimited",
            "--cache-dir",
            cache.to_str().unwrap(),
            "--output",
            output.to_str().unwrap(),
        ],
    );
    let _workers: Vec<Process> = (0..workers)
        .map(|index| worker(dir, port, &format!("w{index}"), &[]))
        .collect();
    let (status, _, lines) = coordinator.wait_exit(MINUTE);
    assert!(
        status.success(),
        "the coordinator fails:\n{}",
        lines.join("\n")
    );
    let commits: Vec<&String> = lines
        .iter()
        .filter(|line| line.contains("node committed"))
        .collect();
    assert_eq!(commits.len(), 86, "the whole tree is committed");
    let mut seconds = seconds_of_day(commits[85]) - seconds_of_day(commits[0]);
    if seconds < 0.0 {
        seconds += 86_400.0; // the run crossed midnight
    }
    (seconds, evaluations(&output))
}

#[test]
fn eight_worker_processes_finish_the_tree_several_times_sooner_than_one() {
    let dir = tempfile::tempdir().unwrap();
    let task_file = dir.path().join("slow-synthetic.txt");
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("common/tasks/synthetic-example.txt"),
    )
    .unwrap();
    std::fs::write(&task_file, format!("{shipped}duration-ms {DURATION_MS}\n")).unwrap();
    let (one, one_results) = run(dir.path(), &task_file, 1);
    let (eight, eight_results) = run(dir.path(), &task_file, 8);
    // After the root, one worker evaluates the other 85 nodes in turn: at least 85 × 80 ms = 6.8 s.
    // RegretBFS hands out the root's 5 children, then the 5 expansions of 4 and the 20 of 3
    // children, each as one batch, so 8 workers need 1 + 5 + 20 = 26 rounds of 80 ms: 2.1 s, a
    // speed-up of 3.3 with no overhead. Asked: at least 2, a margin for a loaded 2-core machine
    // (the evaluations sleep, so they need no core).
    assert!(one >= 6.8, "one worker took {one:.2} s");
    let speedup = one / eight;
    assert!(
        speedup >= 2.0,
        "8 workers: {eight:.2} s against {one:.2} s, a speed-up of only {speedup:.2}"
    );
    let without_provenance = |results: Vec<serde_json::Value>| {
        results
            .into_iter()
            .map(|mut evaluation| {
                evaluation.as_object_mut().unwrap().remove("from_cache");
                evaluation
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(
        without_provenance(one_results),
        without_provenance(eight_results),
        "the same evaluations in the same order"
    );
}
