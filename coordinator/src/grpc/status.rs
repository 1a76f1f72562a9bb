//! Why a gRPC call to the coordinator fails, and the one function mapping that to a
//! `tonic::Status` code.

use cursus_proto::convert::ConvertError;
use tonic::{Code, Status};

/// A refused or failed call.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The call carries no token or the wrong one.
    #[error("missing or wrong token: pass the coordinator's token (--token, CURSUS_TOKEN or --token-file)")]
    Unauthenticated,
    /// The worker speaks another protocol version.
    #[error("protocol version mismatch: the worker speaks cursus.v{worker}, this coordinator speaks cursus.v{coordinator}")]
    ProtocolVersion {
        /// The worker's version.
        worker: u32,
        /// Ours.
        coordinator: u32,
    },
    /// The worker serves the run's domain at another version.
    #[error("domain version mismatch: the worker serves {domain} version {worker}, this coordinator runs {domain} version {coordinator}")]
    DomainVersion {
        /// The run's domain.
        domain: String,
        /// The worker's version of it.
        worker: u32,
        /// The coordinator's.
        coordinator: u32,
    },
    /// The worker id is not registered (coordinator restarted, or the worker was declared dead).
    #[error("unknown worker `{0}`: register again")]
    UnknownWorker(String),
    /// The task set digest is not this run's.
    #[error("unknown task set {0}")]
    UnknownTaskSet(String),
    /// No pending job needs a policy with this digest.
    #[error("unknown policy {0}")]
    UnknownPolicy(String),
    /// A message does not make sense.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// A message field does not convert.
    #[error("malformed message: {0}")]
    Convert(#[from] ConvertError),
    /// A policy larger than the limit.
    #[error("policy of {declared} bytes exceeds the limit of {limit} bytes")]
    PolicyTooLarge {
        /// Declared or received size.
        declared: u64,
        /// The limit.
        limit: u64,
    },
    /// The policy bytes received do not match their declared digest or size.
    #[error("policy bytes do not match their reference: {0}")]
    PolicyMismatch(String),
    /// The job id was never issued by this coordinator (or the job was abandoned).
    #[error("unknown job {0:?}")]
    UnknownJob(String),
    /// The job exists but is not (and was never) assigned to the calling worker.
    #[error("job {0:?} is not assigned to this worker")]
    NotHolder(String),
    /// A result's numbers are out of bounds (NaN or infinite scores, counts beyond 2^53, ...).
    #[error("invalid result: {0}")]
    InvalidResult(ConvertError),
    /// A result's child policy does not belong to the run's task set (it does not decode, or is
    /// of another kind or shape than the domain's learner produces).
    #[error("invalid result: {0}")]
    InvalidPolicy(cursus_common::domain::policy_check::ChildPolicyError),
    /// A client stream failed.
    #[error("stream error: {0}")]
    Stream(#[from] Status),
}

/// The status code and message of a [`ServiceError`] (the only place codes are chosen).
pub fn to_status(error: ServiceError) -> Status {
    let code = match &error {
        ServiceError::Unauthenticated => Code::Unauthenticated,
        ServiceError::ProtocolVersion { .. } | ServiceError::DomainVersion { .. } => {
            Code::FailedPrecondition
        }
        ServiceError::UnknownWorker(_) => Code::NotFound,
        ServiceError::UnknownTaskSet(_)
        | ServiceError::UnknownPolicy(_)
        | ServiceError::UnknownJob(_) => Code::NotFound,
        ServiceError::NotHolder(_) => Code::FailedPrecondition,
        ServiceError::Malformed(_)
        | ServiceError::Convert(_)
        | ServiceError::InvalidResult(_)
        | ServiceError::InvalidPolicy(_) => Code::InvalidArgument,
        ServiceError::PolicyTooLarge { .. } => Code::ResourceExhausted,
        ServiceError::PolicyMismatch(_) => Code::DataLoss,
        ServiceError::Stream(status) => return status.clone(),
    };
    Status::new(code, error.to_string())
}

impl From<ServiceError> for Status {
    fn from(error: ServiceError) -> Self {
        to_status(error)
    }
}
