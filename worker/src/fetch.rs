//! Getting what a job needs before it can be evaluated: the task set (by content digest and
//! source selection, fetched once per run) and the parent policy (the copy the worker holds, the
//! bytes sent inside the assignment, or fetched by digest), each checked against the reference
//! the assignment names; then the assignment's fields are converted into a [`PreparedJob`].

use std::sync::Arc;

use cursus_common::task_set::TaskSet;
use cursus_proto::convert::{
    curriculum_from_wire, policy_digest, settings_from_wire, task_set_from_wire, ConvertError,
};
use cursus_proto::v1;
use tokio_stream::StreamExt;
use tonic::Status;

use crate::shared::Shared;
use crate::task_set_store::TaskSetKey;
use crate::transport::Transport;

/// The largest policy a worker accepts from the coordinator (the codec's payload limit).
const MAX_POLICY_BYTES: u64 = cursus_common::agent::codec::MAX_PAYLOAD_LENGTH;

/// What a job needs locally, prepared from an assignment.
pub(crate) struct PreparedJob {
    /// A node evaluation, or a test phase of `parent` (design.md §10).
    pub kind: v1::JobKind,
    pub task_set: Arc<TaskSet>,
    pub settings: cursus_common::settings::EvaluationSettings,
    pub node: cursus_common::curriculum::Curriculum,
    pub label: String,
    pub seed: u64,
    pub parent: Arc<Vec<u8>>,
}

/// Why a job could not be prepared.
pub(crate) enum PrepareError {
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

/// The job of `assignment`, with its task set and parent policy at hand.
pub(crate) async fn prepare<T: Transport>(
    shared: &Shared<T>,
    worker_id: &str,
    assignment: v1::Assignment,
) -> Result<PreparedJob, PrepareError> {
    let evaluation = assignment
        .evaluation
        .ok_or(ConvertError::Missing("evaluation"))?;
    let reference = evaluation
        .task_set
        .ok_or(ConvertError::Missing("evaluation.task_set"))?;
    let kind = v1::JobKind::try_from(evaluation.kind).map_err(|_| ConvertError::Invalid {
        field: "kind",
        reason: format!(
            "unknown job kind {} (this worker knows evaluate and test)",
            evaluation.kind
        ),
    })?;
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
        kind,
        task_set,
        settings,
        node,
        label,
        seed: evaluation.seed,
        parent,
    })
}

/// The task set `reference` names: the one fetched before, else fetched now and kept.
async fn task_set<T: Transport>(
    shared: &Shared<T>,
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
        .coordinator
        .fetch_task_set(v1::FetchTaskSetRequest {
            worker_id: worker_id.to_string(),
            content_digest: reference.content_digest.clone(),
        })
        .await?;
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
async fn policy<T: Transport>(
    shared: &Shared<T>,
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
async fn fetch_policy<T: Transport>(
    shared: &Shared<T>,
    worker_id: &str,
    reference: &v1::PolicyRef,
) -> Result<Vec<u8>, PrepareError> {
    let mut stream = shared
        .coordinator
        .fetch_policy(v1::FetchPolicyRequest {
            worker_id: worker_id.to_string(),
            digest: reference.digest.clone(),
        })
        .await?;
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
