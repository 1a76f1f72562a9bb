//! TLS (rustls) for the coordinator's server, by configuration: a PEM certificate chain and key.

use std::path::{Path, PathBuf};

use tonic::transport::{Identity, ServerTlsConfig};

/// Where the server's certificate and key are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// PEM certificate chain.
    pub certificate: PathBuf,
    /// PEM private key.
    pub key: PathBuf,
}

/// A TLS file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("cannot read TLS file {path}: {source}")]
pub struct TlsError {
    /// The file.
    pub path: PathBuf,
    /// The OS error.
    pub source: std::io::Error,
}

fn read(path: &Path) -> Result<Vec<u8>, TlsError> {
    std::fs::read(path).map_err(|source| TlsError {
        path: path.to_path_buf(),
        source,
    })
}

impl TlsFiles {
    /// The server TLS configuration of these files.
    pub fn server_config(&self) -> Result<ServerTlsConfig, TlsError> {
        let certificate = read(&self.certificate)?;
        let key = read(&self.key)?;
        Ok(ServerTlsConfig::new().identity(Identity::from_pem(certificate, key)))
    }
}
