//! [`Interruptible`]: an [`Evaluator`] that gives up with [`EvaluatorError::Shutdown`] once a
//! cancellation token fires (SIGINT or SIGTERM on `cursus run`), so that the driver ends the
//! search the way it ends any failed one: what was committed is flushed to the cache, and a rerun
//! resumes from it. Evaluations already running are abandoned, not waited for.

use tokio_util::sync::CancellationToken;

use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError, TestJob};
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::NodeRecord;

/// `inner`, ending each pending evaluation with [`EvaluatorError::Shutdown`] once `shutdown`
/// fires.
pub struct Interruptible<E> {
    inner: E,
    shutdown: CancellationToken,
}

impl<E: Evaluator> Interruptible<E> {
    /// `inner`, interrupted by `shutdown`.
    pub fn new(inner: E, shutdown: CancellationToken) -> Self {
        Interruptible { inner, shutdown }
    }
}

impl<E: Evaluator> Evaluator for Interruptible<E> {
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        if self.shutdown.is_cancelled() {
            return Err(EvaluatorError::Shutdown);
        }
        tokio::select! {
            records = self.inner.evaluate(jobs) => records,
            () = self.shutdown.cancelled() => Err(EvaluatorError::Shutdown),
        }
    }

    async fn test(&self, jobs: Vec<TestJob>) -> Result<Vec<TestOutcome>, EvaluatorError> {
        if self.shutdown.is_cancelled() {
            return Err(EvaluatorError::Shutdown);
        }
        tokio::select! {
            outcomes = self.inner.test(jobs) => outcomes,
            () = self.shutdown.cancelled() => Err(EvaluatorError::Shutdown),
        }
    }

    fn parallelism(&self) -> usize {
        self.inner.parallelism()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    use cursus_common::agent::codec::encode_policy;
    use cursus_common::curriculum::Curriculum;
    use cursus_common::registry::DomainKind;
    use cursus_common::task_set::TaskSet;
    use cursus_common::task_set_evaluation::fresh_policy;

    use crate::local_evaluator::LocalEvaluator;

    fn root_job(task_set: &TaskSet) -> EvaluationJob {
        EvaluationJob {
            node: Curriculum::root(),
            parent_policy: Arc::new(encode_policy(&fresh_policy(task_set))),
            seed: 1,
            settings: None,
        }
    }

    #[tokio::test]
    async fn evaluations_run_until_the_token_fires_and_then_end_as_a_shutdown() {
        let task_set = Arc::new(TaskSet::shipped(DomainKind::Chain));
        let settings = task_set.kind.domain().default_settings();
        let shutdown = CancellationToken::new();
        let evaluator = Interruptible::new(
            LocalEvaluator::new(task_set.clone(), settings, 1),
            shutdown.clone(),
        );
        assert_eq!(evaluator.parallelism(), 1);
        let records = evaluator.evaluate(vec![root_job(&task_set)]).await.unwrap();
        assert_eq!(records.len(), 1);
        shutdown.cancel();
        let error = evaluator
            .evaluate(vec![root_job(&task_set)])
            .await
            .unwrap_err();
        assert!(matches!(error, EvaluatorError::Shutdown), "{error}");
    }
}
