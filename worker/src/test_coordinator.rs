//! A coordinator held in the test process, for the worker's unit tests: it implements
//! [`Transport`] by answering each call from a state the test sets up and reads back — the jobs
//! to give out, the task set and policies it serves, how it answers (stopping, restarted, failing
//! polls, refusing, jobs to abandon) — and it records every registration, heartbeat, result,
//! hand-back and leave. The worker
//! under test is the real one: registration, slots, fetches, evaluations (of the synthetic
//! domain, which take microseconds) and results.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use cursus_common::agent::codec::encode_policy;
use cursus_common::node_result::NodeResult;
use cursus_common::registry::DomainKind;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_common::task_set_evaluation::{evaluate_encoded, fresh_policy};
use cursus_proto::convert::{
    curriculum_from_wire, policy_ref, settings_to_wire, task_set_content, task_set_ref,
};
use cursus_proto::v1::{self, result_chunk::Part};
use cursus_proto::PROTOCOL_VERSION;
use tokio_util::sync::CancellationToken;
use tonic::Status;

use crate::config::WorkerConfig;
use crate::transport::Transport;

/// The test's coordinator; clones share one state.
#[derive(Clone, Default)]
pub struct TestCoordinator {
    state: Arc<Mutex<State>>,
}

/// A result as the coordinator received it.
#[derive(Debug, Clone)]
pub struct Received {
    pub(crate) header: v1::ResultHeader,
    pub(crate) policy: Vec<u8>,
}

/// What the coordinator serves, how it answers, and what it was sent.
#[derive(Default)]
pub struct State {
    /// Jobs to give out, in order, to polls and with the replies to results.
    pub(crate) queue: VecDeque<v1::Assignment>,
    /// Say `run_finished` once the queue is empty and no job is out.
    pub(crate) finish_when_done: bool,
    /// Answer polls, heartbeats and results with `coordinator_stopping` (going away).
    pub(crate) stopping: bool,
    /// Begin stopping when a result arrives (and answer it so).
    pub(crate) stop_at_result: bool,
    /// Fail this many polls with UNAVAILABLE, as a client does when nothing listens.
    pub(crate) unavailable_polls: usize,
    /// Fail every call with UNAVAILABLE: the coordinator is gone.
    pub(crate) unreachable: bool,
    /// Answer `Register` with this status.
    pub(crate) refuse_registration: Option<Status>,
    /// Cancel this token when the task set is fetched (a SIGTERM while a job is being prepared).
    pub(crate) shutdown_on_fetch: Option<CancellationToken>,
    /// Jobs to take back (as past their deadline): a heartbeat listing one as running is told to
    /// abandon it, and the job is no longer out.
    pub(crate) abandon: HashSet<String>,
    /// The running jobs of every heartbeat, in order.
    pub(crate) heartbeats: Vec<Vec<String>>,
    /// Task sets served, by content digest.
    pub(crate) task_sets: HashMap<String, v1::TaskSetContent>,
    /// Policies served, by digest.
    pub(crate) policies: HashMap<String, Vec<u8>>,
    /// The worker ids given out by this coordinator process (a restart forgets them).
    pub(crate) known_workers: HashSet<String>,
    /// Every worker id given out, in order.
    pub(crate) registrations: Vec<String>,
    /// Give jobs to requests for a job held ahead (design.md §10); without it they get none.
    pub(crate) grant_ahead: bool,
    /// Requests for a job held ahead (polls and results), granted or not.
    pub(crate) ahead_requests: usize,
    /// Jobs given out and not yet answered (result or hand-back).
    pub(crate) out: HashSet<String>,
    /// The most jobs out at once.
    pub(crate) most_out: usize,
    /// `FetchTaskSet` and `FetchPolicy` calls.
    pub(crate) fetches: usize,
    pub(crate) results: Vec<Received>,
    pub(crate) handed_back: Vec<v1::HandBackRequest>,
    pub(crate) leaves: Vec<v1::LeaveRequest>,
}

impl State {
    /// The next job, if any; counted out.
    fn give_out(&mut self) -> Option<v1::Assignment> {
        let job = self.queue.pop_front()?;
        self.out.insert(job.job_id.clone());
        self.most_out = self.most_out.max(self.out.len());
        Some(job)
    }

    fn run_finished(&self) -> bool {
        self.finish_when_done && self.queue.is_empty() && self.out.is_empty()
    }

    /// A call reached the coordinator: an error if it is gone, or if it does not know
    /// `worker_id` (never registered, or registered before a restart).
    fn knows(&self, worker_id: &str) -> Result<(), Status> {
        self.reachable()?;
        if self.known_workers.contains(worker_id) {
            Ok(())
        } else {
            Err(Status::not_found(format!("unknown worker {worker_id}")))
        }
    }
}

impl State {
    fn reachable(&self) -> Result<(), Status> {
        if self.unreachable {
            return Err(Status::unavailable("connection refused"));
        }
        Ok(())
    }
}

impl TestCoordinator {
    /// The state, to set up or to read.
    pub fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap()
    }

    /// Serves `job`'s task set and parent policy, and queues the job.
    pub fn queue(&self, job: &TestJob) {
        let mut state = self.state();
        state.task_sets.insert(
            job.task_set_ref().content_digest,
            task_set_content(&job.task_set),
        );
        state
            .policies
            .insert(policy_ref(&job.parent).digest, job.parent.clone());
        state.queue.push_back(job.assignment());
    }

    /// The coordinator process restarted: it knows no worker and is not stopping any more.
    pub fn restart(&self) {
        let mut state = self.state();
        state.known_workers.clear();
        state.out.clear();
        state.stopping = false;
        state.stop_at_result = false;
    }

    /// The state for a fetch call, counted.
    fn fetch(&self) -> Result<MutexGuard<'_, State>, Status> {
        let mut state = self.state();
        state.reachable()?;
        state.fetches += 1;
        Ok(state)
    }

    /// Waits (up to 10 s) until `condition` holds of the state.
    pub async fn wait_until(&self, what: &str, condition: impl Fn(&State) -> bool) {
        for _ in 0..2000 {
            if condition(&self.state()) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        panic!("the test coordinator waited 10 s for {what}");
    }
}

impl Transport for TestCoordinator {
    type PolicyChunks = tokio_stream::Iter<std::vec::IntoIter<Result<v1::PolicyChunk, Status>>>;

    async fn register(&self, request: v1::RegisterRequest) -> Result<v1::RegisterReply, Status> {
        let mut state = self.state();
        state.reachable()?;
        if let Some(status) = state.refuse_registration.clone() {
            return Err(status);
        }
        let worker_id = format!("{}#{}", request.worker_name, state.registrations.len() + 1);
        state.known_workers.insert(worker_id.clone());
        state.registrations.push(worker_id.clone());
        Ok(v1::RegisterReply {
            worker_id,
            protocol_version: PROTOCOL_VERSION,
            heartbeat_interval_ms: 50,
            run_domain: None,
        })
    }

    async fn heartbeat(&self, request: v1::HeartbeatRequest) -> Result<v1::HeartbeatReply, Status> {
        let mut state = self.state();
        state.reachable()?;
        let abandon: Vec<String> = request
            .running_jobs
            .iter()
            .filter(|job| state.abandon.contains(*job))
            .cloned()
            .collect();
        for job in &abandon {
            state.out.remove(job);
        }
        state.heartbeats.push(request.running_jobs);
        Ok(v1::HeartbeatReply {
            known: state.known_workers.contains(&request.worker_id),
            coordinator_stopping: state.stopping,
            abandon_jobs: abandon,
        })
    }

    async fn poll_work(
        &self,
        request: v1::PollWorkRequest,
        ahead: bool,
    ) -> Result<v1::PollWorkReply, Status> {
        {
            let mut state = self.state();
            if state.unavailable_polls > 0 {
                state.unavailable_polls -= 1;
                return Err(Status::unavailable("connection refused"));
            }
            state.knows(&request.worker_id)?;
            if state.stopping {
                return Ok(v1::PollWorkReply {
                    coordinator_stopping: true,
                    ..Default::default()
                });
            }
            if ahead {
                state.ahead_requests += 1;
                if !state.grant_ahead {
                    return Ok(v1::PollWorkReply::default());
                }
            }
            if let Some(job) = state.give_out() {
                return Ok(v1::PollWorkReply {
                    assignment: Some(job),
                    ..Default::default()
                });
            }
            if state.run_finished() {
                return Ok(v1::PollWorkReply {
                    run_finished: true,
                    ..Default::default()
                });
            }
        }
        // No work yet: hold the poll a little, as the coordinator holds it up to `wait_ms`.
        tokio::time::sleep(Duration::from_millis(5)).await;
        Ok(v1::PollWorkReply::default())
    }

    async fn fetch_task_set(
        &self,
        request: v1::FetchTaskSetRequest,
    ) -> Result<v1::TaskSetContent, Status> {
        let state = self.fetch()?;
        if let Some(shutdown) = &state.shutdown_on_fetch {
            shutdown.cancel();
        }
        state
            .task_sets
            .get(&request.content_digest)
            .cloned()
            .ok_or_else(|| Status::not_found("no such task set"))
    }

    async fn fetch_policy(
        &self,
        request: v1::FetchPolicyRequest,
    ) -> Result<Self::PolicyChunks, Status> {
        let state = self.fetch()?;
        let bytes = state
            .policies
            .get(&request.digest)
            .ok_or_else(|| Status::not_found("no such policy"))?;
        let chunks: Vec<_> = bytes
            .chunks(64 << 10)
            .map(|data| {
                Ok(v1::PolicyChunk {
                    data: data.to_vec(),
                })
            })
            .collect();
        Ok(tokio_stream::iter(chunks))
    }

    async fn submit_result(
        &self,
        chunks: Vec<v1::ResultChunk>,
        ahead: bool,
    ) -> Result<v1::SubmitResultReply, Status> {
        let mut header = None;
        let mut policy = Vec::new();
        for chunk in chunks {
            match chunk.part {
                Some(Part::Header(first)) => header = Some(first),
                Some(Part::PolicyData(data)) => policy.extend(data),
                None => return Err(Status::invalid_argument("empty chunk")),
            }
        }
        let header = header.ok_or_else(|| Status::invalid_argument("no header"))?;
        let mut state = self.state();
        state.knows(&header.worker_id)?;
        if state.stop_at_result {
            state.stopping = true;
        }
        let accepted = state.out.remove(&header.job_id);
        let want_next = header.want_next;
        state.results.push(Received { header, policy });
        let stopping = state.stopping;
        if want_next && ahead {
            state.ahead_requests += 1;
        }
        let granted = !ahead || state.grant_ahead;
        let next = (want_next && !stopping && granted)
            .then(|| state.give_out())
            .flatten();
        Ok(v1::SubmitResultReply {
            accepted,
            run_finished: want_next && next.is_none() && state.run_finished(),
            next_assignment: next,
            coordinator_stopping: stopping,
        })
    }

    async fn hand_back(&self, request: v1::HandBackRequest) -> Result<v1::HandBackReply, Status> {
        let mut state = self.state();
        state.reachable()?;
        let requeued = state.out.remove(&request.job_id);
        state.handed_back.push(request);
        Ok(v1::HandBackReply { requeued })
    }

    async fn leave(&self, request: v1::LeaveRequest) -> Result<v1::LeaveReply, Status> {
        let mut state = self.state();
        state.reachable()?;
        for job in &request.returned_jobs {
            state.out.remove(job);
        }
        state.leaves.push(request);
        Ok(v1::LeaveReply {})
    }
}

/// The target episodes of [`TestJob::slow`].
const SLOW_TARGET_EPISODES: u64 = 50_000;

/// One evaluation to give a worker: a node of a shipped task set, its parent policy and seed.
pub struct TestJob {
    pub(crate) job_id: String,
    pub(crate) task_set: TaskSet,
    pub(crate) settings: EvaluationSettings,
    /// Source task names, in training order.
    pub(crate) curriculum: Vec<String>,
    pub(crate) seed: u64,
    pub(crate) parent: Vec<u8>,
}

impl TestJob {
    /// The synthetic-domain job `job_id`: source `source` appended to the root, with `seed`.
    pub fn synthetic(job_id: &str, source: usize, seed: u64) -> Self {
        let task_set = TaskSet::shipped(DomainKind::Synthetic);
        TestJob {
            job_id: job_id.to_string(),
            settings: EvaluationSettings::default_for(DomainKind::Synthetic),
            curriculum: vec![task_set.source_names[source].clone()],
            seed,
            parent: encode_policy(&fresh_policy(&task_set)),
            task_set,
        }
    }

    /// A job that takes a while (half a second on the 2-core development machine): the Block Dude root, scored with
    /// `target_episodes` learning episodes on each target training task.
    pub fn slow(job_id: &str) -> Self {
        let task_set = TaskSet::shipped(DomainKind::BlockDude);
        let mut settings = EvaluationSettings::default_for(DomainKind::BlockDude);
        settings.target_episodes = SLOW_TARGET_EPISODES;
        TestJob {
            job_id: job_id.to_string(),
            settings,
            curriculum: Vec::new(),
            seed: 1,
            parent: encode_policy(&fresh_policy(&task_set)),
            task_set,
        }
    }

    fn task_set_ref(&self) -> v1::TaskSetRef {
        task_set_ref(&self.task_set)
    }

    /// The job as the coordinator assigns it (the parent policy to be fetched by digest).
    pub fn assignment(&self) -> v1::Assignment {
        v1::Assignment {
            job_id: self.job_id.clone(),
            run_id: "test-run".into(),
            evaluation: Some(v1::Evaluation {
                domain: self.task_set.kind.name().to_string(),
                task_set: Some(self.task_set_ref()),
                curriculum: self.curriculum.clone(),
                settings: Some(settings_to_wire(&self.settings)),
                seed: self.seed,
                parent_policy: Some(policy_ref(&self.parent)),
                parent_policy_bytes: Vec::new(),
                kind: v1::JobKind::Evaluate as i32,
            }),
        }
    }

    /// What evaluating the job gives, computed here directly: its numbers and child policy.
    pub fn expected(&self) -> (NodeResult, Vec<u8>) {
        let node = curriculum_from_wire(&self.task_set, &self.curriculum).unwrap();
        let (evaluation, child) = evaluate_encoded(
            &self.task_set,
            &self.settings,
            &node,
            &self.parent,
            self.seed,
        )
        .unwrap();
        (evaluation.result, child)
    }
}

/// A worker configuration for the tests: `slots` slots, short waits, the given drain grace and
/// give-up time.
pub fn config(slots: usize, drain_grace: Duration, give_up_after: Duration) -> WorkerConfig {
    WorkerConfig {
        coordinator: "http://test-coordinator".into(),
        token: "test-token".into(),
        tls: None,
        slots,
        name: "test-worker".into(),
        policy_cache_bytes: 1 << 20,
        drain_grace,
        give_up_after,
        stay: false,
        max_message_bytes: 4 << 20,
        poll_wait: Duration::from_millis(20),
    }
}
