//! Faults with real processes: a worker killed with SIGKILL mid-evaluation (its job is reassigned
//! after the timeout; the restarted worker rejoins), a worker that stops responding (SIGSTOP), and
//! a coordinator killed with SIGKILL and restarted on the same cache (no stored node is trained
//! again; also while speculating), and a job handed back by a worker that cannot run it (another
//! worker runs it). Each run's result equals an uninterrupted local run's. A job handed back for
//! ever (a livelock no attempt counts) ends the run at `--stall-timeout`. A worker killed while it
//! holds a job ahead of its slot loses nothing: both its jobs are reassigned.

use std::collections::HashSet;
use std::path::Path;
use std::time::Duration;

use cursus_proto::v1;

use crate::support::{
    as_strs, assert_logged, assert_same_as_local, coordinator, coordinator_args, coordinator_at,
    node_of, raw, restartable_coordinator, results, worker, Process, MINUTE,
};

const KEY_CORRIDOR: [&str; 4] = ["--domain", "keycorridor", "--budget", "4M"];

/// Starts the coordinator of the worker-fault tests: KeyCorridor (evaluations long enough to be
/// caught in flight), its cache and results file in `dir`, and a 1 s worker timeout.
fn start_fault_run(dir: &Path) -> (Process, u16) {
    let args = coordinator_args(dir, &KEY_CORRIDOR, &["--worker-timeout", "1"]);
    coordinator(dir, &as_strs(&args))
}

#[test]
fn a_killed_workers_job_is_reassigned_and_the_restarted_worker_rejoins() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_fault_run(dir.path());
    let doomed = worker(dir.path(), port, "a", &[]);
    coordinator.wait_for(&["job assigned", "worker=a"], 1, Duration::from_secs(30));
    doomed.signal(libc::SIGKILL);
    let _ = doomed.wait_exit(Duration::from_secs(5));
    let restarted = worker(dir.path(), port, "a", &[]);
    restarted.wait_for(
        &["registered with the coordinator"],
        1,
        Duration::from_secs(10),
    );
    let lost = coordinator.wait_for(&["worker lost", "worker=a"], 1, Duration::from_secs(10));
    assert!(
        lost.contains("requeued=[\"["),
        "the in-flight job was requeued: {lost}"
    );
    let (_, log) = coordinator.wait_success(MINUTE);
    assert_eq!(
        log.iter()
            .filter(|line| line.contains("worker joined") && line.contains("worker=a"))
            .count(),
        2,
        "the restarted worker joined again"
    );
    assert_same_as_local(dir.path(), &KEY_CORRIDOR);
}

#[test]
fn a_worker_killed_holding_a_job_ahead_loses_nothing() {
    // A worker holds one job ahead of its slot while it evaluates (design.md §10). Killed then,
    // both its jobs are reassigned (the one held ahead uncounted), and the run's result is the
    // local one.
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_fault_run(dir.path());
    let doomed = worker(dir.path(), port, "a", &[]);
    doomed.wait_for(&["job held ahead"], 1, MINUTE);
    doomed.signal(libc::SIGKILL);
    let _ = doomed.wait_exit(Duration::from_secs(5));
    let _steady = worker(dir.path(), port, "b", &[]);
    let lost = coordinator.wait_for(&["worker lost", "worker=a"], 1, Duration::from_secs(10));
    // KeyCorridor evaluations take far longer than the kill: the job running and the one held
    // ahead of it, both queued again, neither at its last attempt.
    assert!(
        lost.contains("requeued=[\"") && lost.contains("\", \"") && lost.contains("failed=[]"),
        "both jobs were requeued: {lost}"
    );
    coordinator.wait_success(MINUTE);
    assert_same_as_local(dir.path(), &KEY_CORRIDOR);
}

#[test]
fn an_unresponsive_worker_is_treated_as_dead() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_fault_run(dir.path());
    let frozen = worker(dir.path(), port, "frozen", &[]);
    coordinator.wait_for(
        &["job assigned", "worker=frozen"],
        1,
        Duration::from_secs(30),
    );
    frozen.signal(libc::SIGSTOP);
    let _healthy = worker(dir.path(), port, "healthy", &[]);
    let lost = coordinator.wait_for(
        &["worker lost", "worker=frozen"],
        1,
        Duration::from_secs(10),
    );
    assert!(
        lost.contains("requeued=[\"["),
        "the frozen worker's job was requeued: {lost}"
    );
    coordinator.wait_success(MINUTE);
    frozen.signal(libc::SIGCONT);
    drop(frozen);
    assert_same_as_local(dir.path(), &KEY_CORRIDOR);
}

#[test]
fn a_restarted_coordinator_resumes_from_its_cache() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("distributed.json");
    let (first, port, args) = restartable_coordinator(dir.path(), &["--worker-timeout", "2"]);
    let args = as_strs(&args);
    let _worker = worker(dir.path(), port, "steady", &["--slots", "2"]);
    first.wait_for(&["node committed"], 150, MINUTE);
    first.signal(libc::SIGKILL);
    let (_, _, first_log) = first.wait_exit(Duration::from_secs(5));
    // Group commit: the nodes committed before the last "cache flushed" line are on disk.
    let last_flush = first_log
        .iter()
        .rposition(|line| line.contains("cache flushed"))
        .expect("the cache was flushed at least once before the kill");
    let committed_before: HashSet<String> = first_log[..last_flush]
        .iter()
        .filter(|line| line.contains("node committed"))
        .map(|line| node_of(line))
        .collect();
    assert!(committed_before.len() >= 50, "{}", committed_before.len());
    let (second, _) = coordinator_at(dir.path(), &args);
    let (_, second_log) = second.wait_success(MINUTE);
    let retrained: Vec<String> = second_log
        .iter()
        .filter(|line| line.contains("node evaluated"))
        .map(|line| node_of(line))
        .filter(|node| committed_before.contains(node))
        .collect();
    assert!(
        retrained.is_empty(),
        "stored nodes trained again: {retrained:?}"
    );
    let file = results(&output);
    let cache_hits = file["cache_hits"].as_u64().unwrap() as usize;
    assert!(
        cache_hits >= committed_before.len(),
        "{cache_hits} cache hits, {} durable before",
        committed_before.len()
    );
    assert!(
        second_log
            .iter()
            .any(|line| line.contains("worker joined") && line.contains("worker=steady")),
        "the worker rejoined the new coordinator"
    );
    assert_same_as_local(dir.path(), &["--budget", "unlimited"]);
}

#[test]
fn a_speculating_coordinator_killed_and_restarted_gives_the_local_result() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("distributed.json");
    let speculating = ["--worker-timeout", "2", "--speculation", "auto"];
    let (first, port, args) = restartable_coordinator(dir.path(), &speculating);
    let args = as_strs(&args);
    let _a = worker(dir.path(), port, "a", &[]);
    let _b = worker(dir.path(), port, "b", &[]);
    first.wait_for(&["node committed"], 100, MINUTE);
    first.signal(libc::SIGKILL);
    first.wait_exit(Duration::from_secs(5));
    // The cache now holds committed and speculated nodes; the resumed run commits the same ones.
    let (second, _) = coordinator_at(dir.path(), &args);
    second.wait_success(MINUTE);
    let file = results(&output);
    assert_eq!(file["speculation"]["setting"], "auto");
    assert!(
        file["cache_hits"].as_u64() > Some(0),
        "the second run resumed from the cache"
    );
    assert_same_as_local(dir.path(), &["--budget", "unlimited"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_handed_back_is_run_by_another_worker() {
    let dir = tempfile::tempdir().unwrap();
    let run = ["--budget", "300k"];
    let args = coordinator_args(dir.path(), &run, &[]);
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let mut client = raw::client(port).await;
    let taker = raw::register(&mut client, "taker", &[]).await.unwrap();
    let bystander = raw::register(&mut client, "bystander", &[]).await.unwrap();
    let reply = raw::poll(&mut client, &taker, 5000).await.unwrap();
    let job_id = reply.assignment.expect("the root job").job_id;
    let hand_back = |worker_id: &str| v1::HandBackRequest {
        worker_id: worker_id.to_string(),
        job_id: job_id.clone(),
        reason: "test: cannot fetch".to_string(),
    };
    // Only the worker holding the job can hand it back.
    let ignored = client.hand_back(raw::authed(hand_back(&bystander))).await;
    assert!(!ignored.unwrap().into_inner().requeued);
    let requeued = client.hand_back(raw::authed(hand_back(&taker))).await;
    assert!(requeued.unwrap().into_inner().requeued);

    let _worker = worker(dir.path(), port, "steady", &[]);
    let (_, log) = tokio::task::spawn_blocking(move || coordinator.wait_success(MINUTE))
        .await
        .unwrap();
    assert_logged(&log, &["job handed back", "node=[]"]);
    tokio::task::spawn_blocking(move || assert_same_as_local(dir.path(), &run))
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_handed_back_for_ever_ends_the_run_at_the_stall_timeout() {
    // A livelock no attempt counts: the only worker hands back every job it is given (as one
    // that can never fetch what the job needs would), for ever. --stall-timeout ends it.
    let dir = tempfile::tempdir().unwrap();
    let args = coordinator_args(dir.path(), &["--budget", "300k"], &["--stall-timeout", "3"]);
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let mut client = raw::client(port).await;
    let fumbler = raw::register(&mut client, "fumbler", &[]).await.unwrap();
    let started = std::time::Instant::now();
    let ended = tokio::task::spawn_blocking(move || coordinator.wait_exit(Duration::from_secs(30)));
    let mut handed_back = 0;
    while !ended.is_finished() {
        let Ok(reply) = raw::poll(&mut client, &fumbler, 200).await else {
            break;
        };
        if let Some(assignment) = reply.assignment {
            let request = v1::HandBackRequest {
                worker_id: fumbler.clone(),
                job_id: assignment.job_id,
                reason: "test: cannot fetch".to_string(),
            };
            if client.hand_back(raw::authed(request)).await.is_ok() {
                handed_back += 1;
            }
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (status, _, log) = ended.await.unwrap();
    assert!(!status.success(), "the run fails");
    assert!(handed_back > 10, "the job went round {handed_back} times");
    // 3 s without a completion, noticed within a check interval.
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );
    // The one job (the root, `[]`) is queued or held at that moment.
    assert_logged(
        &log,
        &[
            "no progress for 3 s (--stall-timeout): no node completed; jobs queued: ",
            "; live workers: 1",
        ],
    );
}
