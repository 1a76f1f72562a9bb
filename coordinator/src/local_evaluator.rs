//! The in-process evaluator: runs node evaluations on a fixed number of blocking threads.

use std::sync::Arc;

use cursus_common::agent::codec::{decode_policy, encode_policy};
use cursus_common::evaluation::evaluate_node;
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

/// Decodes the parent, evaluates, encodes the child: one job, synchronously. Shared with the worker.
pub fn run_job(task_set: &TaskSet, settings: &EvaluationSettings, job: &EvaluationJob) -> Result<NodeRecord, EvaluatorError> {
    let parent = decode_policy(&job.parent_policy).map_err(|source| EvaluatorError::PolicyDecode {
        node: job.node.clone(),
        source,
    })?;
    let evaluation = evaluate_node(task_set, settings, &job.node, &parent, job.seed).map_err(|source| {
        EvaluatorError::Evaluation {
            node: job.node.clone(),
            source,
        }
    })?;
    Ok(NodeRecord {
        result: NodeResult::of(&evaluation),
        policy: Arc::new(encode_policy(&evaluation.child_policy)),
    })
}

impl Evaluator for LocalEvaluator {
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        let mut handles = Vec::with_capacity(jobs.len());
        for job in jobs {
            let permit = self.permits.clone().acquire_owned().await.map_err(|_| EvaluatorError::Shutdown)?;
            let task_set = self.task_set.clone();
            let settings = self.settings;
            handles.push(tokio::task::spawn_blocking(move || {
                let _permit = permit;
                run_job(&task_set, &settings, &job)
            }));
        }
        let mut records = Vec::with_capacity(handles.len());
        for handle in handles {
            records.push(handle.await.map_err(|_| EvaluatorError::Shutdown)??);
        }
        Ok(records)
    }

    fn parallelism(&self) -> usize {
        self.workers
    }
}
