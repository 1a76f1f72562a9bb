//! The worker's registration: registers with backoff until a coordinator answers (giving up
//! after the contact's give-up time, or at once on a permanent failure), and again after the
//! coordinator says it does not know the worker (it restarted, or declared it dead). Each
//! registration has a generation so that concurrent slots re-register only once.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use cursus_proto::convert::served_domains_to_wire;
use cursus_proto::v1;
use cursus_proto::PROTOCOL_VERSION;
use tokio_util::sync::CancellationToken;
use tonic::Code;
use tracing::{info, warn};

use crate::contact::{error_chain, Contact};
use crate::error::WorkerError;
use crate::transport::Transport;

/// One registration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Registration {
    /// The id the coordinator gave.
    pub worker_id: String,
    /// Counts registrations of this process.
    pub generation: u64,
    /// How often to heartbeat.
    pub heartbeat_interval: Duration,
}

/// The current registration, shared by the slots and the heartbeat.
pub struct Session<T: Transport> {
    coordinator: Arc<T>,
    contact: Arc<Contact>,
    name: String,
    slots: u32,
    current: Mutex<Option<Registration>>,
    registering: tokio::sync::Mutex<u64>,
}

impl<T: Transport> Session<T> {
    /// A session not yet registered; `contact` learns of every answer and failure.
    pub fn new(coordinator: Arc<T>, contact: Arc<Contact>, name: String, slots: u32) -> Self {
        Session {
            coordinator,
            contact,
            name,
            slots,
            current: Mutex::new(None),
            registering: tokio::sync::Mutex::new(0),
        }
    }

    /// The current registration, if any (without registering).
    pub fn current(&self) -> Option<Registration> {
        self.current.lock().expect("session lock").clone()
    }

    /// Forgets registration `generation` (the next call to [`Session::registration`] registers again).
    pub fn invalidate(&self, generation: u64) {
        let mut current = self.current.lock().expect("session lock");
        if current.as_ref().is_some_and(|r| r.generation == generation) {
            *current = None;
        }
    }

    /// The current registration, registering (with backoff) if there is none. `None` if
    /// `stop` fires first; an error if the coordinator refuses the worker for good, the
    /// connection can never succeed, or no coordinator answered for the give-up time.
    pub async fn registration(
        &self,
        stop: &CancellationToken,
    ) -> Result<Option<Registration>, WorkerError> {
        if let Some(registration) = self.current() {
            return Ok(Some(registration));
        }
        let mut generation = self.registering.lock().await;
        if let Some(registration) = self.current() {
            return Ok(Some(registration));
        }
        let mut backoff = Duration::from_millis(50);
        let mut warned = false;
        loop {
            let request = v1::RegisterRequest {
                protocol_version: PROTOCOL_VERSION,
                worker_name: self.name.clone(),
                slots: self.slots,
                domains: served_domains_to_wire(),
            };
            let reply = tokio::select! {
                reply = self.coordinator.register(request) => reply,
                () = stop.cancelled() => return Ok(None),
            };
            match reply {
                Ok(reply) => {
                    self.contact.answered();
                    if reply.protocol_version != PROTOCOL_VERSION {
                        return Err(WorkerError::Refused(format!(
                            "protocol version mismatch: the coordinator speaks cursus.v{}, this worker speaks cursus.v{PROTOCOL_VERSION}",
                            reply.protocol_version
                        )));
                    }
                    if let Some(run) = reply
                        .run_domain
                        .as_ref()
                        .filter(|run| !served_domains_to_wire().iter().any(|d| d.name == run.name))
                    {
                        warn!(worker = %self.name, run_domain = %run.name.escape_debug(), run_version = run.version, "this worker does not serve the run's domain: it gets no jobs (a Rust `cursus worker` serves the built-in domains; an external domain needs workers that declare it)");
                    }
                    *generation += 1;
                    let registration = Registration {
                        worker_id: reply.worker_id,
                        generation: *generation,
                        heartbeat_interval: Duration::from_millis(u64::from(
                            reply.heartbeat_interval_ms.max(10),
                        )),
                    };
                    info!(worker = %self.name, worker_id = %registration.worker_id, "registered with the coordinator");
                    *self.current.lock().expect("session lock") = Some(registration.clone());
                    return Ok(Some(registration));
                }
                Err(status)
                    if matches!(
                        status.code(),
                        Code::Unauthenticated
                            | Code::FailedPrecondition
                            | Code::InvalidArgument
                            | Code::PermissionDenied
                    ) =>
                {
                    return Err(WorkerError::Refused(status.message().to_string()));
                }
                Err(status) => {
                    self.contact.failed(&status)?;
                    if !warned {
                        warn!(worker = %self.name, error = %error_chain(&status), "coordinator not reachable: retrying");
                        warned = true;
                    }
                    tokio::select! {
                        () = tokio::time::sleep(backoff) => {}
                        () = stop.cancelled() => return Ok(None),
                    }
                    backoff = (backoff * 2).min(Duration::from_secs(1));
                }
            }
        }
    }
}
