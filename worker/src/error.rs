//! Why a worker stops with an error, and the exit code each reason gives (the worker contract,
//! documented in the crate root): 2 bad configuration, 3 no coordinator answered for the
//! give-up time, 4 refused for good, 5 drained before the run was over.

use std::path::PathBuf;
use std::time::Duration;

/// The process exit code of bad usage or configuration.
pub const EXIT_CONFIGURATION: u8 = 2;
/// The process exit code when no coordinator could be reached for `--give-up-after`.
pub const EXIT_UNREACHABLE: u8 = 3;
/// The process exit code when the coordinator refused the worker for good.
pub const EXIT_REFUSED: u8 = 4;
/// The process exit code of a worker stopped (SIGTERM/SIGINT) before its coordinator said the run
/// is finished: it drained (jobs finished or handed back) and left. Not 0, so that a scheduler
/// (a Kubernetes Job) tells it from a worker whose run is over and replaces it.
pub const EXIT_DRAINED: u8 = 5;

/// A worker failure that ends the process.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// The coordinator address is not a valid URL, or TLS settings are wrong.
    #[error("coordinator address: {0}")]
    Address(#[from] tonic::transport::Error),
    /// A TLS file cannot be read.
    #[error("cannot read TLS file {path}: {source}")]
    TlsFile {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The CA file holds no usable certificate.
    #[error("TLS CA file {path}: {reason}")]
    CaFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The token cannot travel in a gRPC header.
    #[error("token: must be printable ASCII")]
    Token,
    /// The coordinator refused the worker for good (wrong token, other protocol version).
    #[error("the coordinator refused this worker: {0}")]
    Refused(String),
    /// The connection can never succeed as configured: the coordinator's certificate is not
    /// trusted, or the URL's scheme does not match what the coordinator serves.
    #[error("cannot connect to {coordinator}: {reason}")]
    Handshake {
        /// The coordinator's URL.
        coordinator: String,
        /// Why, with what to change.
        reason: String,
    },
    /// No coordinator answered for the whole give-up time.
    #[error(
        "no coordinator answered at {coordinator} for {:.1} s (--give-up-after): giving up; last error: {last_error}",
        tried.as_secs_f64()
    )]
    Unreachable {
        /// The coordinator's URL.
        coordinator: String,
        /// How long the worker tried.
        tried: Duration,
        /// The last failure seen.
        last_error: String,
    },
}

impl WorkerError {
    /// The process exit code of this failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            WorkerError::Address(_)
            | WorkerError::TlsFile { .. }
            | WorkerError::CaFile { .. }
            | WorkerError::Token => EXIT_CONFIGURATION,
            WorkerError::Unreachable { .. } => EXIT_UNREACHABLE,
            WorkerError::Refused(_) | WorkerError::Handshake { .. } => EXIT_REFUSED,
        }
    }
}
