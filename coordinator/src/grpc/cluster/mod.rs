//! The cluster state: live workers, the job queue, heartbeats and reassignment. [`ClusterState`]
//! is pure and synchronous (time is passed in); [`Cluster`] wraps it in a mutex and adds the long
//! poll. Both the gRPC service and the [`GrpcEvaluator`](super::evaluator::GrpcEvaluator) talk to
//! it, and tests drive it directly under `tokio::time::pause()`.
//!
//! Rules: a job goes to the first polling worker; a worker not heard from (any call) for the
//! timeout is dead and its jobs go back to the front of the queue; a leaving worker's unfinished
//! jobs are requeued at once.
//!
//! Attempts (design.md §6.1): holding a job is an attempt at it. An attempt fails when its worker
//! reports that the evaluation failed ([`ClusterState::fail`]), when it runs past the evaluation
//! deadline ([`ClusterState::overdue`]; the holder is then told to abandon the job in its
//! heartbeat replies, [`ClusterState::heartbeat`]), or when the worker holding it is lost
//! ([`ClusterState::expire`]) or dropped for invalid results. A failed attempt queues the job
//! again at the front, for a worker that has not failed it — the one that failed it gets it back
//! only when no other serving worker is left that has not — until [`MAX_FAILED_ATTEMPTS`]
//! attempts have failed; then the job's outcome is a [`NodeFailure`] naming each cause, and it
//! ends the run. A hand-back, a leave and a refused result are not attempts.
//!
//! Results: only a worker the job was assigned to (its holder, or a former holder whose job was
//! reassigned) can complete it; any other worker is refused ([`CompleteError::NotHolder`]), and a
//! job id never issued is [`CompleteError::UnknownJob`]. The first result wins; a later one from a
//! (former) holder is a duplicate, dropped ([`Completion::Dropped`]). A result whose numbers are
//! invalid is refused ([`ClusterState::refuse`]): its job goes back to the front of the queue, for
//! another worker first (the refused worker gets it again only when nothing else is queued), and a
//! worker refused [`MAX_INVALID_RESULTS`] times is dropped like a dead one.
//!
//! A job held ahead (design.md §10): a worker whose slots are all busy may take one job more,
//! to start the moment a slot frees ([`ClusterState::poll_for`] with `ahead`). It is granted only
//! while the queue holds more jobs than the other workers have slots, one per worker. Held
//! ahead, a job is not yet an attempt: when the worker reports on one of its running jobs (a
//! result, a failure, a hand-back: [`ClusterState::slot_freed`]) the job held ahead runs, and its
//! attempt starts then; a worker lost or dropped holding it queues it again uncounted, and one
//! held ahead past the evaluation deadline is taken back, uncounted, and abandoned.
//!
//! Ids are not guessable ([`ids`]).
//!
//! Layout: this file holds the state, the workers, the policies and the results; [`queue`]
//! (submit, poll, hand-back, leave, requeue), [`failures`] (the rules above: refused results,
//! failed evaluations, lost and dropped workers, overdue attempts) and [`ids`] add to
//! [`ClusterState`] from their own files.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use cursus_common::curriculum::Curriculum;
use rustc_hash::{FxHashMap, FxHashSet};
use tokio::sync::{oneshot, Notify};
use tokio::time::Instant;

use super::attempts::{AttemptFailure, FailedAttempt, NodeFailure};
use super::held_policies::HeldPolicies;
use crate::evaluator::EvaluatorError;
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::NodeRecord;

pub mod failures;
pub mod ids;
pub mod queue;

use ids::IdSource;
pub use ids::{JobId, WorkerId};

/// Invalid results after which a worker is dropped (its jobs requeued; its next call is refused
/// as from an unknown worker).
pub const MAX_INVALID_RESULTS: u32 = 3;

/// The most slots one worker's registration counts for (a worker may claim any number).
const MAX_COUNTED_SLOTS: usize = 1024;

/// Failed attempts at one job after which its failure is final (the first attempt and two
/// retries, on other workers where there are any).
pub const MAX_FAILED_ATTEMPTS: usize = 3;

/// The default evaluation deadline: 30 minutes (design.md §6.1 says why).
pub const DEFAULT_EVALUATION_TIMEOUT: Duration = Duration::from_secs(1800);

/// How many completed jobs are remembered (with their holders) to tell a late duplicate from a
/// result for a job the sender never held.
const REMEMBERED_COMPLETIONS: usize = 1 << 16;

/// What a job asks of its worker (design.md §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobKind {
    /// A node evaluation (design.md §3): the answer is a [`NodeRecord`].
    Evaluate,
    /// The test phase of the policy sent as the parent (design.md §8): the answer is a
    /// [`TestOutcome`].
    Test,
}

/// What a worker needs to run one job: a node evaluation, or a test phase.
#[derive(Debug)]
pub struct JobSpec {
    /// What the job asks for.
    pub kind: JobKind,
    /// The node (of a test job: the node whose policy is tested).
    pub node: Curriculum,
    /// The node as log lines name it, `[a,b]`.
    pub label: String,
    /// The node seed.
    pub seed: u64,
    /// The parent policy's bytes (of a test job: the policy to test).
    pub parent_policy: Arc<Vec<u8>>,
    /// Their digest (hex SHA-256).
    pub parent_digest: String,
    /// The settings to evaluate with instead of the run's (design.md §5.2.7); `None` = the run's.
    pub settings: Option<cursus_common::settings::EvaluationSettings>,
}

/// What a finished job gives back, by its [`JobKind`].
#[derive(Debug, Clone, PartialEq)]
pub enum JobOutput {
    /// A node evaluation's record.
    Evaluated(NodeRecord),
    /// A test phase's outcome.
    Tested(TestOutcome),
}

impl From<NodeRecord> for JobOutput {
    fn from(record: NodeRecord) -> Self {
        JobOutput::Evaluated(record)
    }
}

/// The end of a job: its output, or why it failed.
pub type JobOutcome = Result<JobOutput, EvaluatorError>;

/// What a poll returns.
#[derive(Debug)]
pub enum Poll {
    /// A job for the worker.
    Job(JobId, Arc<JobSpec>),
    /// Nothing to do now.
    Empty,
    /// The worker is not registered (the coordinator restarted, or declared it dead).
    UnknownWorker,
    /// The run is over.
    Finished,
}

/// What happened to a submitted result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Completion {
    /// The first result for the job: it goes to the evaluator.
    Accepted,
    /// The job was completed already (the sender held it before it was reassigned): dropped.
    Dropped,
}

/// Why a worker may not complete (or report on) a job.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CompleteError {
    /// The worker is not registered (restarted coordinator, declared dead, or dropped).
    #[error("unknown worker")]
    UnknownWorker,
    /// No such job was ever issued (or it was abandoned, or completed long ago).
    #[error("unknown job")]
    UnknownJob,
    /// The job exists but was never assigned to this worker.
    #[error("the job is not assigned to this worker")]
    NotHolder,
}

/// Where a job stands for the worker that reports on it ([`ClusterState::holding`]).
#[derive(Debug)]
pub enum Holding {
    /// Pending and held (now or before) by the worker: its spec and how long it has run.
    Pending(Arc<JobSpec>, Duration),
    /// Completed already, and the worker held it: its result would be a duplicate.
    Done,
}

/// What refusing an invalid result did ([`ClusterState::refuse`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused {
    /// The job's label, if it was requeued (it was pending and held by the worker).
    pub requeued: Option<String>,
    /// Invalid results from this worker so far.
    pub strikes: u32,
    /// Set when the worker was dropped for it: the labels of its other jobs, requeued.
    pub dropped: Option<Vec<String>>,
}

/// A worker declared dead by [`ClusterState::expire`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LostWorker {
    /// Its id.
    pub id: WorkerId,
    /// Its name.
    pub name: String,
    /// Labels of the jobs it held, now requeued (each counted as a failed attempt).
    pub requeued: Vec<String>,
    /// Labels of the jobs it held whose last attempt this was: each ended with a [`NodeFailure`].
    pub failed: Vec<String>,
}

/// What a failed attempt did to its job.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Attempted {
    /// Queued again for another attempt: the job's label and its failed attempts so far.
    Retried {
        /// The job's label.
        label: String,
        /// Failed attempts so far.
        attempts: usize,
    },
    /// Not an attempt: the job was held ahead of its worker's slots and never started (design.md
    /// §10); queued again, its failed attempts unchanged.
    NotStarted {
        /// The job's label.
        label: String,
    },
    /// The last attempt ([`MAX_FAILED_ATTEMPTS`]): the job ended with a [`NodeFailure`].
    Final {
        /// The job's label.
        label: String,
    },
    /// Not counted: the worker is a former holder, and another attempt runs now (its own
    /// attempt was counted when it was taken from it).
    Superseded {
        /// The job's label.
        label: String,
    },
}

/// A job taken from its holder because it ran past the evaluation deadline
/// ([`ClusterState::overdue`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Overdue {
    /// The job's id.
    pub job: JobId,
    /// The holder's name.
    pub worker: String,
    /// What the failed attempt did.
    pub attempted: Attempted,
}

/// Counts for the status line and the metrics endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClusterCounts {
    /// Registered, live workers that serve the run's domain.
    pub workers_alive: usize,
    /// The evaluation slots of those workers: how many evaluations they run at once.
    pub slots_alive: usize,
    /// Jobs waiting for a worker, or for a slot of the worker that holds them ahead (design.md
    /// §10: not started yet).
    pub queued: usize,
    /// Jobs running on a worker.
    pub running: usize,
    /// Jobs completed since start.
    pub completed: u64,
    /// Failed attempts since start (design.md §6.1: a failed evaluation, an attempt past the
    /// evaluation deadline, a job whose worker was lost or dropped).
    pub failed_attempts: u64,
    /// Workers lost (silent for the worker timeout) or dropped (for invalid results) since start.
    pub workers_lost: u64,
}

#[derive(Debug)]
struct WorkerEntry {
    name: String,
    /// False for a worker that does not serve the run's domain: it is kept (and may say so in
    /// its log) but gets no jobs and does not count as alive for the run.
    serves_run: bool,
    /// Evaluations it runs at once (its registration's `slots`, at least 1).
    slots: usize,
    last_seen: Instant,
    running: FxHashSet<JobId>,
    /// The job among `running` held ahead of its slots, not started yet (design.md §10).
    ahead: Option<JobId>,
    holds: HeldPolicies,
    invalid_results: u32,
    /// Jobs taken from it past their deadline, to abandon; true once a heartbeat reply said so.
    abandon: FxHashMap<JobId, bool>,
    /// The domains a worker that does not serve the run declared (for the no-worker message).
    other_domains: Vec<String>,
}

#[derive(Debug)]
struct JobEntry {
    spec: Arc<JobSpec>,
    /// Submission number: requeued jobs go back in this order.
    number: u64,
    assigned: Option<(WorkerId, Instant)>,
    /// Every worker the job was assigned to, the current holder included.
    holders: Vec<WorkerId>,
    /// Workers whose result for this job was refused as invalid.
    refused: Vec<WorkerId>,
    /// Each failed attempt in order, with its worker's id (a worker appears once per attempt).
    failures: Vec<(WorkerId, FailedAttempt)>,
    reply: oneshot::Sender<JobOutcome>,
}

/// The pure cluster state.
#[derive(Debug)]
pub struct ClusterState {
    incarnation: String,
    timeout: Duration,
    evaluation_timeout: Duration,
    ids: IdSource,
    next_job: u64,
    workers: FxHashMap<WorkerId, WorkerEntry>,
    jobs: FxHashMap<JobId, JobEntry>,
    queue: VecDeque<JobId>,
    /// Completed jobs and their holders, oldest first in `done_order`.
    done: FxHashMap<JobId, Vec<WorkerId>>,
    done_order: VecDeque<JobId>,
    policies: FxHashMap<String, (Arc<Vec<u8>>, usize)>,
    finished: bool,
    completed: u64,
    failed_attempts: u64,
    workers_lost: u64,
}

impl ClusterState {
    /// An empty cluster; workers silent for `timeout` are dead, attempts past
    /// [`DEFAULT_EVALUATION_TIMEOUT`] are overdue. `incarnation` prefixes ids.
    pub fn new(incarnation: String, timeout: Duration) -> Self {
        ClusterState {
            incarnation,
            timeout,
            evaluation_timeout: DEFAULT_EVALUATION_TIMEOUT,
            ids: IdSource::new(),
            next_job: 0,
            workers: FxHashMap::default(),
            jobs: FxHashMap::default(),
            queue: VecDeque::new(),
            done: FxHashMap::default(),
            done_order: VecDeque::new(),
            policies: FxHashMap::default(),
            finished: false,
            completed: 0,
            failed_attempts: 0,
            workers_lost: 0,
        }
    }

    /// This cluster with attempts overdue after `evaluation_timeout` (the evaluation deadline).
    pub fn with_evaluation_timeout(mut self, evaluation_timeout: Duration) -> Self {
        self.evaluation_timeout = evaluation_timeout;
        self
    }

    /// Registers a worker with one slot that serves the run's domain; returns its id.
    pub fn register(&mut self, name: &str, now: Instant) -> WorkerId {
        self.register_as(name, true, 1, now)
    }

    /// Registers a worker running `slots` evaluations at once (at least 1 is counted), serving
    /// the run's domain or not (one that does not gets no jobs).
    pub fn register_as(
        &mut self,
        name: &str,
        serves_run: bool,
        slots: u32,
        now: Instant,
    ) -> WorkerId {
        let id = format!("{}-w{}", self.incarnation, self.ids.next(b'w'));
        self.workers.insert(
            id.clone(),
            WorkerEntry {
                name: name.to_string(),
                serves_run,
                slots: (slots as usize).clamp(1, MAX_COUNTED_SLOTS),
                last_seen: now,
                running: FxHashSet::default(),
                ahead: None,
                holds: HeldPolicies::default(),
                invalid_results: 0,
                abandon: FxHashMap::default(),
                other_domains: Vec::new(),
            },
        );
        id
    }

    /// Records the domains a worker that does not serve the run declared.
    pub fn note_other_domains(&mut self, worker: &str, domains: Vec<String>) {
        if let Some(entry) = self.workers.get_mut(worker) {
            entry.other_domains = domains;
        }
    }

    /// The registered workers that do not serve the run, each as its name and the domains it
    /// declared, by name.
    pub fn bystanders(&self) -> Vec<(String, Vec<String>)> {
        let mut bystanders: Vec<(String, Vec<String>)> = self
            .workers
            .values()
            .filter(|worker| !worker.serves_run)
            .map(|worker| (worker.name.clone(), worker.other_domains.clone()))
            .collect();
        bystanders.sort();
        bystanders
    }

    /// Records that a worker was heard from; false if it is unknown.
    pub fn touch(&mut self, worker: &str, now: Instant) -> bool {
        match self.workers.get_mut(worker) {
            Some(entry) => {
                entry.last_seen = now;
                true
            }
            None => false,
        }
    }

    /// A heartbeat from `worker`, which runs `running` now: the jobs it must abandon (taken from
    /// it past their deadline), or `None` if the worker is unknown. A job is listed until a reply
    /// has listed it and the worker no longer reports it as running (a lost reply is repeated).
    pub fn heartbeat(
        &mut self,
        worker: &str,
        running: &[String],
        now: Instant,
    ) -> Option<Vec<JobId>> {
        let entry = self.workers.get_mut(worker)?;
        entry.last_seen = now;
        entry
            .abandon
            .retain(|job, told| !*told || running.iter().any(|id| id == job));
        let mut abandon: Vec<JobId> = entry
            .abandon
            .iter_mut()
            .map(|(job, told)| {
                *told = true;
                job.clone()
            })
            .collect();
        abandon.sort();
        Some(abandon)
    }

    /// A worker's name (for logs), if known.
    pub fn worker_name(&self, worker: &str) -> Option<&str> {
        self.workers.get(worker).map(|entry| entry.name.as_str())
    }

    /// Whether `worker` must be sent the policy `digest` (it is not believed to hold it); from
    /// now on it is believed to hold it. Unknown workers need everything.
    pub fn needs_policy(&mut self, worker: &str, digest: &str) -> bool {
        self.workers
            .get_mut(worker)
            .is_none_or(|entry| entry.holds.insert(digest))
    }

    /// Records that `worker` holds the policy `digest` (it produced it).
    pub fn note_held(&mut self, worker: &str, digest: &str) {
        if let Some(entry) = self.workers.get_mut(worker) {
            entry.holds.insert(digest);
        }
    }

    /// A policy a pending job needs, by digest.
    pub fn policy(&self, digest: &str) -> Option<Arc<Vec<u8>>> {
        self.policies.get(digest).map(|(bytes, _)| bytes.clone())
    }

    /// Where job `job` stands for `worker`, which reports on it: an error unless the worker is
    /// registered and the job was assigned to it (now or before).
    pub fn holding(&self, worker: &str, job: &str, now: Instant) -> Result<Holding, CompleteError> {
        Ok(match self.pending_for(worker, job)? {
            Some(entry) => {
                let elapsed = entry
                    .assigned
                    .as_ref()
                    .map_or(Duration::ZERO, |(_, since)| {
                        now.saturating_duration_since(*since)
                    });
                Holding::Pending(entry.spec.clone(), elapsed)
            }
            None => Holding::Done,
        })
    }

    /// The pending job `job` if `worker` holds or held it, `None` if it held it and the job is
    /// done, or why `worker` may not report on it.
    fn pending_for(&self, worker: &str, job: &str) -> Result<Option<&JobEntry>, CompleteError> {
        if !self.workers.contains_key(worker) {
            return Err(CompleteError::UnknownWorker);
        }
        let held_by = |holders: &[WorkerId]| holders.iter().any(|holder| holder == worker);
        if let Some(entry) = self.jobs.get(job) {
            return if held_by(&entry.holders) {
                Ok(Some(entry))
            } else {
                Err(CompleteError::NotHolder)
            };
        }
        match self.done.get(job) {
            Some(holders) if held_by(holders) => Ok(None),
            Some(_) => Err(CompleteError::NotHolder),
            None => Err(CompleteError::UnknownJob),
        }
    }

    /// Delivers a job's outcome from `worker`, which must hold or have held the job
    /// ([`ClusterState::holding`]). The first result wins; later ones are dropped.
    pub fn complete(
        &mut self,
        worker: &str,
        job_id: &str,
        outcome: JobOutcome,
    ) -> Result<Completion, CompleteError> {
        if self.pending_for(worker, job_id)?.is_none() {
            return Ok(Completion::Dropped);
        }
        self.end_job(job_id, outcome);
        Ok(Completion::Accepted)
    }

    /// Ends the pending job `job_id` with `outcome`: it leaves its holders and the queue, and is
    /// remembered as done.
    fn end_job(&mut self, job_id: &str, outcome: JobOutcome) {
        let (job_id, job) = self.jobs.remove_entry(job_id).expect("a pending job");
        for holder in &job.holders {
            if let Some(entry) = self.workers.get_mut(holder) {
                entry.running.remove(&job_id);
                if entry.ahead.as_ref() == Some(&job_id) {
                    entry.ahead = None;
                }
            }
        }
        self.queue.retain(|queued| *queued != job_id);
        self.release_policy(&job.spec.parent_digest);
        self.completed += 1;
        self.remember_done(job_id, job.holders);
        // The evaluator may have given up on the job (run failed): nothing to deliver then.
        let _ = job.reply.send(outcome);
    }

    fn remember_done(&mut self, job_id: JobId, holders: Vec<WorkerId>) {
        if self.done_order.len() == REMEMBERED_COMPLETIONS {
            if let Some(oldest) = self.done_order.pop_front() {
                self.done.remove(&oldest);
            }
        }
        self.done_order.push_back(job_id.clone());
        self.done.insert(job_id, holders);
    }

    /// Drops every pending job (the evaluator gave up).
    pub fn abandon_all(&mut self) {
        for (_, job) in self.jobs.drain() {
            drop(job);
        }
        self.queue.clear();
        self.policies.clear();
        for entry in self.workers.values_mut() {
            entry.running.clear();
            entry.ahead = None;
        }
    }

    /// `worker` reports on its job `job` (a result, a failure or a hand-back): the slot that ran
    /// it is free, so the job it holds ahead, if another, runs now and its attempt starts (the
    /// worker starts it before it reports). Call it before the report itself is applied.
    pub fn slot_freed(&mut self, worker: &str, job: &str, now: Instant) {
        let Some(entry) = self.workers.get_mut(worker) else {
            return;
        };
        let Some(ahead) = entry.ahead.take() else {
            return;
        };
        if ahead == job {
            // A report on the job held ahead itself: it ran (its start went unreported).
            return;
        }
        if let Some((holder, since)) = self
            .jobs
            .get_mut(&ahead)
            .and_then(|entry| entry.assigned.as_mut())
        {
            if holder == worker {
                *since = now;
            }
        }
    }

    /// The job `worker` holds ahead of its slots, if any.
    pub fn held_ahead(&self, worker: &str) -> Option<&str> {
        self.workers.get(worker)?.ahead.as_deref()
    }

    fn release_policy(&mut self, digest: &str) {
        if let Some((_, count)) = self.policies.get_mut(digest) {
            *count -= 1;
            if *count == 0 {
                self.policies.remove(digest);
            }
        }
    }

    /// Marks the run over: polls answer [`Poll::Finished`] from now on.
    pub fn finish(&mut self) {
        self.finished = true;
    }

    /// True once [`ClusterState::finish`] was called.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// Labels of the jobs waiting in the queue, in queue order, at most `limit`.
    pub fn queued_labels(&self, limit: usize) -> Vec<String> {
        self.queue
            .iter()
            .filter_map(|id| self.jobs.get(id))
            .filter(|job| job.assigned.is_none())
            .take(limit)
            .map(|job| job.spec.label.clone())
            .collect()
    }

    /// Counts for the status line and the metrics endpoint.
    pub fn counts(&self) -> ClusterCounts {
        let held_ahead = self
            .workers
            .values()
            .filter(|worker| worker.ahead.is_some())
            .count();
        let running = self
            .jobs
            .values()
            .filter(|job| job.assigned.is_some())
            .count()
            .saturating_sub(held_ahead);
        ClusterCounts {
            workers_alive: self.workers.values().filter(|w| w.serves_run).count(),
            slots_alive: self
                .workers
                .values()
                .filter(|w| w.serves_run)
                .map(|w| w.slots)
                .sum(),
            queued: self.jobs.len() - running,
            running,
            completed: self.completed,
            failed_attempts: self.failed_attempts,
            workers_lost: self.workers_lost,
        }
    }
}

/// The shared cluster: [`ClusterState`] behind a mutex, plus a wake-up for long polls.
#[derive(Debug)]
pub struct Cluster {
    state: Mutex<ClusterState>,
    work_available: Notify,
}

impl Cluster {
    /// A new, empty cluster (with the default evaluation deadline).
    pub fn new(incarnation: String, timeout: Duration) -> Arc<Self> {
        Self::of(ClusterState::new(incarnation, timeout))
    }

    /// A cluster over `state`.
    pub fn of(state: ClusterState) -> Arc<Self> {
        Arc::new(Cluster {
            state: Mutex::new(state),
            work_available: Notify::new(),
        })
    }

    /// Runs `f` on the state; wakes pollers afterwards if `f` may have queued work.
    pub fn with<T>(&self, f: impl FnOnce(&mut ClusterState) -> T) -> T {
        let mut state = self.state.lock().expect("cluster lock poisoned");
        let queued_before = state.queue.len();
        let was_finished = state.finished;
        let value = f(&mut state);
        let wake = state.queue.len() > queued_before || state.finished != was_finished;
        drop(state);
        if wake {
            self.work_available.notify_waiters();
        }
        value
    }

    /// Waits up to `wait` for a job for `worker`.
    pub async fn poll(&self, worker: &str, wait: Duration) -> Poll {
        self.poll_for(worker, wait, false).await
    }

    /// [`Cluster::poll`], or with `ahead` for a job to hold ahead of the worker's slots
    /// ([`ClusterState::poll_for`]).
    pub async fn poll_for(&self, worker: &str, wait: Duration, ahead: bool) -> Poll {
        let deadline = Instant::now() + wait;
        loop {
            let notified = self.work_available.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            match self.with(|state| state.poll_for(worker, Instant::now(), ahead)) {
                Poll::Empty => {}
                other => return other,
            }
            if Instant::now() >= deadline {
                // No wait left (a request for a job held ahead waits none): answer now, not at
                // the timer's next tick, up to a millisecond later.
                return Poll::Empty;
            }
            if tokio::time::timeout_at(deadline, notified).await.is_err() {
                return Poll::Empty;
            }
        }
    }
}

#[cfg(test)]
mod tests;
