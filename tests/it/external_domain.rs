//! External domains (docs/external-tasks.md) against a real `cursus coordinator` process, with a
//! protocol-level worker written here (the Python SDK's own tests, `tests/it/python_workers.rs`, run
//! the real Python worker): the coordinator gives the jobs only to a worker that declares the
//! file's domain — a `cursus worker` gets none, a worker at another version is refused naming both
//! versions — sends the declared name, the task file under a digest of that name and the parent
//! policies as the opaque bytes it was given, reuses them by prefix, and writes the results file;
//! a failed evaluation is logged with its traceback and retried on another worker, and the third
//! failure ends the run with it. `cursus run` and `tasks check` handle external files too.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use cursus_common::agent::codec::{decode_policy, encode_policy, Policy};
use cursus_common::node_result::NodeResult;
use cursus_proto::convert::{policy_digest, policy_ref, result_header};
use cursus_proto::v1;
use cursus_proto::v1::coordinator_client::CoordinatorClient;
use sha2::{Digest, Sha256};
use tonic::transport::Channel;
use tonic::Code;

use crate::support::raw::{authed, poll, registered, submit};
use crate::support::{
    self, as_strs, assert_contains_each, coordinator, coordinator_args, results, text, worker,
    Process, MINUTE,
};

const TASKS: &str = r#"# a test domain
format = "cursus-external-tasks"
version = 1
domain = "ext-demo"
domain-version = 3
sources = ["a", "b", "c"]
target-training = ["t"]
target-test = ["t"]

[settings]
anything = "passed unread"
"#;

fn write_tasks(dir: &Path) -> String {
    let path = dir.join("tasks.toml");
    std::fs::write(&path, TASKS).unwrap();
    path.to_str().unwrap().to_string()
}

fn start_coordinator(dir: &Path) -> (Process, u16) {
    let tasks = write_tasks(dir);
    let run = [
        "--domain",
        "external",
        "--tasks",
        &tasks,
        "--max-length",
        "2",
        "--budget",
        "unlimited",
    ];
    let extra = ["--worker-timeout", "60", "--no-worker-grace", "120"];
    coordinator(dir, &as_strs(&coordinator_args(dir, &run, &extra)))
}

/// The next job, or `None` once the run is finished (polls bounded by a minute).
async fn next_job(client: &mut CoordinatorClient<Channel>, id: &str) -> Option<v1::Assignment> {
    let deadline = Instant::now() + MINUTE;
    loop {
        let reply = poll(client, id, 500).await.unwrap();
        if reply.assignment.is_some() || reply.run_finished {
            return reply.assignment;
        }
        assert!(Instant::now() < deadline, "no job within a minute");
    }
}

/// The node's numbers in this test's domain: a function of the curriculum and the seed.
fn numbers_of(curriculum: &[String], seed: u64) -> NodeResult {
    let score = curriculum
        .iter()
        .map(|name| f64::from(name.as_bytes()[0] - b'a' + 1))
        .sum::<f64>()
        - curriculum.len() as f64 * 1.5
        + (seed % 7) as f64 / 100.0;
    NodeResult {
        score,
        score_stderr: None,
        policy_change: 0.25,
        source_steps: 10 * curriculum.len() as u64,
        source_episodes: curriculum.len() as u64,
        target_steps: 20,
        target_episodes: 2,
        capped_configurations: 0,
    }
}

/// The parent policy of `evaluation`: its inline bytes, or fetched by digest.
async fn parent_policy(
    client: &mut CoordinatorClient<Channel>,
    id: &str,
    evaluation: &v1::Evaluation,
) -> Vec<u8> {
    let reference = evaluation.parent_policy.clone().unwrap();
    let bytes = if evaluation.parent_policy_bytes.is_empty() {
        let mut stream = client
            .fetch_policy(authed(v1::FetchPolicyRequest {
                worker_id: id.to_string(),
                digest: reference.digest.clone(),
            }))
            .await
            .unwrap()
            .into_inner();
        let mut bytes = Vec::new();
        while let Some(chunk) = stream.message().await.unwrap() {
            bytes.extend_from_slice(&chunk.data);
        }
        bytes
    } else {
        evaluation.parent_policy_bytes.clone()
    };
    assert_eq!(policy_digest(&bytes), reference.digest);
    assert_eq!(reference.format, "cursus.opaque.v1");
    bytes
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_workers_declaring_the_domain_get_its_jobs_and_policies_are_reused_by_prefix() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator(dir.path());

    // Another version of the domain is refused, naming both.
    let status = registered(port, "old", &[("ext-demo", 2)])
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::FailedPrecondition, "{status:?}");
    assert!(
        status.message().contains("ext-demo version 2") && status.message().contains("version 3"),
        "{status:?}"
    );
    // A Rust worker serves the built-in domains only: registered, but no job.
    let rust_worker = worker(dir.path(), port, "rust-worker", &[]);
    coordinator.wait_for(
        &["serves none of this run's domains", "worker=rust-worker"],
        1,
        MINUTE,
    );

    let (mut client, id) = registered(port, "ext-worker", &[("ext-demo", 3)])
        .await
        .unwrap();
    let mut task_file_fetched = false;
    // The child policy this worker produced for each curriculum.
    let mut produced: BTreeMap<Vec<String>, Vec<u8>> = BTreeMap::new();
    let mut evaluated = Vec::new();
    while let Some(job) = next_job(&mut client, &id).await {
        let evaluation = job.evaluation.unwrap();
        assert_eq!(evaluation.domain, "ext-demo");
        let reference = evaluation.task_set.clone().unwrap();
        if !task_file_fetched {
            let content = client
                .fetch_task_set(authed(v1::FetchTaskSetRequest {
                    worker_id: id.clone(),
                    content_digest: reference.content_digest.clone(),
                }))
                .await
                .unwrap()
                .into_inner();
            assert_eq!(
                (content.domain.as_str(), content.content.as_str()),
                ("ext-demo", TASKS)
            );
            let mut hasher = Sha256::new();
            hasher.update(b"ext-demo\0");
            hasher.update(TASKS.as_bytes());
            let digest: String = hasher
                .finalize()
                .iter()
                .map(|byte| format!("{byte:02x}"))
                .collect();
            assert_eq!(reference.content_digest, digest);
            task_file_fetched = true;
        }
        let curriculum = evaluation.curriculum.clone();
        let parent = parent_policy(&mut client, &id, &evaluation).await;
        // The root starts from the empty opaque policy; a child from the policy its parent
        // produced, byte for byte.
        match curriculum.split_last() {
            None => assert_eq!(decode_policy(&parent).unwrap(), Policy::opaque(Vec::new())),
            Some((_, prefix)) => assert_eq!(&parent, &produced[prefix]),
        }
        let child = encode_policy(&Policy::opaque(curriculum.join("/").into_bytes()));
        let header = result_header(
            &numbers_of(&curriculum, evaluation.seed),
            &id,
            &job.job_id,
            policy_ref(&child),
        );
        let reply = submit(&mut client, header, child.clone()).await.unwrap();
        assert!(reply.accepted);
        produced.insert(curriculum.clone(), child);
        evaluated.push((curriculum, evaluation.seed));
    }
    let (_, log) = tokio::task::spawn_blocking(move || coordinator.wait_success(MINUTE))
        .await
        .unwrap();
    assert_eq!(
        log.iter()
            .filter(|line| line.contains("job assigned") && line.contains("worker=rust-worker"))
            .count(),
        0,
        "the Rust worker got a job of the external domain"
    );
    drop(rust_worker);

    let results = results(&dir.path().join("distributed.json"));
    assert_eq!(results["settings"]["domain"], "external");
    assert_eq!(
        results["settings"]["external_domain"],
        serde_json::json!({"name": "ext-demo", "version": 3})
    );
    let recorded = results["evaluations"].as_array().unwrap();
    assert_eq!(recorded.len(), evaluated.len());
    for (record, (curriculum, seed)) in recorded.iter().zip(&evaluated) {
        assert_eq!(record["curriculum"], serde_json::json!(curriculum));
        assert_eq!(record["score"], numbers_of(curriculum, *seed).score);
    }
    // L = 2 over 3 sources, unlimited budget: the root, 3 children, and some grandchildren.
    assert!(evaluated.len() >= 4, "{evaluated:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_evaluation_is_retried_on_another_worker_and_the_third_failure_ends_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = start_coordinator(dir.path());
    let (mut first, first_id) = registered(port, "first", &[("ext-demo", 3)]).await.unwrap();
    let (mut second, second_id) = registered(port, "second", &[("ext-demo", 3)])
        .await
        .unwrap();
    let traceback = "Traceback (most recent call last):\n  File \"domain.py\", line 9, in train\nValueError: the map `a` is unknown";
    let fail = |id: &str, job: &v1::Assignment| v1::ResultHeader {
        worker_id: id.to_string(),
        job_id: job.job_id.clone(),
        error: traceback.to_string(),
        ..Default::default()
    };

    let job = next_job(&mut first, &first_id).await.unwrap();
    assert!(
        submit(&mut first, fail(&first_id, &job), Vec::new())
            .await
            .unwrap()
            .accepted
    );
    coordinator.wait_for(
        &[
            "WARN",
            "evaluation failed on the worker",
            "attempts=1",
            "ValueError: the map `a` is unknown",
        ],
        1,
        MINUTE,
    );
    // The worker that failed it does not get it back while the other has not tried it.
    let reply = poll(&mut first, &first_id, 300).await.unwrap();
    assert!(reply.assignment.is_none(), "{reply:?}");
    let retry = next_job(&mut second, &second_id).await.unwrap();
    assert_eq!(retry.job_id, job.job_id);
    assert!(
        submit(&mut second, fail(&second_id, &retry), Vec::new())
            .await
            .unwrap()
            .accepted
    );
    let last = next_job(&mut first, &first_id).await.unwrap();
    assert_eq!(last.job_id, job.job_id);
    submit(&mut first, fail(&first_id, &last), Vec::new())
        .await
        .unwrap();

    let (status, _, log) = tokio::task::spawn_blocking(move || coordinator.wait_exit(MINUTE))
        .await
        .unwrap();
    assert!(!status.success(), "{log:?}");
    let failed: Vec<&String> = log
        .iter()
        .filter(|line| line.contains("ValueError: the map `a` is unknown"))
        .collect();
    assert!(
        failed
            .iter()
            .any(|line| line.contains("evaluation failed on every attempt")),
        "{log:#?}"
    );
    assert!(
        log.last()
            .is_some_and(|line| line.contains("ValueError: the map `a` is unknown")),
        "the run's error names the traceback: {log:#?}"
    );
}

#[test]
fn cursus_run_refuses_an_external_domain_and_tasks_check_reads_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = write_tasks(dir.path());
    let cursus = |args: &[&str]| support::cursus(dir.path(), args);
    for (args, expected) in [
        (
            vec!["run", "--domain", "external", "--tasks", &tasks],
            "`ext-demo` (version 3) is evaluated by the workers that declare it",
        ),
        (
            vec!["run", "--domain", "external"],
            "the external domain needs --tasks FILE",
        ),
    ] {
        let output = cursus(&args);
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(expected), "{stderr}");
    }

    let output = cursus(&["tasks", "check", &tasks]);
    let stdout = text(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert_contains_each(&stdout, &["source 2", "target training", "target test"]);
    let broken = dir.path().join("broken.toml");
    std::fs::write(
        &broken,
        TASKS.replace("sources = [\"a\"", "sources = [\"a a\""),
    )
    .unwrap();
    let output = cursus(&["tasks", "check", broken.to_str().unwrap()]);
    let stderr = text(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("broken.toml:6:12: sources: `a a` is not a name"),
        "{stderr}"
    );
}
