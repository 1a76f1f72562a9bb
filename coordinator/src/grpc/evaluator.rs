//! [`GrpcEvaluator`]: the [`Evaluator`] whose jobs run on remote workers. It queues each job in
//! the [`Cluster`], waits for the outcomes in job order, and meanwhile, at every check interval,
//! declares silent workers dead and takes from their holders the jobs past the evaluation
//! deadline (each a failed attempt: the job is queued again, or at the third the run fails naming
//! the node and each cause, design.md §6.1). It gives up with [`EvaluatorError::NoWorkers`] when
//! no worker has been alive for the grace period, and with [`EvaluatorError::Stalled`] when no
//! job has completed for the stall timeout while jobs were waiting. The driver keeps one
//! evaluation per node in flight; they share one record of when the last worker was lost and of
//! when a job last completed, so the grace period, the stall bound and their log lines are the
//! run's, not each evaluation's.

use std::sync::Arc;
use std::time::Duration;

use cursus_common::task_set::TaskSet;
use cursus_proto::convert::policy_digest;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{error, info, warn};

use super::cluster::{Attempted, Cluster, JobKind, JobOutput, JobSpec, MAX_FAILED_ATTEMPTS};
use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError, TestJob};
use cursus_common::curriculum::Curriculum;
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::NodeRecord;

/// How the evaluator waits.
#[derive(Debug, Clone, Copy)]
pub struct WaitPolicy {
    /// How long the run waits with no live worker before failing.
    pub no_worker_grace: Duration,
    /// How long the run waits with jobs waiting and none completing before failing.
    pub stall_timeout: Duration,
    /// How often it checks for dead workers, jobs past their deadline and a stall.
    pub check_interval: Duration,
}

/// The last progress the stall bound saw: the count of completed jobs and since when it stands.
#[derive(Debug, Clone, Copy)]
struct LastProgress {
    completed: u64,
    since: Instant,
}

/// Evaluates nodes on the workers of a [`Cluster`].
pub struct GrpcEvaluator {
    cluster: Arc<Cluster>,
    task_set: Arc<TaskSet>,
    run_id: String,
    wait: WaitPolicy,
    shutdown: CancellationToken,
    /// Since when no worker has been alive, if none is.
    alone_since: std::sync::Mutex<Option<Instant>>,
    /// When a job last completed (or jobs started waiting after none were).
    progress: std::sync::Mutex<LastProgress>,
}

impl GrpcEvaluator {
    /// An evaluator over `cluster`; `shutdown` aborts a pending evaluation.
    pub fn new(
        cluster: Arc<Cluster>,
        task_set: Arc<TaskSet>,
        run_id: String,
        wait: WaitPolicy,
        shutdown: CancellationToken,
    ) -> Self {
        GrpcEvaluator {
            cluster,
            task_set,
            run_id,
            wait,
            shutdown,
            alone_since: std::sync::Mutex::new(None),
            progress: std::sync::Mutex::new(LastProgress {
                completed: 0,
                since: Instant::now(),
            }),
        }
    }

    fn label(&self, node: &Curriculum) -> String {
        self.task_set.label(node)
    }

    /// The error of a run that waited `waited_seconds` for a serving worker: the run's domain,
    /// what to start, and the domains of the registered workers that serve others (a misspelt
    /// domain name shows there).
    fn no_workers(&self, waited_seconds: u64) -> EvaluatorError {
        let served = self.task_set.served_domain();
        let start = if self.task_set.kind.domain().evaluated_in_process() {
            "start workers with `cursus worker --coordinator ADDRESS`".to_string()
        } else {
            format!(
                "start workers that declare `{}` version {} (the Python SDK's `cursus-worker --coordinator ADDRESS MODULE:CLASS`; a Rust `cursus worker` serves only the built-in domains)",
                served.name, served.version
            )
        };
        let bystanders = self.cluster.with(|state| state.bystanders());
        let advice = if bystanders.is_empty() {
            start
        } else {
            /// The most workers named in the message.
            const NAMED: usize = 8;
            let mut named: Vec<String> = bystanders
                .iter()
                .take(NAMED)
                .map(|(name, domains)| {
                    if domains.is_empty() {
                        format!("{name} (the built-in domains)")
                    } else {
                        format!("{name} ({})", domains.join(", "))
                    }
                })
                .collect();
            if bystanders.len() > NAMED {
                named.push(format!("and {} more", bystanders.len() - NAMED));
            }
            format!(
                "{start}; the registered workers serve other domains: {}",
                named.join("; ")
            )
        };
        EvaluatorError::NoWorkers {
            waited_seconds,
            domain: format!("{} version {}", served.name, served.version),
            advice,
        }
    }

    /// Declares silent workers dead and takes the jobs past their deadline from their holders
    /// (logging each); returns how many workers are alive.
    fn check_workers(&self) -> usize {
        let now = Instant::now();
        let (lost, overdue) = self
            .cluster
            .with(|state| (state.expire(now), state.overdue(now)));
        for worker in lost {
            warn!(run = %self.run_id, worker = %worker.name, worker_id = %worker.id, requeued = ?worker.requeued, failed = ?worker.failed, "worker lost: its jobs are reassigned, each a failed attempt");
            for node in &worker.failed {
                error!(run = %self.run_id, node = %node, worker = %worker.name, attempts = MAX_FAILED_ATTEMPTS, "node failed on every attempt: the run fails");
            }
        }
        for late in overdue {
            match late.attempted {
                Attempted::Retried { label, attempts } => {
                    warn!(run = %self.run_id, node = %label, worker = %late.worker, job = %late.job, attempts, max_attempts = MAX_FAILED_ATTEMPTS, "evaluation past its deadline: the worker is told to abandon it, queued again for another attempt");
                }
                Attempted::NotStarted { label } => {
                    warn!(run = %self.run_id, node = %label, worker = %late.worker, job = %late.job, "job held ahead past the evaluation deadline, never started: the worker is told to abandon it, queued again (not an attempt)");
                }
                Attempted::Final { label } | Attempted::Superseded { label } => {
                    error!(run = %self.run_id, node = %label, worker = %late.worker, job = %late.job, attempts = MAX_FAILED_ATTEMPTS, "evaluation past its deadline on every attempt: the run fails");
                }
            }
        }
        self.cluster.with(|state| state.counts().workers_alive)
    }

    /// Restarts the stall clock if no job was waiting (call it before queueing jobs).
    fn note_waiting(&self) {
        let counts = self.cluster.with(|state| state.counts());
        if counts.queued + counts.running == 0 {
            *self.progress.lock().expect("progress lock") = LastProgress {
                completed: counts.completed,
                since: Instant::now(),
            };
        }
    }

    /// The stall error if no job has completed for the stall timeout.
    fn stalled(&self) -> Option<EvaluatorError> {
        let (counts, waiting) = self
            .cluster
            .with(|state| (state.counts(), state.queued_labels(5)));
        let mut progress = self.progress.lock().expect("progress lock");
        let now = Instant::now();
        if counts.completed != progress.completed {
            *progress = LastProgress {
                completed: counts.completed,
                since: now,
            };
            return None;
        }
        let stalled = now.saturating_duration_since(progress.since);
        (stalled >= self.wait.stall_timeout).then(|| {
            error!(run = %self.run_id, seconds = stalled.as_secs_f64(), queued = counts.queued, running = counts.running, workers_alive = counts.workers_alive, waiting = ?waiting, "no progress for the stall timeout: the run fails");
            EvaluatorError::Stalled {
                seconds: stalled.as_secs(),
                queued: counts.queued,
                waiting,
                running: counts.running,
                workers_alive: counts.workers_alive,
            }
        })
    }
}

impl GrpcEvaluator {
    /// Queues every job in the cluster and waits for their outputs, in job order (see the
    /// module header for what ends the wait early).
    async fn run_jobs(&self, specs: Vec<JobSpec>) -> Result<Vec<JobOutput>, EvaluatorError> {
        self.note_waiting();
        let receivers: Vec<_> = specs
            .into_iter()
            .map(|spec| self.cluster.with(|state| state.submit(spec)).1)
            .collect();
        let mut outputs = Vec::with_capacity(receivers.len());
        for mut receiver in receivers {
            loop {
                tokio::select! {
                    outcome = &mut receiver => {
                        match outcome {
                            Ok(Ok(output)) => outputs.push(output),
                            Ok(Err(error)) => {
                                self.cluster.with(|state| state.abandon_all());
                                return Err(error);
                            }
                            Err(_) => return Err(EvaluatorError::Shutdown),
                        }
                        break;
                    }
                    () = tokio::time::sleep(self.wait.check_interval) => {
                        let alive = self.check_workers();
                        if let Some(stalled) = self.stalled() {
                            self.cluster.with(|state| state.abandon_all());
                            return Err(stalled);
                        }
                        if alive > 0 {
                            if self.alone_since.lock().expect("alone lock").take().is_some() {
                                info!(run = %self.run_id, "workers available again");
                            }
                            continue;
                        }
                        let since = *self.alone_since.lock().expect("alone lock").get_or_insert_with(|| {
                            warn!(run = %self.run_id, grace_seconds = self.wait.no_worker_grace.as_secs_f64(), "no live worker: waiting for one to join");
                            Instant::now()
                        });
                        if since.elapsed() >= self.wait.no_worker_grace {
                            self.cluster.with(|state| state.abandon_all());
                            return Err(self.no_workers(since.elapsed().as_secs()));
                        }
                    }
                    () = self.shutdown.cancelled() => {
                        self.cluster.with(|state| state.abandon_all());
                        return Err(EvaluatorError::Shutdown);
                    }
                }
            }
        }
        Ok(outputs)
    }
}

impl Evaluator for GrpcEvaluator {
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        let specs = jobs
            .iter()
            .map(|job| JobSpec {
                kind: JobKind::Evaluate,
                node: job.node.clone(),
                label: self.label(&job.node),
                seed: job.seed,
                parent_digest: policy_digest(&job.parent_policy),
                parent_policy: job.parent_policy.clone(),
                settings: job.settings.clone(),
            })
            .collect();
        let outputs = self.run_jobs(specs).await?;
        Ok(outputs
            .into_iter()
            .map(|output| match output {
                JobOutput::Evaluated(record) => record,
                // The service checks every result against its job's kind.
                JobOutput::Tested(_) => unreachable!("a test outcome for an evaluation job"),
            })
            .collect())
    }

    async fn test(&self, jobs: Vec<TestJob>) -> Result<Vec<TestOutcome>, EvaluatorError> {
        let specs = jobs
            .iter()
            .map(|job| JobSpec {
                kind: JobKind::Test,
                node: job.node.clone(),
                label: format!("test {}", self.label(&job.node)),
                seed: job.seed,
                parent_digest: policy_digest(&job.policy),
                parent_policy: job.policy.clone(),
                settings: None,
            })
            .collect();
        let outputs = self.run_jobs(specs).await?;
        Ok(outputs
            .into_iter()
            .map(|output| match output {
                JobOutput::Tested(outcome) => outcome,
                // The service checks every result against its job's kind.
                JobOutput::Evaluated(_) => unreachable!("a node record for a test job"),
            })
            .collect())
    }

    /// The slots of the live serving workers: evaluations they run at once.
    fn parallelism(&self) -> usize {
        self.cluster.with(|state| state.counts().slots_alive).max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grpc::cluster::{ClusterState, Completion, Poll};
    use cursus_common::node_result::NodeResult;
    use cursus_common::registry::DomainKind;

    fn evaluator(cluster: &Arc<Cluster>, grace: Duration) -> GrpcEvaluator {
        GrpcEvaluator::new(
            cluster.clone(),
            Arc::new(TaskSet::shipped(DomainKind::Synthetic)),
            "run".into(),
            WaitPolicy {
                no_worker_grace: grace,
                stall_timeout: Duration::from_secs(3600),
                check_interval: Duration::from_millis(100),
            },
            CancellationToken::new(),
        )
    }

    fn job(task: u16) -> EvaluationJob {
        EvaluationJob {
            node: Curriculum::from_tasks(vec![task]).unwrap(),
            seed: u64::from(task),
            parent_policy: Arc::new(vec![0]),
            settings: None,
        }
    }

    /// A fake worker answering every job with its seed as the score.
    async fn serve_jobs(cluster: Arc<Cluster>, worker: String, count: usize) {
        for _ in 0..count {
            match cluster.poll(&worker, Duration::from_secs(60)).await {
                Poll::Job(id, spec) => {
                    let record = NodeRecord {
                        result: NodeResult {
                            score: spec.seed as f64,
                            ..NodeResult::default()
                        },
                        policy: Arc::new(vec![]),
                    };
                    let completion =
                        cluster.with(|state| state.complete(&worker, &id, Ok(record.into())));
                    assert_eq!(completion, Ok(Completion::Accepted));
                }
                other => panic!("{other:?}"),
            }
        }
    }

    #[tokio::test(start_paused = true)]
    async fn results_come_back_in_job_order() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(5));
        let worker = cluster.with(|state| state.register("a", Instant::now()));
        tokio::spawn(serve_jobs(cluster.clone(), worker, 3));
        let records = evaluator(&cluster, Duration::from_secs(5))
            .evaluate(vec![job(3), job(1), job(2)])
            .await
            .unwrap();
        let scores: Vec<f64> = records.iter().map(|r| r.result.score).collect();
        assert_eq!(scores, [3.0, 1.0, 2.0]);
    }

    #[tokio::test(start_paused = true)]
    async fn no_worker_fails_after_the_grace_period() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(5));
        let started = Instant::now();
        let error = evaluator(&cluster, Duration::from_secs(10))
            .evaluate(vec![job(0)])
            .await
            .unwrap_err();
        assert!(
            matches!(
                error,
                EvaluatorError::NoWorkers {
                    waited_seconds: 10,
                    ..
                }
            ),
            "{error}"
        );
        assert!(started.elapsed() >= Duration::from_secs(10));
        assert!(started.elapsed() < Duration::from_secs(11));
    }

    #[tokio::test(start_paused = true)]
    async fn a_dead_workers_job_is_done_by_a_later_one() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(2));
        let silent = cluster.with(|state| state.register("silent", Instant::now()));
        let evaluation = {
            let cluster = cluster.clone();
            tokio::spawn(async move {
                evaluator(&cluster, Duration::from_secs(30))
                    .evaluate(vec![job(4)])
                    .await
            })
        };
        tokio::time::sleep(Duration::from_millis(10)).await;
        assert!(matches!(
            cluster.poll(&silent, Duration::ZERO).await,
            Poll::Job(..)
        ));
        tokio::time::sleep(Duration::from_secs(3)).await;
        let late = cluster.with(|state| state.register("late", Instant::now()));
        tokio::spawn(serve_jobs(cluster.clone(), late, 1));
        let records = evaluation.await.unwrap().unwrap();
        assert_eq!(records[0].result.score, 4.0);
    }

    /// An evaluator over `cluster` whose run fails after `stall` without a completed job.
    fn stalling_evaluator(cluster: &Arc<Cluster>, stall: Duration) -> GrpcEvaluator {
        let mut evaluator = evaluator(cluster, Duration::from_secs(3600));
        evaluator.wait.stall_timeout = stall;
        evaluator
    }

    #[tokio::test(start_paused = true)]
    async fn a_job_handed_back_for_ever_fails_the_run_at_the_stall_timeout() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(5));
        let worker = cluster.with(|state| state.register("fumbler", Instant::now()));
        // A worker that takes every job and hands it back at once, for ever (a livelock that
        // no attempt counts: a hand-back says nothing about the node).
        let fumbler = {
            let cluster = cluster.clone();
            tokio::spawn(async move {
                loop {
                    if let Poll::Job(id, _) = cluster.poll(&worker, Duration::from_secs(1)).await {
                        cluster.with(|state| state.hand_back(&worker, &id));
                    }
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            })
        };
        let started = Instant::now();
        let error = stalling_evaluator(&cluster, Duration::from_secs(20))
            .evaluate(vec![job(3)])
            .await
            .unwrap_err();
        fumbler.abort();
        let waited = started.elapsed();
        assert!(
            (Duration::from_secs(20)..Duration::from_secs(21)).contains(&waited),
            "{waited:?}"
        );
        match &error {
            EvaluatorError::Stalled {
                seconds: 20,
                queued,
                running,
                workers_alive: 1,
                ..
            } if queued + running == 1 => {}
            other => panic!("{other}"),
        }
        assert!(
            error.to_string().starts_with(
                "no progress for 20 s (--stall-timeout): no node completed; jobs queued: "
            ),
            "{error}"
        );
        assert_eq!(cluster.with(|state| state.counts().queued), 0, "given up");
    }

    #[tokio::test(start_paused = true)]
    async fn completions_restart_the_stall_clock() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(60));
        let worker = cluster.with(|state| state.register("slow", Instant::now()));
        // Each job takes 15 s: slower than nothing, quicker than the 20 s stall timeout.
        let slow = {
            let cluster = cluster.clone();
            tokio::spawn(async move {
                loop {
                    if let Poll::Job(id, spec) = cluster.poll(&worker, Duration::from_secs(1)).await
                    {
                        tokio::time::sleep(Duration::from_secs(15)).await;
                        let record = NodeRecord {
                            result: NodeResult {
                                score: spec.seed as f64,
                                ..NodeResult::default()
                            },
                            policy: Arc::new(vec![]),
                        };
                        let _ =
                            cluster.with(|state| state.complete(&worker, &id, Ok(record.into())));
                    }
                }
            })
        };
        let records = stalling_evaluator(&cluster, Duration::from_secs(20))
            .evaluate(vec![job(1), job(2), job(3)])
            .await
            .unwrap();
        slow.abort();
        assert_eq!(
            records.len(),
            3,
            "45 s of work, never 20 s without a result"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn three_attempts_past_the_deadline_fail_the_run_naming_each() {
        let cluster = Cluster::of(
            ClusterState::new("c".into(), Duration::from_secs(3600))
                .with_evaluation_timeout(Duration::from_secs(5)),
        );
        let evaluation = {
            let cluster = cluster.clone();
            tokio::spawn(async move {
                evaluator(&cluster, Duration::from_secs(3600))
                    .evaluate(vec![job(2)])
                    .await
            })
        };
        // Three workers, each hangs with the job it takes (and keeps heartbeating).
        let stuck: Vec<String> = ["h1", "h2", "h3"]
            .iter()
            .map(|name| cluster.with(|state| state.register(name, Instant::now())))
            .collect();
        let started = Instant::now();
        for worker in &stuck {
            loop {
                if let Poll::Job(..) = cluster.poll(worker, Duration::from_millis(100)).await {
                    break;
                }
            }
        }
        let error = evaluation.await.unwrap().unwrap_err();
        // Three attempts of 5 s each, noticed within a check interval (100 ms) of each deadline.
        assert!(
            started.elapsed() < Duration::from_secs(16),
            "{:?}",
            started.elapsed()
        );
        let EvaluatorError::Attempts(failure) = &error else {
            panic!("{error}")
        };
        let causes: Vec<String> = failure.attempts.iter().map(ToString::to_string).collect();
        assert_eq!(
            causes,
            ["h1", "h2", "h3"]
                .map(|name| format!("timed out after 5 s on {name} (--evaluation-timeout)"))
        );
        let abandon = cluster.with(|state| state.heartbeat(&stuck[0], &[], Instant::now()));
        assert_eq!(
            abandon.map(|jobs| jobs.len()),
            Some(1),
            "h1 is told to abandon it"
        );
    }

    #[test]
    fn parallelism_is_the_slots_of_the_serving_workers() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(5));
        let evaluator = evaluator(&cluster, Duration::from_secs(1));
        assert_eq!(evaluator.parallelism(), 1, "at least one");
        cluster.with(|state| state.register_as("four", true, 4, Instant::now()));
        cluster.with(|state| state.register_as("one", true, 1, Instant::now()));
        cluster.with(|state| state.register_as("elsewhere", false, 8, Instant::now()));
        assert_eq!(evaluator.parallelism(), 5);
    }
}
