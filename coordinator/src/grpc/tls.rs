//! TLS (rustls) for the coordinator's server, by configuration: a PEM certificate chain and key,
//! loaded and checked when the configuration is resolved — at start, before the coordinator
//! listens — so that a missing, garbage or mismatched file fails at once, naming the file and the
//! reason (the server configuration is built once here, as the server will build it).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tonic::transport::{Identity, ServerTlsConfig};

/// Where the server's certificate and key are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// PEM certificate chain.
    pub certificate: PathBuf,
    /// PEM private key.
    pub key: PathBuf,
}

/// Why the TLS files cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A file cannot be read.
    #[error("cannot read TLS file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file is not what it should be (no PEM block of the right kind, or bad PEM).
    #[error("TLS file {path}: {reason}")]
    Content {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// rustls refuses the pair (the key does not belong to the certificate, an unsupported key).
    #[error("TLS files {certificate} and {key}: {reason}")]
    Pair {
        /// The certificate file.
        certificate: PathBuf,
        /// The key file.
        key: PathBuf,
        /// rustls's reason.
        reason: String,
    },
}

/// A certificate chain and key that were read and checked.
#[derive(Debug, Clone)]
pub struct ServerTls {
    /// Where they came from.
    pub files: TlsFiles,
    certificate_pem: Vec<u8>,
    key_pem: Vec<u8>,
}

fn read(path: &Path) -> Result<Vec<u8>, TlsError> {
    std::fs::read(path).map_err(|source| TlsError::Read {
        path: path.to_path_buf(),
        source,
    })
}

impl TlsFiles {
    /// Reads both files and checks them: the certificate file holds a PEM certificate chain, the
    /// key file a PEM private key, and the key belongs to the first certificate.
    pub fn load(&self) -> Result<ServerTls, TlsError> {
        let content = |path: &Path, reason: String| TlsError::Content {
            path: path.to_path_buf(),
            reason,
        };
        let certificate_pem = read(&self.certificate)?;
        let chain = CertificateDer::pem_slice_iter(&certificate_pem)
            .collect::<Result<Vec<_>, _>>()
            .map_err(|error| content(&self.certificate, format!("not valid PEM: {error}")))?;
        if chain.is_empty() {
            return Err(content(
                &self.certificate,
                "holds no PEM certificate (-----BEGIN CERTIFICATE-----)".into(),
            ));
        }
        let key_pem = read(&self.key)?;
        let key = PrivateKeyDer::from_pem_slice(&key_pem).map_err(|error| {
            content(
                &self.key,
                format!("holds no usable PEM private key (-----BEGIN PRIVATE KEY-----): {error}"),
            )
        })?;
        // The provider tonic's `tls-ring` builds its server with (deprecated in rustls for its lack
        // of post-quantum key exchange, which does not matter for checking a key pair).
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        rustls::ServerConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .and_then(|builder| builder.with_no_client_auth().with_single_cert(chain, key))
            .map_err(|error| TlsError::Pair {
                certificate: self.certificate.clone(),
                key: self.key.clone(),
                reason: match error {
                    rustls::Error::InconsistentKeys(_) => {
                        "the private key does not belong to the certificate".to_string()
                    }
                    other => other.to_string(),
                },
            })?;
        Ok(ServerTls {
            files: self.clone(),
            certificate_pem,
            key_pem,
        })
    }
}

impl ServerTls {
    /// The server TLS configuration, with a bound on the handshake's duration.
    pub fn server_config(&self, handshake_timeout: Duration) -> ServerTlsConfig {
        ServerTlsConfig::new()
            .identity(Identity::from_pem(
                self.certificate_pem.clone(),
                self.key_pem.clone(),
            ))
            .timeout(handshake_timeout)
    }
}
