//! The evaluations a search has running: one future per node (the evaluator's
//! [`evaluate`](crate::evaluator::Evaluator::evaluate) of a one-job batch), awaited one completion
//! at a time, so that the driver can commit a result and start the next evaluation as soon as a
//! worker is done, with no batch barrier.
//!
//! [`InFlight::next`] returns exactly one completion per call: the first ready one in the order
//! the evaluations were started (a simulated evaluator relies on this to advance its virtual clock
//! one completion at a time). All futures are polled at each wake-up; there are at most a few
//! hundred, and polling one costs nanoseconds.

use std::future::Future;
use std::pin::Pin;
use std::task::Poll;

use cursus_common::curriculum::Curriculum;

use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError};
use cursus_common::node_result::NodeRecord;

type Running<'a> = Pin<Box<dyn Future<Output = Result<NodeRecord, EvaluatorError>> + Send + 'a>>;

/// The running evaluations, in the order they were started.
pub struct InFlight<'a> {
    running: Vec<(Curriculum, Running<'a>)>,
}

impl<'a> InFlight<'a> {
    /// No evaluation running.
    pub fn new() -> Self {
        InFlight {
            running: Vec::new(),
        }
    }

    /// Starts evaluating `job` on `evaluator`.
    pub fn start<E: Evaluator>(&mut self, evaluator: &'a E, job: EvaluationJob) {
        let node = job.node.clone();
        let evaluation = evaluator.evaluate(vec![job]);
        let running: Running<'a> = Box::pin(async move {
            let mut records = evaluation.await?;
            Ok(records.pop().expect("one record for one job"))
        });
        self.running.push((node, running));
    }

    /// Whether `node` is running.
    pub fn contains(&self, node: &Curriculum) -> bool {
        self.running.iter().any(|(running, _)| running == node)
    }

    /// How many evaluations are running.
    pub fn len(&self) -> usize {
        self.running.len()
    }

    /// The running nodes, in start order.
    pub fn nodes(&self) -> impl Iterator<Item = &Curriculum> {
        self.running.iter().map(|(node, _)| node)
    }

    /// Waits for the next evaluation to finish and returns its node and result; `None` if none is
    /// running.
    pub async fn next(&mut self) -> Option<(Curriculum, Result<NodeRecord, EvaluatorError>)> {
        if self.running.is_empty() {
            return None;
        }
        std::future::poll_fn(|context| {
            for index in 0..self.running.len() {
                if let Poll::Ready(result) = self.running[index].1.as_mut().poll(context) {
                    let (node, _) = self.running.remove(index);
                    return Poll::Ready(Some((node, result)));
                }
            }
            Poll::Pending
        })
        .await
    }
}
