//! Why a worker stops with an error.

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
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The coordinator refused the worker for good (wrong token, other protocol version).
    #[error("the coordinator refused this worker: {0}")]
    Refused(String),
}
