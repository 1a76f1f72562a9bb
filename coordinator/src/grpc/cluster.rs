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
//! Ids are not guessable: worker and job ids carry 128 bits of SipHash (std's `RandomState`,
//! keyed from the OS's randomness once per cluster) of a counter, so a token holder cannot name
//! another worker's job. Jobs keep their submission number separately, for requeue order.

use std::collections::VecDeque;
use std::hash::{BuildHasher, RandomState};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use cursus_common::curriculum::Curriculum;
use rustc_hash::{FxHashMap, FxHashSet};
use tokio::sync::{oneshot, Notify};
use tokio::time::Instant;

use super::attempts::{AttemptFailure, FailedAttempt, NodeFailure};
use super::held_policies::HeldPolicies;
use crate::evaluator::EvaluatorError;
use cursus_common::node_result::NodeRecord;

/// A worker's id, unique across coordinator restarts (it starts with the incarnation), with 128
/// random bits.
pub type WorkerId = String;
/// A job's id: 128 random bits in hex.
pub type JobId = String;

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

/// What a worker needs to run one node evaluation.
#[derive(Debug)]
pub struct JobSpec {
    /// The node.
    pub node: Curriculum,
    /// The node as log lines name it, `[a,b]`.
    pub label: String,
    /// The node seed.
    pub seed: u64,
    /// The parent policy's bytes.
    pub parent_policy: Arc<Vec<u8>>,
    /// Their digest (hex SHA-256).
    pub parent_digest: String,
    /// The settings to evaluate with instead of the run's (design.md §5.2.7); `None` = the run's.
    pub settings: Option<cursus_common::settings::EvaluationSettings>,
}

/// The end of a job: the node's record, or why it failed.
pub type JobOutcome = Result<NodeRecord, EvaluatorError>;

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

/// Counts for the status line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClusterCounts {
    /// Registered, live workers that serve the run's domain.
    pub workers_alive: usize,
    /// The evaluation slots of those workers: how many evaluations they run at once.
    pub slots_alive: usize,
    /// Jobs waiting for a worker.
    pub queued: usize,
    /// Jobs running on a worker.
    pub running: usize,
    /// Jobs completed since start.
    pub completed: u64,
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

/// 128-bit ids from SipHash keyed by the OS's randomness (see the module header).
#[derive(Debug)]
struct IdSource {
    key: RandomState,
    counter: u64,
}

impl IdSource {
    fn new() -> Self {
        IdSource {
            key: RandomState::new(),
            counter: 0,
        }
    }

    fn next(&mut self, kind: u8) -> String {
        self.counter += 1;
        let high = self.key.hash_one((kind, self.counter, 0u8));
        let low = self.key.hash_one((kind, self.counter, 1u8));
        format!("{high:016x}{low:016x}")
    }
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

    /// Queues a job; the receiver gets its outcome.
    pub fn submit(&mut self, spec: JobSpec) -> (JobId, oneshot::Receiver<JobOutcome>) {
        self.next_job += 1;
        let id = self.ids.next(b'j');
        let (reply, receiver) = oneshot::channel();
        self.policies
            .entry(spec.parent_digest.clone())
            .or_insert_with(|| (spec.parent_policy.clone(), 0))
            .1 += 1;
        self.jobs.insert(
            id.clone(),
            JobEntry {
                spec: Arc::new(spec),
                number: self.next_job,
                assigned: None,
                holders: Vec::new(),
                refused: Vec::new(),
                failures: Vec::new(),
                reply,
            },
        );
        self.queue.push_back(id.clone());
        (id, receiver)
    }

    /// The next job for `worker`, if any: among the queued jobs it may take (not one it failed
    /// while another serving worker has not), the first whose result from this worker was not
    /// refused before, else the first.
    pub fn poll(&mut self, worker: &str, now: Instant) -> Poll {
        if self.finished {
            return Poll::Finished;
        }
        if !self.touch(worker, now) {
            return Poll::UnknownWorker;
        }
        if !self.workers[worker].serves_run {
            return Poll::Empty;
        }
        let jobs = &self.jobs;
        self.queue.retain(|id| jobs.contains_key(id));
        let mut first_takeable = None;
        let mut position = None;
        for (index, id) in self.queue.iter().enumerate() {
            let job = &self.jobs[id];
            if !self.may_take(worker, job) {
                continue;
            }
            first_takeable.get_or_insert(index);
            if !job.refused.iter().any(|refused| refused == worker) {
                position = Some(index);
                break;
            }
        }
        let Some(position) = position.or(first_takeable) else {
            return Poll::Empty;
        };
        let Some(job_id) = self.queue.remove(position) else {
            return Poll::Empty;
        };
        let job = self.jobs.get_mut(&job_id).expect("kept above");
        job.assigned = Some((worker.to_string(), now));
        if !job.holders.iter().any(|holder| holder == worker) {
            job.holders.push(worker.to_string());
        }
        let spec = job.spec.clone();
        self.workers
            .get_mut(worker)
            .expect("touched above")
            .running
            .insert(job_id.clone());
        Poll::Job(job_id, spec)
    }

    /// Whether `worker` may take `job`: yes, unless it failed the job before and another serving
    /// worker is registered that has not.
    fn may_take(&self, worker: &str, job: &JobEntry) -> bool {
        let failed = |id: &str| job.failures.iter().any(|(failed, _)| failed == id);
        !failed(worker)
            || !self
                .workers
                .iter()
                .any(|(id, entry)| entry.serves_run && id != worker && !failed(id))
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

    /// Refuses `worker`'s invalid result for `job_id`: if the worker holds the job it is requeued
    /// at the front (for another worker first), and the worker earns a strike; at
    /// [`MAX_INVALID_RESULTS`] it is dropped and its other jobs are requeued. Call it only for a
    /// job the worker holds or held ([`ClusterState::holding`]).
    pub fn refuse(&mut self, worker: &str, job_id: &str) -> Refused {
        let mut requeued = None;
        if let Some(job) = self.jobs.get_mut(job_id) {
            if !job.refused.iter().any(|refused| refused == worker) {
                job.refused.push(worker.to_string());
            }
            let held = self
                .workers
                .get_mut(worker)
                .and_then(|entry| entry.running.take(job_id));
            if let Some(held) = held {
                requeued = self.requeue(FxHashSet::from_iter([held])).pop();
            }
        }
        let Some(entry) = self.workers.get_mut(worker) else {
            return Refused {
                requeued,
                strikes: 0,
                dropped: None,
            };
        };
        entry.invalid_results += 1;
        let strikes = entry.invalid_results;
        let dropped = (strikes >= MAX_INVALID_RESULTS).then(|| {
            let (requeued, failed) = self.drop_worker(worker, AttemptFailure::WorkerDropped);
            requeued.into_iter().chain(failed).collect()
        });
        Refused {
            requeued,
            strikes,
            dropped,
        }
    }

    /// Records that `worker`'s attempt at `job_id` failed with `message` (call it only for a job
    /// the worker holds or held, [`ClusterState::holding`]). `None` if the job is not pending
    /// (done already); else what the failure did ([`Attempted`]): a former holder's report is
    /// not counted while another attempt runs.
    pub fn fail(&mut self, worker: &str, job_id: &str, message: &str) -> Option<Attempted> {
        let job = self.jobs.get(job_id)?;
        let holds = job
            .assigned
            .as_ref()
            .is_some_and(|(holder, _)| holder == worker);
        if !holds {
            // Taken from it (its attempt was counted then, as timed out or lost) or handed back
            // by it: queued again or running elsewhere, so this is not another attempt.
            let label = job.spec.label.clone();
            return Some(Attempted::Superseded { label });
        }
        let name = self.worker_name(worker).unwrap_or(worker).to_string();
        let cause = AttemptFailure::Failed(message.to_string());
        Some(self.attempt_failed(job_id, worker, name, cause))
    }

    /// Counts a failed attempt at `job_id` by `worker` (named `name`), whose hold on the job
    /// ends: the job is queued again at the front, or, at the last attempt, ended with a
    /// [`NodeFailure`]. The job must be pending.
    fn attempt_failed(
        &mut self,
        job_id: &str,
        worker: &str,
        name: String,
        cause: AttemptFailure,
    ) -> Attempted {
        if let Some(entry) = self.workers.get_mut(worker) {
            entry.running.remove(job_id);
        }
        let job = self.jobs.get_mut(job_id).expect("a pending job");
        job.failures.push((
            worker.to_string(),
            FailedAttempt {
                worker: name,
                cause,
            },
        ));
        let attempts = job.failures.len();
        let label = job.spec.label.clone();
        if attempts < MAX_FAILED_ATTEMPTS {
            self.requeue(FxHashSet::from_iter([job_id.to_string()]));
            return Attempted::Retried { label, attempts };
        }
        let attempts = job
            .failures
            .iter()
            .map(|(_, attempt)| attempt.clone())
            .collect();
        let failure = NodeFailure {
            node: label.clone(),
            attempts,
        };
        self.end_job(job_id, Err(EvaluatorError::Attempts(failure)));
        Attempted::Final { label }
    }

    /// A worker hands back one job it cannot run: requeued at the front, for any worker. Returns
    /// the job's label, or `None` if the job is not (or no longer) assigned to that worker.
    pub fn hand_back(&mut self, worker: &str, job: &str) -> Option<String> {
        let entry = self.workers.get_mut(worker)?;
        let job = entry.running.take(job)?;
        self.requeue(FxHashSet::from_iter([job])).pop()
    }

    /// A worker hands back jobs and leaves: every job it still holds is requeued at once.
    pub fn leave(&mut self, worker: &str) -> Vec<String> {
        match self.workers.remove(worker) {
            Some(entry) => self.requeue(entry.running),
            None => Vec::new(),
        }
    }

    /// Declares workers silent for the timeout dead and requeues their jobs.
    pub fn expire(&mut self, now: Instant) -> Vec<LostWorker> {
        let timeout = self.timeout;
        let dead: Vec<WorkerId> = self
            .workers
            .iter()
            .filter(|(_, entry)| now.saturating_duration_since(entry.last_seen) > timeout)
            .map(|(id, _)| id.clone())
            .collect();
        let mut lost = Vec::with_capacity(dead.len());
        for id in dead {
            let name = self.workers[&id].name.clone();
            let (requeued, failed) = self.drop_worker(&id, AttemptFailure::WorkerLost);
            lost.push(LostWorker {
                id,
                name,
                requeued,
                failed,
            });
        }
        lost
    }

    /// Removes `worker` (lost or dropped, not leaving): each job it held counts a failed attempt
    /// with `cause`. Returns the labels of the jobs queued again and of those that ended, each in
    /// submission order.
    fn drop_worker(&mut self, worker: &str, cause: AttemptFailure) -> (Vec<String>, Vec<String>) {
        let Some(entry) = self.workers.get(worker) else {
            return (Vec::new(), Vec::new());
        };
        let name = entry.name.clone();
        let mut held: Vec<JobId> = entry
            .running
            .iter()
            .filter(|id| self.jobs.contains_key(*id))
            .cloned()
            .collect();
        // The latest submitted first: each retried job goes to the front, so the earliest ends
        // up first again.
        held.sort_by_key(|id| std::cmp::Reverse(self.jobs[id].number));
        let (mut requeued, mut failed) = (Vec::new(), Vec::new());
        for id in held {
            match self.attempt_failed(&id, worker, name.clone(), cause.clone()) {
                Attempted::Retried { label, .. } => requeued.push(label),
                Attempted::Final { label } | Attempted::Superseded { label } => failed.push(label),
            }
        }
        self.workers.remove(worker);
        requeued.reverse();
        failed.reverse();
        (requeued, failed)
    }

    /// Takes every job whose current attempt has run past the evaluation deadline from its
    /// holder: the holder is told to abandon it (its next heartbeat replies), and the attempt
    /// counts as failed. In submission order.
    pub fn overdue(&mut self, now: Instant) -> Vec<Overdue> {
        let deadline = self.evaluation_timeout;
        let mut late: Vec<(u64, JobId, WorkerId)> = self
            .jobs
            .iter()
            .filter_map(|(id, job)| {
                let (holder, since) = job.assigned.as_ref()?;
                (now.saturating_duration_since(*since) > deadline)
                    .then(|| (job.number, id.clone(), holder.clone()))
            })
            .collect();
        // The latest first, as in `drop_worker`, so that requeued jobs keep submission order.
        late.sort_by_key(|(number, _, _)| std::cmp::Reverse(*number));
        let mut overdue = Vec::with_capacity(late.len());
        for (_, job, holder) in late {
            let name = match self.workers.get_mut(&holder) {
                Some(entry) => {
                    entry.abandon.insert(job.clone(), false);
                    entry.name.clone()
                }
                None => holder.clone(),
            };
            let attempted = self.attempt_failed(
                &job,
                &holder,
                name.clone(),
                AttemptFailure::TimedOut(deadline),
            );
            overdue.push(Overdue {
                job,
                worker: name,
                attempted,
            });
        }
        overdue.reverse();
        overdue
    }

    fn requeue(&mut self, running: FxHashSet<JobId>) -> Vec<String> {
        let mut ids: Vec<JobId> = running
            .into_iter()
            .filter(|id| self.jobs.contains_key(id))
            .collect();
        // The earliest submitted job goes first again.
        ids.sort_by_key(|id| self.jobs[id].number);
        let mut labels = Vec::with_capacity(ids.len());
        for id in ids.into_iter().rev() {
            let job = self.jobs.get_mut(&id).expect("filtered above");
            job.assigned = None;
            labels.push(job.spec.label.clone());
            self.queue.push_front(id);
        }
        labels.reverse();
        labels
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
        }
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

    /// Counts for the status line.
    pub fn counts(&self) -> ClusterCounts {
        let running = self
            .jobs
            .values()
            .filter(|job| job.assigned.is_some())
            .count();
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
        let deadline = Instant::now() + wait;
        loop {
            let notified = self.work_available.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            match self.with(|state| state.poll(worker, Instant::now())) {
                Poll::Empty => {}
                other => return other,
            }
            if tokio::time::timeout_at(deadline, notified).await.is_err() {
                return Poll::Empty;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::node_result::NodeResult;

    fn spec(label: &str) -> JobSpec {
        JobSpec {
            node: Curriculum::root(),
            label: label.to_string(),
            seed: 7,
            parent_policy: Arc::new(vec![1, 2, 3]),
            parent_digest: "p".to_string(),
            settings: None,
        }
    }

    fn record(score: f64) -> NodeRecord {
        NodeRecord {
            result: NodeResult {
                score,
                ..NodeResult::default()
            },
            policy: Arc::new(vec![9]),
        }
    }

    #[tokio::test(start_paused = true)]
    async fn a_silent_worker_loses_its_job_after_the_timeout() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(3));
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let b = cluster.with(|state| state.register("b", Instant::now()));
        let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
        assert!(matches!(cluster.poll(&a, Duration::ZERO).await, Poll::Job(id, _) if id == job));
        tokio::time::advance(Duration::from_secs(2)).await;
        cluster.with(|state| state.touch(&b, Instant::now()));
        assert!(cluster
            .with(|state| state.expire(Instant::now()))
            .is_empty());
        tokio::time::advance(Duration::from_millis(1500)).await;
        cluster.with(|state| state.touch(&b, Instant::now()));
        let lost = cluster.with(|state| state.expire(Instant::now()));
        assert_eq!(lost.len(), 1);
        assert_eq!(
            (lost[0].name.as_str(), lost[0].requeued.clone()),
            ("a", vec!["x".to_string()])
        );
        assert!(matches!(cluster.poll(&b, Duration::ZERO).await, Poll::Job(id, _) if id == job));
        assert!(matches!(
            cluster.poll(&a, Duration::ZERO).await,
            Poll::UnknownWorker
        ));
        assert_eq!(cluster.with(|state| state.counts()).workers_alive, 1);
    }

    #[tokio::test(start_paused = true)]
    async fn the_first_result_wins_and_duplicates_are_dropped() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(3));
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let (job, receiver) = cluster.with(|state| state.submit(spec("x")));
        assert!(cluster.with(|state| state.policy("p")).is_some());
        let _ = cluster.poll(&a, Duration::ZERO).await;
        let first = cluster.with(|state| state.complete(&a, &job, Ok(record(1.0))));
        let second = cluster.with(|state| state.complete(&a, &job, Ok(record(2.0))));
        assert_eq!(
            (first, second),
            (Ok(Completion::Accepted), Ok(Completion::Dropped))
        );
        assert_eq!(receiver.await.unwrap().unwrap().result.score, 1.0);
        assert!(
            cluster.with(|state| state.policy("p")).is_none(),
            "released with its last job"
        );
        assert_eq!(cluster.with(|state| state.counts()).completed, 1);
    }

    #[tokio::test(start_paused = true)]
    async fn only_a_holder_completes_a_job_and_a_late_duplicate_is_dropped() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(30));
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let b = cluster.with(|state| state.register("b", Instant::now()));
        let intruder = cluster.with(|state| state.register("intruder", Instant::now()));
        let (job, receiver) = cluster.with(|state| state.submit(spec("x")));
        let _ = cluster.poll(&a, Duration::ZERO).await;
        let refused = cluster.with(|state| state.complete(&intruder, &job, Ok(record(1e9))));
        assert_eq!(refused, Err(CompleteError::NotHolder));
        let unknown = cluster.with(|state| state.complete(&intruder, "nope", Ok(record(1e9))));
        assert_eq!(unknown, Err(CompleteError::UnknownJob));
        let stranger = cluster.with(|state| state.complete("ghost", &job, Ok(record(1e9))));
        assert_eq!(stranger, Err(CompleteError::UnknownWorker));
        // `a` hands the job back, `b` completes it; `a`'s late result is a clean duplicate, and the
        // intruder is still refused for the completed job.
        assert!(cluster.with(|state| state.hand_back(&a, &job)).is_some());
        let _ = cluster.poll(&b, Duration::ZERO).await;
        let first = cluster.with(|state| state.complete(&b, &job, Ok(record(1.0))));
        let late = cluster.with(|state| state.complete(&a, &job, Ok(record(1.0))));
        assert_eq!(
            (first, late),
            (Ok(Completion::Accepted), Ok(Completion::Dropped))
        );
        let after = cluster.with(|state| state.complete(&intruder, &job, Ok(record(1e9))));
        assert_eq!(after, Err(CompleteError::NotHolder));
        assert_eq!(receiver.await.unwrap().unwrap().result.score, 1.0);
    }

    #[tokio::test(start_paused = true)]
    async fn a_refused_job_goes_to_another_worker_and_three_strikes_drop_a_worker() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(30));
        let bad = cluster.with(|state| state.register("bad", Instant::now()));
        let (first, _r1) = cluster.with(|state| state.submit(spec("first")));
        let (second, _r2) = cluster.with(|state| state.submit(spec("second")));
        assert!(
            matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == first)
        );
        let refused = cluster.with(|state| state.refuse(&bad, &first));
        assert_eq!(
            refused,
            Refused {
                requeued: Some("first".into()),
                strikes: 1,
                dropped: None
            }
        );
        // Requeued at the front, but `bad` is given the other job first.
        assert!(
            matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == second)
        );
        let good = cluster.with(|state| state.register("good", Instant::now()));
        assert!(
            matches!(cluster.poll(&good, Duration::ZERO).await, Poll::Job(id, _) if id == first)
        );
        assert_eq!(cluster.with(|state| state.refuse(&bad, &first)).strikes, 2);
        // With nothing else queued, `bad` gets its refused job again.
        assert!(cluster
            .with(|state| state.hand_back(&good, &first))
            .is_some());
        assert!(
            matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == first)
        );
        let third = cluster.with(|state| state.refuse(&bad, &first));
        assert_eq!(third.strikes, MAX_INVALID_RESULTS);
        // Dropped: its other job is requeued, and it is unknown from now on.
        assert_eq!(third.dropped, Some(vec!["second".to_string()]));
        assert!(matches!(
            cluster.poll(&bad, Duration::ZERO).await,
            Poll::UnknownWorker
        ));
        assert_eq!(
            cluster.with(|state| state.complete(&bad, &second, Ok(record(1.0)))),
            Err(CompleteError::UnknownWorker)
        );
        let counts = cluster.with(|state| state.counts());
        assert_eq!((counts.workers_alive, counts.queued), (1, 2));
    }

    #[test]
    fn ids_are_random_and_requeues_keep_submission_order() {
        let mut state = ClusterState::new("c".into(), Duration::from_secs(30));
        let a = state.register("a", Instant::now());
        let ids: Vec<JobId> = (0..3)
            .map(|n| state.submit(spec(&n.to_string())).0)
            .collect();
        for id in &ids {
            assert!(
                id.len() == 32 && id.bytes().all(|b| b.is_ascii_hexdigit()),
                "{id}"
            );
        }
        let numbers: Vec<u128> = ids
            .iter()
            .map(|id| u128::from_str_radix(id, 16).unwrap())
            .collect();
        assert!(numbers.windows(2).all(|pair| pair[0].abs_diff(pair[1]) > 1));
        let other = ClusterState::new("c".into(), Duration::from_secs(30))
            .ids
            .next(b'j');
        assert!(!ids.contains(&other), "another cluster draws other ids");
        assert!(a.starts_with("c-w") && a.len() == 3 + 32, "{a}");
        for _ in 0..3 {
            let _ = state.poll(&a, Instant::now());
        }
        assert_eq!(state.leave(&a), vec!["0", "1", "2"]);
    }

    #[tokio::test(start_paused = true)]
    async fn a_long_poll_wakes_on_new_work_and_times_out_without() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(30));
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let started = Instant::now();
        assert!(matches!(
            cluster.poll(&a, Duration::from_secs(5)).await,
            Poll::Empty
        ));
        assert_eq!(started.elapsed(), Duration::from_secs(5));
        let poller = {
            let cluster = cluster.clone();
            let a = a.clone();
            tokio::spawn(async move { cluster.poll(&a, Duration::from_secs(5)).await })
        };
        tokio::time::sleep(Duration::from_secs(1)).await;
        cluster.with(|state| state.submit(spec("y")));
        assert!(matches!(poller.await.unwrap(), Poll::Job(..)));
        cluster.with(|state| state.finish());
        assert!(matches!(
            cluster.poll(&a, Duration::from_secs(5)).await,
            Poll::Finished
        ));
    }

    #[tokio::test(start_paused = true)]
    async fn a_handed_back_job_goes_to_the_next_poll_and_only_its_holder_can_return_it() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(30));
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let b = cluster.with(|state| state.register("b", Instant::now()));
        for label in ["first", "second"] {
            cluster.with(|state| state.submit(spec(label)));
        }
        let Poll::Job(job, _) = cluster.poll(&a, Duration::ZERO).await else {
            panic!("a job for a")
        };
        assert_eq!(cluster.with(|state| state.hand_back(&b, &job)), None);
        assert_eq!(
            cluster.with(|state| state.hand_back(&a, &job)),
            Some("first".to_string())
        );
        assert_eq!(cluster.with(|state| state.hand_back(&a, &job)), None);
        assert_eq!(cluster.with(|state| state.counts()).running, 0);
        match cluster.poll(&b, Duration::ZERO).await {
            Poll::Job(again, spec) => {
                assert_eq!((again, spec.label.as_str()), (job, "first"));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_policy_is_sent_to_a_worker_once() {
        let mut state = ClusterState::new("c".into(), Duration::from_secs(30));
        let a = state.register("a", Instant::now());
        let b = state.register("b", Instant::now());
        // `a` produced the policy (it submitted the result whose child it is).
        state.note_held(&a, "child");
        assert!(!state.needs_policy(&a, "child"));
        assert!(state.needs_policy(&b, "child"));
        assert!(!state.needs_policy(&b, "child"));
        assert!(state.needs_policy("unknown", "child"));
    }

    #[tokio::test]
    async fn a_leaving_worker_hands_back_its_jobs_in_order() {
        let cluster = Cluster::new("c".into(), Duration::from_secs(30));
        let a = cluster.with(|state| state.register("a", Instant::now()));
        for label in ["first", "second", "third"] {
            cluster.with(|state| state.submit(spec(label)));
        }
        let _ = cluster.poll(&a, Duration::ZERO).await;
        let _ = cluster.poll(&a, Duration::ZERO).await;
        assert_eq!(cluster.with(|state| state.counts()).running, 2);
        let returned = cluster.with(|state| state.leave(&a));
        assert_eq!(returned, vec!["first".to_string(), "second".to_string()]);
        let b = cluster.with(|state| state.register("b", Instant::now()));
        let order: Vec<String> = [(); 3]
            .iter()
            .map(
                |_| match cluster.with(|state| state.poll(&b, Instant::now())) {
                    Poll::Job(_, spec) => spec.label.clone(),
                    other => panic!("{other:?}"),
                },
            )
            .collect();
        assert_eq!(order, ["first", "second", "third"]);
    }

    #[test]
    fn a_worker_that_does_not_serve_the_run_gets_no_jobs_and_does_not_count() {
        let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
        let other = state.register_as("other-domain", false, 4, Instant::now());
        let (_id, _reply) = state.submit(spec("root"));
        assert!(matches!(state.poll(&other, Instant::now()), Poll::Empty));
        assert_eq!(state.counts().workers_alive, 0);
        assert_eq!(state.counts().slots_alive, 0);
        let serving = state.register_as("serving", true, 3, Instant::now());
        state.register_as("claims-none", true, 0, Instant::now());
        assert!(matches!(
            state.poll(&serving, Instant::now()),
            Poll::Job(..)
        ));
        assert_eq!(state.counts().workers_alive, 2);
        assert_eq!(
            state.counts().slots_alive,
            3 + 1,
            "a worker counts at least one slot"
        );
    }

    #[test]
    fn a_failed_job_is_retried_on_another_worker_and_its_last_failure_is_final() {
        let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
        let now = Instant::now();
        let first = state.register("first", now);
        let second = state.register("second", now);
        let (job, _reply) = state.submit(spec("root"));
        assert!(matches!(state.poll(&first, now), Poll::Job(..)));
        assert_eq!(
            state.fail(&first, &job, "boom"),
            Some(Attempted::Retried {
                label: "root".into(),
                attempts: 1
            })
        );
        // The worker that failed it does not get it back while another has not failed it.
        assert!(matches!(state.poll(&first, now), Poll::Empty));
        assert!(matches!(state.poll(&second, now), Poll::Job(id, _) if id == job));
        assert_eq!(
            state.fail(&second, &job, "boom"),
            Some(Attempted::Retried {
                label: "root".into(),
                attempts: 2
            })
        );
        // Both failed it: either may take the last attempt.
        assert!(matches!(state.poll(&first, now), Poll::Job(id, _) if id == job));
        assert_eq!(
            state.fail(&first, &job, "boom"),
            Some(Attempted::Final {
                label: "root".into()
            }),
            "the third failure is final"
        );
        assert_eq!(MAX_FAILED_ATTEMPTS, 3);
    }

    /// A cluster whose workers are lost after 30 s of silence and whose attempts are overdue
    /// after 10 s.
    fn with_deadline() -> Arc<Cluster> {
        Cluster::of(
            ClusterState::new("c".into(), Duration::from_secs(30))
                .with_evaluation_timeout(Duration::from_secs(10)),
        )
    }

    /// The causes of the failed attempts at `job` so far.
    fn causes(cluster: &Cluster, job: &str) -> Vec<AttemptFailure> {
        cluster.with(|state| {
            state.jobs[job]
                .failures
                .iter()
                .map(|(_, attempt)| attempt.cause.clone())
                .collect()
        })
    }

    #[tokio::test(start_paused = true)]
    async fn an_attempt_past_its_deadline_goes_to_another_worker_and_its_holder_is_told_to_abandon_it(
    ) {
        let cluster = with_deadline();
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let b = cluster.with(|state| state.register("b", Instant::now()));
        let (job, receiver) = cluster.with(|state| state.submit(spec("x")));
        assert!(matches!(cluster.poll(&a, Duration::ZERO).await, Poll::Job(id, _) if id == job));
        tokio::time::advance(Duration::from_secs(9)).await;
        assert!(cluster
            .with(|state| state.overdue(Instant::now()))
            .is_empty());
        let running = [job.clone()];
        assert_eq!(
            cluster.with(|state| state.heartbeat(&a, &running, Instant::now())),
            Some(vec![]),
            "nothing to abandon within the deadline"
        );
        tokio::time::advance(Duration::from_secs(2)).await;
        let overdue = cluster.with(|state| state.overdue(Instant::now()));
        assert_eq!(
            overdue,
            [Overdue {
                job: job.clone(),
                worker: "a".into(),
                attempted: Attempted::Retried {
                    label: "x".into(),
                    attempts: 1
                },
            }]
        );
        assert_eq!(
            causes(&cluster, &job),
            [AttemptFailure::TimedOut(Duration::from_secs(10))]
        );
        // The holder is told in every heartbeat reply while it still reports the job running,
        // and no more once a reply told it and it stopped.
        for _ in 0..2 {
            let reply = cluster.with(|state| state.heartbeat(&a, &running, Instant::now()));
            assert_eq!(reply, Some(vec![job.clone()]));
        }
        assert_eq!(
            cluster.with(|state| state.heartbeat(&a, &[], Instant::now())),
            Some(vec![])
        );
        assert_eq!(
            cluster.with(|state| state.heartbeat("ghost", &[], Instant::now())),
            None
        );
        // It failed the attempt, so the other worker takes the job; then `a`'s late result is a
        // duplicate.
        assert!(matches!(
            cluster.poll(&a, Duration::ZERO).await,
            Poll::Empty
        ));
        assert!(matches!(cluster.poll(&b, Duration::ZERO).await, Poll::Job(id, _) if id == job));
        let done = cluster.with(|state| state.complete(&b, &job, Ok(record(1.0))));
        let late = cluster.with(|state| state.complete(&a, &job, Ok(record(1.0))));
        assert_eq!(
            (done, late),
            (Ok(Completion::Accepted), Ok(Completion::Dropped))
        );
        assert_eq!(receiver.await.unwrap().unwrap().result.score, 1.0);
    }

    #[tokio::test(start_paused = true)]
    async fn a_job_told_to_be_abandoned_before_it_ran_is_repeated_until_the_worker_reports_it() {
        let cluster = with_deadline();
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
        let _ = cluster.poll(&a, Duration::ZERO).await;
        tokio::time::advance(Duration::from_secs(11)).await;
        assert_eq!(cluster.with(|state| state.overdue(Instant::now())).len(), 1);
        // A reply is lost: the job stays listed until a reply has listed it.
        let first = cluster.with(|state| state.heartbeat(&a, &[], Instant::now()));
        assert_eq!(first, Some(vec![job.clone()]));
        let second = cluster.with(|state| state.heartbeat(&a, &[], Instant::now()));
        assert_eq!(second, Some(vec![]));
    }

    #[tokio::test(start_paused = true)]
    async fn a_worker_lost_or_dropped_while_holding_a_job_counts_a_failed_attempt_and_a_leave_does_not(
    ) {
        let cluster = with_deadline();
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
        let _ = cluster.poll(&a, Duration::ZERO).await;
        // `a` leaves: not an attempt.
        assert_eq!(cluster.with(|state| state.leave(&a)), ["x"]);
        assert!(causes(&cluster, &job).is_empty());
        // `b` hands it back: not an attempt either.
        let b = cluster.with(|state| state.register("b", Instant::now()));
        let _ = cluster.poll(&b, Duration::ZERO).await;
        assert!(cluster.with(|state| state.hand_back(&b, &job)).is_some());
        assert!(causes(&cluster, &job).is_empty());
        // `b` takes it again and goes silent: lost, one failed attempt.
        let _ = cluster.poll(&b, Duration::ZERO).await;
        tokio::time::advance(Duration::from_secs(31)).await;
        let lost = cluster.with(|state| state.expire(Instant::now()));
        assert_eq!(
            lost,
            [LostWorker {
                id: b.clone(),
                name: "b".into(),
                requeued: vec!["x".into()],
                failed: vec![],
            }]
        );
        assert_eq!(causes(&cluster, &job), [AttemptFailure::WorkerLost]);
        // `bad` holds it and is dropped for three invalid results on another job: a second one.
        let bad = cluster.with(|state| state.register("bad", Instant::now()));
        assert!(matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == job));
        let (other, _other_receiver) = cluster.with(|state| state.submit(spec("y")));
        for strike in 1..=MAX_INVALID_RESULTS {
            assert!(
                matches!(cluster.poll(&bad, Duration::ZERO).await, Poll::Job(id, _) if id == other)
            );
            let refused = cluster.with(|state| state.refuse(&bad, &other));
            assert_eq!(refused.strikes, strike);
        }
        assert!(
            causes(&cluster, &other).is_empty(),
            "a refused result is not an attempt"
        );
        assert_eq!(
            causes(&cluster, &job),
            [AttemptFailure::WorkerLost, AttemptFailure::WorkerDropped]
        );
        assert_eq!(cluster.with(|state| state.counts().queued), 2);
    }

    #[tokio::test(start_paused = true)]
    async fn the_third_failed_attempt_ends_the_node_with_every_cause() {
        let cluster = with_deadline();
        let (job, receiver) = cluster.with(|state| state.submit(spec("[a,b]")));
        // w1 dies holding it.
        let w1 = cluster.with(|state| state.register("w1", Instant::now()));
        let _ = cluster.poll(&w1, Duration::ZERO).await;
        let w2 = cluster.with(|state| state.register("w2", Instant::now()));
        let w3 = cluster.with(|state| state.register("w3", Instant::now()));
        tokio::time::advance(Duration::from_secs(20)).await;
        cluster.with(|state| {
            state.touch(&w2, Instant::now());
            state.touch(&w3, Instant::now());
        });
        tokio::time::advance(Duration::from_secs(11)).await;
        let lost = cluster.with(|state| state.expire(Instant::now()));
        assert_eq!((lost.len(), lost[0].requeued.len()), (1, 1));
        // w2 hangs with it past the deadline.
        assert!(matches!(cluster.poll(&w2, Duration::ZERO).await, Poll::Job(id, _) if id == job));
        tokio::time::advance(Duration::from_secs(11)).await;
        let overdue = cluster.with(|state| state.overdue(Instant::now()));
        assert_eq!(
            overdue[0].attempted,
            Attempted::Retried {
                label: "[a,b]".into(),
                attempts: 2
            }
        );
        // w3 reports an exception: the third failure is final.
        assert!(matches!(cluster.poll(&w3, Duration::ZERO).await, Poll::Job(id, _) if id == job));
        let traceback = "Traceback (most recent call last):\n  File \"d.py\", line 3, in train\nValueError: boom\n";
        let attempted = cluster.with(|state| state.fail(&w3, &job, traceback));
        assert_eq!(
            attempted,
            Some(Attempted::Final {
                label: "[a,b]".into()
            })
        );
        let error = receiver.await.unwrap().unwrap_err();
        assert_eq!(
            error.to_string(),
            "node [a,b] failed 3 times: worker w1 was lost holding it (silent for the worker \
             timeout); timed out after 10 s on w2 (--evaluation-timeout); evaluation failed on w3 \
             (ValueError: boom)\nthe last error, from w3:\nTraceback (most recent call last):\n  \
             File \"d.py\", line 3, in train\nValueError: boom"
        );
        assert_eq!(cluster.with(|state| state.fail(&w3, &job, "again")), None);
        let counts = cluster.with(|state| state.counts());
        assert_eq!((counts.queued, counts.running), (0, 0));
    }

    #[tokio::test(start_paused = true)]
    async fn a_node_that_kills_every_worker_that_takes_it_ends_after_three_deaths() {
        // A poison pill under a restart loop: the same pod registers again after each death.
        let cluster = with_deadline();
        let (job, receiver) = cluster.with(|state| state.submit(spec("[poison]")));
        let mut ended = Vec::new();
        for death in 1..=MAX_FAILED_ATTEMPTS {
            let pod = cluster.with(|state| state.register("pod", Instant::now()));
            assert!(
                matches!(cluster.poll(&pod, Duration::ZERO).await, Poll::Job(id, _) if id == job),
                "death {death}"
            );
            tokio::time::advance(Duration::from_secs(31)).await;
            let lost = cluster.with(|state| state.expire(Instant::now()));
            ended = lost[0].failed.clone();
        }
        assert_eq!(ended, ["[poison]"]);
        let lost = "worker pod was lost holding it (silent for the worker timeout)";
        assert_eq!(
            receiver.await.unwrap().unwrap_err().to_string(),
            format!("node [poison] failed 3 times: {lost}; {lost}; {lost}")
        );
    }

    #[tokio::test(start_paused = true)]
    async fn a_failure_reported_by_a_former_holder_is_not_another_attempt() {
        let cluster = with_deadline();
        let a = cluster.with(|state| state.register("a", Instant::now()));
        let b = cluster.with(|state| state.register("b", Instant::now()));
        let (job, _receiver) = cluster.with(|state| state.submit(spec("x")));
        let _ = cluster.poll(&a, Duration::ZERO).await;
        tokio::time::advance(Duration::from_secs(11)).await;
        cluster.with(|state| state.overdue(Instant::now()));
        let _ = cluster.poll(&b, Duration::ZERO).await;
        assert_eq!(
            cluster.with(|state| state.fail(&a, &job, "late")),
            Some(Attempted::Superseded { label: "x".into() })
        );
        assert_eq!(causes(&cluster, &job).len(), 1, "only the timeout counted");
        assert_eq!(cluster.with(|state| state.counts().running), 1);
    }

    #[test]
    fn a_lone_worker_retries_the_job_it_failed() {
        let mut state = ClusterState::new("t".into(), Duration::from_secs(10));
        let now = Instant::now();
        let only = state.register("only", now);
        let (job, _reply) = state.submit(spec("root"));
        let (other_job, _other_reply) = state.submit(spec("other"));
        assert!(matches!(state.poll(&only, now), Poll::Job(id, _) if id == job));
        assert!(state.fail(&only, &job, "boom").is_some());
        // Another worker joins: it takes the failed job; the lone worker the other one.
        let late = state.register("late", now);
        assert!(matches!(state.poll(&only, now), Poll::Job(id, _) if id == other_job));
        assert!(matches!(state.poll(&late, now), Poll::Job(id, _) if id == job));
        assert!(state.fail(&late, &job, "boom").is_some());
        assert!(matches!(state.poll(&only, now), Poll::Job(id, _) if id == job));
    }
}
