//! [`AnyEvaluator`]: any [`Evaluator`] as one type, so that code generic over the evaluator is
//! compiled once for all of them instead of once per evaluator type.
//!
//! The chapter-6 experiment runs on three evaluators (local threads, a cluster's workers, the
//! bench's simulated cluster). Generic over each, cursus-lab compiled the experiment, its search
//! driver and its verification three times: the largest part of the release build's last step
//! (docs/benchmarks.md, "Build times"). Behind [`AnyEvaluator`] the calls are the same, in the same
//! order, with the same jobs; each batch costs one more allocation (the boxed future).

use std::future::Future;
use std::pin::Pin;

use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::NodeRecord;

use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError, TestJob};

/// `inner`, whichever evaluator it is.
pub struct AnyEvaluator<'a> {
    inner: &'a dyn ErasedEvaluator,
}

impl<'a> AnyEvaluator<'a> {
    /// `inner` behind this type.
    pub fn new<E: Evaluator>(inner: &'a E) -> Self {
        AnyEvaluator { inner }
    }
}

impl Evaluator for AnyEvaluator<'_> {
    fn evaluate(
        &self,
        jobs: Vec<EvaluationJob>,
    ) -> impl Future<Output = Result<Vec<NodeRecord>, EvaluatorError>> + Send {
        self.inner.evaluate_boxed(jobs)
    }

    fn test(
        &self,
        jobs: Vec<TestJob>,
    ) -> impl Future<Output = Result<Vec<TestOutcome>, EvaluatorError>> + Send {
        self.inner.test_boxed(jobs)
    }

    fn parallelism(&self) -> usize {
        self.inner.parallelism()
    }
}

/// A future of `T` on the heap, borrowing for `'a`.
type Boxed<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// [`Evaluator`] with boxed futures: a trait that can be a `dyn` object.
trait ErasedEvaluator: Send + Sync {
    fn evaluate_boxed(
        &self,
        jobs: Vec<EvaluationJob>,
    ) -> Boxed<'_, Result<Vec<NodeRecord>, EvaluatorError>>;
    fn test_boxed(&self, jobs: Vec<TestJob>)
        -> Boxed<'_, Result<Vec<TestOutcome>, EvaluatorError>>;
    fn parallelism(&self) -> usize;
}

impl<E: Evaluator> ErasedEvaluator for E {
    fn evaluate_boxed(
        &self,
        jobs: Vec<EvaluationJob>,
    ) -> Boxed<'_, Result<Vec<NodeRecord>, EvaluatorError>> {
        Box::pin(self.evaluate(jobs))
    }

    fn test_boxed(
        &self,
        jobs: Vec<TestJob>,
    ) -> Boxed<'_, Result<Vec<TestOutcome>, EvaluatorError>> {
        Box::pin(self.test(jobs))
    }

    fn parallelism(&self) -> usize {
        Evaluator::parallelism(self)
    }
}
