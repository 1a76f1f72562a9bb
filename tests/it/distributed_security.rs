//! Security and bad input against a real coordinator process, with raw gRPC clients: calls without
//! the right token are refused (and a worker with a wrong token exits with a clear error), a worker
//! of another protocol version, or serving the run's domain at another version, is refused with
//! both versions named, one serving other domains only gets no job, malformed and oversized
//! messages are rejected while the server keeps serving, and the gRPC health service answers.

use std::time::Duration;

use bytes::{Buf, BufMut};
use cursus_proto::v1::coordinator_client::CoordinatorClient;
use cursus_proto::v1::{self, result_chunk::Part};
use cursus_proto::PROTOCOL_VERSION;
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic::transport::Channel;
use tonic::{Code, Request, Status};

use crate::support::raw::served;
use crate::support::{self, assert_logged, coordinator, worker, TOKEN};

/// Sends and receives raw bytes: lets a test put any bytes on the wire.
#[derive(Default)]
struct RawCodec;
struct RawEncoder;
struct RawDecoder;

impl Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawEncoder;
    type Decoder = RawDecoder;
    fn encoder(&mut self) -> RawEncoder {
        RawEncoder
    }
    fn decoder(&mut self) -> RawDecoder {
        RawDecoder
    }
}

impl Encoder for RawEncoder {
    type Item = Vec<u8>;
    type Error = Status;
    fn encode(&mut self, item: Vec<u8>, dst: &mut EncodeBuf<'_>) -> Result<(), Status> {
        dst.put_slice(&item);
        Ok(())
    }
}

impl Decoder for RawDecoder {
    type Item = Vec<u8>;
    type Error = Status;
    fn decode(&mut self, src: &mut DecodeBuf<'_>) -> Result<Option<Vec<u8>>, Status> {
        let length = src.remaining();
        Ok(Some(src.copy_to_bytes(length).to_vec()))
    }
}

fn with_token<T>(message: T, token: Option<&str>) -> Request<T> {
    let mut request = Request::new(message);
    if let Some(token) = token {
        request
            .metadata_mut()
            .insert("authorization", format!("Bearer {token}").parse().unwrap());
    }
    request
}

fn register(version: u32, name: &str) -> v1::RegisterRequest {
    v1::RegisterRequest {
        protocol_version: version,
        worker_name: name.to_string(),
        slots: 1,
        domains: Vec::new(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_coordinator_refuses_bad_calls_and_keeps_serving() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let (coordinator, port) = coordinator(
        dir.path(),
        &[
            "--budget",
            "1M",
            "--cache-dir",
            cache.to_str().unwrap(),
            "--worker-timeout",
            "60",
            "--no-worker-grace",
            "120",
            "--max-message-bytes",
            "2097152",
        ],
    );
    let channel = Channel::from_shared(format!("http://127.0.0.1:{port}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut client = CoordinatorClient::new(channel.clone()).max_encoding_message_size(64 << 20);

    // Tokens.
    for token in [None, Some("wrong"), Some("test-token-7f3")] {
        let status = client
            .register(with_token(register(PROTOCOL_VERSION, "intruder"), token))
            .await
            .unwrap_err();
        assert_eq!(
            status.code(),
            Code::Unauthenticated,
            "{token:?}: {status:?}"
        );
    }
    let reply = client
        .register(with_token(register(PROTOCOL_VERSION, "good"), Some(TOKEN)))
        .await
        .unwrap();
    assert!(!reply.get_ref().worker_id.is_empty());
    let good_id = reply.get_ref().worker_id.clone();

    // Protocol version: a newer one, and version 1, which had no test jobs (design.md §10).
    for (version, name) in [(PROTOCOL_VERSION + 1, "future"), (1, "old")] {
        let status = client
            .register(with_token(register(version, name), Some(TOKEN)))
            .await
            .unwrap_err();
        assert_eq!(status.code(), Code::FailedPrecondition);
        assert!(
            status.message().contains(&format!("cursus.v{version}"))
                && status
                    .message()
                    .contains(&format!("cursus.v{PROTOCOL_VERSION}")),
            "{}",
            status.message()
        );
    }

    // Served domains. The run is Block Dude: a worker serving it at another version is refused
    // with both versions named; one serving only other domains joins but gets no job; a worker
    // that lists nothing (today's message shape, as above) gets one.
    let serving = |name: &str, domains: &[(&str, u32)]| v1::RegisterRequest {
        domains: served(domains),
        ..register(PROTOCOL_VERSION, name)
    };
    let status = client
        .register(with_token(
            serving("old-dynamics", &[("blockdude", 7)]),
            Some(TOKEN),
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition);
    assert!(
        status.message().contains("blockdude version 7")
            && status.message().contains("blockdude version 1"),
        "{}",
        status.message()
    );
    let elsewhere = client
        .register(with_token(
            serving("frozenlake-only", &[("frozenlake", 1)]),
            Some(TOKEN),
        ))
        .await
        .unwrap()
        .into_inner()
        .worker_id;
    let poll = |worker_id: String, wait_ms: u32| v1::PollWorkRequest { worker_id, wait_ms };
    let idle = client
        .poll_work(with_token(poll(elsewhere, 300), Some(TOKEN)))
        .await
        .unwrap()
        .into_inner();
    assert!(
        idle.assignment.is_none(),
        "a job for a worker that does not serve the run's domain"
    );
    let busy = client
        .poll_work(with_token(poll(good_id.clone(), 10_000), Some(TOKEN)))
        .await
        .unwrap()
        .into_inner();
    assert!(
        busy.assignment.is_some(),
        "no job for today's worker message"
    );

    // Malformed bytes: a length-delimited field claiming far more bytes than there are.
    let mut raw = tonic::client::Grpc::new(channel.clone());
    raw.ready().await.unwrap();
    let path =
        tonic::codegen::http::uri::PathAndQuery::from_static("/cursus.v1.Coordinator/Register");
    let status = raw
        .unary(
            with_token(vec![0x12, 0xff, 0xff, 0xff, 0x0f, b'x'], Some(TOKEN)),
            path,
            RawCodec,
        )
        .await
        .unwrap_err();
    assert_ne!(status.code(), Code::Ok);
    assert!(
        status.message().to_lowercase().contains("decode"),
        "{status:?}"
    );

    // Oversized: a 3 MiB message against a 2 MiB limit.
    let status = client
        .register(with_token(
            register(PROTOCOL_VERSION, &"n".repeat(3 << 20)),
            Some(TOKEN),
        ))
        .await
        .unwrap_err();
    assert!(
        matches!(status.code(), Code::OutOfRange | Code::ResourceExhausted),
        "{status:?}"
    );

    // A result declaring a policy beyond the limit, and one whose bytes do not match.
    let worker_id = reply.get_ref().worker_id.clone();
    let header = |size: u64| v1::ResultChunk {
        part: Some(Part::Header(v1::ResultHeader {
            worker_id: worker_id.clone(),
            job_id: "nope".into(),
            child_policy: Some(v1::PolicyRef {
                digest: "00".into(),
                format: "x".into(),
                size_bytes: size,
            }),
            ..Default::default()
        })),
    };
    let status = client
        .submit_result(with_token(
            tokio_stream::iter(vec![header(1 << 40)]),
            Some(TOKEN),
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::ResourceExhausted, "{status:?}");
    let chunks = vec![
        header(3),
        v1::ResultChunk {
            part: Some(Part::PolicyData(vec![1, 2, 3])),
        },
    ];
    let status = client
        .submit_result(with_token(tokio_stream::iter(chunks), Some(TOKEN)))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::DataLoss, "{status:?}");
    let status = client
        .submit_result(with_token(
            tokio_stream::iter(Vec::<v1::ResultChunk>::new()),
            Some(TOKEN),
        ))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");

    // Still serving: a valid call works and health says SERVING, overall and for the service.
    let reply = client
        .register(with_token(register(PROTOCOL_VERSION, "after"), Some(TOKEN)))
        .await
        .unwrap();
    assert!(!reply.get_ref().worker_id.is_empty());
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel.clone());
    for service in ["", "cursus.v1.Coordinator"] {
        let status = health
            .check(tonic_health::pb::HealthCheckRequest {
                service: service.into(),
            })
            .await
            .unwrap()
            .into_inner()
            .status;
        assert_eq!(
            status,
            tonic_health::pb::health_check_response::ServingStatus::Serving as i32,
            "{service:?}"
        );
    }

    // A worker process with the wrong token gives up with a clear message.
    let intruder = worker(dir.path(), port, "intruder", &["--token", "wrong"]);
    let (status, _, log) =
        tokio::task::spawn_blocking(move || intruder.wait_exit(Duration::from_secs(10)))
            .await
            .unwrap();
    assert!(!status.success());
    assert_logged(&log, &["refused", "token"]);
    assert_eq!(coordinator.count(&["worker joined", "worker=intruder"]), 0);
    drop(coordinator);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn declared_domains_are_bounded_named_by_the_rule_and_listed_once() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = support::idle_coordinator(dir.path(), &[]);
    let huge = "d".repeat(1 << 20);
    let many: Vec<String> = (0..65).map(|i| format!("domain{i}")).collect();
    let many: Vec<(&str, u32)> = many.iter().map(|name| (name.as_str(), 1)).collect();
    for (name, domains, expected) in [
        (
            "huge-name",
            vec![("blockdude", 1), (huge.as_str(), 1)],
            "entry 2: a name of 1048576 characters is too long",
        ),
        (
            "twice",
            vec![("blockdude", 1), ("blockdude", 2)],
            "entry 2: `blockdude` is listed twice",
        ),
        (
            "forged",
            vec![("frozen\nlake", 1)],
            "entry 1: `frozen\\nlake` is not a name",
        ),
        ("too-many", many, "65 domains listed, at most 64"),
    ] {
        let status = support::raw::registered(port, name, &domains)
            .await
            .unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{name}: {status:?}");
        assert!(
            status.message().contains("domains") && status.message().contains(expected),
            "{name}: {}",
            status.message()
        );
    }
    // Refused, logged once each in a line of bounded length, and the coordinator still serves.
    // The log is read on its own thread: wait for the last refusal's line before counting.
    coordinator.wait_for(
        &["worker refused: invalid domains"],
        4,
        Duration::from_secs(10),
    );
    let log = coordinator.lines();
    let refusals: Vec<&String> = log
        .iter()
        .filter(|line| line.contains("worker refused: invalid domains"))
        .collect();
    assert_eq!(refusals.len(), 4, "{refusals:?}");
    assert!(
        refusals.iter().all(|line| line.len() < 1024),
        "{refusals:?}"
    );
    assert_eq!(coordinator.count(&["worker joined"]), 0);
    support::raw::registered(port, "good", &[("blockdude", 1)])
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_of_another_domain_learns_the_runs_and_the_failure_names_both() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = coordinator(
        dir.path(),
        &[
            "--budget",
            "100k",
            "--no-worker-grace",
            "2",
            "--worker-timeout",
            "60",
        ],
    );
    let mut client = support::raw::client(port).await;
    let reply = client
        .register(support::raw::authed(v1::RegisterRequest {
            protocol_version: cursus_proto::PROTOCOL_VERSION,
            worker_name: "misspelt".into(),
            slots: 1,
            domains: served(&[("block-dude", 1), ("frozenlake", 2)]),
        }))
        .await
        .unwrap()
        .into_inner();
    // The reply names the run's domain, so the worker can tell it gets no jobs.
    assert_eq!(
        reply.run_domain,
        Some(v1::ServedDomain {
            name: "blockdude".into(),
            version: 1
        })
    );
    let (status, _, log) =
        tokio::task::spawn_blocking(move || coordinator.wait_exit(Duration::from_secs(60)))
            .await
            .unwrap();
    assert!(!status.success());
    let error = log
        .iter()
        .find(|line| line.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error line: {}", log.join("\n")));
    assert!(
        error.contains("serves this run's domain blockdude version 1")
            && error.contains("start workers with `cursus worker --coordinator ADDRESS`")
            && error.contains(
                "the registered workers serve other domains: misspelt (block-dude, frozenlake)"
            ),
        "{error}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_workers_traceback_ends_the_run_on_lines_of_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = support::idle_coordinator(dir.path(), &[]);
    let (mut client, worker_id) = support::raw::registered(port, "failing", &[("blockdude", 1)])
        .await
        .unwrap();
    let traceback = "Traceback (most recent call last):\n  File \"lake.py\", line 9, in score\n    raise KeyError(\"no such lake\")\nKeyError: 'no such lake'";
    // Every attempt comes back to the only worker; the third failure ends the run.
    for _ in 0..3 {
        let job = support::raw::poll(&mut client, &worker_id, 10_000)
            .await
            .unwrap()
            .assignment
            .expect("a job");
        let header = v1::ResultHeader {
            worker_id: worker_id.clone(),
            job_id: job.job_id,
            error: traceback.into(),
            ..Default::default()
        };
        support::raw::submit(&mut client, header, Vec::new())
            .await
            .unwrap();
    }
    let (status, _, log) =
        tokio::task::spawn_blocking(move || coordinator.wait_exit(Duration::from_secs(60)))
            .await
            .unwrap();
    assert!(!status.success());
    // The log line keeps the traceback on one line, escaped.
    assert_logged(
        &log,
        &[
            "evaluation failed on every attempt",
            "Traceback (most recent call last):\\n  File \\\"lake.py\\\"",
        ],
    );
    // The final message gives it back its lines, after the line naming the node and the cause of
    // each attempt (design.md §6.1), and no other line does (a log line keeps it escaped).
    let start = log
        .iter()
        .position(|line| {
            line.starts_with("error: node [] failed 3 times: ")
                && line.contains("evaluation failed on failing (KeyError: 'no such lake')")
        })
        .unwrap_or_else(|| panic!("no error line: {}", log.join("\n")));
    assert_eq!(log[start + 1], "the last error, from failing:");
    assert_eq!(
        log[start + 2..start + 6],
        traceback.lines().collect::<Vec<_>>(),
        "{}",
        log.join("\n")
    );
    let unescaped = log
        .iter()
        .filter(|line| line.as_str() == "Traceback (most recent call last):")
        .count();
    assert_eq!(unescaped, 1, "{}", log.join("\n"));
}
