//! Integrity of a distributed run against a real `cursus coordinator` process, with raw gRPC
//! clients playing broken or hostile workers: invalid numbers (NaN, infinite, huge step counts) and
//! child policies that do not belong to the run (garbage, empty, one flipped byte, another kind or
//! shape than the domain's learner produces), each sent with its correct digest, are refused with
//! INVALID_ARGUMENT, never stored, and the job is done by a real worker; a token holder cannot
//! complete another worker's job, and job ids are not sequential; a cache record poisoned with a
//! NaN score or with policy bytes that do not decode is recomputed; worker names that could forge
//! log lines are refused; and calls with a wrong token are logged with the peer's address. Every
//! run ends with the result of a clean `cursus run`.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use cursus_cache::{Namespace, PolicyCache, PolicyStore};
use cursus_common::agent::codec::{encode_policy, Policy, PolicyKind};
use cursus_common::domain::blockdude::TileWeights;
use cursus_common::domain::keycorridor::QTable;
use cursus_common::domain::synthetic::task_file::SyntheticTaskSet;
use cursus_common::node_result::{NodeRecord, NodeResult};
use cursus_common::registry::DomainKind;
use cursus_common::task_set::TaskSet;
use cursus_coordinator::run_config::{RunConfig, RunOptions};
use cursus_proto::convert::{policy_ref, result_header};
use cursus_proto::v1;
use cursus_proto::v1::coordinator_client::CoordinatorClient;
use tonic::transport::Channel;
use tonic::{Code, Request, Status};

use crate::support::raw::{self, authed, client, poll};
use crate::support::{
    as_strs, assert_logged, assert_same_as_local, coordinator, coordinator_args, worker, Process,
    MINUTE,
};

/// The run every test makes: the synthetic domain, curricula of length ≤ 2 (31 nodes).
const RUN: [&str; 4] = ["--domain", "synthetic", "--max-length", "2"];

/// A small Block Dude run: two sources, curricula of length ≤ 1 (3 nodes).
const BLOCK_DUDE_RUN: [&str; 6] = [
    "--sources",
    "4,step_min",
    "--max-length",
    "1",
    "--budget",
    "unlimited",
];

fn start_coordinator(dir: &Path) -> (Process, u16) {
    start_coordinator_of(dir, &RUN)
}

fn start_coordinator_of(dir: &Path, run: &[&str]) -> (Process, u16) {
    let extra = ["--worker-timeout", "60", "--no-worker-grace", "120"];
    let args = coordinator_args(dir, run, &extra);
    coordinator(dir, &as_strs(&args))
}

/// Waits (off the async threads) for the coordinator to end the run, checks it succeeded and
/// that its results equal a clean local run's; returns its log.
async fn ends_with_the_clean_result(coordinator: Process, dir: &Path) -> Vec<String> {
    ends_with_the_clean_result_of(coordinator, dir, &RUN).await
}

/// [`ends_with_the_clean_result`] for the run `run`.
async fn ends_with_the_clean_result_of(
    coordinator: Process,
    dir: &Path,
    run: &[&str],
) -> Vec<String> {
    let (_, log) = tokio::task::spawn_blocking(move || coordinator.wait_success(MINUTE))
        .await
        .unwrap();
    assert_same_as_local(dir, run);
    log
}

/// How many lines of `log` contain every one of `needles`.
fn count_logged(log: &[String], needles: &[&str]) -> usize {
    log.iter()
        .filter(|line| needles.iter().all(|needle| line.contains(needle)))
        .count()
}

/// A client of the coordinator on `port` registered as a worker named `name` (of no external
/// domain), and its worker id.
async fn registered(port: u16, name: &str) -> (CoordinatorClient<Channel>, String) {
    raw::registered(port, name, &[]).await.unwrap()
}

/// Polls until a job comes (bounded).
async fn next_job(
    client: &mut CoordinatorClient<Channel>,
    worker_id: &str,
) -> Result<v1::Assignment, Status> {
    let deadline = Instant::now() + MINUTE;
    loop {
        let reply = poll(client, worker_id, 2000).await?;
        if let Some(assignment) = reply.assignment {
            return Ok(assignment);
        }
        assert!(Instant::now() < deadline, "no job within a minute");
    }
}

fn numbers(score: f64) -> NodeResult {
    NodeResult {
        score,
        score_stderr: None,
        policy_change: 0.5,
        source_steps: 1000,
        source_episodes: 0,
        target_steps: 4000,
        target_episodes: 0,
        capped_configurations: 0,
    }
}

/// A child policy of the shape every synthetic node returns: an opaque policy of the shipped
/// file's `policy-bytes`.
fn synthetic_policy() -> Vec<u8> {
    let shipped = TaskSet::shipped(DomainKind::Synthetic);
    let policy_bytes = shipped.tasks_as::<SyntheticTaskSet>().unwrap().policy_bytes;
    encode_policy(&Policy::opaque(vec![7; policy_bytes]))
}

/// Submits `numbers` (with a well-formed synthetic child policy) as `worker_id`'s result for
/// `job_id`.
async fn submit(
    client: &mut CoordinatorClient<Channel>,
    worker_id: &str,
    job_id: &str,
    numbers: NodeResult,
) -> Result<v1::SubmitResultReply, Status> {
    submit_policy(client, worker_id, job_id, numbers, synthetic_policy()).await
}

/// Submits `numbers` and the child policy `policy`, with its correct digest and size.
async fn submit_policy(
    client: &mut CoordinatorClient<Channel>,
    worker_id: &str,
    job_id: &str,
    numbers: NodeResult,
    policy: Vec<u8>,
) -> Result<v1::SubmitResultReply, Status> {
    let header = result_header(&numbers, worker_id, job_id, policy_ref(&policy));
    raw::submit(client, header, policy).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn invalid_numbers_are_refused_and_a_real_worker_finishes_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator(dir.path());
    let (mut forger, id) = registered(port, "forger").await;
    let poisons = [
        (numbers(f64::NAN), "`score`"),
        (numbers(f64::INFINITY), "`score`"),
        (
            NodeResult {
                target_steps: u64::MAX,
                ..numbers(1.0)
            },
            "`target_steps`",
        ),
    ];
    let mut root_job = None;
    for (poison, field) in poisons {
        let job = next_job(&mut forger, &id).await.unwrap();
        // Only the root is queued, so the refused job comes back to the forger each time.
        assert_eq!(
            root_job.get_or_insert_with(|| job.job_id.clone()),
            &job.job_id
        );
        let status = submit(&mut forger, &id, &job.job_id, poison)
            .await
            .unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
        assert!(status.message().contains(field), "{}", status.message());
    }
    // Three invalid results: the forger is dropped.
    let status = next_job(&mut forger, &id).await.unwrap_err();
    assert_eq!(status.code(), Code::NotFound, "{status:?}");

    let _honest = worker(dir.path(), port, "honest", &[]);
    let log = ends_with_the_clean_result(coordinator, dir.path()).await;
    assert_eq!(
        count_logged(&log, &["WARN", "invalid result refused", "worker=forger"]),
        3
    );
    assert_eq!(count_logged(&log, &["worker dropped", "worker=forger"]), 1);
}

/// `policy` with bit 0 of the byte before its Adler-32 trailer flipped: the payload's last byte
/// for a stored (small) policy.
fn flipped(mut policy: Vec<u8>) -> Vec<u8> {
    let at = policy.len() - 5;
    policy[at] ^= 1;
    policy
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn child_policies_that_do_not_belong_to_the_run_are_refused_and_a_real_worker_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator(dir.path());
    // Each poison with its correct digest, from its own forger (three strikes drop a worker).
    let poisons = [
        (
            "garbage",
            b"not a policy at all".to_vec(),
            "does not decode",
        ),
        ("empty", Vec::new(), "does not decode"),
        ("flipped", flipped(synthetic_policy()), "does not decode"),
        (
            "short",
            encode_policy(&Policy::opaque(vec![7; 3])),
            "3 bytes, but every child policy of this task set has",
        ),
        (
            "tile-weights",
            encode_policy(&Policy::new(
                PolicyKind::TILE_WEIGHTS,
                TileWeights::new().to_payload(),
            )),
            "of kind tile-weights",
        ),
    ];
    let names: Vec<&str> = poisons.iter().map(|(name, ..)| *name).collect();
    let mut root_job = None;
    for (name, policy, reason) in poisons {
        let forger = format!("forger-{name}");
        let (mut client, id) = registered(port, &forger).await;
        let job = next_job(&mut client, &id).await.unwrap();
        // Only the root is queued, so the refused job comes back to the next forger each time.
        assert_eq!(
            root_job.get_or_insert_with(|| job.job_id.clone()),
            &job.job_id
        );
        let status = submit_policy(&mut client, &id, &job.job_id, numbers(1.0), policy)
            .await
            .unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{name}: {status:?}");
        assert!(
            status.message().contains("child policy") && status.message().contains(reason),
            "{name}: {}",
            status.message()
        );
    }
    let _honest = worker(dir.path(), port, "honest", &[]);
    let log = ends_with_the_clean_result(coordinator, dir.path()).await;
    for name in names {
        let forger = format!("worker=forger-{name}");
        assert_eq!(
            count_logged(
                &log,
                &["WARN", "invalid result refused", &forger, "child policy"]
            ),
            1,
            "{forger}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_policy_of_another_domain_or_shape_in_a_block_dude_run_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator_of(dir.path(), &BLOCK_DUDE_RUN);
    let mut out_of_range = TileWeights::new();
    // Tiling 0, feature 7's coordinate 12: features in [0, 1] give at most 11.
    out_of_range.tile_values_mut(12 << 28)[0] = 1.0;
    let poisons = [
        (
            encode_policy(&Policy::opaque(vec![7; 64])),
            "of kind opaque",
        ),
        (
            encode_policy(&Policy::new(
                PolicyKind::Q_TABLE,
                QTable::new().to_payload(),
            )),
            "of kind q-table",
        ),
        (
            encode_policy(&Policy::new(
                PolicyKind::TILE_WEIGHTS,
                out_of_range.to_payload(),
            )),
            "tile key 0xc0000000 has a coordinate above 11",
        ),
    ];
    let (mut forger, id) = registered(port, "forger").await;
    for (policy, reason) in poisons {
        let job = next_job(&mut forger, &id).await.unwrap();
        let status = submit_policy(&mut forger, &id, &job.job_id, numbers(1.0), policy)
            .await
            .unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
        assert!(status.message().contains(reason), "{}", status.message());
    }
    // Three invalid results: the forger is dropped.
    let status = next_job(&mut forger, &id).await.unwrap_err();
    assert_eq!(status.code(), Code::NotFound, "{status:?}");

    let _honest = worker(dir.path(), port, "honest", &[]);
    let log = ends_with_the_clean_result_of(coordinator, dir.path(), &BLOCK_DUDE_RUN).await;
    assert_eq!(
        count_logged(
            &log,
            &[
                "WARN",
                "invalid result refused",
                "worker=forger",
                "blockdude"
            ]
        ),
        3
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_worker_holding_a_job_can_complete_it() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator(dir.path());
    let (mut holder, holder_id) = registered(port, "holder").await;
    let job = next_job(&mut holder, &holder_id).await.unwrap();

    // Another token holder tries to complete it: with a fake best score, and with an error that
    // would fail the run.
    let (mut intruder, intruder_id) = registered(port, "intruder").await;
    let status = submit(&mut intruder, &intruder_id, &job.job_id, numbers(1e9))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition, "{status:?}");
    let error_header = v1::ResultHeader {
        worker_id: intruder_id.clone(),
        job_id: job.job_id.clone(),
        error: "forged failure".into(),
        ..Default::default()
    };
    let status = raw::submit(&mut intruder, error_header, Vec::new())
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition, "{status:?}");
    // A job id that was never issued, and the holder's job claimed under a made-up worker id.
    let status = submit(&mut intruder, &intruder_id, "1", numbers(1e9))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::NotFound, "{status:?}");
    let status = submit(&mut intruder, "w1", &job.job_id, numbers(1e9))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::NotFound, "{status:?}");

    // The holder gives the job back; a real worker does the whole run.
    let handed = holder
        .hand_back(authed(v1::HandBackRequest {
            worker_id: holder_id.clone(),
            job_id: job.job_id.clone(),
            reason: "test".into(),
        }))
        .await
        .unwrap();
    assert!(handed.into_inner().requeued);
    let _honest = worker(dir.path(), port, "honest", &[]);
    let log = ends_with_the_clean_result(coordinator, dir.path()).await;

    // Job ids are 128 random bits: no order, nothing to guess from one's neighbours.
    let ids: Vec<String> = log
        .iter()
        .filter(|line| line.contains("job assigned"))
        .filter_map(|line| line.split(" job=").nth(1))
        .map(|rest| rest.split_whitespace().next().unwrap().to_string())
        .collect();
    assert!(ids.len() >= 10, "{ids:?}");
    let numbers: Vec<u128> = ids
        .iter()
        .map(|id| {
            assert!(
                id.len() == 32 && id.bytes().all(|b| b.is_ascii_hexdigit()),
                "{id}"
            );
            u128::from_str_radix(id, 16).unwrap()
        })
        .collect();
    // The root's job is assigned twice (holder, then honest); every other id is new.
    let distinct: std::collections::BTreeSet<u128> = numbers.iter().copied().collect();
    assert_eq!(distinct.len(), numbers.len() - 1, "{ids:?}");
    for pair in numbers.windows(2) {
        assert!(
            pair[0].abs_diff(pair[1]) > 1 << 64 || pair[0] == pair[1],
            "{ids:?}"
        );
    }
}

/// Stores `poisoned` as the root's record in a fresh cache (with the cache's own API, as a
/// coordinator without validation stored a worker's result), then runs the coordinator and a
/// real worker on it: the clean result, and one WARN line naming the root and `reason`.
async fn a_poisoned_root_record_is_recomputed(poisoned: NodeRecord, reason: &str) {
    let dir = tempfile::tempdir().unwrap();
    let config = RunConfig::resolve(RunOptions {
        domain: Some("synthetic".into()),
        max_length: Some(2),
        cache_dir: Some(dir.path().join("cache")),
        ..Default::default()
    })
    .unwrap();
    let namespace = Namespace::of(&config.task_set, &config.settings, config.seed);
    {
        let cache = PolicyCache::open(&config.cache_dir).unwrap();
        cache
            .put(
                &namespace.key(&cursus_common::curriculum::Curriculum::root()),
                &poisoned,
                &config.task_set,
            )
            .unwrap();
        cache.flush().await.unwrap();
    }
    let (coordinator, port) = start_coordinator(dir.path());
    let _honest = worker(dir.path(), port, "honest", &[]);
    let log = ends_with_the_clean_result(coordinator, dir.path()).await;
    let recomputed = [
        "WARN",
        "invalid cache entry: recomputing",
        "node=[]",
        reason,
    ];
    assert_eq!(count_logged(&log, &recomputed), 1, "{}", log.join("\n"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cache_record_poisoned_with_a_nan_score_is_recomputed() {
    let poisoned = NodeRecord {
        result: numbers(f64::NAN),
        policy: Arc::new(synthetic_policy()),
    };
    a_poisoned_root_record_is_recomputed(poisoned, "score").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cache_record_whose_policy_does_not_decode_is_recomputed() {
    // Valid numbers and a valid record around garbage: before, the run committed the root from
    // the cache and then failed on every attempt of its children ("the parent policy does not
    // decode"), and so did every later run on that cache.
    let poisoned = NodeRecord {
        result: numbers(1.0),
        policy: Arc::new(vec![0; 64]),
    };
    a_poisoned_root_record_is_recomputed(poisoned, "child policy does not decode").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn names_that_forge_log_lines_are_refused_and_bad_tokens_are_logged() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator(dir.path());
    let mut client = client(port).await;
    for name in [
        "evil\nINFO fake: worker joined worker=admin",
        "\u{1b}[2K\u{1b}[1Gred",
        "two words",
    ] {
        let status = raw::register(&mut client, name, &[]).await.unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{name:?}: {status:?}");
        assert!(
            status.message().contains("worker_name"),
            "{}",
            status.message()
        );
    }

    // Wrong tokens: one line with the peer's address, then at most one per second.
    let started = Instant::now();
    for _ in 0..20 {
        let mut request = Request::new(v1::RegisterRequest {
            protocol_version: cursus_proto::PROTOCOL_VERSION,
            worker_name: "guess".into(),
            slots: 1,
            domains: Vec::new(),
        });
        request
            .metadata_mut()
            .insert("authorization", "Bearer guess".parse().unwrap());
        let status = client.register(request).await.unwrap_err();
        assert_eq!(status.code(), Code::Unauthenticated);
    }
    let burst_seconds = started.elapsed().as_secs();
    let first = coordinator.wait_for(&["call refused", "peer=127.0.0.1:"], 1, MINUTE);
    assert!(first.contains("WARN"), "{first}");
    tokio::time::sleep(Duration::from_millis(1100)).await;
    let status = client
        .register(Request::new(v1::RegisterRequest::default()))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated);
    // Every refusal is either a line or counted in the next line's `suppressed`: 21 in all.
    let deadline = Instant::now() + MINUTE;
    let (lines, accounted) = loop {
        let lines: Vec<String> = coordinator
            .lines()
            .into_iter()
            .filter(|line| line.contains("call refused"))
            .collect();
        let accounted: u64 = lines
            .iter()
            .map(|line| {
                assert!(line.contains("peer=127.0.0.1:"), "{line}");
                let suppressed = line.split("suppressed=").nth(1).expect("a count");
                1 + suppressed
                    .split_whitespace()
                    .next()
                    .unwrap()
                    .parse::<u64>()
                    .unwrap()
            })
            .sum();
        if accounted >= 21 || Instant::now() > deadline {
            break (lines, accounted);
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_eq!(accounted, 21, "{lines:?}");
    assert!(
        (2..=burst_seconds as usize + 3).contains(&lines.len()),
        "{} lines for 21 refusals in {burst_seconds} s + 1.1 s: {lines:?}",
        lines.len()
    );

    // A worker with the default name (`<host>-<pid>`) joins and does the run.
    let url = format!("http://127.0.0.1:{port}");
    let default_worker = Process::spawn(
        "default-name",
        dir.path(),
        &["worker", "--coordinator", &url],
    );
    let log = ends_with_the_clean_result(coordinator, dir.path()).await;
    let suffix = format!("-{}", default_worker.pid());
    assert_logged(&log, &["worker joined", &suffix]);
    // Nothing the refused names carried reached the log raw.
    assert!(
        log.iter()
            .all(|line| !line.starts_with("INFO fake") && !line.contains('\u{1b}')),
        "{}",
        log.join("\n")
    );
}
