//! A simulated cluster: an [`Evaluator`] of W workers on a virtual clock, answering every job
//! from a [`Recording`] after a recorded duration, with no sleeping. A recording keeps the
//! results, not the policies: every node's child policy is the task set's fresh one, which is of
//! the domain's kind and shape and so passes the driver's check of child policies (the search
//! reads only the numbers). The real driver, search and experiment run against it unchanged, so a
//! whole search on 256 workers takes milliseconds of real time and its virtual time to result is
//! exact and repeatable.
//!
//! The clock: a job (node evaluation or test phase) is queued when it is started; a free worker
//! takes the first queued one (FIFO) at the current virtual time and finishes it `seconds` later.
//! The running job that finishes first (ties: the one started first) completes when the future
//! waiting for it is polled twice with nothing queued or completed in between (the first poll
//! wakes it again, so that every other caller that can run at this instant — a seed just started —
//! is polled and starts its jobs first): the clock moves to its finish time and the freed worker
//! takes the next queued job. A future polled while its jobs are not the first to finish wakes
//! the future waiting for that one, so several searches (the seeds in flight of an experiment)
//! can share the cluster. The clock never moves while a caller is busy or waiting for something
//! else (a cache flush), so everything a caller would start at one instant is started before the
//! clock moves.
//! This relies on how callers wait: each polls the futures of its jobs until one completes (the
//! coordinator's `InFlight::next`, an experiment's batches). A finished test batch also wakes the
//! future of the job that finishes first: an experiment's seed ends with its test phase, and with
//! it the polls that would wake the seeds still waiting (a finished evaluation batch does not, as
//! its search may flush the cache before it starts its next jobs).

use std::collections::VecDeque;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::task::{Poll, Waker};

use cursus_common::agent::codec::encode_policy;
use cursus_common::curriculum::Curriculum;
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::{NodeRecord, NodeResult};
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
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

/// What a simulated cluster answers, and how long each answer takes. `Err` is a message naming
/// why the job is not in the recording.
pub trait Recording: Send + Sync {
    /// The recorded result of an evaluation job and its virtual seconds.
    fn evaluation(&self, job: &EvaluationJob) -> Result<RecordedNode, String>;
    /// The recorded outcome of a test job and its virtual seconds.
    fn test(&self, job: &TestJob) -> Result<(TestOutcome, f64), String>;
}

/// One recorded search tree (every node of one run seed), answered by curriculum; it holds no
/// test phase.
impl Recording for FxHashMap<Curriculum, RecordedNode> {
    fn evaluation(&self, job: &EvaluationJob) -> Result<RecordedNode, String> {
        self.get(&job.node)
            .copied()
            .ok_or_else(|| "the node is not in the recorded tree".to_string())
    }

    fn test(&self, _: &TestJob) -> Result<(TestOutcome, f64), String> {
        Err("the recorded tree holds node evaluations only, no test phase".to_string())
    }
}

/// One job on the virtual clock.
#[derive(Debug)]
struct Job {
    node: Curriculum,
    seconds: f64,
    /// When it finishes, once a worker has taken it.
    finishes_at: Option<f64>,
    done: bool,
    /// The future waiting for it, once it has been polled.
    waker: Option<Waker>,
}

/// The clock and the workers.
#[derive(Debug, Default)]
struct ClusterState {
    now: f64,
    jobs: Vec<Job>,
    /// Indices of queued jobs, in start order.
    queue: VecDeque<usize>,
    /// Indices of running jobs.
    running: Vec<usize>,
    /// Virtual time at which each node's evaluation finished (its last one).
    finished_at: FxHashMap<Curriculum, f64>,
    /// Virtual worker-seconds spent.
    busy_seconds: f64,
    /// Jobs queued plus jobs completed so far: a caller completes its job only after a poll of
    /// everyone else that could run found nothing more to start (see [`SimulatedCluster`]).
    activity: u64,
}

impl ClusterState {
    /// The running job that finishes first (ties: the one started first).
    fn first_to_finish(&self) -> Option<usize> {
        self.running.iter().copied().min_by(|&a, &b| {
            let (ta, tb) = (self.jobs[a].finishes_at, self.jobs[b].finishes_at);
            ta.partial_cmp(&tb).expect("finite times").then(a.cmp(&b))
        })
    }

    /// Wakes the future waiting for the running job that finishes first, if it waits.
    fn wake_first(&mut self) {
        if let Some(first) = self.first_to_finish() {
            if let Some(waker) = self.jobs[first].waker.take() {
                waker.wake();
            }
        }
    }

    /// Free workers take queued jobs at the current time.
    fn assign(&mut self, workers: usize) {
        while self.running.len() < workers {
            let Some(index) = self.queue.pop_front() else {
                return;
            };
            let seconds = self.jobs[index].seconds;
            self.jobs[index].finishes_at = Some(self.now + seconds);
            self.busy_seconds += seconds;
            self.running.push(index);
        }
    }

    /// Completes the running job `index`: the clock moves to its finish time.
    fn complete(&mut self, index: usize, workers: usize, evaluation: bool) {
        let finishes_at = self.jobs[index].finishes_at.expect("running");
        self.now = finishes_at;
        self.running.retain(|&running| running != index);
        self.jobs[index].done = true;
        self.activity += 1;
        if evaluation {
            let node = self.jobs[index].node.clone();
            self.finished_at.insert(node, finishes_at);
        }
        self.assign(workers);
    }
}

/// W simulated workers over a recording.
pub struct SimulatedCluster<R> {
    workers: usize,
    recording: Arc<R>,
    /// The encoded policy every node returns.
    policy: Arc<Vec<u8>>,
    state: Mutex<ClusterState>,
}

/// The virtual figures of one simulated search.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterClock {
    /// Virtual time when the last job finished.
    pub now: f64,
    /// When each evaluated node finished.
    pub finished_at: FxHashMap<Curriculum, f64>,
    /// Worker-seconds spent.
    pub busy_seconds: f64,
}

impl<R: Recording> SimulatedCluster<R> {
    /// `workers` (≥ 1) simulated workers over `recording`, each node answered with `policy` (an
    /// encoded child policy of the recording's task set).
    pub fn new(workers: usize, recording: Arc<R>, policy: Arc<Vec<u8>>) -> Self {
        SimulatedCluster {
            workers: workers.max(1),
            recording,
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

    /// Queues a job of `seconds` now and lets free workers take queued jobs; returns its index.
    fn queue(&self, node: Curriculum, seconds: f64) -> usize {
        let mut state = self.state.lock().expect("cluster lock");
        let index = state.jobs.len();
        state.jobs.push(Job {
            node,
            seconds,
            finishes_at: None,
            done: false,
            waker: None,
        });
        state.queue.push_back(index);
        state.activity += 1;
        state.assign(self.workers);
        index
    }

    /// Completes `indices` on the clock: ready once every one is done (see the module docs).
    fn finish(
        &self,
        indices: Vec<usize>,
        evaluation: bool,
    ) -> impl Future<Output = ()> + Send + '_ {
        // The activity count at which this future found one of its jobs the first to finish.
        let mut armed = None;
        std::future::poll_fn(move |context| {
            let mut state = self.state.lock().expect("cluster lock");
            loop {
                if indices.iter().all(|&index| state.jobs[index].done) {
                    if !evaluation {
                        state.wake_first();
                    }
                    return Poll::Ready(());
                }
                let first = state
                    .first_to_finish()
                    .expect("a job of ours is running or queued");
                if indices.contains(&first) {
                    if armed != Some(state.activity) {
                        // Let every other caller that can run now start its jobs first.
                        armed = Some(state.activity);
                        context.waker().wake_by_ref();
                        return Poll::Pending;
                    }
                    state.complete(first, self.workers, evaluation);
                    continue;
                }
                for &index in &indices {
                    if !state.jobs[index].done {
                        state.jobs[index].waker = Some(context.waker().clone());
                    }
                }
                state.wake_first();
                return Poll::Pending;
            }
        })
    }
}

/// The encoded child policy a simulated cluster answers every node with: the root's, evaluated
/// once for real, so that it is of the task set's kind and shape and passes the driver's check.
pub fn root_child_policy(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
) -> Result<Arc<Vec<u8>>, cursus_common::evaluation::EvaluationError> {
    let tasks = &task_set.tasks;
    let root = tasks.evaluate(settings, &Curriculum::root(), &tasks.fresh_policy(), 0)?;
    Ok(Arc::new(encode_policy(&root.child_policy)))
}

/// An error naming the job the recording cannot answer.
fn not_recorded(node: &Curriculum, message: String) -> EvaluatorError {
    EvaluatorError::Remote {
        node: node.clone(),
        worker: "simulated".to_string(),
        message,
    }
}

impl<R: Recording> Evaluator for SimulatedCluster<R> {
    /// Queues the jobs now (the driver's start time); the future completes once every one has
    /// completed on the virtual clock.
    fn evaluate(
        &self,
        jobs: Vec<EvaluationJob>,
    ) -> impl Future<Output = Result<Vec<NodeRecord>, EvaluatorError>> + Send {
        let recorded: Result<Vec<(Curriculum, NodeResult, usize)>, EvaluatorError> = jobs
            .iter()
            .map(|job| {
                let recorded = self
                    .recording
                    .evaluation(job)
                    .map_err(|message| not_recorded(&job.node, message))?;
                let index = self.queue(job.node.clone(), recorded.seconds);
                Ok((job.node.clone(), recorded.result, index))
            })
            .collect();
        async move {
            let recorded = recorded?;
            self.finish(recorded.iter().map(|(_, _, index)| *index).collect(), true)
                .await;
            Ok(recorded
                .into_iter()
                .map(|(_, result, _)| NodeRecord {
                    result,
                    policy: Arc::clone(&self.policy),
                })
                .collect())
        }
    }

    /// Queues the test jobs now; the future completes once every one has completed.
    fn test(
        &self,
        jobs: Vec<TestJob>,
    ) -> impl Future<Output = Result<Vec<TestOutcome>, EvaluatorError>> + Send {
        let recorded: Result<Vec<(TestOutcome, usize)>, EvaluatorError> = jobs
            .iter()
            .map(|job| {
                let (outcome, seconds) = self
                    .recording
                    .test(job)
                    .map_err(|message| not_recorded(&job.node, message))?;
                Ok((outcome, self.queue(job.node.clone(), seconds)))
            })
            .collect();
        async move {
            let recorded = recorded?;
            self.finish(recorded.iter().map(|(_, index)| *index).collect(), false)
                .await;
            Ok(recorded.into_iter().map(|(outcome, _)| outcome).collect())
        }
    }

    fn parallelism(&self) -> usize {
        self.workers
    }
}
