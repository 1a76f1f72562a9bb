//! A simulated cluster: an [`Evaluator`] of W workers on a virtual clock, answering every node
//! from a recorded tree after a recorded duration, with no sleeping. A recorded tree keeps the
//! results, not the policies: every node's child policy is the task set's fresh one, which is of
//! the domain's kind and shape and so passes the driver's check of child policies (the search
//! reads only the numbers). The real driver and search run
//! against it unchanged, so a whole search on 256 workers takes milliseconds of real time and its
//! virtual time to result is exact and repeatable.
//!
//! The clock: an evaluation is queued when the driver starts it; a free worker takes the first
//! queued one (FIFO) at the current virtual time and finishes it `duration` later. When the driver
//! waits, the running evaluation that finishes first (ties: the one started first) completes: the
//! clock moves to its finish time and the freed worker takes the next queued evaluation. This
//! relies on how the driver waits (`InFlight::next` in the coordinator's driver): it polls every
//! running evaluation and returns after exactly one completion, so the driver has started
//! everything it would start at one instant before the clock moves on.

use std::collections::VecDeque;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::task::Poll;

use cursus_common::curriculum::Curriculum;
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::{NodeRecord, NodeResult};
use cursus_coordinator::evaluator::{EvaluationJob, Evaluator, EvaluatorError, TestJob};
use rustc_hash::FxHashMap;

/// One node of a recorded tree: its result and how long evaluating it takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedNode {
    /// The recorded result.
    pub result: NodeResult,
    /// Virtual seconds of evaluation.
    pub seconds: f64,
}

/// One evaluation on the virtual clock.
#[derive(Debug)]
struct Evaluation {
    node: Curriculum,
    /// When it finishes, once a worker has taken it.
    finishes_at: Option<f64>,
    done: bool,
}

/// The clock and the workers.
#[derive(Debug, Default)]
struct ClusterState {
    now: f64,
    evaluations: Vec<Evaluation>,
    /// Indices of queued evaluations, in start order.
    queue: VecDeque<usize>,
    /// Indices of running evaluations.
    running: Vec<usize>,
    /// Virtual time at which each node finished (its last evaluation).
    finished_at: FxHashMap<Curriculum, f64>,
    /// Virtual worker-seconds spent evaluating.
    busy_seconds: f64,
}

/// W simulated workers over a recorded tree.
pub struct SimulatedCluster {
    workers: usize,
    tree: Arc<FxHashMap<Curriculum, RecordedNode>>,
    /// The encoded policy every node returns.
    policy: Arc<Vec<u8>>,
    state: Mutex<ClusterState>,
}

/// The virtual figures of one simulated search.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterClock {
    /// Virtual time when the last evaluation finished.
    pub now: f64,
    /// When each evaluated node finished.
    pub finished_at: FxHashMap<Curriculum, f64>,
    /// Worker-seconds spent.
    pub busy_seconds: f64,
}

impl SimulatedCluster {
    /// `workers` (≥ 1) simulated workers over `tree`, each node answered with `policy` (an
    /// encoded child policy of the tree's task set).
    pub fn new(
        workers: usize,
        tree: Arc<FxHashMap<Curriculum, RecordedNode>>,
        policy: Arc<Vec<u8>>,
    ) -> Self {
        SimulatedCluster {
            workers: workers.max(1),
            tree,
            policy,
            state: Mutex::new(ClusterState::default()),
        }
    }

    /// The clock's figures so far.
    pub fn clock(&self) -> ClusterClock {
        let state = self.state.lock().expect("cluster lock");
        ClusterClock {
            now: state.now,
            finished_at: state.finished_at.clone(),
            busy_seconds: state.busy_seconds,
        }
    }

    fn seconds(&self, node: &Curriculum) -> f64 {
        self.tree.get(node).map_or(0.0, |recorded| recorded.seconds)
    }

    /// Queues `node` and lets free workers take queued evaluations; returns its index.
    fn queue(&self, node: Curriculum) -> usize {
        let mut state = self.state.lock().expect("cluster lock");
        let index = state.evaluations.len();
        state.evaluations.push(Evaluation {
            node,
            finishes_at: None,
            done: false,
        });
        state.queue.push_back(index);
        self.assign(&mut state);
        index
    }

    /// Free workers take queued evaluations at the current time.
    fn assign(&self, state: &mut ClusterState) {
        while state.running.len() < self.workers {
            let Some(index) = state.queue.pop_front() else {
                return;
            };
            let seconds = self.seconds(&state.evaluations[index].node);
            state.evaluations[index].finishes_at = Some(state.now + seconds);
            state.busy_seconds += seconds;
            state.running.push(index);
        }
    }

    /// Completes `index` if it is the running evaluation that finishes first; true once it is done.
    fn try_complete(&self, index: usize) -> bool {
        let mut state = self.state.lock().expect("cluster lock");
        if state.evaluations[index].done {
            return true;
        }
        let first = state.running.iter().copied().min_by(|&a, &b| {
            let (ta, tb) = (
                state.evaluations[a].finishes_at,
                state.evaluations[b].finishes_at,
            );
            ta.partial_cmp(&tb).expect("finite times").then(a.cmp(&b))
        });
        if first != Some(index) {
            return false;
        }
        let finishes_at = state.evaluations[index].finishes_at.expect("running");
        state.now = finishes_at;
        state.running.retain(|&running| running != index);
        state.evaluations[index].done = true;
        let node = state.evaluations[index].node.clone();
        state.finished_at.insert(node, finishes_at);
        self.assign(&mut state);
        true
    }

    fn record(&self, node: &Curriculum) -> Result<NodeRecord, EvaluatorError> {
        let recorded = self.tree.get(node).ok_or_else(|| EvaluatorError::Remote {
            node: node.clone(),
            worker: "simulated".to_string(),
            message: "the node is not in the recorded tree".to_string(),
        })?;
        Ok(NodeRecord {
            result: recorded.result,
            policy: Arc::clone(&self.policy),
        })
    }
}

impl Evaluator for SimulatedCluster {
    /// Queues the jobs now (the driver's start time); the future completes once every one has
    /// completed on the virtual clock.
    fn evaluate(
        &self,
        jobs: Vec<EvaluationJob>,
    ) -> impl Future<Output = Result<Vec<NodeRecord>, EvaluatorError>> + Send {
        let evaluations: Vec<(Curriculum, usize)> = jobs
            .into_iter()
            .map(|job| {
                let index = self.queue(job.node.clone());
                (job.node, index)
            })
            .collect();
        let mut waiting = 0;
        std::future::poll_fn(move |_| {
            while waiting < evaluations.len() {
                if !self.try_complete(evaluations[waiting].1) {
                    return Poll::Pending;
                }
                waiting += 1;
            }
            Poll::Ready(
                evaluations
                    .iter()
                    .map(|(node, _)| self.record(node))
                    .collect(),
            )
        })
    }

    /// The recorded trees hold the search's node evaluations only: a test phase has no record
    /// to replay, so it is refused, naming the first node.
    async fn test(&self, jobs: Vec<TestJob>) -> Result<Vec<TestOutcome>, EvaluatorError> {
        match jobs.into_iter().next() {
            None => Ok(Vec::new()),
            Some(job) => Err(EvaluatorError::Remote {
                node: job.node,
                worker: "simulated".to_string(),
                message:
                    "the simulated cluster replays recorded node evaluations and runs no test phase"
                        .to_string(),
            }),
        }
    }

    fn parallelism(&self) -> usize {
        self.workers
    }
}
