//! Sending back what came of a job: a result (its header, then the child policy in chunks of at
//! most [`POLICY_CHUNK_BYTES`]), or the job itself, handed back when the worker cannot run it.

use std::sync::Arc;
use std::time::Duration;

use cursus_proto::v1::{self, result_chunk::Part};
use cursus_proto::POLICY_CHUNK_BYTES;
use tracing::{info, warn};

use crate::shared::Shared;
use crate::transport::Transport;

/// Streams a result: the header, then the child policy in chunks of at most 1 MiB; with `ahead`,
/// the next job it asks for is to be held ahead of the busy slots (design.md §10). Returns the
/// coordinator's reply if it was delivered.
pub(crate) async fn submit<T: Transport>(
    shared: &Shared<T>,
    header: v1::ResultHeader,
    child: Option<Arc<Vec<u8>>>,
    ahead: bool,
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
    match shared.coordinator.submit_result(chunks, ahead).await {
        Ok(reply) => {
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

/// Gives a job this worker cannot run back to the coordinator, which queues it again. If the
/// coordinator cannot be reached it has gone away, and a restarted one does not know the job.
pub(crate) async fn hand_back<T: Transport>(
    shared: &Shared<T>,
    worker_id: &str,
    job_id: &str,
    reason: &str,
) {
    let request = v1::HandBackRequest {
        worker_id: worker_id.to_string(),
        job_id: job_id.to_string(),
        reason: reason.to_string(),
    };
    let answer = tokio::time::timeout(
        Duration::from_secs(2),
        shared.coordinator.hand_back(request),
    );
    match answer.await {
        Ok(Ok(_)) => {}
        Ok(Err(status)) => {
            warn!(worker = %shared.config.name, job = %job_id, error = %status.message(), "could not hand the job back")
        }
        Err(_) => {
            warn!(worker = %shared.config.name, job = %job_id, "could not hand the job back: no answer within 2 s")
        }
    }
}
