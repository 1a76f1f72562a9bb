//! The in-process evaluator: the jobs of a batch — node evaluations or test phases — run on
//! `workers` dedicated threads ([`EvaluationThreads`]: one shared queue, so long and short
//! evaluations balance themselves).

use std::sync::Arc;

use cursus_common::evaluation::TestOutcome;

use cursus_common::evaluation_threads::{EvaluationThreads, JobError};
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_common::task_set_evaluation::{evaluate_encoded, test_encoded};

use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError, TestJob};
use cursus_common::node_result::NodeRecord;

/// Evaluates nodes on `workers` dedicated threads.
pub struct LocalEvaluator {
    task_set: Arc<TaskSet>,
    settings: EvaluationSettings,
    threads: EvaluationThreads,
}

impl LocalEvaluator {
    /// An evaluator running at most `workers` evaluations at once (`workers` ≥ 1).
    pub fn new(task_set: Arc<TaskSet>, settings: EvaluationSettings, workers: usize) -> Self {
        Self {
            task_set,
            settings,
            threads: EvaluationThreads::new(workers, "cursus-evaluator"),
        }
    }

    /// The evaluator of `config`: its task set and settings on `config.workers` threads.
    pub fn for_run(config: &crate::run_config::RunConfig) -> Self {
        Self::new(
            Arc::new(config.task_set.clone()),
            config.settings.clone(),
            config.workers,
        )
    }
}

/// Runs one job synchronously (decode parent, evaluate, encode child), with the job's own
/// settings when it has them and `settings` (the run's) otherwise.
pub fn run_job(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    job: &EvaluationJob,
) -> Result<NodeRecord, EvaluatorError> {
    let settings = job.settings.as_ref().unwrap_or(settings);
    let (evaluation, child) =
        evaluate_encoded(task_set, settings, &job.node, &job.parent_policy, job.seed).map_err(
            |source| EvaluatorError::Evaluation {
                node: job.node.clone(),
                source,
            },
        )?;
    Ok(NodeRecord {
        result: evaluation.result,
        policy: Arc::new(child),
    })
}

/// Runs one test job synchronously (decode the policy, test it) with `settings` (the run's).
pub fn run_test(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    job: &TestJob,
) -> Result<TestOutcome, EvaluatorError> {
    test_encoded(task_set, settings, &job.policy, job.seed).map_err(|source| {
        EvaluatorError::Evaluation {
            node: job.node.clone(),
            source,
        }
    })
}

impl LocalEvaluator {
    /// Runs `one` on every job on the threads (all queued at once); results in job order.
    async fn run_all<J: Send + 'static, R: Send + 'static>(
        &self,
        jobs: Vec<J>,
        one: fn(&TaskSet, &EvaluationSettings, &J) -> Result<R, EvaluatorError>,
    ) -> Result<Vec<R>, EvaluatorError> {
        let pending: Vec<_> = jobs
            .into_iter()
            .map(|job| {
                let (task_set, settings) = (Arc::clone(&self.task_set), self.settings.clone());
                self.threads.submit(move || one(&task_set, &settings, &job))
            })
            .collect();
        let mut results = Vec::with_capacity(pending.len());
        for result in pending {
            results.push(result.await.map_err(|error| match error {
                JobError::Panicked(message) => EvaluatorError::Panicked(message),
                JobError::Shutdown => EvaluatorError::Shutdown,
            })??);
        }
        Ok(results)
    }
}

impl Evaluator for LocalEvaluator {
    /// Queues every job at once; results in job order.
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        self.run_all(jobs, run_job).await
    }

    /// Queues every test at once; results in job order.
    async fn test(&self, jobs: Vec<TestJob>) -> Result<Vec<TestOutcome>, EvaluatorError> {
        self.run_all(jobs, run_test).await
    }

    fn parallelism(&self) -> usize {
        self.threads.threads()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::agent::codec::encode_policy;
    use cursus_common::curriculum::Curriculum;
    use cursus_common::registry::DomainKind;
    use cursus_common::task_set_evaluation::fresh_policy;

    #[tokio::test]
    async fn results_come_back_in_job_order_for_any_worker_count() {
        let task_set = Arc::new(TaskSet::shipped(DomainKind::Synthetic));
        let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
        let root = Arc::new(encode_policy(&fresh_policy(&task_set)));
        let jobs: Vec<EvaluationJob> = (0..5)
            .map(|task| EvaluationJob {
                node: Curriculum::from_tasks(vec![task]).unwrap(),
                seed: u64::from(task),
                parent_policy: Arc::clone(&root),
                settings: None,
            })
            .collect();
        let one = LocalEvaluator::new(Arc::clone(&task_set), settings.clone(), 1)
            .evaluate(jobs.clone())
            .await
            .unwrap();
        let three = LocalEvaluator::new(Arc::clone(&task_set), settings, 3);
        assert_eq!(three.parallelism(), 3);
        assert_eq!(three.evaluate(jobs).await.unwrap(), one);
        assert_eq!(one.len(), 5);
    }

    #[tokio::test]
    async fn a_job_with_its_own_settings_is_evaluated_with_them() {
        let task_set = Arc::new(TaskSet::shipped(DomainKind::Chain));
        let run = EvaluationSettings::default_for(DomainKind::Chain);
        let longer = EvaluationSettings {
            target_episodes: run.target_episodes * 3,
            ..run.clone()
        };
        let job = |settings| EvaluationJob {
            node: Curriculum::root(),
            seed: 9,
            parent_policy: Arc::new(encode_policy(&fresh_policy(&task_set))),
            settings,
        };
        let evaluator = LocalEvaluator::new(Arc::clone(&task_set), run, 1);
        let own = evaluator
            .evaluate(vec![job(Some(longer.clone()))])
            .await
            .unwrap();
        let reference = LocalEvaluator::new(Arc::clone(&task_set), longer, 1)
            .evaluate(vec![job(None)])
            .await
            .unwrap();
        assert_eq!(own, reference);
        let usual = evaluator.evaluate(vec![job(None)]).await.unwrap();
        assert_eq!(
            own[0].result.target_episodes,
            3 * usual[0].result.target_episodes
        );
    }

    #[tokio::test]
    async fn tests_come_back_in_job_order_for_any_worker_count_and_a_failure_names_the_node() {
        let task_set = Arc::new(TaskSet::shipped(DomainKind::BlockDude));
        let mut settings = EvaluationSettings::default_for(DomainKind::BlockDude);
        settings.test_episodes = 20;
        let fresh = Arc::new(encode_policy(&fresh_policy(&task_set)));
        let jobs: Vec<TestJob> = (0..3u16)
            .map(|task| TestJob {
                node: Curriculum::from_tasks(vec![task]).unwrap(),
                seed: u64::from(task) + 5,
                policy: Arc::clone(&fresh),
            })
            .collect();
        let one = LocalEvaluator::new(Arc::clone(&task_set), settings.clone(), 1)
            .test(jobs.clone())
            .await
            .unwrap();
        let three = LocalEvaluator::new(Arc::clone(&task_set), settings.clone(), 3)
            .test(jobs.clone())
            .await
            .unwrap();
        assert_eq!(one, three);
        assert!(one.iter().all(|test| test.curve.len() == 20));
        assert_ne!(one[0], one[1], "each job with its own seed");
        let broken = TestJob {
            policy: Arc::new(b"not a policy".to_vec()),
            ..jobs[2].clone()
        };
        let error = LocalEvaluator::new(task_set, settings, 2)
            .test(vec![jobs[0].clone(), broken])
            .await
            .unwrap_err();
        assert!(
            error
                .to_string()
                .starts_with("node [2]: the parent policy does not decode"),
            "{error}"
        );
    }

    #[tokio::test]
    async fn a_failed_evaluation_is_an_error_naming_the_node() {
        let task_set = Arc::new(TaskSet::shipped(DomainKind::Synthetic));
        let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
        let job = EvaluationJob {
            node: Curriculum::root(),
            seed: 1,
            parent_policy: Arc::new(b"not a policy".to_vec()),
            settings: None,
        };
        let error = LocalEvaluator::new(task_set, settings, 2)
            .evaluate(vec![job])
            .await
            .unwrap_err();
        assert!(
            error
                .to_string()
                .starts_with("node []: the parent policy does not decode"),
            "{error}"
        );
    }
}
