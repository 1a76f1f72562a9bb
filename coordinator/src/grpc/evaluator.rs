//! [`GrpcEvaluator`]: the [`Evaluator`] whose jobs run on remote workers. It queues each job in
//! the [`Cluster`], waits for the outcomes in job order, and meanwhile declares silent workers dead
//! (their jobs are requeued) and gives up with [`EvaluatorError::NoWorkers`] when no worker has been
//! alive for the grace period. The driver keeps one evaluation per node in flight; they share one
//! record of when the last worker was lost, so the grace period and its log lines are the run's,
//! not each evaluation's.

use std::sync::Arc;
use std::time::Duration;

use cursus_common::task_set::TaskSet;
use cursus_proto::convert::policy_digest;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

use super::cluster::{Cluster, JobSpec};
use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError};
use crate::node_record::NodeRecord;

/// How the evaluator waits.
#[derive(Debug, Clone, Copy)]
pub struct WaitPolicy {
    /// How long the run waits with no live worker before failing.
    pub no_worker_grace: Duration,
    /// How often it checks for dead workers.
    pub check_interval: Duration,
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
        }
    }

    fn label(&self, job: &EvaluationJob) -> String {
        self.task_set.label(&job.node)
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

    /// Declares silent workers dead (logging each) and returns how many are alive.
    fn check_workers(&self) -> usize {
        let lost = self.cluster.with(|state| state.expire(Instant::now()));
        for worker in lost {
            warn!(run = %self.run_id, worker = %worker.name, worker_id = %worker.id, requeued = ?worker.requeued, "worker lost: its jobs are reassigned");
        }
        self.cluster.with(|state| state.counts().workers_alive)
    }
}

impl Evaluator for GrpcEvaluator {
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        let mut receivers = Vec::with_capacity(jobs.len());
        for job in &jobs {
            let spec = JobSpec {
                node: job.node.clone(),
                label: self.label(job),
                seed: job.seed,
                parent_digest: policy_digest(&job.parent_policy),
                parent_policy: job.parent_policy.clone(),
            };
            receivers.push(self.cluster.with(|state| state.submit(spec)).1);
        }
        let mut records = Vec::with_capacity(receivers.len());
        for mut receiver in receivers {
            loop {
                tokio::select! {
                    outcome = &mut receiver => {
                        match outcome {
                            Ok(Ok(record)) => records.push(record),
                            Ok(Err(error)) => {
                                self.cluster.with(|state| state.abandon_all());
                                return Err(error);
                            }
                            Err(_) => return Err(EvaluatorError::Shutdown),
                        }
                        break;
                    }
                    () = tokio::time::sleep(self.wait.check_interval) => {
                        if self.check_workers() > 0 {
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
        Ok(records)
    }

    /// The slots of the live serving workers: evaluations they run at once.
    fn parallelism(&self) -> usize {
        self.cluster.with(|state| state.counts().slots_alive).max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grpc::cluster::{Completion, Poll};
    use crate::node_record::NodeResult;
    use cursus_common::curriculum::Curriculum;
    use cursus_common::domain::DomainKind;

    fn evaluator(cluster: &Arc<Cluster>, grace: Duration) -> GrpcEvaluator {
        GrpcEvaluator::new(
            cluster.clone(),
            Arc::new(TaskSet::shipped(DomainKind::Synthetic)),
            "run".into(),
            WaitPolicy {
                no_worker_grace: grace,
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
                    let completion = cluster.with(|state| state.complete(&worker, &id, Ok(record)));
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
