//! The in-process evaluator: runs node evaluations on a fixed number of blocking threads.

use std::sync::Arc;

use cursus_common::evaluation::evaluate_encoded;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use tokio::sync::Semaphore;

use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError};
use crate::node_record::{NodeRecord, NodeResult};

/// Evaluates nodes on up to `workers` threads of tokio's blocking pool.
pub struct LocalEvaluator {
    task_set: Arc<TaskSet>,
    settings: EvaluationSettings,
    permits: Arc<Semaphore>,
    workers: usize,
}

impl LocalEvaluator {
    /// An evaluator running at most `workers` evaluations at once (`workers` ≥ 1).
    pub fn new(task_set: Arc<TaskSet>, settings: EvaluationSettings, workers: usize) -> Self {
        let workers = workers.max(1);
        Self {
            task_set,
            settings,
            permits: Arc::new(Semaphore::new(workers)),
            workers,
        }
    }
}

/// Runs one job synchronously (decode parent, evaluate, encode child).
pub fn run_job(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    job: &EvaluationJob,
) -> Result<NodeRecord, EvaluatorError> {
    let (evaluation, child) =
        evaluate_encoded(task_set, settings, &job.node, &job.parent_policy, job.seed).map_err(
            |source| EvaluatorError::Evaluation {
                node: job.node.clone(),
                source,
            },
        )?;
    Ok(NodeRecord {
        result: NodeResult::of(&evaluation),
        policy: Arc::new(child),
    })
}

impl Evaluator for LocalEvaluator {
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        let mut handles = Vec::with_capacity(jobs.len());
        for job in jobs {
            let permit = self
                .permits
                .clone()
                .acquire_owned()
                .await
                .map_err(|_| EvaluatorError::Shutdown)?;
            let task_set = self.task_set.clone();
            let settings = self.settings;
            handles.push(tokio::task::spawn_blocking(move || {
                let _permit = permit;
                run_job(&task_set, &settings, &job)
            }));
        }
        let mut records = Vec::with_capacity(handles.len());
        for handle in handles {
            let record = handle
                .await
                .map_err(|error| EvaluatorError::Panicked(error.to_string()))??;
            records.push(record);
        }
        Ok(records)
    }

    fn parallelism(&self) -> usize {
        self.workers
    }
}
