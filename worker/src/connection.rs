//! The connection to the coordinator: one lazily connected channel (TLS and message limits by
//! configuration, HTTP/2 keep-alive so that a coordinator that vanished without closing the
//! connection is noticed) and the shared token added to every call. The CA file is read and
//! checked here, before the first connection: a missing or unusable file is a configuration
//! error (exit 2), not a connection failure.

use cursus_proto::v1::coordinator_client;
use std::path::Path;
use std::time::Duration;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::service::Interceptor;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::CertificateDer;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};

use crate::config::WorkerConfig;
use crate::error::WorkerError;

/// The coordinator client every part of the worker uses (cheap to clone).
pub type CoordinatorClient =
    coordinator_client::CoordinatorClient<InterceptedService<Channel, BearerToken>>;

/// Adds `authorization: Bearer <token>` to each call.
#[derive(Clone)]
pub struct BearerToken(MetadataValue<Ascii>);

impl Interceptor for BearerToken {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        request
            .metadata_mut()
            .insert("authorization", self.0.clone());
        Ok(request)
    }
}

/// A client for the configured coordinator (it connects on first use, and reconnects).
pub fn connect(config: &WorkerConfig) -> Result<CoordinatorClient, WorkerError> {
    let mut endpoint = Endpoint::from_shared(config.coordinator.clone())?
        .connect_timeout(Duration::from_secs(2))
        .tcp_nodelay(true)
        .http2_keep_alive_interval(Duration::from_secs(10))
        .keep_alive_timeout(Duration::from_secs(10))
        .keep_alive_while_idle(true);
    if let Some(tls) = &config.tls {
        let ca = read_ca_file(&tls.ca_certificate)?;
        let mut tls_config = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(ca));
        if let Some(domain) = &tls.domain {
            tls_config = tls_config.domain_name(domain.clone());
        }
        endpoint = endpoint.tls_config(tls_config)?;
    }
    let token: MetadataValue<Ascii> = format!("Bearer {}", config.token)
        .parse()
        .map_err(|_| WorkerError::Token)?;
    Ok(coordinator_client::CoordinatorClient::with_interceptor(
        endpoint.connect_lazy(),
        BearerToken(token),
    )
    .max_decoding_message_size(config.max_message_bytes)
    .max_encoding_message_size(config.max_message_bytes))
}

/// The CA file's content, checked: it must hold at least one PEM certificate, and each must be
/// usable as a trust anchor.
pub fn read_ca_file(path: &Path) -> Result<Vec<u8>, WorkerError> {
    let pem = std::fs::read(path).map_err(|source| WorkerError::TlsFile {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |reason: String| WorkerError::CaFile {
        path: path.to_path_buf(),
        reason,
    };
    let certificates = CertificateDer::pem_slice_iter(&pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|error| bad(format!("not valid PEM: {error}")))?;
    if certificates.is_empty() {
        return Err(bad(
            "holds no PEM certificate (-----BEGIN CERTIFICATE-----)".into(),
        ));
    }
    let mut roots = rustls::RootCertStore::empty();
    for (index, certificate) in certificates.into_iter().enumerate() {
        roots
            .add(certificate)
            .map_err(|error| bad(format!("certificate {}: {error}", index + 1)))?;
    }
    Ok(pem)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ca_file_must_hold_a_certificate() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ca.pem");
        let missing = read_ca_file(&path).unwrap_err();
        assert!(missing.to_string().contains("ca.pem"), "{missing}");
        std::fs::write(&path, "not a certificate\n").unwrap();
        let empty = read_ca_file(&path).unwrap_err().to_string();
        assert!(
            empty.contains("ca.pem") && empty.contains("no PEM certificate"),
            "{empty}"
        );
        std::fs::write(
            &path,
            "-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n",
        )
        .unwrap();
        let garbage = read_ca_file(&path).unwrap_err();
        assert_eq!(garbage.exit_code(), crate::error::EXIT_CONFIGURATION);
        assert!(garbage.to_string().contains("certificate 1"), "{garbage}");
    }
}
