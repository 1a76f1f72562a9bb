//! One slot of the worker: poll for a job → fetch what it needs ([`crate::fetch`]) → evaluate it
//! on one of the worker's evaluation threads → send the result ([`crate::submit`]), whose reply
//! may carry the next job; a worker with `slots` slots runs `slots` of these loops, so at most
//! `slots` jobs at once. A job is a node evaluation or a test job (`cursus experiment --listen`,
//! design.md §10): the test phase of the policy sent in the parent's place, answered with the
//! score and curve and no policy.
//!
//! The decisions a slot makes:
//! - **Shutdown** (SIGTERM): stop polling; a running evaluation has the drain grace to finish
//!   (its result is sent), after that its job is handed back (with `Leave`, by the lifecycle).
//! - **Run finished**: every slot stops (a running evaluation is not needed any more); with
//!   `stay`, keep polling for the next run instead.
//! - **Coordinator stopping** (it goes away before the run is over): keep evaluating, keep an
//!   evaluation's result it could not take ([`crate::kept_results`]; a test job's is dropped: the
//!   resumed experiment asks again), poll again after a pause; a restarted
//!   coordinator answers NOT_FOUND, the slot registers again and later answers the same
//!   evaluation from the kept result.
//! - **A failed poll**: retry with backoff (50 ms doubling to 1 s) until the give-up time passes
//!   without an answer ([`crate::contact`]), or at once stop on a permanent failure.
//! - **Abandon** (the coordinator took the job back past its evaluation deadline, design.md
//!   §6.1): a thread cannot be stopped, so the computation runs to its end, but its result is
//!   dropped, and the slot takes its next job only when the computation returns; the job held
//!   ahead, which would wait behind it, is handed back.
//!
//! **A job held ahead** (design.md §10): while a slot evaluates, the worker asks for one job more
//! (`PollWork` with the ahead metadata, answered at once). When an evaluation ends with a job held
//! ahead, the slot starts that job first and sends the result behind it, in the background,
//! asking with it for the next job ahead (again answered at once); so neither the result's round
//! trip nor the next job's wait is on the slot's path. Without a job held ahead (the coordinator
//! had none to spare) the result goes as before, its reply waiting up to one poll for the next
//! job. The worker holds at most one job ahead; whoever asks for it holds [`Shared::ahead`]'s
//! lock until the answer, so a slot that frees meanwhile waits for that answer (one round trip at
//! most) rather than asking again, and the coordinator's view (design.md §10: the job held ahead
//! runs when the worker reports on one of its running jobs) matches what the worker does. A
//! draining worker asks for nothing ahead, and a job held ahead when it stops goes back with
//! `Leave`.

use std::sync::Arc;
use std::time::{Duration, Instant};

use cursus_common::evaluation::{NodeEvaluation, TestOutcome};

use cursus_common::task_set_evaluation::{evaluate_encoded, test_encoded, EncodedEvaluationError};
use cursus_proto::convert::{failure_header, policy_ref, result_header, test_header};
use cursus_proto::v1;
use tokio::sync::OwnedMutexGuard;
use tonic::Code;
use tracing::{debug, info, warn};

use crate::contact::error_chain;
use crate::error::WorkerError;
use crate::fetch::{prepare, PrepareError};
use crate::kept_results::{EvaluationKey, KeptResult};
use crate::shared::{AheadJob, Shared};
use crate::submit::{hand_back, submit};
use crate::transport::Transport;

/// How long a slot waits before polling again a coordinator that said it is stopping.
const STOPPING_RETRY: Duration = Duration::from_millis(500);

/// A job for a slot: the worker id it was assigned under, the assignment, and whether it was
/// held ahead (then the result sent behind it asks for the job after it).
struct Pending {
    worker_id: String,
    assignment: v1::Assignment,
    was_ahead: bool,
}

/// One slot: returns the jobs it handed back. Before it returns, every answer the worker still
/// waits for about a job held ahead (a request, a result sent behind one) has come, so that a
/// `Leave` after it returns every job this worker holds.
pub(crate) async fn slot_loop<T: Transport>(
    shared: Arc<Shared<T>>,
    slot: usize,
) -> Result<Vec<String>, WorkerError> {
    let result = serve(&shared, slot).await;
    drop(shared.ahead.lock().await);
    result
}

async fn serve<T: Transport>(
    shared: &Arc<Shared<T>>,
    slot: usize,
) -> Result<Vec<String>, WorkerError> {
    let shared = shared.clone();
    let mut handed_back = Vec::new();
    let mut backoff = Duration::from_millis(50);
    let mut pending: Option<Pending> = None;
    loop {
        if shared.shutdown.is_cancelled() || shared.finished.is_cancelled() {
            // A job received with the last result, or held ahead, is handed back by Leave.
            return Ok(handed_back);
        }
        if pending.is_none() {
            // A job held ahead that no running job waited for (it came after the slot's last
            // result, or the slot's last job could not run).
            let mut ahead = shared.ahead.lock().await;
            pending = shared
                .take_ahead(&mut ahead)
                .map(|(worker_id, assignment)| Pending {
                    worker_id,
                    assignment,
                    was_ahead: true,
                });
            drop(ahead);
        }
        if let Some(Pending {
            worker_id,
            assignment,
            was_ahead,
        }) = pending.take()
        {
            match run_assignment(&shared, &worker_id, assignment, was_ahead).await {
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
                    pending = next.map(|next| match next {
                        Next::Assigned(assignment) => Pending {
                            worker_id,
                            assignment: *assignment,
                            was_ahead: false,
                        },
                        Next::HeldAhead(worker_id, assignment) => Pending {
                            worker_id,
                            assignment: *assignment,
                            was_ahead: true,
                        },
                    });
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
        let reply = tokio::select! {
            reply = shared.coordinator.poll_work(request, false) => reply,
            () = shared.shutdown.cancelled() => return Ok(handed_back),
            () = shared.finished.cancelled() => return Ok(handed_back),
        };
        match reply {
            Ok(reply) => {
                backoff = Duration::from_millis(50);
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
                pending = reply.assignment.map(|assignment| Pending {
                    worker_id: registration.worker_id.clone(),
                    assignment,
                    was_ahead: false,
                });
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
fn run_over<T: Transport>(shared: &Shared<T>) {
    if !shared.finished.is_cancelled() {
        info!(worker = %shared.config.name, "the coordinator says the run is finished");
    }
    shared.finished.cancel();
}

/// The coordinator said it is going away before the run is over: wait a little before polling
/// again (a restarted coordinator answers NOT_FOUND, and the worker registers with it), unless no
/// coordinator has answered for the give-up time.
async fn coordinator_stopping<T: Transport>(
    shared: &Shared<T>,
    slot: usize,
) -> Result<(), WorkerError> {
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

/// The job a slot runs after the one that ended.
enum Next {
    /// Sent with the reply to the result, under the same worker id.
    Assigned(Box<v1::Assignment>),
    /// The job held ahead (with the worker id it was assigned under); the result goes behind it.
    HeldAhead(String, Box<v1::Assignment>),
}

/// How one assignment ended.
enum AssignmentEnd {
    /// Finished (or dropped); the coordinator's reply may carry the next job.
    Done {
        /// The next job: sent with the reply to the result, or the one held ahead.
        next: Option<Next>,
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

/// What a finished job sends back.
enum Finished {
    /// A node evaluation's numbers and child policy, kept for the coordinator that resumes the run
    /// if they cannot be delivered (with the evaluation's key).
    Evaluated(Option<EvaluationKey>, KeptResult),
    /// A test job's result header (not kept if undelivered: design.md §8).
    Tested(v1::ResultHeader),
}

/// What a result asks for with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ask {
    /// Nothing (draining).
    Nothing,
    /// The next job, the reply waiting up to one poll for it.
    Next,
    /// The next job to hold ahead, answered at once (design.md §10).
    Ahead,
}

/// Asks, in the background, for a job to hold ahead of the slots, unless the worker is draining,
/// holds one already, is asking already (design.md §10), or skips asking after refusals (a
/// request on its own costs a round trip; one with a result costs nothing more).
fn ask_ahead<T: Transport>(shared: &Arc<Shared<T>>, worker_id: &str) {
    if shared.shutdown.is_cancelled() {
        return;
    }
    let Ok(mut ahead) = shared.ahead.clone().try_lock_owned() else {
        return;
    };
    if ahead.is_some() || !shared.may_ask_ahead() {
        return;
    }
    let shared = shared.clone();
    let worker_id = worker_id.to_string();
    tokio::spawn(async move {
        let request = v1::PollWorkRequest {
            worker_id: worker_id.clone(),
            wait_ms: 0,
        };
        match shared.coordinator.poll_work(request, true).await {
            Ok(reply) => {
                shared.ahead_answered(reply.assignment.is_some());
                if let Some(assignment) = reply.assignment {
                    debug!(worker = %shared.config.name, job = %assignment.job_id, "job held ahead");
                    shared.keep_ahead(&mut ahead, worker_id, assignment);
                }
            }
            // The slot's own calls notice a lost coordinator or registration.
            Err(status) => {
                debug!(worker = %shared.config.name, error = %status.message(), "no job held ahead: the request failed");
            }
        }
    });
}

/// Hands back the job held ahead, if any: the slot it waited for stays busy with a computation
/// that cannot be stopped (its job was abandoned).
async fn hand_back_ahead<T: Transport>(shared: &Shared<T>) {
    let taken = shared.take_ahead(&mut *shared.ahead.lock().await);
    let Some((worker_id, assignment)) = taken else {
        return;
    };
    info!(worker = %shared.config.name, job = %assignment.job_id, "job held ahead handed back: the job before it was abandoned and still occupies its slot");
    hand_back(
        shared,
        &worker_id,
        &assignment.job_id,
        "the job before it on this worker was abandoned and still occupies the slot",
    )
    .await;
}

/// Runs one assignment to its end; `was_ahead`: it was held ahead, and the result before it asked
/// for the job after it (else the worker asks for one ahead while it runs).
async fn run_assignment<T: Transport>(
    shared: &Arc<Shared<T>>,
    worker_id: &str,
    assignment: v1::Assignment,
    was_ahead: bool,
) -> AssignmentEnd {
    let job_id = assignment.job_id.clone();
    let run_id = assignment.run_id.clone();
    let key = EvaluationKey::of(&assignment);
    let kept = key
        .as_ref()
        .and_then(|key| shared.kept.lock().expect("kept lock").take(key));
    if let (Some(key), Some(kept)) = (key.clone(), kept) {
        info!(run = %run_id, worker = %shared.config.name, job = %job_id, score = kept.numbers.score, "result kept from an earlier coordinator: sent without evaluating again");
        return finish(
            shared,
            worker_id,
            &job_id,
            Finished::Evaluated(Some(key), kept),
        )
        .await;
    }
    let held = shared.hold(&job_id);
    let prepared = match prepare(shared, worker_id, assignment).await {
        Ok(prepared) => prepared,
        Err(PrepareError::Convert(error)) => {
            warn!(run = %run_id, worker = %shared.config.name, job = %job_id, %error, "malformed assignment");
            submit(
                shared,
                failure_header(worker_id, &job_id, error.to_string()),
                None,
                false,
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
    if shared.is_abandoned(&job_id) {
        info!(run = %run_id, worker = %shared.config.name, job = %job_id, "job abandoned before its evaluation started: not evaluated");
        return NOTHING_NEXT;
    }
    let started = Instant::now();
    let evaluation = {
        let prepared = Arc::new(prepared);
        let inputs = prepared.clone();
        let task = shared.evaluations.submit(move || match inputs.kind {
            v1::JobKind::Evaluate => Computed::Evaluated(evaluate_encoded(
                &inputs.task_set,
                &inputs.settings,
                &inputs.node,
                &inputs.parent,
                inputs.seed,
            )),
            v1::JobKind::Test => Computed::Tested(test_encoded(
                &inputs.task_set,
                &inputs.settings,
                &inputs.parent,
                inputs.seed,
            )),
        });
        if !was_ahead {
            ask_ahead(shared, worker_id);
        }
        let drain_over = async {
            shared.shutdown.cancelled().await;
            tokio::time::sleep(shared.config.drain_grace).await;
        };
        let mut task = std::pin::pin!(task);
        tokio::select! {
            joined = &mut task => Some((joined, prepared)),
            () = drain_over => None,
            () = shared.finished.cancelled() => None,
            () = shared.abandon_of(&job_id) => {
                // No longer ours: stop listing it, let the computation end, drop its result.
                held.release();
                hand_back_ahead(shared).await;
                tokio::select! {
                    _ = &mut task => {}
                    () = shared.shutdown.cancelled() => {}
                    () = shared.finished.cancelled() => {}
                }
                info!(run = %run_id, worker = %shared.config.name, job = %job_id, seconds = started.elapsed().as_secs_f64(), "abandoned evaluation ended: its result is dropped");
                return NOTHING_NEXT;
            }
        }
    };
    drop(held);
    let Some((joined, prepared)) = evaluation else {
        if !shared.finished.is_cancelled() {
            info!(run = %run_id, worker = %shared.config.name, job = %job_id, "drain grace over: job handed back");
        }
        return AssignmentEnd::HandedBack(job_id);
    };
    let seconds = started.elapsed().as_secs_f64();
    let failure = match joined {
        Ok(Computed::Tested(Ok(outcome))) => {
            debug!(run = %run_id, node = %prepared.label, worker = %shared.config.name, score = outcome.score, steps = outcome.steps, seconds, "test finished");
            let header = test_header(&outcome, worker_id, &job_id);
            return finish(shared, worker_id, &job_id, Finished::Tested(header)).await;
        }
        Ok(Computed::Evaluated(Ok((evaluation, child)))) => {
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
            return finish(shared, worker_id, &job_id, Finished::Evaluated(key, kept)).await;
        }
        Ok(Computed::Evaluated(Err(error)) | Computed::Tested(Err(error))) => {
            warn!(run = %run_id, node = %prepared.label, worker = %shared.config.name, %error, "evaluation failed");
            error.to_string()
        }
        Err(error) => {
            warn!(run = %run_id, node = %prepared.label, worker = %shared.config.name, %error, "evaluation did not run to its end");
            error.to_string()
        }
    };
    submit(
        shared,
        failure_header(worker_id, &job_id, failure),
        None,
        false,
    )
    .await;
    NOTHING_NEXT
}

/// What an evaluation thread computed for a job, by its kind.
enum Computed {
    /// A node evaluation and its encoded child policy.
    Evaluated(Result<(NodeEvaluation, Vec<u8>), EncodedEvaluationError>),
    /// A test phase.
    Tested(Result<TestOutcome, EncodedEvaluationError>),
}

/// Sends what a finished job gives back. With a job held ahead (and not draining), the slot runs
/// that job next and the result goes behind it, in the background, asking for the next job ahead
/// ([`send_behind`]); otherwise it is sent now, asking for the next job unless draining.
async fn finish<T: Transport>(
    shared: &Arc<Shared<T>>,
    worker_id: &str,
    job_id: &str,
    finished: Finished,
) -> AssignmentEnd {
    if shared.shutdown.is_cancelled() {
        return send(shared, worker_id, job_id, finished, Ask::Nothing).await;
    }
    let mut ahead = shared.ahead.clone().lock_owned().await;
    let Some((ahead_worker, assignment)) = shared.take_ahead(&mut ahead) else {
        drop(ahead);
        return send(shared, worker_id, job_id, finished, Ask::Next).await;
    };
    tokio::spawn(send_behind(
        shared.clone(),
        worker_id.to_string(),
        job_id.to_string(),
        finished,
        ahead,
    ));
    AssignmentEnd::Done {
        next: Some(Next::HeldAhead(ahead_worker, Box::new(assignment))),
        run_finished: false,
        stopping: false,
    }
}

/// Sends a result while the slot runs the job that was held ahead, asking for the next job
/// ahead, which is kept in `ahead` (whose lock is held until the answer).
async fn send_behind<T: Transport>(
    shared: Arc<Shared<T>>,
    worker_id: String,
    job_id: String,
    finished: Finished,
    mut ahead: OwnedMutexGuard<Option<AheadJob>>,
) {
    let end = send(&shared, &worker_id, &job_id, finished, Ask::Ahead).await;
    if let AssignmentEnd::Done {
        next, run_finished, ..
    } = end
    {
        if run_finished && !shared.config.stay {
            run_over(&shared);
        }
        if let Some(Next::Assigned(assignment)) = next {
            debug!(worker = %shared.config.name, job = %assignment.job_id, "job held ahead");
            shared.keep_ahead(&mut ahead, worker_id, *assignment);
        }
    }
}

/// Sends a finished job's result, asking for `ask`. An evaluation's result that cannot be
/// delivered, or that the coordinator took while stopping (its run ended without it), is kept
/// for the coordinator that resumes the run; a test job's is not (design.md §8).
async fn send<T: Transport>(
    shared: &Arc<Shared<T>>,
    worker_id: &str,
    job_id: &str,
    finished: Finished,
    ask: Ask,
) -> AssignmentEnd {
    let (mut header, child, key) = match finished {
        Finished::Evaluated(key, kept) => {
            let header = result_header(&kept.numbers, worker_id, job_id, policy_ref(&kept.child));
            (header, Some(kept), key)
        }
        Finished::Tested(header) => (header, None, None),
    };
    let evaluation_without_key = child.is_some() && key.is_none();
    if ask != Ask::Nothing && !evaluation_without_key {
        header.want_next = true;
        header.next_wait_ms = match ask {
            Ask::Ahead => 0,
            _ => shared.config.poll_wait.as_millis() as u32,
        };
    }
    let policy = child.as_ref().map(|kept| kept.child.clone());
    let reply = submit(shared, header, policy, ask == Ask::Ahead).await;
    let stopping = reply
        .as_ref()
        .is_none_or(|reply| reply.coordinator_stopping);
    match (key, child) {
        (Some(key), Some(kept)) if stopping => {
            info!(worker = %shared.config.name, job = %job_id, "result kept for the coordinator that resumes the run");
            shared.kept.lock().expect("kept lock").keep(key, kept);
        }
        (Some(_), Some(_)) => shared.contact.answered(),
        _ if reply.is_some() => shared.contact.answered(),
        _ => {}
    }
    match reply {
        Some(reply) => AssignmentEnd::Done {
            next: reply
                .next_assignment
                .map(|assignment| Next::Assigned(Box::new(assignment))),
            run_finished: reply.run_finished,
            stopping: reply.coordinator_stopping,
        },
        None => NOTHING_NEXT,
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use tokio_util::sync::CancellationToken;

    use crate::config::WorkerConfig;
    use crate::error::{WorkerError, EXIT_REFUSED, EXIT_UNREACHABLE};
    use crate::lifecycle::{run_worker_on, WorkerExit};
    use crate::test_coordinator::{config, TestCoordinator, TestJob};

    const GRACE: Duration = Duration::from_secs(30);
    const GIVE_UP: Duration = Duration::from_secs(30);

    /// Runs a worker with `config` against `coordinator` to its end (no SIGTERM).
    async fn run(
        coordinator: &TestCoordinator,
        config: WorkerConfig,
    ) -> Result<WorkerExit, WorkerError> {
        run_worker_on(coordinator.clone(), config, CancellationToken::new()).await
    }

    #[tokio::test]
    async fn every_job_is_evaluated_once_and_no_slot_holds_two() {
        let coordinator = TestCoordinator::default();
        let jobs: Vec<TestJob> = (0..6)
            .map(|i| TestJob::synthetic(&format!("job-{i}"), i % 3, 100 + i as u64))
            .collect();
        for job in &jobs {
            coordinator.queue(job);
        }
        coordinator.state().finish_when_done = true;
        let exit = run(&coordinator, config(2, GRACE, GIVE_UP)).await.unwrap();
        assert_eq!((exit, exit.exit_code()), (WorkerExit::RunFinished, 0));
        let state = coordinator.state();
        // Two slots: both poll at the start and each gets a job before either can answer
        // (an evaluation runs on a thread), so two are out at once, and never three.
        assert_eq!(state.most_out, 2);
        assert_eq!(state.results.len(), 6);
        for job in &jobs {
            let received: Vec<_> = state
                .results
                .iter()
                .filter(|result| result.header.job_id == job.job_id)
                .collect();
            assert_eq!(received.len(), 1, "{} answered once", job.job_id);
            let (numbers, child) = job.expected();
            assert_eq!(received[0].header.score, numbers.score);
            assert_eq!(received[0].header.source_steps, numbers.source_steps);
            assert_eq!(received[0].policy, child);
            assert!(received[0].header.error.is_empty());
            // Not draining: every result asks for the next job.
            assert!(received[0].header.want_next);
        }
        // One task set and one parent policy for all six jobs: fetched once each, then held.
        assert_eq!(state.fetches, 2);
        // Told the run is over, the worker leaves once, handing nothing back, so that the
        // coordinator's finish linger need not wait for it.
        assert_eq!(state.leaves.len(), 1);
        assert!(state.leaves[0].returned_jobs.is_empty());
    }

    #[tokio::test]
    async fn with_a_job_held_ahead_every_job_is_evaluated_once_and_at_most_one_waits() {
        let coordinator = TestCoordinator::default();
        let jobs: Vec<TestJob> = (0..6)
            .map(|i| TestJob::synthetic(&format!("job-{i}"), i % 3, 100 + i as u64))
            .collect();
        for job in &jobs {
            coordinator.queue(job);
        }
        {
            let mut state = coordinator.state();
            state.finish_when_done = true;
            state.grant_ahead = true;
        }
        let exit = run(&coordinator, config(1, GRACE, GIVE_UP)).await.unwrap();
        assert_eq!(exit, WorkerExit::RunFinished);
        let state = coordinator.state();
        // One slot: the job it runs and one held ahead of it are out at once, never three.
        assert_eq!(state.most_out, 2);
        assert!(state.ahead_requests > 0);
        // Every job answered once, in the order given out (a slot runs the job held ahead
        // next), with the numbers and child policy it computes anywhere.
        let answered: Vec<&str> = state
            .results
            .iter()
            .map(|result| result.header.job_id.as_str())
            .collect();
        let expected: Vec<&str> = jobs.iter().map(|job| job.job_id.as_str()).collect();
        assert_eq!(answered, expected);
        for (received, job) in state.results.iter().zip(&jobs) {
            let (numbers, child) = job.expected();
            assert_eq!(received.header.score, numbers.score);
            assert_eq!(received.policy, child);
            assert!(received.header.want_next);
        }
        assert!(state.handed_back.is_empty());
        assert_eq!(state.leaves.len(), 1);
    }

    #[tokio::test]
    async fn an_abandoned_job_hands_back_the_job_held_ahead_of_it() {
        let coordinator = TestCoordinator::default();
        coordinator.queue(&TestJob::slow("slow-job"));
        coordinator.queue(&TestJob::synthetic("next-job", 0, 1));
        {
            let mut state = coordinator.state();
            state.abandon.insert("slow-job".into());
            state.finish_when_done = true;
            state.grant_ahead = true;
        }
        let exit = run(&coordinator, config(1, GRACE, GIVE_UP)).await.unwrap();
        assert_eq!(exit, WorkerExit::RunFinished);
        let state = coordinator.state();
        // next-job was held ahead of slow-job; slow-job's computation cannot be stopped, so
        // next-job goes back rather than wait behind it, and nothing is answered.
        assert_eq!(state.ahead_requests, 1);
        let handed_back: Vec<&str> = state
            .handed_back
            .iter()
            .map(|request| request.job_id.as_str())
            .collect();
        assert_eq!(handed_back, ["next-job"]);
        assert!(state.results.is_empty());
    }

    #[tokio::test]
    async fn a_shutdown_lets_the_running_job_finish_within_the_grace_then_the_worker_leaves() {
        let coordinator = TestCoordinator::default();
        let shutdown = CancellationToken::new();
        coordinator.queue(&TestJob::synthetic("job-1", 0, 1));
        coordinator.queue(&TestJob::synthetic("job-2", 1, 2));
        // SIGTERM arrives while job-1 is being prepared.
        coordinator.state().shutdown_on_fetch = Some(shutdown.clone());
        let exit = run_worker_on(coordinator.clone(), config(1, GRACE, GIVE_UP), shutdown)
            .await
            .unwrap();
        assert_eq!(exit, WorkerExit::Drained { handed_back: 0 });
        assert_eq!(exit.exit_code(), crate::error::EXIT_DRAINED);
        let state = coordinator.state();
        assert_eq!(state.results.len(), 1, "job-1 finished, job-2 never polled");
        assert_eq!(state.results[0].header.job_id, "job-1");
        assert!(
            !state.results[0].header.want_next,
            "a draining worker takes no more jobs"
        );
        assert_eq!(state.queue.len(), 1);
        assert_eq!(state.leaves.len(), 1);
        assert!(state.leaves[0].returned_jobs.is_empty());
    }

    #[tokio::test]
    async fn a_job_that_outlasts_the_drain_grace_is_handed_back_with_leave() {
        let coordinator = TestCoordinator::default();
        let shutdown = CancellationToken::new();
        coordinator.queue(&TestJob::slow("slow-job"));
        coordinator.state().shutdown_on_fetch = Some(shutdown.clone());
        let exit = run_worker_on(
            coordinator.clone(),
            config(1, Duration::ZERO, GIVE_UP),
            shutdown,
        )
        .await
        .unwrap();
        assert_eq!(exit, WorkerExit::Drained { handed_back: 1 });
        let state = coordinator.state();
        assert!(state.results.is_empty());
        assert_eq!(state.leaves.len(), 1);
        assert_eq!(state.leaves[0].returned_jobs, ["slow-job"]);
    }

    #[tokio::test]
    async fn a_result_a_stopping_coordinator_took_is_kept_and_given_to_the_restarted_one() {
        let coordinator = TestCoordinator::default();
        let job = TestJob::synthetic("job-1", 2, 7);
        coordinator.queue(&job);
        // The coordinator begins to stop (its run failed, say) as the result arrives: it takes
        // the result but says it is stopping, and then answers every poll so.
        coordinator.state().stop_at_result = true;
        let worker = tokio::spawn(run_worker_on(
            coordinator.clone(),
            config(1, GRACE, GIVE_UP),
            CancellationToken::new(),
        ));
        coordinator
            .wait_until("the result", |state| state.results.len() == 1)
            .await;
        // The restarted coordinator resumes the run: the same evaluation, under a new job id.
        coordinator.restart();
        let mut again = job.assignment();
        again.job_id = "job-1-again".into();
        // Under a task set no coordinator serves: only the kept result can answer it.
        let evaluation = again.evaluation.as_mut().unwrap();
        evaluation.task_set.as_mut().unwrap().content_digest = "not served".into();
        coordinator.state().queue.push_back(again);
        coordinator.state().finish_when_done = true;
        let exit = worker.await.unwrap().unwrap();
        assert_eq!(exit, WorkerExit::RunFinished);
        let state = coordinator.state();
        // NOT_FOUND from the restarted coordinator: the worker registered again.
        assert_eq!(state.registrations, ["test-worker#1", "test-worker#2"]);
        assert_eq!(state.results.len(), 2);
        let (first, second) = (&state.results[0], &state.results[1]);
        assert_eq!(second.header.job_id, "job-1-again");
        assert_eq!(second.header.worker_id, "test-worker#2");
        assert_eq!(
            (second.header.score, &second.policy),
            (first.header.score, &first.policy)
        );
        // Answered from the kept result: nothing fetched again, nothing handed back.
        assert_eq!(state.fetches, 2);
        assert!(state.handed_back.is_empty());
    }

    #[tokio::test]
    async fn an_abandoned_job_runs_to_its_end_but_its_result_is_dropped() {
        let coordinator = TestCoordinator::default();
        coordinator.queue(&TestJob::slow("slow-job"));
        coordinator.queue(&TestJob::synthetic("next-job", 0, 1));
        {
            let mut state = coordinator.state();
            state.abandon.insert("slow-job".into());
            state.finish_when_done = true;
        }
        let exit = run(&coordinator, config(1, GRACE, GIVE_UP)).await.unwrap();
        assert_eq!(exit, WorkerExit::RunFinished);
        let state = coordinator.state();
        let answered: Vec<&str> = state
            .results
            .iter()
            .map(|result| result.header.job_id.as_str())
            .collect();
        assert_eq!(answered, ["next-job"], "no result for the abandoned job");
        // Listed while held (from before its fetch), then never again once abandoned.
        let listed: Vec<bool> = state
            .heartbeats
            .iter()
            .map(|running| running.iter().any(|job| job == "slow-job"))
            .collect();
        let first = listed
            .iter()
            .position(|&held| held)
            .expect("reported running");
        assert!(listed[first + 1..].iter().all(|&held| !held), "{listed:?}");
        // Nothing handed back; told the run is over, the worker leaves once, returning nothing.
        assert!(state.handed_back.is_empty());
        assert_eq!(state.leaves.len(), 1);
        assert!(state.leaves[0].returned_jobs.is_empty());
    }

    #[tokio::test]
    async fn failed_polls_are_retried_until_the_give_up_time_passes_without_an_answer() {
        let coordinator = TestCoordinator::default();
        coordinator.queue(&TestJob::synthetic("job-1", 0, 1));
        coordinator.state().finish_when_done = true;
        coordinator.state().unavailable_polls = 3;
        let exit = run(&coordinator, config(1, GRACE, Duration::from_secs(10)))
            .await
            .unwrap();
        assert_eq!(exit, WorkerExit::RunFinished);
        assert_eq!(coordinator.state().results.len(), 1);

        // Registered, then the coordinator is gone: polls and heartbeats fail until the give-up
        // time (300 ms) has passed since the last answer.
        let gone = TestCoordinator::default();
        let worker = tokio::spawn(run_worker_on(
            gone.clone(),
            config(1, GRACE, Duration::from_millis(300)),
            CancellationToken::new(),
        ));
        gone.wait_until("the registration", |state| state.registrations.len() == 1)
            .await;
        gone.state().unreachable = true;
        let error = worker.await.unwrap().unwrap_err();
        assert_eq!(error.exit_code(), EXIT_UNREACHABLE);
        assert!(error.to_string().contains("connection refused"), "{error}");
    }

    #[tokio::test]
    async fn a_refused_registration_ends_the_worker_for_good() {
        let coordinator = TestCoordinator::default();
        coordinator.state().refuse_registration = Some(tonic::Status::unauthenticated("bad token"));
        let error = run(&coordinator, config(1, GRACE, GIVE_UP))
            .await
            .unwrap_err();
        assert_eq!(error.exit_code(), EXIT_REFUSED);
        assert!(error.to_string().contains("bad token"), "{error}");
    }

    #[tokio::test]
    async fn a_job_that_cannot_be_fetched_is_handed_back_and_a_malformed_one_fails() {
        let coordinator = TestCoordinator::default();
        let mut unfetchable = TestJob::synthetic("unfetchable", 0, 1).assignment();
        let evaluation = unfetchable.evaluation.as_mut().unwrap();
        evaluation.task_set.as_mut().unwrap().content_digest = "not served".into();
        let mut tampered = TestJob::synthetic("tampered", 1, 2).assignment();
        let evaluation = tampered.evaluation.as_mut().unwrap();
        evaluation.parent_policy_bytes =
            vec![0; evaluation.parent_policy.as_ref().unwrap().size_bytes as usize];
        let fine = TestJob::synthetic("fine", 2, 3);
        coordinator.queue(&fine);
        {
            let mut state = coordinator.state();
            let fine = state.queue.pop_back().unwrap();
            state.queue.push_back(unfetchable);
            state.queue.push_back(tampered);
            state.queue.push_back(without_evaluation("empty"));
            state.queue.push_back(fine);
            state.finish_when_done = true;
        }
        let exit = run(&coordinator, config(1, GRACE, GIVE_UP)).await.unwrap();
        assert_eq!(exit, WorkerExit::RunFinished);
        let state = coordinator.state();
        assert_eq!(state.handed_back.len(), 1);
        assert_eq!(state.handed_back[0].job_id, "unfetchable");
        let errors: Vec<(&str, &str)> = state
            .results
            .iter()
            .map(|result| (result.header.job_id.as_str(), result.header.error.as_str()))
            .collect();
        assert_eq!(errors.len(), 3, "{errors:?}");
        assert_eq!(errors[0].0, "tampered");
        assert!(
            errors[0].1.contains("do not match the digest"),
            "{errors:?}"
        );
        assert_eq!(errors[1].0, "empty");
        assert!(errors[1].1.contains("evaluation"), "{errors:?}");
        assert_eq!(errors[2], ("fine", ""));
    }

    fn without_evaluation(job_id: &str) -> cursus_proto::v1::Assignment {
        cursus_proto::v1::Assignment {
            job_id: job_id.into(),
            run_id: "test-run".into(),
            evaluation: None,
        }
    }
}
