//! The cluster state's rules, driven directly (time under `tokio::time::pause()`).

use super::*;
use cursus_common::node_result::NodeResult;

fn spec(label: &str) -> JobSpec {
    JobSpec {
        kind: JobKind::Evaluate,
        node: Curriculum::root(),
        label: label.to_string(),
        seed: 7,
        parent_policy: Arc::new(vec![1, 2, 3]),
        parent_digest: "p".to_string(),
        settings: None,
    }
}

fn record(score: f64) -> NodeRecord {
    NodeRecord {
        result: NodeResult {
            score,
            ..NodeResult::default()
        },
        policy: Arc::new(vec![9]),
    }
}

#[tokio::test(start_paused = true)]
async fn a_silent_worker_loses_its_job_after_the_timeout() {
    let cluster = Cluster::new("c".into(), Duration::from_secs(3));
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let b = cluster.with(|state| state.register("b", Instant::now()));
    let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
    assert!(matches!(cluster.poll(&a, Duration::ZERO).await, Poll::Job(id, _) if id == job));
    tokio::time::advance(Duration::from_secs(2)).await;
    cluster.with(|state| state.touch(&b, Instant::now()));
    assert!(cluster
        .with(|state| state.expire(Instant::now()))
        .is_empty());
    tokio::time::advance(Duration::from_millis(1500)).await;
    cluster.with(|state| state.touch(&b, Instant::now()));
    let lost = cluster.with(|state| state.expire(Instant::now()));
    assert_eq!(lost.len(), 1);
    assert_eq!(
        (lost[0].name.as_str(), lost[0].requeued.clone()),
        ("a", vec!["x".to_string()])
    );
    assert!(matches!(cluster.poll(&b, Duration::ZERO).await, Poll::Job(id, _) if id == job));
    assert!(matches!(
        cluster.poll(&a, Duration::ZERO).await,
        Poll::UnknownWorker
    ));
    assert_eq!(cluster.with(|state| state.counts()).workers_alive, 1);
}

#[tokio::test(start_paused = true)]
async fn the_first_result_wins_and_duplicates_are_dropped() {
    let cluster = Cluster::new("c".into(), Duration::from_secs(3));
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let (job, receiver) = cluster.with(|state| state.submit(spec("x")));
    assert!(cluster.with(|state| state.policy("p")).is_some());
    let _ = cluster.poll(&a, Duration::ZERO).await;
    let first = cluster.with(|state| state.complete(&a, &job, Ok(record(1.0).into())));
    let second = cluster.with(|state| state.complete(&a, &job, Ok(record(2.0).into())));
    assert_eq!(
        (first, second),
        (Ok(Completion::Accepted), Ok(Completion::Dropped))
    );
    assert_eq!(receiver.await.unwrap().unwrap(), record(1.0).into());
    assert!(
        cluster.with(|state| state.policy("p")).is_none(),
        "released with its last job"
    );
    assert_eq!(cluster.with(|state| state.counts()).completed, 1);
}

#[tokio::test(start_paused = true)]
async fn only_a_holder_completes_a_job_and_a_late_duplicate_is_dropped() {
    let cluster = Cluster::new("c".into(), Duration::from_secs(30));
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let b = cluster.with(|state| state.register("b", Instant::now()));
    let intruder = cluster.with(|state| state.register("intruder", Instant::now()));
    let (job, receiver) = cluster.with(|state| state.submit(spec("x")));
    let _ = cluster.poll(&a, Duration::ZERO).await;
    let refused = cluster.with(|state| state.complete(&intruder, &job, Ok(record(1e9).into())));
    assert_eq!(refused, Err(CompleteError::NotHolder));
    let unknown = cluster.with(|state| state.complete(&intruder, "nope", Ok(record(1e9).into())));
    assert_eq!(unknown, Err(CompleteError::UnknownJob));
    let stranger = cluster.with(|state| state.complete("ghost", &job, Ok(record(1e9).into())));
    assert_eq!(stranger, Err(CompleteError::UnknownWorker));
    // `a` hands the job back, `b` completes it; `a`'s late result is a clean duplicate, and the
    // intruder is still refused for the completed job.
    assert!(cluster.with(|state| state.hand_back(&a, &job)).is_some());
    let _ = cluster.poll(&b, Duration::ZERO).await;
    let first = cluster.with(|state| state.complete(&b, &job, Ok(record(1.0).into())));
    let late = cluster.with(|state| state.complete(&a, &job, Ok(record(1.0).into())));
    assert_eq!(
        (first, late),
        (Ok(Completion::Accepted), Ok(Completion::Dropped))
    );
    let after = cluster.with(|state| state.complete(&intruder, &job, Ok(record(1e9).into())));
    assert_eq!(after, Err(CompleteError::NotHolder));
    assert_eq!(receiver.await.unwrap().unwrap(), record(1.0).into());
}

#[tokio::test(start_paused = true)]
async fn a_refused_job_goes_to_another_worker_and_three_strikes_drop_a_worker() {
    let cluster = Cluster::new("c".into(), Duration::from_secs(30));
    let bad = cluster.with(|state| state.register("bad", Instant::now()));
    let (first, _r1) = cluster.with(|state| state.submit(spec("first")));
    let (second, _r2) = cluster.with(|state| state.submit(spec("second")));
    assert!(matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == first));
    let refused = cluster.with(|state| state.refuse(&bad, &first));
    assert_eq!(
        refused,
        Refused {
            requeued: Some("first".into()),
            strikes: 1,
            dropped: None
        }
    );
    // Requeued at the front, but `bad` is given the other job first.
    assert!(matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == second));
    let good = cluster.with(|state| state.register("good", Instant::now()));
    assert!(matches!(cluster.poll(&good, Duration::ZERO).await, Poll::Job(id, _) if id == first));
    assert_eq!(cluster.with(|state| state.refuse(&bad, &first)).strikes, 2);
    // With nothing else queued, `bad` gets its refused job again.
    assert!(cluster
        .with(|state| state.hand_back(&good, &first))
        .is_some());
    assert!(matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == first));
    let third = cluster.with(|state| state.refuse(&bad, &first));
    assert_eq!(third.strikes, MAX_INVALID_RESULTS);
    // Dropped: its other job is requeued, and it is unknown from now on.
    assert_eq!(third.dropped, Some(vec!["second".to_string()]));
    assert!(matches!(
        cluster.poll(&bad, Duration::ZERO).await,
        Poll::UnknownWorker
    ));
    assert_eq!(
        cluster.with(|state| state.complete(&bad, &second, Ok(record(1.0).into()))),
        Err(CompleteError::UnknownWorker)
    );
    let counts = cluster.with(|state| state.counts());
    assert_eq!((counts.workers_alive, counts.queued), (1, 2));
}

#[test]
fn ids_are_random_and_requeues_keep_submission_order() {
    let mut state = ClusterState::new("c".into(), Duration::from_secs(30));
    let a = state.register("a", Instant::now());
    let ids: Vec<JobId> = (0..3)
        .map(|n| state.submit(spec(&n.to_string())).0)
        .collect();
    for id in &ids {
        assert!(
            id.len() == 32 && id.bytes().all(|b| b.is_ascii_hexdigit()),
            "{id}"
        );
    }
    let numbers: Vec<u128> = ids
        .iter()
        .map(|id| u128::from_str_radix(id, 16).unwrap())
        .collect();
    assert!(numbers.windows(2).all(|pair| pair[0].abs_diff(pair[1]) > 1));
    let other = ClusterState::new("c".into(), Duration::from_secs(30))
        .ids
        .next(b'j');
    assert!(!ids.contains(&other), "another cluster draws other ids");
    assert!(a.starts_with("c-w") && a.len() == 3 + 32, "{a}");
    for _ in 0..3 {
        let _ = state.poll(&a, Instant::now());
    }
    assert_eq!(state.leave(&a), vec!["0", "1", "2"]);
}

#[tokio::test(start_paused = true)]
async fn a_long_poll_wakes_on_new_work_and_times_out_without() {
    let cluster = Cluster::new("c".into(), Duration::from_secs(30));
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let started = Instant::now();
    assert!(matches!(
        cluster.poll(&a, Duration::from_secs(5)).await,
        Poll::Empty
    ));
    assert_eq!(started.elapsed(), Duration::from_secs(5));
    let poller = {
        let cluster = cluster.clone();
        let a = a.clone();
        tokio::spawn(async move { cluster.poll(&a, Duration::from_secs(5)).await })
    };
    tokio::time::sleep(Duration::from_secs(1)).await;
    cluster.with(|state| state.submit(spec("y")));
    assert!(matches!(poller.await.unwrap(), Poll::Job(..)));
    cluster.with(|state| state.finish());
    assert!(matches!(
        cluster.poll(&a, Duration::from_secs(5)).await,
        Poll::Finished
    ));
}

#[tokio::test(start_paused = true)]
async fn a_handed_back_job_goes_to_the_next_poll_and_only_its_holder_can_return_it() {
    let cluster = Cluster::new("c".into(), Duration::from_secs(30));
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let b = cluster.with(|state| state.register("b", Instant::now()));
    for label in ["first", "second"] {
        cluster.with(|state| state.submit(spec(label)));
    }
    let Poll::Job(job, _) = cluster.poll(&a, Duration::ZERO).await else {
        panic!("a job for a")
    };
    assert_eq!(cluster.with(|state| state.hand_back(&b, &job)), None);
    assert_eq!(
        cluster.with(|state| state.hand_back(&a, &job)),
        Some("first".to_string())
    );
    assert_eq!(cluster.with(|state| state.hand_back(&a, &job)), None);
    assert_eq!(cluster.with(|state| state.counts()).running, 0);
    match cluster.poll(&b, Duration::ZERO).await {
        Poll::Job(again, spec) => {
            assert_eq!((again, spec.label.as_str()), (job, "first"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_policy_is_sent_to_a_worker_once() {
    let mut state = ClusterState::new("c".into(), Duration::from_secs(30));
    let a = state.register("a", Instant::now());
    let b = state.register("b", Instant::now());
    // `a` produced the policy (it submitted the result whose child it is).
    state.note_held(&a, "child");
    assert!(!state.needs_policy(&a, "child"));
    assert!(state.needs_policy(&b, "child"));
    assert!(!state.needs_policy(&b, "child"));
    assert!(state.needs_policy("unknown", "child"));
}

#[tokio::test]
async fn a_leaving_worker_hands_back_its_jobs_in_order() {
    let cluster = Cluster::new("c".into(), Duration::from_secs(30));
    let a = cluster.with(|state| state.register("a", Instant::now()));
    for label in ["first", "second", "third"] {
        cluster.with(|state| state.submit(spec(label)));
    }
    let _ = cluster.poll(&a, Duration::ZERO).await;
    let _ = cluster.poll(&a, Duration::ZERO).await;
    assert_eq!(cluster.with(|state| state.counts()).running, 2);
    let returned = cluster.with(|state| state.leave(&a));
    assert_eq!(returned, vec!["first".to_string(), "second".to_string()]);
    let b = cluster.with(|state| state.register("b", Instant::now()));
    let order: Vec<String> = [(); 3]
        .iter()
        .map(
            |_| match cluster.with(|state| state.poll(&b, Instant::now())) {
                Poll::Job(_, spec) => spec.label.clone(),
                other => panic!("{other:?}"),
            },
        )
        .collect();
    assert_eq!(order, ["first", "second", "third"]);
}

#[test]
fn a_worker_that_does_not_serve_the_run_gets_no_jobs_and_does_not_count() {
    let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
    let other = state.register_as("other-domain", false, 4, Instant::now());
    let (_id, _reply) = state.submit(spec("root"));
    assert!(matches!(state.poll(&other, Instant::now()), Poll::Empty));
    assert_eq!(state.counts().workers_alive, 0);
    assert_eq!(state.counts().slots_alive, 0);
    let serving = state.register_as("serving", true, 3, Instant::now());
    state.register_as("claims-none", true, 0, Instant::now());
    assert!(matches!(
        state.poll(&serving, Instant::now()),
        Poll::Job(..)
    ));
    assert_eq!(state.counts().workers_alive, 2);
    assert_eq!(
        state.counts().slots_alive,
        3 + 1,
        "a worker counts at least one slot"
    );
}

#[test]
fn a_failed_job_is_retried_on_another_worker_and_its_last_failure_is_final() {
    let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
    let now = Instant::now();
    let first = state.register("first", now);
    let second = state.register("second", now);
    let (job, _reply) = state.submit(spec("root"));
    assert!(matches!(state.poll(&first, now), Poll::Job(..)));
    assert_eq!(
        state.fail(&first, &job, "boom"),
        Some(Attempted::Retried {
            label: "root".into(),
            attempts: 1
        })
    );
    // The worker that failed it does not get it back while another has not failed it.
    assert!(matches!(state.poll(&first, now), Poll::Empty));
    assert!(matches!(state.poll(&second, now), Poll::Job(id, _) if id == job));
    assert_eq!(
        state.fail(&second, &job, "boom"),
        Some(Attempted::Retried {
            label: "root".into(),
            attempts: 2
        })
    );
    // Both failed it: either may take the last attempt.
    assert!(matches!(state.poll(&first, now), Poll::Job(id, _) if id == job));
    assert_eq!(
        state.fail(&first, &job, "boom"),
        Some(Attempted::Final {
            label: "root".into()
        }),
        "the third failure is final"
    );
    assert_eq!(MAX_FAILED_ATTEMPTS, 3);
}

/// A cluster whose workers are lost after 30 s of silence and whose attempts are overdue
/// after 10 s.
fn with_deadline() -> Arc<Cluster> {
    Cluster::of(
        ClusterState::new("c".into(), Duration::from_secs(30))
            .with_evaluation_timeout(Duration::from_secs(10)),
    )
}

/// The causes of the failed attempts at `job` so far.
fn causes(cluster: &Cluster, job: &str) -> Vec<AttemptFailure> {
    cluster.with(|state| {
        state.jobs[job]
            .failures
            .iter()
            .map(|(_, attempt)| attempt.cause.clone())
            .collect()
    })
}

#[tokio::test(start_paused = true)]
async fn an_attempt_past_its_deadline_goes_to_another_worker_and_its_holder_is_told_to_abandon_it()
{
    let cluster = with_deadline();
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let b = cluster.with(|state| state.register("b", Instant::now()));
    let (job, receiver) = cluster.with(|state| state.submit(spec("x")));
    assert!(matches!(cluster.poll(&a, Duration::ZERO).await, Poll::Job(id, _) if id == job));
    tokio::time::advance(Duration::from_secs(9)).await;
    assert!(cluster
        .with(|state| state.overdue(Instant::now()))
        .is_empty());
    let running = [job.clone()];
    assert_eq!(
        cluster.with(|state| state.heartbeat(&a, &running, Instant::now())),
        Some(vec![]),
        "nothing to abandon within the deadline"
    );
    tokio::time::advance(Duration::from_secs(2)).await;
    let overdue = cluster.with(|state| state.overdue(Instant::now()));
    assert_eq!(
        overdue,
        [Overdue {
            job: job.clone(),
            worker: "a".into(),
            attempted: Attempted::Retried {
                label: "x".into(),
                attempts: 1
            },
        }]
    );
    assert_eq!(
        causes(&cluster, &job),
        [AttemptFailure::TimedOut(Duration::from_secs(10))]
    );
    // The holder is told in every heartbeat reply while it still reports the job running,
    // and no more once a reply told it and it stopped.
    for _ in 0..2 {
        let reply = cluster.with(|state| state.heartbeat(&a, &running, Instant::now()));
        assert_eq!(reply, Some(vec![job.clone()]));
    }
    assert_eq!(
        cluster.with(|state| state.heartbeat(&a, &[], Instant::now())),
        Some(vec![])
    );
    assert_eq!(
        cluster.with(|state| state.heartbeat("ghost", &[], Instant::now())),
        None
    );
    // It failed the attempt, so the other worker takes the job; then `a`'s late result is a
    // duplicate.
    assert!(matches!(
        cluster.poll(&a, Duration::ZERO).await,
        Poll::Empty
    ));
    assert!(matches!(cluster.poll(&b, Duration::ZERO).await, Poll::Job(id, _) if id == job));
    let done = cluster.with(|state| state.complete(&b, &job, Ok(record(1.0).into())));
    let late = cluster.with(|state| state.complete(&a, &job, Ok(record(1.0).into())));
    assert_eq!(
        (done, late),
        (Ok(Completion::Accepted), Ok(Completion::Dropped))
    );
    assert_eq!(receiver.await.unwrap().unwrap(), record(1.0).into());
}

#[tokio::test(start_paused = true)]
async fn a_job_told_to_be_abandoned_before_it_ran_is_repeated_until_the_worker_reports_it() {
    let cluster = with_deadline();
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
    let _ = cluster.poll(&a, Duration::ZERO).await;
    tokio::time::advance(Duration::from_secs(11)).await;
    assert_eq!(cluster.with(|state| state.overdue(Instant::now())).len(), 1);
    // A reply is lost: the job stays listed until a reply has listed it.
    let first = cluster.with(|state| state.heartbeat(&a, &[], Instant::now()));
    assert_eq!(first, Some(vec![job.clone()]));
    let second = cluster.with(|state| state.heartbeat(&a, &[], Instant::now()));
    assert_eq!(second, Some(vec![]));
}

#[tokio::test(start_paused = true)]
async fn a_worker_lost_or_dropped_while_holding_a_job_counts_a_failed_attempt_and_a_leave_does_not()
{
    let cluster = with_deadline();
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
    let _ = cluster.poll(&a, Duration::ZERO).await;
    // `a` leaves: not an attempt.
    assert_eq!(cluster.with(|state| state.leave(&a)), ["x"]);
    assert!(causes(&cluster, &job).is_empty());
    // What the metrics endpoint counts: (failed attempts, workers lost or dropped).
    let failures = || {
        cluster.with(|state| {
            let counts = state.counts();
            (counts.failed_attempts, counts.workers_lost)
        })
    };
    assert_eq!(failures(), (0, 0), "a leave is neither");
    // `b` hands it back: not an attempt either.
    let b = cluster.with(|state| state.register("b", Instant::now()));
    let _ = cluster.poll(&b, Duration::ZERO).await;
    assert!(cluster.with(|state| state.hand_back(&b, &job)).is_some());
    assert!(causes(&cluster, &job).is_empty());
    // `b` takes it again and goes silent: lost, one failed attempt.
    let _ = cluster.poll(&b, Duration::ZERO).await;
    tokio::time::advance(Duration::from_secs(31)).await;
    let lost = cluster.with(|state| state.expire(Instant::now()));
    assert_eq!(
        lost,
        [LostWorker {
            id: b.clone(),
            name: "b".into(),
            requeued: vec!["x".into()],
            failed: vec![],
        }]
    );
    assert_eq!(causes(&cluster, &job), [AttemptFailure::WorkerLost]);
    assert_eq!(failures(), (1, 1));
    // `bad` holds it and is dropped for three invalid results on another job: a second one.
    let bad = cluster.with(|state| state.register("bad", Instant::now()));
    assert!(matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == job));
    let (other, _other_receiver) = cluster.with(|state| state.submit(spec("y")));
    for strike in 1..=MAX_INVALID_RESULTS {
        assert!(
            matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == other)
        );
        let refused = cluster.with(|state| state.refuse(&bad, &other));
        assert_eq!(refused.strikes, strike);
    }
    assert!(
        causes(&cluster, &other).is_empty(),
        "a refused result is not an attempt"
    );
    assert_eq!(
        causes(&cluster, &job),
        [AttemptFailure::WorkerLost, AttemptFailure::WorkerDropped]
    );
    assert_eq!(cluster.with(|state| state.counts().queued), 2);
    // The three refused results counted no attempt; dropping `bad` counted one (its job `x`).
    assert_eq!(failures(), (2, 2));
}

#[tokio::test(start_paused = true)]
async fn the_third_failed_attempt_ends_the_node_with_every_cause() {
    let cluster = with_deadline();
    let (job, receiver) = cluster.with(|state| state.submit(spec("[a,b]")));
    // w1 dies holding it.
    let w1 = cluster.with(|state| state.register("w1", Instant::now()));
    let _ = cluster.poll(&w1, Duration::ZERO).await;
    let w2 = cluster.with(|state| state.register("w2", Instant::now()));
    let w3 = cluster.with(|state| state.register("w3", Instant::now()));
    tokio::time::advance(Duration::from_secs(20)).await;
    cluster.with(|state| {
        state.touch(&w2, Instant::now());
        state.touch(&w3, Instant::now());
    });
    tokio::time::advance(Duration::from_secs(11)).await;
    let lost = cluster.with(|state| state.expire(Instant::now()));
    assert_eq!((lost.len(), lost[0].requeued.len()), (1, 1));
    // w2 hangs with it past the deadline.
    assert!(matches!(cluster.poll(&w2, Duration::ZERO).await, Poll::Job(id, _) if id == job));
    tokio::time::advance(Duration::from_secs(11)).await;
    let overdue = cluster.with(|state| state.overdue(Instant::now()));
    assert_eq!(
        overdue[0].attempted,
        Attempted::Retried {
            label: "[a,b]".into(),
            attempts: 2
        }
    );
    // w3 reports an exception: the third failure is final.
    assert!(matches!(cluster.poll(&w3, Duration::ZERO).await, Poll::Job(id, _) if id == job));
    let traceback =
        "Traceback (most recent call last):\n  File \"d.py\", line 3, in train\nValueError: boom\n";
    let attempted = cluster.with(|state| state.fail(&w3, &job, traceback));
    assert_eq!(
        attempted,
        Some(Attempted::Final {
            label: "[a,b]".into()
        })
    );
    let error = receiver.await.unwrap().unwrap_err();
    assert_eq!(
        error.to_string(),
        "node [a,b] failed 3 times: worker w1 was lost holding it (silent for the worker \
         timeout); timed out after 10 s on w2 (--evaluation-timeout); evaluation failed on w3 \
         (ValueError: boom)\nthe last error, from w3:\nTraceback (most recent call last):\n  \
         File \"d.py\", line 3, in train\nValueError: boom"
    );
    assert_eq!(cluster.with(|state| state.fail(&w3, &job, "again")), None);
    let counts = cluster.with(|state| state.counts());
    assert_eq!((counts.queued, counts.running), (0, 0));
}

#[tokio::test(start_paused = true)]
async fn a_node_that_kills_every_worker_that_takes_it_ends_after_three_deaths() {
    // A poison pill under a restart loop: the same pod registers again after each death.
    let cluster = with_deadline();
    let (job, receiver) = cluster.with(|state| state.submit(spec("[poison]")));
    let mut ended = Vec::new();
    for death in 1..=MAX_FAILED_ATTEMPTS {
        let pod = cluster.with(|state| state.register("pod", Instant::now()));
        assert!(
            matches!(cluster.poll(&pod, Duration::ZERO).await, Poll::Job(id, _) if id == job),
            "death {death}"
        );
        tokio::time::advance(Duration::from_secs(31)).await;
        let lost = cluster.with(|state| state.expire(Instant::now()));
        ended = lost[0].failed.clone();
    }
    assert_eq!(ended, ["[poison]"]);
    let lost = "worker pod was lost holding it (silent for the worker timeout)";
    assert_eq!(
        receiver.await.unwrap().unwrap_err().to_string(),
        format!("node [poison] failed 3 times: {lost}; {lost}; {lost}")
    );
}

#[tokio::test(start_paused = true)]
async fn a_failure_reported_by_a_former_holder_is_not_another_attempt() {
    let cluster = with_deadline();
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let b = cluster.with(|state| state.register("b", Instant::now()));
    let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
    let _ = cluster.poll(&a, Duration::ZERO).await;
    tokio::time::advance(Duration::from_secs(11)).await;
    cluster.with(|state| state.overdue(Instant::now()));
    let _ = cluster.poll(&b, Duration::ZERO).await;
    assert_eq!(
        cluster.with(|state| state.fail(&a, &job, "late")),
        Some(Attempted::Superseded { label: "x".into() })
    );
    assert_eq!(causes(&cluster, &job).len(), 1, "only the timeout counted");
    assert_eq!(cluster.with(|state| state.counts().running), 1);
}

#[test]
fn a_lone_worker_retries_the_job_it_failed() {
    let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
    let now = Instant::now();
    let only = state.register("only", now);
    let (job, _reply) = state.submit(spec("root"));
    let (other_job, _other_reply) = state.submit(spec("other"));
    assert!(matches!(state.poll(&only, now), Poll::Job(id, _) if id == job));
    assert!(state.fail(&only, &job, "boom").is_some());
    // Another worker joins: it takes the failed job; the lone worker the other one.
    let late = state.register("late", now);
    assert!(matches!(state.poll(&only, now), Poll::Job(id, _) if id == other_job));
    assert!(matches!(state.poll(&late, now), Poll::Job(id, _) if id == job));
    assert!(state.fail(&late, &job, "boom").is_some());
    assert!(matches!(state.poll(&only, now), Poll::Job(id, _) if id == job));
}

/// `worker`'s poll for a job to hold ahead of its slots, as a `SubmitResult` or `PollWork` with
/// the ahead metadata makes it (design.md §10).
fn poll_ahead(cluster: &Cluster, worker: &str) -> Poll {
    cluster.with(|state| state.poll_for(worker, Instant::now(), true))
}

#[tokio::test(start_paused = true)]
async fn a_job_held_ahead_is_no_attempt_until_a_slot_frees_and_a_lost_holder_loses_nothing() {
    let cluster = with_deadline();
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let (x, _x) = cluster.with(|state| state.submit(spec("x")));
    let (y, _y) = cluster.with(|state| state.submit(spec("y")));
    let (z, _z) = cluster.with(|state| state.submit(spec("z")));
    // With its one slot free, an ahead request is an ordinary poll: x runs.
    assert!(matches!(poll_ahead(&cluster, &a), Poll::Job(id, _) if id == x));
    assert_eq!(
        cluster.with(|state| state.held_ahead(&a).map(str::to_string)),
        None
    );
    // Its slot busy, `a` takes y ahead of it, and no second job ahead.
    assert!(matches!(poll_ahead(&cluster, &a), Poll::Job(id, _) if id == y));
    assert_eq!(
        cluster.with(|state| state.held_ahead(&a).map(str::to_string)),
        Some(y.clone())
    );
    assert!(matches!(poll_ahead(&cluster, &a), Poll::Empty));
    // Held ahead, y's deadline clock is not an attempt's: x is overdue after 10 s and y, taken
    // 0 s later, would be too; but x's result comes at 8 s, y runs from then.
    tokio::time::advance(Duration::from_secs(8)).await;
    cluster
        .with(|state| {
            state.slot_freed(&a, &x, Instant::now());
            state.complete(&a, &x, Ok(record(1.0).into()))
        })
        .unwrap();
    assert_eq!(
        cluster.with(|state| state.held_ahead(&a).map(str::to_string)),
        None
    );
    tokio::time::advance(Duration::from_secs(9)).await;
    assert!(
        cluster
            .with(|state| state.overdue(Instant::now()))
            .is_empty(),
        "y has run 9 s"
    );
    // y runs now and z is held ahead of it; then `a` goes silent and is lost: y is a failed
    // attempt, z only goes back to the queue (design.md §10), in submission order.
    assert!(matches!(poll_ahead(&cluster, &a), Poll::Job(id, _) if id == z));
    tokio::time::advance(Duration::from_secs(31)).await;
    let lost = cluster.with(|state| state.expire(Instant::now()));
    assert_eq!(lost.len(), 1);
    assert_eq!(lost[0].requeued, ["y", "z"]);
    assert_eq!(causes(&cluster, &y), [AttemptFailure::WorkerLost]);
    assert!(causes(&cluster, &z).is_empty(), "z never started");
    assert_eq!(cluster.with(|state| state.counts().failed_attempts), 1);
    // Nothing is lost: another worker takes both, in order.
    let b = cluster.with(|state| state.register("b", Instant::now()));
    assert!(matches!(cluster.poll(&b, Duration::ZERO).await, Poll::Job(id, _) if id == y));
    assert!(matches!(poll_ahead(&cluster, &b), Poll::Job(id, _) if id == z));
}

#[test]
fn no_job_is_held_ahead_while_another_worker_has_a_free_slot_for_it() {
    let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
    let now = Instant::now();
    let a = state.register("a", now);
    let b = state.register_as("b", true, 2, now);
    let (x, _x) = state.submit(spec("x"));
    let (y, _y) = state.submit(spec("y"));
    assert!(matches!(state.poll(&a, now), Poll::Job(id, _) if id == x));
    // One job queued, and `b` has two free slots: it would start there sooner.
    assert!(matches!(state.poll_for(&a, now, true), Poll::Empty));
    assert!(matches!(state.poll(&b, now), Poll::Job(id, _) if id == y));
    // `b` has one free slot left; three queued jobs outnumber it: `a` takes the first ahead.
    let (z, _z) = state.submit(spec("z"));
    let _more: Vec<_> = (0..2).map(|_| state.submit(spec("more"))).collect();
    assert!(matches!(state.poll_for(&a, now, true), Poll::Job(id, _) if id == z));
    assert_eq!(state.held_ahead(&a), Some(z.as_str()));
    // A hand-back of the job held ahead puts it back at the front; a worker that leaves returns
    // the job it held ahead with the others.
    assert_eq!(state.hand_back(&a, &z), Some("z".to_string()));
    assert_eq!(state.held_ahead(&a), None);
    assert!(matches!(state.poll_for(&a, now, true), Poll::Job(id, _) if id == z));
    assert_eq!(state.leave(&a), ["x", "z"]);
}

#[test]
fn no_job_is_held_ahead_that_a_busy_worker_may_free_a_slot_for_first() {
    let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
    let now = Instant::now();
    let a = state.register("a", now);
    let b = state.register("b", now);
    let jobs = ["w", "x", "y"].map(|name| state.submit(spec(name)));
    assert!(matches!(state.poll(&a, now), Poll::Job(id, _) if id == jobs[0].0));
    assert!(matches!(state.poll(&b, now), Poll::Job(id, _) if id == jobs[1].0));
    // Both busy, one job queued: `b`'s slot may free before `a`'s, so `a` does not hold it ahead
    // (at the end of a batch it would wait behind `a`'s running job while `b` idled).
    assert!(matches!(state.poll_for(&a, now, true), Poll::Empty));
    // Two queued jobs outnumber `b`'s one slot: `a` holds the first ahead.
    let (z, _z) = state.submit(spec("z"));
    assert!(matches!(state.poll_for(&a, now, true), Poll::Job(id, _) if id == jobs[2].0));
    // Now `b` asks ahead: one job queued against `a`'s one slot, refused.
    assert!(matches!(state.poll_for(&b, now, true), Poll::Empty));
    assert_eq!(state.held_ahead(&b), None);
    assert!(matches!(state.poll(&b, now), Poll::Job(id, _) if id == z));
}

#[tokio::test(start_paused = true)]
async fn a_job_held_ahead_past_the_deadline_is_taken_back_uncounted_and_abandoned() {
    let cluster = with_deadline();
    let a = cluster.with(|state| state.register("a", Instant::now()));
    let (x, _x) = cluster.with(|state| state.submit(spec("x")));
    let (y, _y) = cluster.with(|state| state.submit(spec("y")));
    assert!(matches!(cluster.poll(&a, Duration::ZERO).await, Poll::Job(id, _) if id == x));
    assert!(matches!(poll_ahead(&cluster, &a), Poll::Job(id, _) if id == y));
    tokio::time::advance(Duration::from_secs(11)).await;
    // Both past 10 s: x's attempt failed, y never started (its slot stayed busy).
    let overdue = cluster.with(|state| state.overdue(Instant::now()));
    assert_eq!(
        overdue
            .iter()
            .map(|late| late.attempted.clone())
            .collect::<Vec<_>>(),
        [
            Attempted::Retried {
                label: "x".into(),
                attempts: 1
            },
            Attempted::NotStarted { label: "y".into() },
        ]
    );
    assert!(causes(&cluster, &y).is_empty());
    // The holder is told to abandon both (ids in order, as every reply lists them).
    let mut both = vec![x.clone(), y.clone()];
    both.sort();
    assert_eq!(
        cluster.with(|state| state.heartbeat(&a, &both, Instant::now())),
        Some(both.clone())
    );
}
