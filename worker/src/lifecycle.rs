//! The worker process from start to end: connect, register, run `slots` slot loops and one
//! heartbeat loop, and end in one of the ways of the worker contract (crate docs): the run is
//! over ([`WorkerExit::RunFinished`], exit 0, after `Leave` so that the coordinator's finish
//! linger need not wait for this worker; also at the first poll after registering with a
//! coordinator whose run is already over), drained after `shutdown` (SIGTERM) fired
//! ([`WorkerExit::Drained`], exit 5: the jobs not finished within the drain grace are handed back
//! with `Leave`), or a [`WorkerError`] that a slot or the registration met (exits 2 to 4).

use std::sync::Arc;
use std::time::Duration;

use cursus_common::entry_future::EntryFuture;
use cursus_proto::v1;
use tokio::task::JoinSet;
use tokio_util::sync::CancellationToken;
use tracing::{error, info, warn};

use crate::config::WorkerConfig;
use crate::connection::connect;
use crate::error::WorkerError;
use crate::shared::Shared;
use crate::slot_loop::slot_loop;
use crate::transport::Transport;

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

/// Runs the worker against the configured coordinator (over gRPC) until the run finishes or
/// `shutdown` fires (then drains). Boxed, so that the worker is compiled here ([`EntryFuture`]).
pub fn run_worker(
    config: WorkerConfig,
    shutdown: CancellationToken,
) -> EntryFuture<'static, Result<WorkerExit, WorkerError>> {
    Box::pin(async move {
        let client = connect(&config)?;
        run_worker_on(client, config, shutdown).await
    })
}

/// Runs the worker against `coordinator` until the run finishes or `shutdown` fires (then
/// drains). [`run_worker`] is this over gRPC; `config.coordinator` only names it in messages.
pub async fn run_worker_on<T: Transport>(
    coordinator: T,
    config: WorkerConfig,
    shutdown: CancellationToken,
) -> Result<WorkerExit, WorkerError> {
    let shared = Arc::new(Shared::new(coordinator, config, shutdown.clone()));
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
        // So that the coordinator, which tells late workers that the run is over for a while,
        // need not wait for this one.
        leave(&shared, &handed_back).await;
        info!(worker = %shared.config.name, "run finished: exiting");
        return Ok(WorkerExit::RunFinished);
    }
    leave(&shared, &handed_back).await;
    info!(worker = %shared.config.name, handed_back = handed_back.len(), "drained: left the coordinator");
    Ok(WorkerExit::Drained {
        handed_back: handed_back.len(),
    })
}

/// Tells the coordinator this worker leaves, handing back `handed_back` (it requeues them, and
/// any other job it still counts as this worker's). Waits at most 2 s for the answer.
async fn leave<T: Transport>(shared: &Shared<T>, handed_back: &[String]) {
    let Some(registration) = shared.session.current() else {
        return;
    };
    let leave = shared.coordinator.leave(v1::LeaveRequest {
        worker_id: registration.worker_id,
        returned_jobs: handed_back.to_vec(),
    });
    if let Err(error) = tokio::time::timeout(Duration::from_secs(2), leave).await {
        warn!(worker = %shared.config.name, %error, "could not tell the coordinator that this worker leaves");
    }
}

/// Every heartbeat interval (the registration's, 200 ms before the first one), tells the
/// coordinator which jobs run now; registers again when the coordinator does not know this
/// worker any more; marks the jobs the coordinator says to abandon (design.md §6.1).
async fn heartbeat_loop<T: Transport>(shared: Arc<Shared<T>>) {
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
        if let Ok(reply) = shared.coordinator.heartbeat(request).await {
            if !reply.coordinator_stopping {
                shared.contact.answered();
            }
            for job in shared.abandon(&reply.abandon_jobs) {
                error!(worker = %shared.config.name, job = %job, "job abandoned: it ran past the coordinator's evaluation deadline and went to another worker; its computation runs to its end and its result is dropped");
            }
            if !reply.known {
                info!(worker = %shared.config.name, "the coordinator does not know this worker: registering again");
                shared.session.invalidate(registration.generation);
            }
        }
    }
}
