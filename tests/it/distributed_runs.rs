//! Distributed runs with real `cursus coordinator` and `cursus worker` processes: the result equals
//! `cursus run`'s with the same settings — with two workers, with a worker joining mid-run, with
//! policies over 16 MiB, over TLS, with a worker drained by SIGTERM, and with a speculating
//! coordinator; and a run without workers
//! fails with a clear error after the grace period. A task file too large for
//! `--max-message-bytes` is refused at start, naming the flag, and runs with the flag raised.

use std::time::Duration;

use crate::support::tls::{self_signed, tls_flags, tls_worker};
use crate::support::{
    self, as_strs, assert_logged, assert_same_as_local, coordinator, worker, Process, MINUTE, TOKEN,
};

/// A coordinator's options for `run`: a 2 s worker timeout and a status line every 0.2 s.
fn coordinator_args(dir: &std::path::Path, run: &[&str]) -> Vec<String> {
    support::coordinator_args(
        dir,
        run,
        &["--worker-timeout", "2", "--status-interval", "0.2"],
    )
}

/// Starts a coordinator for `run` with the options of [`coordinator_args`].
fn start_coordinator(dir: &std::path::Path, run: &[&str]) -> (Process, u16) {
    coordinator(dir, &as_strs(&coordinator_args(dir, run)))
}

#[test]
fn two_workers_give_the_local_result() {
    let dir = tempfile::tempdir().unwrap();
    let run = ["--budget", "3M"];
    let (coordinator, port) = start_coordinator(dir.path(), &run);
    let a = worker(dir.path(), port, "a", &[]);
    let b = worker(dir.path(), port, "b", &["--slots", "2"]);
    let (stdout, log) = coordinator.wait_success(MINUTE);
    assert!(
        stdout.contains("best curriculum:") && stdout.contains("spent:"),
        "{stdout}"
    );
    // The periodic status line: cluster counts, rate and ETA, best so far (once a node is in).
    assert_logged(
        &log,
        &[
            "status",
            "workers_alive=",
            "rate=",
            "eta_seconds=",
            "best_curriculum=",
        ],
    );
    assert_logged(&log, &["run finished", "best_curriculum=", "best_score="]);
    for worker in [a, b] {
        let name = worker.name.clone();
        let (status, _, log) = worker.wait_exit(Duration::from_secs(10));
        assert!(status.success(), "worker {name} exits 0 on run_finished");
        assert!(
            log.iter().any(|line| line.contains("evaluation finished")),
            "worker {name} did work"
        );
    }
    let distributed = assert_same_as_local(dir.path(), &run);
    assert!(distributed.len() > 30);
}

#[test]
fn a_speculating_coordinator_gives_the_local_result_and_reports_its_overhead() {
    let dir = tempfile::tempdir().unwrap();
    let run = ["--budget", "1M"];
    let mut args = coordinator_args(dir.path(), &run);
    args.extend(["--speculation", "auto"].map(String::from));
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let _a = worker(dir.path(), port, "a", &[]);
    let _b = worker(dir.path(), port, "b", &[]);
    let (stdout, log) = coordinator.wait_success(MINUTE);
    assert!(stdout.contains("speculation:"), "{stdout}");
    // What speculation cost, at the end; the status lines (every 0.2 s: this run may end before
    // the first) count it as it goes.
    assert_logged(&log, &["run finished", "trained_past_budget="]);
    for status in log.iter().filter(|line| line.contains(" status ")) {
        assert!(status.contains(" trained_uncommitted="), "{status}");
    }
    // The local run does not speculate; the search's results are the same.
    assert_same_as_local(dir.path(), &run);
}

#[test]
fn a_worker_joining_mid_run_takes_work_and_the_result_is_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let run = ["--budget", "unlimited"];
    let (coordinator, port) = start_coordinator(dir.path(), &run);
    let _first = worker(dir.path(), port, "first", &[]);
    coordinator.wait_for(&["node committed"], 40, MINUTE);
    let late = worker(dir.path(), port, "late", &[]);
    coordinator.wait_success(MINUTE);
    let (_, _, late_log) = late.wait_exit(Duration::from_secs(10));
    assert!(
        late_log
            .iter()
            .any(|line| line.contains("evaluation finished")),
        "the late worker did work"
    );
    assert_same_as_local(dir.path(), &run);
}

#[test]
fn policies_over_16_mib_cross_the_wire() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = dir.path().join("big.txt");
    std::fs::write(
        &tasks,
        "sources a b c\npolicy-bytes 17000000\nsource-steps 1000\ntarget-steps 4000\nutility a 1\nutility b 2\nutility c -1\n",
    )
    .unwrap();
    let tasks = tasks.to_str().unwrap().to_string();
    let run = [
        "--domain",
        "synthetic",
        "--tasks",
        &tasks,
        "--budget",
        "25k",
        "--max-length",
        "2",
    ];
    let (coordinator, port) = start_coordinator(dir.path(), &run);
    let _a = worker(dir.path(), port, "a", &[]);
    let _b = worker(dir.path(), port, "b", &[]);
    coordinator.wait_success(MINUTE);
    let distributed = assert_same_as_local(dir.path(), &run);
    assert!(distributed.len() >= 4);

    let cache_bytes: u64 = walk_size(&dir.path().join("cache"));
    assert!(
        cache_bytes > 16 << 20,
        "the cache holds the >16 MiB policies ({cache_bytes} bytes)"
    );
}

fn walk_size(path: &std::path::Path) -> u64 {
    std::fs::read_dir(path)
        .map(|entries| {
            entries
                .flatten()
                .map(|entry| {
                    let meta = entry.metadata().unwrap();
                    if meta.is_dir() {
                        walk_size(&entry.path())
                    } else {
                        meta.len()
                    }
                })
                .sum()
        })
        .unwrap_or(0)
}

/// A valid Block Dude task file of over 4 MiB in `dir`: the shipped task set followed by 240
/// spare maps of 200 × 100 cells (spare maps are parsed and checked, and are not part of the
/// task set); returns its path.
fn oversized_blockdude_file(dir: &std::path::Path) -> std::path::PathBuf {
    let shipped =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("common/tasks/blockdude-maps.txt");
    let mut text = std::fs::read_to_string(shipped).unwrap();
    let (width, height) = (200, 100);
    for index in 0..240 {
        text.push_str(&format!(
            "\n[spare-{index}]  width={width} height={height}\n"
        ));
        for _ in 0..height - 2 {
            text.push_str(&".".repeat(width));
            text.push('\n');
        }
        text.push_str(&format!("<{}E\n", ".".repeat(width - 2)));
        text.push_str(&"#".repeat(width));
        text.push('\n');
    }
    assert!(text.len() > 4_800_000, "{} bytes", text.len());
    let path = dir.join("many-maps.txt");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_task_file_over_the_message_limit_is_refused_at_start_and_runs_with_the_flag_raised() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = oversized_blockdude_file(dir.path());
    let run = ["--tasks", tasks.to_str().unwrap(), "--budget", "20k"];
    // With the default limit (4 MiB) no worker could fetch the task set: refused before listening
    // (before the fix the coordinator listened, and its worker handed the job back for ever).
    let mut args = vec![
        "coordinator".to_string(),
        "--listen".into(),
        "127.0.0.1:0".into(),
    ];
    args.extend(coordinator_args(dir.path(), &run));
    let refused = Process::spawn("refused", dir.path(), &as_strs(&args));
    let (status, _, log) = refused.wait_exit(Duration::from_secs(30));
    assert_eq!(status.code(), Some(2), "{}", log.join("\n"));
    let error = log.join("\n");
    support::assert_contains_each(
        &error,
        &[
            "max-message-bytes:",
            "FetchTaskSet reply",
            "4194304 bytes",
            "give --max-message-bytes",
        ],
    );
    assert!(!error.contains("listening"), "{error}");
    // Raised on the coordinator alone, the run finishes with a `cursus worker` at its defaults.
    let mut args = coordinator_args(dir.path(), &run);
    args.extend(["--max-message-bytes", "8388608"].map(String::from));
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let worker = worker(dir.path(), port, "w", &[]);
    let (stdout, log) = coordinator.wait_success(MINUTE);
    assert!(stdout.contains("best curriculum:"), "{stdout}");
    assert!(
        !log.iter().any(|line| line.contains("job handed back")),
        "{}",
        log.join("\n")
    );
    let (status, _, worker_log) = worker.wait_exit(Duration::from_secs(15));
    assert!(status.success(), "{}", worker_log.join("\n"));
    assert_logged(&worker_log, &["evaluation finished"]);
    let file = support::results(&dir.path().join("distributed.json"));
    assert!(!file["evaluations"].as_array().unwrap().is_empty());
}

#[test]
fn without_workers_the_run_fails_clearly_after_the_grace_period() {
    let dir = tempfile::tempdir().unwrap();
    let mut args = coordinator_args(dir.path(), &["--budget", "1M"]);
    args.extend(["--no-worker-grace", "1"].map(String::from));
    let (coordinator, _) = coordinator(dir.path(), &as_strs(&args));
    let (status, _, log) = coordinator.wait_exit(Duration::from_secs(20));
    assert!(!status.success());
    assert_logged(&log, &["no live worker: waiting"]);
    assert_logged(&log, &["no live worker for 1 s (grace period)"]);
}

#[test]
fn a_tls_run_gives_the_local_result() {
    let dir = tempfile::tempdir().unwrap();
    let (cert, key) = self_signed(dir.path(), "coordinator");
    let run = ["--budget", "300k"];
    let mut args = coordinator_args(dir.path(), &run);
    args.extend(tls_flags(&cert, &key).map(String::from));
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let _worker = tls_worker(dir.path(), port, "tls", &cert);
    let plain = worker(dir.path(), port, "plain", &[]);
    let (_, log) = coordinator.wait_success(MINUTE);
    assert_logged(&log, &["worker joined", "worker=tls"]);
    assert!(
        !log.iter()
            .any(|line| line.contains("worker joined") && line.contains("worker=plain")),
        "a plain-text worker cannot join a TLS coordinator"
    );
    drop(plain);
    assert_same_as_local(dir.path(), &run);
    let _ = TOKEN;
}

#[test]
fn sigterm_drains_a_worker_and_the_run_still_completes() {
    let dir = tempfile::tempdir().unwrap();
    let run = ["--budget", "unlimited"];
    let (coordinator, port) = start_coordinator(dir.path(), &run);
    let leaving = worker(dir.path(), port, "leaving", &["--drain-grace", "5"]);
    let _staying = worker(dir.path(), port, "staying", &[]);
    coordinator.wait_for(&["node committed"], 60, MINUTE);
    leaving.signal(libc::SIGTERM);
    let (status, _, leaving_log) = leaving.wait_exit(Duration::from_secs(10));
    assert_eq!(
        status.code(),
        Some(5),
        "a worker drained before the run is over exits 5"
    );
    assert_logged(&leaving_log, &["drained"]);
    coordinator.wait_for(
        &["worker left", "worker=leaving"],
        1,
        Duration::from_secs(5),
    );
    coordinator.wait_success(MINUTE);
    assert_same_as_local(dir.path(), &run);
}

#[test]
fn sigterm_stops_the_coordinator_with_its_results_stored() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator(dir.path(), &["--budget", "unlimited"]);
    let worker = worker(dir.path(), port, "w", &[]);
    coordinator.wait_for(&["node committed"], 50, MINUTE);
    coordinator.signal(libc::SIGTERM);
    let (status, _, log) = coordinator.wait_exit(Duration::from_secs(10));
    assert!(!status.success());
    assert_logged(&log, &["interrupted: every result so far is stored"]);
    let committed = log
        .iter()
        .filter(|line| line.contains("node committed"))
        .count();
    // The worker is told that this coordinator is stopping, not that the run is over: it stays
    // and reconnects (tests/it/distributed_lifecycle.rs follows it to the resumed coordinator).
    worker.wait_for(&["the coordinator is stopping"], 1, Duration::from_secs(10));
    drop(worker);
    let (resumed, port) = start_coordinator(dir.path(), &["--budget", "unlimited"]);
    let _worker = support::worker(dir.path(), port, "w", &[]);
    resumed.wait_success(MINUTE);
    let file = support::results(&dir.path().join("distributed.json"));
    assert!(
        file["cache_hits"].as_u64().unwrap() as usize >= committed,
        "{committed} committed before SIGTERM"
    );
}
