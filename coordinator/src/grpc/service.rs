//! The `cursus.v1.Coordinator` service: a thin adapter from gRPC calls to the [`Cluster`]. Wire
//! conversions are in `cursus_proto::convert`, status codes in [`super::status`].
//!
//! Nothing a worker sends is trusted: its name must follow `worker_name_from_wire` and the domains
//! it declares `served_domains_from_wire` (both go into log lines); a result is taken only from a worker the job was assigned to (others get
//! `NOT_FOUND` for an unknown job or worker, `FAILED_PRECONDITION` for a job held by another), and
//! only if its numbers pass `NodeResult::validate` (and `NodeResult::check_score_seeds`: a score
//! standard error exactly when the run scores each node K ≥ 2 times, design.md §5.1) and its child policy belongs to the run's task
//! set (`check_child_policy`: it decodes, and is of the kind and shape the domain's learner
//! produces) — an invalid one is refused with `INVALID_ARGUMENT`, logged with the worker's name,
//! never stored, and its job queued again (see [`Cluster`] for the strikes after which the worker
//! is dropped). Free text from workers (error messages, hand-back reasons, unknown ids) is logged
//! escaped.
//!
//! A failed evaluation (the result's `error`: an exception's traceback from the worker) is logged
//! and its job queued again for another worker, up to [`MAX_FAILED_ATTEMPTS`] attempts; the last
//! failure ends the run naming each attempt's cause (see [`Cluster`]). A heartbeat's reply lists
//! the jobs its worker must abandon: taken from it past the evaluation deadline (design.md §6.1).

use std::pin::Pin;
use std::sync::Arc;
use std::time::Duration;

use cursus_common::domain::policy_check::check_child_policy;
use cursus_common::domain::ServedDomain;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_proto::convert::{
    curriculum_to_wire, policy_digest, policy_ref_with_digest, result_from_header,
    served_domains_from_wire, served_version, settings_to_wire, task_set_content, task_set_ref,
    test_from_header, worker_name_from_wire,
};
use cursus_proto::v1::coordinator_server::Coordinator;
use cursus_proto::v1::{self, result_chunk::Part};
use cursus_proto::{
    AHEAD_METADATA, AHEAD_VALUE, INLINE_POLICY_BYTES, POLICY_CHUNK_BYTES, PROTOCOL_VERSION,
};
use tokio::time::Instant;
use tokio_stream::{Stream, StreamExt};
use tokio_util::sync::CancellationToken;
use tonic::{Request, Response, Status, Streaming};
use tracing::{debug, error, info, warn};

use super::cluster::{
    Attempted, Cluster, CompleteError, Completion, Holding, JobKind, JobOutput, JobSpec, Poll,
    MAX_FAILED_ATTEMPTS,
};
use super::status::ServiceError;
use cursus_common::node_result::NodeRecord;

/// What the service tells workers about the run, fixed for its lifetime.
#[derive(Debug, Clone)]
pub struct RunDescription {
    /// The run id (in assignments and logs).
    pub run_id: String,
    /// The run's task set.
    pub task_set: Arc<TaskSet>,
    /// The evaluation settings.
    pub settings: EvaluationSettings,
}

/// Service limits and timings.
#[derive(Debug, Clone, Copy)]
pub struct ServiceLimits {
    /// How often workers must heartbeat.
    pub heartbeat_interval: Duration,
    /// The longest a poll is held.
    pub max_poll_wait: Duration,
    /// The largest child policy accepted.
    pub max_policy_bytes: u64,
}

/// The service implementation.
pub struct CoordinatorService {
    cluster: Arc<Cluster>,
    run: RunDescription,
    wire_task_set: v1::TaskSetRef,
    wire_settings: v1::EvaluationSettings,
    /// The domain workers must declare to get this run's jobs (computed once).
    served: ServedDomain,
    limits: ServiceLimits,
    stopping: CancellationToken,
}

impl CoordinatorService {
    /// A service over `cluster` for `run`.
    pub fn new(cluster: Arc<Cluster>, run: RunDescription, limits: ServiceLimits) -> Self {
        CoordinatorService {
            wire_task_set: task_set_ref(&run.task_set),
            wire_settings: settings_to_wire(&run.settings),
            served: run.task_set.served_domain(),
            cluster,
            run,
            limits,
            stopping: CancellationToken::new(),
        }
    }

    /// This service with `stopping`: once it is cancelled, replies say that this coordinator is
    /// going away before the run is over (`coordinator_stopping`), not that the run is finished.
    pub fn stopping_on(mut self, stopping: CancellationToken) -> Self {
        self.stopping = stopping;
        self
    }

    fn known(&self, worker: &str) -> Result<(), ServiceError> {
        if self
            .cluster
            .with(|state| state.touch(worker, Instant::now()))
        {
            Ok(())
        } else {
            Err(ServiceError::UnknownWorker(worker.to_string()))
        }
    }

    /// The worker's registered name, or the id it presented, escaped (it is the caller's text).
    fn worker_name(&self, worker: &str) -> String {
        self.cluster
            .with(|state| state.worker_name(worker).map(str::to_string))
            .unwrap_or_else(|| escaped(worker))
    }

    /// The assignment of job `job_id`, with the job's settings (the run's unless the job has its
    /// own); the parent policy's bytes go with it when they are small and `send_policy` (the
    /// worker is not believed to hold them).
    fn assignment(&self, job_id: String, spec: &JobSpec, send_policy: bool) -> v1::Assignment {
        let parent = policy_ref_with_digest(&spec.parent_policy, spec.parent_digest.clone());
        v1::Assignment {
            job_id,
            run_id: self.run.run_id.clone(),
            evaluation: Some(v1::Evaluation {
                domain: self.served.name.clone(),
                task_set: Some(self.wire_task_set.clone()),
                curriculum: curriculum_to_wire(&self.run.task_set, &spec.node),
                // A job's own settings (a verification round at the test horizon, design.md
                // §5.2.7), or the run's.
                settings: Some(
                    spec.settings
                        .as_ref()
                        .map_or(self.wire_settings, settings_to_wire),
                ),
                seed: spec.seed,
                parent_policy: Some(parent),
                parent_policy_bytes: if send_policy
                    && spec.parent_policy.len() <= INLINE_POLICY_BYTES
                {
                    spec.parent_policy.to_vec()
                } else {
                    Vec::new()
                },
                kind: match spec.kind {
                    JobKind::Evaluate => v1::JobKind::Evaluate,
                    JobKind::Test => v1::JobKind::Test,
                } as i32,
            }),
        }
    }

    /// The record of a result whose numbers pass `NodeResult::validate` and whose child policy
    /// belongs to the run's task set (`check_child_policy`: it decodes, and is of the kind and
    /// shape the domain's learner produces); the error says which check failed.
    fn checked_record(
        &self,
        header: &v1::ResultHeader,
        policy: Vec<u8>,
    ) -> Result<NodeRecord, ServiceError> {
        if header.child_policy.is_none() {
            return Err(ServiceError::InvalidResult(
                cursus_proto::convert::ConvertError::Missing("child_policy"),
            ));
        }
        if !header.test_curve.is_empty() {
            return Err(ServiceError::InvalidResult(
                cursus_proto::convert::ConvertError::Invalid {
                    field: "test_curve",
                    reason: "a node evaluation has no test curve".into(),
                },
            ));
        }
        let result = result_from_header(header).map_err(ServiceError::InvalidResult)?;
        result
            .check_score_seeds(self.run.settings.score_seeds)
            .map_err(|invalid| ServiceError::InvalidResult(invalid.into()))?;
        check_child_policy(&*self.run.task_set.tasks, &policy)
            .map_err(ServiceError::InvalidPolicy)?;
        Ok(NodeRecord {
            result,
            policy: Arc::new(policy),
        })
    }

    /// The output of a successful result for `spec`: a node evaluation's checked record, or a
    /// test job's checked outcome (its curve as long as the run's `test_episodes`).
    fn checked_output(
        &self,
        spec: &JobSpec,
        header: &v1::ResultHeader,
        policy: Vec<u8>,
    ) -> Result<JobOutput, ServiceError> {
        match spec.kind {
            JobKind::Evaluate => self
                .checked_record(header, policy)
                .map(JobOutput::Evaluated),
            JobKind::Test => test_from_header(header, self.run.settings.test_episodes)
                .map(JobOutput::Tested)
                .map_err(ServiceError::InvalidResult),
        }
    }

    /// Reads a result stream: the header, then exactly the declared policy bytes.
    async fn read_result(
        &self,
        mut stream: Streaming<v1::ResultChunk>,
    ) -> Result<(v1::ResultHeader, Vec<u8>), ServiceError> {
        let header = match stream.next().await {
            Some(chunk) => match chunk?.part {
                Some(Part::Header(header)) => header,
                _ => {
                    return Err(ServiceError::Malformed(
                        "a result must start with its header".into(),
                    ))
                }
            },
            None => return Err(ServiceError::Malformed("empty result stream".into())),
        };
        if !header.error.is_empty() {
            return Ok((header, Vec::new()));
        }
        // No child policy: a test job's result (design.md §10), or an evaluation's that
        // `checked_record` refuses for the missing field.
        let Some(child) = header.child_policy.clone() else {
            if stream.next().await.is_some() {
                return Err(ServiceError::Malformed(
                    "policy data after a header that declares no child policy".into(),
                ));
            }
            return Ok((header, Vec::new()));
        };
        if child.size_bytes > self.limits.max_policy_bytes {
            return Err(ServiceError::PolicyTooLarge {
                declared: child.size_bytes,
                limit: self.limits.max_policy_bytes,
            });
        }
        let mut bytes = Vec::with_capacity(child.size_bytes as usize);
        while let Some(chunk) = stream.next().await {
            match chunk?.part {
                Some(Part::PolicyData(data)) => {
                    if (bytes.len() + data.len()) as u64 > child.size_bytes {
                        return Err(ServiceError::PolicyMismatch(
                            "more bytes than declared".into(),
                        ));
                    }
                    bytes.extend_from_slice(&data);
                }
                _ => return Err(ServiceError::Malformed("a second result header".into())),
            }
        }
        if bytes.len() as u64 != child.size_bytes {
            return Err(ServiceError::PolicyMismatch(format!(
                "{} bytes received, {} declared",
                bytes.len(),
                child.size_bytes
            )));
        }
        if policy_digest(&bytes) != child.digest {
            return Err(ServiceError::PolicyMismatch("digest differs".into()));
        }
        Ok((header, bytes))
    }
}

impl CoordinatorService {
    /// A long poll for `worker`'s next job (PollWork, or SubmitResult with `want_next`).
    /// With `ahead`, a job to hold ahead of the worker's busy slots (design.md §10).
    async fn next_job(
        &self,
        worker: &str,
        wait: Duration,
        ahead: bool,
    ) -> Result<v1::PollWorkReply, ServiceError> {
        Ok(match self.cluster.poll_for(worker, wait, ahead).await {
            Poll::Job(job_id, spec) => {
                let (send_policy, held_ahead) = self.cluster.with(|state| {
                    (
                        state.needs_policy(worker, &spec.parent_digest),
                        ahead && state.held_ahead(worker) == Some(job_id.as_str()),
                    )
                });
                debug!(run = %self.run.run_id, node = %spec.label, worker = %self.worker_name(worker), job = %job_id, held_ahead, "job assigned");
                v1::PollWorkReply {
                    assignment: Some(self.assignment(job_id, &spec, send_policy)),
                    run_finished: false,
                    coordinator_stopping: false,
                }
            }
            Poll::Empty => v1::PollWorkReply::default(),
            Poll::Finished if self.stopping.is_cancelled() => v1::PollWorkReply {
                coordinator_stopping: true,
                ..Default::default()
            },
            Poll::Finished => v1::PollWorkReply {
                assignment: None,
                run_finished: true,
                coordinator_stopping: false,
            },
            Poll::UnknownWorker => return Err(ServiceError::UnknownWorker(worker.to_string())),
        })
    }
}

impl CoordinatorService {
    /// The reply to a taken result, with the worker's next job if it asked for one.
    async fn result_reply(
        &self,
        accepted: bool,
        header: &v1::ResultHeader,
        ahead: bool,
    ) -> Result<Response<v1::SubmitResultReply>, Status> {
        if !header.want_next {
            return Ok(Response::new(v1::SubmitResultReply {
                accepted,
                coordinator_stopping: self.stopping.is_cancelled(),
                ..Default::default()
            }));
        }
        let wait =
            Duration::from_millis(u64::from(header.next_wait_ms)).min(self.limits.max_poll_wait);
        // An unknown worker learns it at its next poll; the result itself was taken.
        let next = self
            .next_job(&header.worker_id, wait, ahead)
            .await
            .unwrap_or_default();
        Ok(Response::new(v1::SubmitResultReply {
            accepted,
            next_assignment: next.assignment,
            run_finished: next.run_finished,
            coordinator_stopping: next.coordinator_stopping,
        }))
    }

    /// Logs and maps a result refused because of who sent it.
    fn refuse_caller(&self, worker: &str, job_id: &str, error: CompleteError) -> ServiceError {
        warn!(run = %self.run.run_id, worker = %worker, job = %escaped(job_id), reason = %error, "result refused");
        match error {
            CompleteError::UnknownWorker => ServiceError::UnknownWorker(worker.to_string()),
            CompleteError::UnknownJob => ServiceError::UnknownJob(job_id.to_string()),
            CompleteError::NotHolder => ServiceError::NotHolder(job_id.to_string()),
        }
    }
}

/// Whether the call asks for a job held ahead of the worker's busy slots (design.md §10): its
/// metadata carries [`AHEAD_METADATA`] with [`AHEAD_VALUE`].
fn asks_ahead<T>(request: &Request<T>) -> bool {
    request
        .metadata()
        .get(AHEAD_METADATA)
        .is_some_and(|value| value.as_bytes() == AHEAD_VALUE.as_bytes())
}

/// The most characters of a worker's error (a traceback) kept in log lines and the run's error.
const MAX_LOGGED_ERROR_CHARS: usize = 16 * 1024;

/// Text a client sent, fit for a log line: control characters (newlines, escape sequences) and
/// quotes escaped, at most 256 characters kept.
pub(crate) fn escaped(text: &str) -> String {
    escaped_up_to(text, 256)
}

/// [`escaped`] keeping at most `kept` characters.
fn escaped_up_to(text: &str, kept: usize) -> String {
    let mut out: String = text
        .chars()
        .take(kept)
        .flat_map(char::escape_debug)
        .collect();
    if text.chars().nth(kept).is_some() {
        out.push_str("...");
    }
    out
}

type PolicyStream = Pin<Box<dyn Stream<Item = Result<v1::PolicyChunk, Status>> + Send>>;

#[tonic::async_trait]
impl Coordinator for CoordinatorService {
    async fn register(
        &self,
        request: Request<v1::RegisterRequest>,
    ) -> Result<Response<v1::RegisterReply>, Status> {
        let request = request.into_inner();
        if request.protocol_version != PROTOCOL_VERSION {
            warn!(worker = %escaped(&request.worker_name), worker_version = request.protocol_version, version = PROTOCOL_VERSION, "worker refused: protocol version mismatch");
            return Err(ServiceError::ProtocolVersion {
                worker: request.protocol_version,
                coordinator: PROTOCOL_VERSION,
            }
            .into());
        }
        if let Err(error) = worker_name_from_wire(&request.worker_name) {
            warn!(worker = %escaped(&request.worker_name), %error, "worker refused: invalid name");
            return Err(ServiceError::from(error).into());
        }
        let declared = match served_domains_from_wire(&request.domains) {
            Ok(declared) => declared,
            Err(error) => {
                warn!(worker = %request.worker_name, %error, "worker refused: invalid domains");
                return Err(ServiceError::from(error).into());
            }
        };
        let domain = &self.served;
        let serves_run = match served_version(&declared, domain) {
            Some(version) if version != domain.version => {
                warn!(worker = %request.worker_name, domain = %domain.name, worker_version = version, version = domain.version, "worker refused: domain version mismatch");
                return Err(ServiceError::DomainVersion {
                    domain: domain.name.clone(),
                    worker: version,
                    coordinator: domain.version,
                }
                .into());
            }
            Some(_) => true,
            None => {
                let served: Vec<&str> = declared.iter().map(|d| d.name.as_str()).collect();
                warn!(run = %self.run.run_id, worker = %request.worker_name, domain = %domain.name, served = ?served, "worker serves none of this run's domains: it gets no jobs");
                false
            }
        };
        let worker_id = self.cluster.with(|state| {
            state.register_as(
                &request.worker_name,
                serves_run,
                request.slots,
                Instant::now(),
            )
        });
        info!(run = %self.run.run_id, worker = %request.worker_name, worker_id = %worker_id, slots = request.slots, serves_run, "worker joined");
        if !serves_run {
            self.cluster.with(|state| {
                state.note_other_domains(&worker_id, declared.into_iter().map(|d| d.name).collect())
            });
        }
        Ok(Response::new(v1::RegisterReply {
            worker_id,
            protocol_version: PROTOCOL_VERSION,
            heartbeat_interval_ms: self.limits.heartbeat_interval.as_millis() as u32,
            run_domain: Some(v1::ServedDomain {
                name: domain.name.clone(),
                version: domain.version,
            }),
        }))
    }

    async fn heartbeat(
        &self,
        request: Request<v1::HeartbeatRequest>,
    ) -> Result<Response<v1::HeartbeatReply>, Status> {
        let request = request.into_inner();
        let abandon = self.cluster.with(|state| {
            state.heartbeat(&request.worker_id, &request.running_jobs, Instant::now())
        });
        if let Some(jobs) = abandon.as_ref().filter(|jobs| !jobs.is_empty()) {
            debug!(run = %self.run.run_id, worker = %self.worker_name(&request.worker_id), jobs = ?jobs, "worker told to abandon jobs past their deadline");
        }
        Ok(Response::new(v1::HeartbeatReply {
            known: abandon.is_some(),
            coordinator_stopping: self.stopping.is_cancelled(),
            abandon_jobs: abandon.unwrap_or_default(),
        }))
    }

    async fn poll_work(
        &self,
        request: Request<v1::PollWorkRequest>,
    ) -> Result<Response<v1::PollWorkReply>, Status> {
        let ahead = asks_ahead(&request);
        let request = request.into_inner();
        let wait = Duration::from_millis(u64::from(request.wait_ms)).min(self.limits.max_poll_wait);
        let reply = self.next_job(&request.worker_id, wait, ahead).await?;
        Ok(Response::new(reply))
    }

    async fn fetch_task_set(
        &self,
        request: Request<v1::FetchTaskSetRequest>,
    ) -> Result<Response<v1::TaskSetContent>, Status> {
        let request = request.into_inner();
        self.known(&request.worker_id)?;
        if request.content_digest != self.wire_task_set.content_digest {
            return Err(ServiceError::UnknownTaskSet(request.content_digest).into());
        }
        Ok(Response::new(task_set_content(&self.run.task_set)))
    }

    type FetchPolicyStream = PolicyStream;

    async fn fetch_policy(
        &self,
        request: Request<v1::FetchPolicyRequest>,
    ) -> Result<Response<Self::FetchPolicyStream>, Status> {
        let request = request.into_inner();
        self.known(&request.worker_id)?;
        let bytes = self
            .cluster
            .with(|state| state.policy(&request.digest))
            .ok_or(ServiceError::UnknownPolicy(request.digest))?;
        debug!(run = %self.run.run_id, worker = %self.worker_name(&request.worker_id), bytes = bytes.len(), "policy sent");
        let chunk_count = bytes.len().div_ceil(POLICY_CHUNK_BYTES).max(1);
        let chunks = (0..chunk_count).map(move |index| {
            let start = index * POLICY_CHUNK_BYTES;
            let end = (start + POLICY_CHUNK_BYTES).min(bytes.len());
            Ok(v1::PolicyChunk {
                data: bytes[start..end].to_vec(),
            })
        });
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks))))
    }

    async fn submit_result(
        &self,
        request: Request<Streaming<v1::ResultChunk>>,
    ) -> Result<Response<v1::SubmitResultReply>, Status> {
        let ahead = asks_ahead(&request);
        let (header, policy) = self.read_result(request.into_inner()).await?;
        let worker_id = header.worker_id.as_str();
        let job_id = header.job_id.as_str();
        let worker = self.worker_name(worker_id);
        let holding = self.cluster.with(|state| {
            let now = Instant::now();
            state.touch(worker_id, now);
            let holding = state.holding(worker_id, job_id, now);
            if holding.is_ok() {
                // The slot that ran this job is free: the job held ahead, if any, runs now.
                state.slot_freed(worker_id, job_id, now);
            }
            holding
        });
        let (spec, elapsed) = match holding {
            Ok(Holding::Pending(spec, elapsed)) => (spec, elapsed),
            Ok(Holding::Done) => {
                info!(run = %self.run.run_id, worker = %worker, job = %job_id, "duplicate result dropped: the job was done already");
                return self.result_reply(false, &header, ahead).await;
            }
            Err(error) => return Err(self.refuse_caller(&worker, job_id, error).into()),
        };
        let outcome = if header.error.is_empty() {
            match self.checked_output(&spec, &header, policy) {
                Ok(output) => Ok(output),
                Err(error) => {
                    let refused = self.cluster.with(|state| state.refuse(worker_id, job_id));
                    warn!(run = %self.run.run_id, node = %spec.label, worker = %worker, job = %job_id, %error, strikes = refused.strikes, requeued = refused.requeued.is_some(), "invalid result refused: the job is queued again");
                    if let Some(requeued) = refused.dropped {
                        warn!(run = %self.run.run_id, worker = %worker, strikes = refused.strikes, requeued = ?requeued, "worker dropped: too many invalid results");
                    }
                    return Err(error.into());
                }
            }
        } else {
            let message = escaped_up_to(&header.error, MAX_LOGGED_ERROR_CHARS);
            let kept: String = header.error.chars().take(MAX_LOGGED_ERROR_CHARS).collect();
            let attempted = self
                .cluster
                .with(|state| state.fail(worker_id, job_id, &kept));
            match attempted {
                Some(Attempted::Retried { attempts, .. }) => {
                    warn!(run = %self.run.run_id, node = %spec.label, worker = %worker, job = %job_id, attempts, max_attempts = MAX_FAILED_ATTEMPTS, error = %message, "evaluation failed on the worker: queued again for another attempt");
                }
                Some(Attempted::Final { .. }) => {
                    error!(run = %self.run.run_id, node = %spec.label, worker = %worker, job = %job_id, attempts = MAX_FAILED_ATTEMPTS, error = %message, "evaluation failed on every attempt: the run fails");
                }
                Some(Attempted::Superseded { .. } | Attempted::NotStarted { .. }) => {
                    warn!(run = %self.run.run_id, node = %spec.label, worker = %worker, job = %job_id, error = %message, "evaluation failed on a former holder: not counted, another attempt is under way");
                    return self.result_reply(false, &header, ahead).await;
                }
                None => {
                    info!(run = %self.run.run_id, worker = %worker, job = %job_id, "duplicate result dropped: the job was done already");
                    return self.result_reply(false, &header, ahead).await;
                }
            }
            return self.result_reply(true, &header, ahead).await;
        };
        let completion = self
            .cluster
            .with(|state| state.complete(worker_id, job_id, outcome));
        let accepted = match completion {
            Ok(Completion::Accepted) => {
                if let Some(child) = &header.child_policy {
                    // The worker keeps the child it produced.
                    self.cluster
                        .with(|state| state.note_held(worker_id, &child.digest));
                }
                debug!(run = %self.run.run_id, node = %spec.label, worker = %worker, score = header.score, steps = header.source_steps.checked_add(header.target_steps), seconds = elapsed.as_secs_f64(), error = %escaped(&header.error), "node evaluated");
                true
            }
            Ok(Completion::Dropped) => {
                info!(run = %self.run.run_id, worker = %worker, job = %job_id, "duplicate result dropped: the job was done already");
                false
            }
            // The worker was dropped or declared dead meanwhile.
            Err(error) => return Err(self.refuse_caller(&worker, job_id, error).into()),
        };
        self.result_reply(accepted, &header, ahead).await
    }

    async fn hand_back(
        &self,
        request: Request<v1::HandBackRequest>,
    ) -> Result<Response<v1::HandBackReply>, Status> {
        let request = request.into_inner();
        self.known(&request.worker_id)?;
        let worker = self.worker_name(&request.worker_id);
        let requeued = self.cluster.with(|state| {
            let held = state.hand_back(&request.worker_id, &request.job_id);
            if held.is_some() {
                // A slot that could not run its job is free: the job held ahead runs now.
                state.slot_freed(&request.worker_id, &request.job_id, Instant::now());
            }
            held
        });
        match &requeued {
            Some(label) => {
                warn!(run = %self.run.run_id, node = %label, worker = %worker, job = %request.job_id, reason = %escaped(&request.reason), "job handed back: queued again")
            }
            None => {
                info!(run = %self.run.run_id, worker = %worker, job = %escaped(&request.job_id), "hand-back of a job not held by this worker ignored")
            }
        }
        Ok(Response::new(v1::HandBackReply {
            requeued: requeued.is_some(),
        }))
    }

    async fn leave(
        &self,
        request: Request<v1::LeaveRequest>,
    ) -> Result<Response<v1::LeaveReply>, Status> {
        let request = request.into_inner();
        let worker = self.worker_name(&request.worker_id);
        let returned = self.cluster.with(|state| state.leave(&request.worker_id));
        info!(run = %self.run.run_id, worker = %worker, returned = ?returned, "worker left");
        Ok(Response::new(v1::LeaveReply {}))
    }
}
