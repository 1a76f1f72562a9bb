//! The connection to the coordinator: one lazily connected channel (TLS and message limits by
//! configuration) and the shared token added to every call.

use cursus_proto::v1::coordinator_client;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::service::Interceptor;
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
        .connect_timeout(std::time::Duration::from_secs(2))
        .tcp_nodelay(true);
    if let Some(tls) = &config.tls {
        let ca = std::fs::read(&tls.ca_certificate).map_err(|source| WorkerError::TlsFile {
            path: tls.ca_certificate.clone(),
            source,
        })?;
        let mut tls_config = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(ca));
        if let Some(domain) = &tls.domain {
            tls_config = tls_config.domain_name(domain.clone());
        }
        endpoint = endpoint.tls_config(tls_config)?;
    }
    let token: MetadataValue<Ascii> = format!("Bearer {}", config.token)
        .parse()
        .map_err(|_| WorkerError::Refused("the token must be printable ASCII".into()))?;
    Ok(coordinator_client::CoordinatorClient::with_interceptor(
        endpoint.connect_lazy(),
        BearerToken(token),
    )
    .max_decoding_message_size(config.max_message_bytes)
    .max_encoding_message_size(config.max_message_bytes))
}
