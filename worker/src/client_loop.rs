//! The worker's main loop: `slots` loops of poll → fetch what is missing → evaluate on one of
//! `slots` dedicated threads → stream the result back, one heartbeat loop, and the drain. On
//! `shutdown` (SIGTERM) the slots stop polling, finish their jobs within the drain grace or hand
//! them back, and the worker leaves; on `run_finished` it exits (or, with `stay`, waits for the
//! next run). When the coordinator says it is stopping (or stops answering), running evaluations
//! go on, their results are kept if they cannot be delivered ([`crate::kept_results`]), and the
//! slots keep reconnecting — a restarted coordinator gets this worker back — until the give-up
//! time passes without an answer ([`crate::contact`]).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use cursus_common::evaluation::evaluate_encoded;
use cursus_common::evaluation_threads::EvaluationThreads;
use cursus_common::task_set::TaskSet;
use cursus_proto::convert::{
    curriculum_from_wire, failure_header, policy_digest, policy_ref, result_header,
    settings_from_wire, task_set_from_wire, ConvertError,
};
use cursus_proto::v1::{self, result_chunk::Part};
use cursus_proto::POLICY_CHUNK_BYTES;
use rustc_hash::FxHashSet;
use tokio::task::JoinSet;
use tokio_stream::StreamExt;
use tokio_util::sync::CancellationToken;
use tonic::{Code, Status};
use tracing::{debug, info, warn};

use crate::config::WorkerConfig;
use crate::connection::{connect, CoordinatorClient};
use crate::contact::{error_chain, Contact};
use crate::error::WorkerError;
use crate::kept_results::{EvaluationKey, KeptResult, KeptResults};
use crate::policy_store::PolicyStore;
use crate::session::Session;
use crate::task_set_store::{TaskSetKey, TaskSetStore};

/// The largest policy a worker accepts from the coordinator (the codec's payload limit).
const MAX_POLICY_BYTES: u64 = cursus_common::agent::codec::MAX_PAYLOAD_LENGTH;

/// How a worker ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorkerExit {
    /// The coordinator said the run is over.
    RunFinished,
    /// Shut down (SIGTERM): jobs finished or handed back, then left.
    Drained {
        /// Jobs handed back unfinished.
        handed_back: usize,
    },
}

impl WorkerExit {
    /// The process exit code of this ending: 0 when the run is over,
    /// [`EXIT_DRAINED`](crate::error::EXIT_DRAINED) when stopped before that.
    pub fn exit_code(&self) -> u8 {
        match self {
            WorkerExit::RunFinished => 0,
            WorkerExit::Drained { .. } => crate::error::EXIT_DRAINED,
        }
    }
}

struct Shared {
    config: WorkerConfig,
    client: CoordinatorClient,
    session: Session,
    contact: Arc<Contact>,
    kept: Mutex<KeptResults>,
    policies: Mutex<PolicyStore>,
    task_sets: Mutex<TaskSetStore>,
    running: Mutex<FxHashSet<String>>,
    evaluations: EvaluationThreads,
    shutdown: CancellationToken,
    /// The run is over, or the worker failed: every slot stops at once.
    finished: CancellationToken,
}

/// How long a slot waits before polling again a coordinator that said it is stopping.
const STOPPING_RETRY: Duration = Duration::from_millis(500);

/// Runs the worker until the run finishes or `shutdown` fires (then drains).
pub async fn run_worker(
    config: WorkerConfig,
    shutdown: CancellationToken,
) -> Result<WorkerExit, WorkerError> {
    let client = connect(&config)?;
    let contact = Arc::new(Contact::new(
        config.coordinator.clone(),
        config.give_up_after,
    ));
    let shared = Arc::new(Shared {
        session: Session::new(
            client.clone(),
            contact.clone(),
            config.name.clone(),
            config.slots as u32,
        ),
        contact,
        kept: Mutex::new(KeptResults::new(2 * config.slots)),
        policies: Mutex::new(PolicyStore::new(config.policy_cache_bytes)),
        task_sets: Mutex::new(TaskSetStore::default()),
        running: Mutex::new(FxHashSet::default()),
        evaluations: EvaluationThreads::new(config.slots, "cursus-worker-evaluation"),
        client,
        config,
        shutdown: shutdown.clone(),
        finished: CancellationToken::new(),
    });
    if shared.session.registration(&shutdown).await?.is_none() {
        return Ok(WorkerExit::Drained { handed_back: 0 });
    }
    let heartbeat = tokio::spawn(heartbeat_loop(shared.clone()));
    let mut slots = JoinSet::new();
    for slot in 0..shared.config.slots {
        slots.spawn(slot_loop(shared.clone(), slot));
    }
    let mut handed_back = Vec::new();
    let mut refusal = None;
    while let Some(joined) = slots.join_next().await {
        match joined.expect("a slot loop panicked") {
            Ok(returned) => handed_back.extend(returned),
            Err(error) => {
                refusal.get_or_insert(error);
                shared.finished.cancel();
            }
        }
    }
    heartbeat.abort();
    if let Some(error) = refusal {
        return Err(error);
    }
    if shared.finished.is_cancelled() && !shutdown.is_cancelled() {
        info!(worker = %shared.config.name, "run finished: exiting");
        return Ok(WorkerExit::RunFinished);
    }
    if let Some(registration) = shared.session.current() {
        let mut client = shared.client.clone();
        let leave = client.leave(v1::LeaveRequest {
            worker_id: registration.worker_id,
            returned_jobs: handed_back.clone(),
        });
        if let Err(error) = tokio::time::timeout(Duration::from_secs(2), leave).await {
            warn!(worker = %shared.config.name, %error, "could not tell the coordinator that this worker leaves");
        }
    }
    info!(worker = %shared.config.name, handed_back = handed_back.len(), "drained: left the coordinator");
    Ok(WorkerExit::Drained {
        handed_back: handed_back.len(),
    })
}

async fn heartbeat_loop(shared: Arc<Shared>) {
    loop {
        let interval = shared
            .session
            .current()
            .map_or(Duration::from_millis(200), |r| r.heartbeat_interval);
        tokio::time::sleep(interval).await;
        let Some(registration) = shared.session.current() else {
            continue;
        };
        let running: Vec<String> = shared
            .running
            .lock()
            .expect("running lock")
            .iter()
            .cloned()
            .collect();
        let request = v1::HeartbeatRequest {
            worker_id: registration.worker_id.clone(),
            running_jobs: running,
        };
        if let Ok(reply) = shared.client.clone().heartbeat(request).await {
            let reply = reply.into_inner();
            if !reply.coordinator_stopping {
                shared.contact.answered();
            }
            if !reply.known {
                info!(worker = %shared.config.name, "the coordinator does not know this worker: registering again");
                shared.session.invalidate(registration.generation);
            }
        }
    }
}

/// One slot: returns the jobs it handed back.
async fn slot_loop(shared: Arc<Shared>, slot: usize) -> Result<Vec<String>, WorkerError> {
    let mut handed_back = Vec::new();
    let mut backoff = Duration::from_millis(50);
    let mut pending: Option<(String, v1::Assignment)> = None;
    loop {
        if shared.shutdown.is_cancelled() || shared.finished.is_cancelled() {
            // A job received with the last result is handed back by Leave.
            return Ok(handed_back);
        }
        if let Some((worker_id, assignment)) = pending.take() {
            match run_assignment(&shared, &worker_id, assignment).await {
                AssignmentEnd::Done {
                    next,
                    run_finished,
                    stopping,
                } => {
                    if run_finished && !shared.config.stay {
                        run_over(&shared);
                        return Ok(handed_back);
                    }
                    if stopping {
                        coordinator_stopping(&shared, slot).await?;
                    }
                    pending = next.map(|assignment| (worker_id, *assignment));
                }
                AssignmentEnd::HandedBack(job) => handed_back.push(job),
            }
            continue;
        }
        let Some(registration) = shared.session.registration(&shared.shutdown).await? else {
            return Ok(handed_back);
        };
        let request = v1::PollWorkRequest {
            worker_id: registration.worker_id.clone(),
            wait_ms: shared.config.poll_wait.as_millis() as u32,
        };
        let mut client = shared.client.clone();
        let reply = tokio::select! {
            reply = client.poll_work(request) => reply,
            () = shared.shutdown.cancelled() => return Ok(handed_back),
            () = shared.finished.cancelled() => return Ok(handed_back),
        };
        match reply {
            Ok(reply) => {
                backoff = Duration::from_millis(50);
                let reply = reply.into_inner();
                if reply.coordinator_stopping {
                    coordinator_stopping(&shared, slot).await?;
                    continue;
                }
                shared.contact.answered();
                if reply.run_finished {
                    if !shared.config.stay {
                        run_over(&shared);
                        return Ok(handed_back);
                    }
                    tokio::time::sleep(Duration::from_millis(500)).await;
                    continue;
                }
                pending = reply
                    .assignment
                    .map(|assignment| (registration.worker_id.clone(), assignment));
            }
            Err(status) if status.code() == Code::NotFound => {
                shared.contact.answered();
                shared.session.invalidate(registration.generation);
            }
            Err(status) => {
                shared.contact.failed(&status)?;
                if backoff == Duration::from_millis(50) {
                    warn!(worker = %shared.config.name, slot, error = %error_chain(&status), "poll failed: retrying");
                }
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(Duration::from_secs(1));
            }
        }
    }
}

/// The run is over: every slot stops (a job still running is not needed any more).
fn run_over(shared: &Shared) {
    if !shared.finished.is_cancelled() {
        info!(worker = %shared.config.name, "the coordinator says the run is finished");
    }
    shared.finished.cancel();
}

/// The coordinator said it is going away before the run is over: wait a little before polling
/// again (a restarted coordinator answers NOT_FOUND, and the worker registers with it), unless no
/// coordinator has answered for the give-up time.
async fn coordinator_stopping(shared: &Shared, slot: usize) -> Result<(), WorkerError> {
    if slot == 0 {
        info!(worker = %shared.config.name, kept_results = shared.kept.lock().expect("kept lock").len(), "the coordinator is stopping before the run is over: reconnecting");
    }
    shared
        .contact
        .check("the coordinator said it is stopping")?;
    tokio::select! {
        () = tokio::time::sleep(STOPPING_RETRY) => {}
        () = shared.shutdown.cancelled() => {}
        () = shared.finished.cancelled() => {}
    }
    Ok(())
}

/// What a job needs locally, prepared from an assignment.
struct PreparedJob {
    task_set: Arc<TaskSet>,
    settings: cursus_common::settings::EvaluationSettings,
    node: cursus_common::curriculum::Curriculum,
    label: String,
    seed: u64,
    parent: Arc<Vec<u8>>,
}

/// Why a job could not be prepared.
enum PrepareError {
    /// The assignment is malformed: reported as a failed evaluation.
    Convert(ConvertError),
    /// A fetch failed (the coordinator went away, or the job is gone).
    Fetch(Status),
}

impl From<ConvertError> for PrepareError {
    fn from(error: ConvertError) -> Self {
        PrepareError::Convert(error)
    }
}

impl From<Status> for PrepareError {
    fn from(status: Status) -> Self {
        PrepareError::Fetch(status)
    }
}

/// How one assignment ended.
enum AssignmentEnd {
    /// Finished (or dropped); the coordinator's reply may carry the next job.
    Done {
        /// The next job, sent with the reply to the result.
        next: Option<Box<v1::Assignment>>,
        /// The run is over.
        run_finished: bool,
        /// The coordinator is going away before the run is over.
        stopping: bool,
    },
    /// The drain grace ran out: the job (by id) is handed back.
    HandedBack(String),
}

const NOTHING_NEXT: AssignmentEnd = AssignmentEnd::Done {
    next: None,
    run_finished: false,
    stopping: false,
};

/// Runs one assignment to its end.
async fn run_assignment(
    shared: &Arc<Shared>,
    worker_id: &str,
    assignment: v1::Assignment,
) -> AssignmentEnd {
    let job_id = assignment.job_id.clone();
    let run_id = assignment.run_id.clone();
    let key = EvaluationKey::of(&assignment);
    let kept = key
        .as_ref()
        .and_then(|key| shared.kept.lock().expect("kept lock").take(key));
    if let (Some(key), Some(kept)) = (key.clone(), kept) {
        info!(run = %run_id, worker = %shared.config.name, job = %job_id, score = kept.numbers.score, "result kept from an earlier coordinator: sent without evaluating again");
        return deliver(shared, worker_id, &job_id, key, kept).await;
    }
    let prepared = match prepare(shared, worker_id, assignment).await {
        Ok(prepared) => prepared,
        Err(PrepareError::Convert(error)) => {
            warn!(run = %run_id, worker = %shared.config.name, job = %job_id, %error, "malformed assignment");
            submit(
                shared,
                failure_header(worker_id, &job_id, error.to_string()),
                None,
            )
            .await;
            return NOTHING_NEXT;
        }
        Err(PrepareError::Fetch(status)) => {
            warn!(run = %run_id, worker = %shared.config.name, job = %job_id, error = %status.message(), "cannot fetch what the job needs: handing it back");
            hand_back(shared, worker_id, &job_id, status.message()).await;
            return NOTHING_NEXT;
        }
    };
    shared
        .running
        .lock()
        .expect("running lock")
        .insert(job_id.clone());
    let started = Instant::now();
    let evaluation = {
        let prepared = Arc::new(prepared);
        let inputs = prepared.clone();
        let task = shared.evaluations.submit(move || {
            evaluate_encoded(
                &inputs.task_set,
                &inputs.settings,
                &inputs.node,
                &inputs.parent,
                inputs.seed,
            )
        });
        let drain_over = async {
            shared.shutdown.cancelled().await;
            tokio::time::sleep(shared.config.drain_grace).await;
        };
        tokio::select! {
            joined = task => Some((joined, prepared)),
            () = drain_over => None,
            () = shared.finished.cancelled() => None,
        }
    };
    shared.running.lock().expect("running lock").remove(&job_id);
    let Some((joined, prepared)) = evaluation else {
        if !shared.finished.is_cancelled() {
            info!(run = %run_id, worker = %shared.config.name, job = %job_id, "drain grace over: job handed back");
        }
        return AssignmentEnd::HandedBack(job_id);
    };
    let seconds = started.elapsed().as_secs_f64();
    match joined {
        Ok(Ok((evaluation, child))) => {
            let numbers = evaluation.result;
            let child = Arc::new(child);
            let reference = policy_ref(&child);
            shared
                .policies
                .lock()
                .expect("policy lock")
                .insert(reference.digest.clone(), child.clone());
            debug!(run = %run_id, node = %prepared.label, worker = %shared.config.name, score = numbers.score, steps = numbers.source_steps + numbers.target_steps, seconds, "evaluation finished");
            let kept = KeptResult { numbers, child };
            if let Some(key) = key {
                return deliver(shared, worker_id, &job_id, key, kept).await;
            }
            let header = result_header(&numbers, worker_id, &job_id, reference);
            submit(shared, header, Some(kept.child)).await;
        }
        Ok(Err(error)) => {
            warn!(run = %run_id, node = %prepared.label, worker = %shared.config.name, %error, "evaluation failed");
            submit(
                shared,
                failure_header(worker_id, &job_id, error.to_string()),
                None,
            )
            .await;
        }
        Err(error) => {
            warn!(run = %run_id, node = %prepared.label, worker = %shared.config.name, %error, "evaluation did not run to its end");
            submit(
                shared,
                failure_header(worker_id, &job_id, error.to_string()),
                None,
            )
            .await;
        }
    }
    NOTHING_NEXT
}

/// Sends a finished result (asking for the next job unless draining). If it cannot be delivered,
/// or the coordinator took it while stopping (its run ended without it), the result is kept for
/// the coordinator that resumes the run.
async fn deliver(
    shared: &Arc<Shared>,
    worker_id: &str,
    job_id: &str,
    key: EvaluationKey,
    kept: KeptResult,
) -> AssignmentEnd {
    let mut header = result_header(&kept.numbers, worker_id, job_id, policy_ref(&kept.child));
    if !shared.shutdown.is_cancelled() {
        header.want_next = true;
        header.next_wait_ms = shared.config.poll_wait.as_millis() as u32;
    }
    let reply = submit(shared, header, Some(kept.child.clone())).await;
    let stopping = reply
        .as_ref()
        .is_none_or(|reply| reply.coordinator_stopping);
    if stopping {
        info!(worker = %shared.config.name, job = %job_id, "result kept for the coordinator that resumes the run");
        shared.kept.lock().expect("kept lock").keep(key, kept);
    } else {
        shared.contact.answered();
    }
    match reply {
        Some(reply) => AssignmentEnd::Done {
            next: reply.next_assignment.map(Box::new),
            run_finished: reply.run_finished,
            stopping,
        },
        None => NOTHING_NEXT,
    }
}

async fn prepare(
    shared: &Arc<Shared>,
    worker_id: &str,
    assignment: v1::Assignment,
) -> Result<PreparedJob, PrepareError> {
    let evaluation = assignment
        .evaluation
        .ok_or(ConvertError::Missing("evaluation"))?;
    let reference = evaluation
        .task_set
        .ok_or(ConvertError::Missing("evaluation.task_set"))?;
    let task_set = task_set(shared, worker_id, &reference).await?;
    if task_set.kind.name() != evaluation.domain {
        return Err(ConvertError::Invalid {
            field: "domain",
            reason: format!("`{}` differs from the task set's", evaluation.domain),
        }
        .into());
    }
    let settings = settings_from_wire(
        evaluation
            .settings
            .as_ref()
            .ok_or(ConvertError::Missing("evaluation.settings"))?,
        task_set.kind,
    )?;
    let node = curriculum_from_wire(&task_set, &evaluation.curriculum)?;
    let parent_ref = evaluation
        .parent_policy
        .ok_or(ConvertError::Missing("evaluation.parent_policy"))?;
    let parent = policy(
        shared,
        worker_id,
        &parent_ref,
        evaluation.parent_policy_bytes,
    )
    .await?;
    let label = cursus_common::curriculum::label(&evaluation.curriculum);
    Ok(PreparedJob {
        task_set,
        settings,
        node,
        label,
        seed: evaluation.seed,
        parent,
    })
}

async fn task_set(
    shared: &Arc<Shared>,
    worker_id: &str,
    reference: &v1::TaskSetRef,
) -> Result<Arc<TaskSet>, PrepareError> {
    let key: TaskSetKey = (
        reference.content_digest.clone(),
        reference
            .has_selection
            .then(|| reference.selected_sources.clone()),
    );
    if let Some(set) = shared.task_sets.lock().expect("task set lock").get(&key) {
        return Ok(set);
    }
    let content = shared
        .client
        .clone()
        .fetch_task_set(v1::FetchTaskSetRequest {
            worker_id: worker_id.to_string(),
            content_digest: reference.content_digest.clone(),
        })
        .await?
        .into_inner();
    let set = Arc::new(task_set_from_wire(content, reference)?);
    shared
        .task_sets
        .lock()
        .expect("task set lock")
        .insert(key, set.clone());
    Ok(set)
}

/// The parent policy: the copy this worker holds, else the bytes sent with the assignment (small
/// policies), else fetched by digest; what is received is checked against the reference and kept.
async fn policy(
    shared: &Arc<Shared>,
    worker_id: &str,
    reference: &v1::PolicyRef,
    sent: Vec<u8>,
) -> Result<Arc<Vec<u8>>, PrepareError> {
    if let Some(bytes) = shared
        .policies
        .lock()
        .expect("policy lock")
        .get(&reference.digest)
    {
        return Ok(bytes);
    }
    if reference.size_bytes > MAX_POLICY_BYTES {
        return Err(ConvertError::Invalid {
            field: "parent_policy.size_bytes",
            reason: format!("{} exceeds {MAX_POLICY_BYTES}", reference.size_bytes),
        }
        .into());
    }
    let bytes = if sent.is_empty() {
        fetch_policy(shared, worker_id, reference).await?
    } else {
        sent
    };
    if bytes.len() as u64 != reference.size_bytes || policy_digest(&bytes) != reference.digest {
        return Err(ConvertError::Invalid {
            field: "parent_policy",
            reason: "bytes do not match the digest and size".into(),
        }
        .into());
    }
    let bytes = Arc::new(bytes);
    shared
        .policies
        .lock()
        .expect("policy lock")
        .insert(reference.digest.clone(), bytes.clone());
    Ok(bytes)
}

/// Streams a policy's bytes from the coordinator (at most the declared size).
async fn fetch_policy(
    shared: &Arc<Shared>,
    worker_id: &str,
    reference: &v1::PolicyRef,
) -> Result<Vec<u8>, PrepareError> {
    let mut stream = shared
        .client
        .clone()
        .fetch_policy(v1::FetchPolicyRequest {
            worker_id: worker_id.to_string(),
            digest: reference.digest.clone(),
        })
        .await?
        .into_inner();
    let mut bytes = Vec::with_capacity(reference.size_bytes as usize);
    while let Some(chunk) = stream.next().await {
        let chunk = chunk?;
        if (bytes.len() + chunk.data.len()) as u64 > reference.size_bytes {
            return Err(ConvertError::Invalid {
                field: "parent_policy",
                reason: "more bytes than declared".into(),
            }
            .into());
        }
        bytes.extend_from_slice(&chunk.data);
    }
    Ok(bytes)
}

/// Gives a job this worker cannot run back to the coordinator, which queues it again. If the
/// coordinator cannot be reached it has gone away, and a restarted one does not know the job.
async fn hand_back(shared: &Arc<Shared>, worker_id: &str, job_id: &str, reason: &str) {
    let request = v1::HandBackRequest {
        worker_id: worker_id.to_string(),
        job_id: job_id.to_string(),
        reason: reason.to_string(),
    };
    let mut client = shared.client.clone();
    match tokio::time::timeout(Duration::from_secs(2), client.hand_back(request)).await {
        Ok(Ok(_)) => {}
        Ok(Err(status)) => {
            warn!(worker = %shared.config.name, job = %job_id, error = %status.message(), "could not hand the job back")
        }
        Err(_) => {
            warn!(worker = %shared.config.name, job = %job_id, "could not hand the job back: no answer within 2 s")
        }
    }
}

/// Streams a result: the header, then the child policy in chunks of at most 1 MiB. Returns the
/// coordinator's reply if it was delivered.
async fn submit(
    shared: &Arc<Shared>,
    header: v1::ResultHeader,
    child: Option<Arc<Vec<u8>>>,
) -> Option<v1::SubmitResultReply> {
    let job_id = header.job_id.clone();
    let mut chunks = vec![v1::ResultChunk {
        part: Some(Part::Header(header)),
    }];
    if let Some(child) = child {
        chunks.extend(
            child
                .chunks(POLICY_CHUNK_BYTES)
                .map(|data| v1::ResultChunk {
                    part: Some(Part::PolicyData(data.to_vec())),
                }),
        );
    }
    // With `want_next` the reply waits up to one poll for the next job; a job that arrives while
    // draining goes back to the coordinator with Leave.
    match shared
        .client
        .clone()
        .submit_result(tokio_stream::iter(chunks))
        .await
    {
        Ok(reply) => {
            let reply = reply.into_inner();
            if !reply.accepted {
                info!(worker = %shared.config.name, job = %job_id, "result not needed: the job was done elsewhere");
            }
            Some(reply)
        }
        Err(status) => {
            warn!(worker = %shared.config.name, job = %job_id, error = %status.message(), "result not delivered");
            None
        }
    }
}
