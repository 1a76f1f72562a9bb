//! The evaluator interface: how the driver gets nodes evaluated, and the experiments get policies
//! tested (design.md §8), wherever that happens (local threads here, gRPC workers in `grpc`). The
//! search never sees which one it talks to.

use std::future::Future;
use std::sync::Arc;

use cursus_common::curriculum::Curriculum;
use cursus_common::settings::EvaluationSettings;

use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::NodeRecord;

/// One node evaluation to run: the node, its seed and its parent's encoded child policy, and the
/// settings it is evaluated with when they are not the run's.
#[derive(Debug, Clone)]
pub struct EvaluationJob {
    /// The node (its last task is the appended one; the root appends none).
    pub node: Curriculum,
    /// The node seed (design.md §3.5).
    pub seed: u64,
    /// The parent's child policy, encoded (for the root: the fresh policy).
    pub parent_policy: Arc<Vec<u8>>,
    /// The settings to evaluate with instead of the run's; `None` (every search job) = the run's.
    /// Only verification rounds at the test horizon set them (design.md §5.2.7).
    pub settings: Option<EvaluationSettings>,
}

/// One test phase to run (design.md §8): a node's trained policy, tested on the target test
/// tasks with `seed` (the first test phase's seed, or a verification re-test's).
#[derive(Debug, Clone)]
pub struct TestJob {
    /// The node whose child policy is tested (for logs and errors; nothing is trained).
    pub node: Curriculum,
    /// The test seed.
    pub seed: u64,
    /// The policy to test, encoded.
    pub policy: Arc<Vec<u8>>,
}

/// Why an evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvaluatorError {
    /// The evaluation failed (bad parent policy, or the domain refused it).
    #[error("node {node}: {source}")]
    Evaluation {
        /// The node.
        node: Curriculum,
        /// What went wrong.
        source: cursus_common::task_set_evaluation::EncodedEvaluationError,
    },
    /// An evaluation thread panicked (a bug: the message says where).
    #[error("an evaluation panicked: {0}")]
    Panicked(String),
    /// A worker reported that the evaluation failed.
    #[error("node {node}: worker {worker} reports: {message}")]
    Remote {
        /// The node.
        node: Curriculum,
        /// The worker's name.
        worker: String,
        /// Its message.
        message: String,
    },
    /// Every attempt at a node failed (design.md §6.1): the node and each cause.
    #[error(transparent)]
    Attempts(#[from] crate::grpc::attempts::NodeFailure),
    /// No job completed for the stall timeout while jobs were waiting (design.md §6.1).
    #[error("no progress for {seconds} s (--stall-timeout): no node completed; jobs queued: {queued}{}, running: {running}; live workers: {workers_alive}", queued_list(.waiting, *.queued))]
    Stalled {
        /// How long nothing completed.
        seconds: u64,
        /// Jobs waiting for a worker.
        queued: usize,
        /// The first of them, by label.
        waiting: Vec<String>,
        /// Jobs held by a worker.
        running: usize,
        /// Live workers serving the run.
        workers_alive: usize,
    },
    /// No worker that serves the run's domain became available within the grace period.
    #[error("no live worker for {waited_seconds} s (grace period) serves this run's domain {domain}: {advice}")]
    NoWorkers {
        /// How long the run waited.
        waited_seconds: u64,
        /// The run's domain and version, e.g. `frozenlake version 1`.
        domain: String,
        /// What to start, and which domains the registered workers serve instead, if any.
        advice: String,
    },
    /// The evaluator was shut down.
    #[error("the evaluator was shut down")]
    Shutdown,
}

/// ` ([a], [b], ...)`: the first queued jobs a stall error names (`...` when there are more),
/// or nothing.
fn queued_list(labels: &[String], queued: usize) -> String {
    if labels.is_empty() {
        return String::new();
    }
    let more = if queued > labels.len() { ", ..." } else { "" };
    format!(" ({}{more})", labels.join(", "))
}

/// Runs node evaluations and test phases. Results come back in the order of `jobs`.
pub trait Evaluator: Send + Sync {
    /// Evaluates every job (possibly in parallel).
    fn evaluate(
        &self,
        jobs: Vec<EvaluationJob>,
    ) -> impl Future<Output = Result<Vec<NodeRecord>, EvaluatorError>> + Send;
    /// Runs the test phase of every job (possibly in parallel).
    fn test(
        &self,
        jobs: Vec<TestJob>,
    ) -> impl Future<Output = Result<Vec<TestOutcome>, EvaluatorError>> + Send;
    /// How many evaluations can run at once (for logs and speculation).
    fn parallelism(&self) -> usize;
}
