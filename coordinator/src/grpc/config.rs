//! The coordinator's server settings: flags merged over an optional TOML file
//! (`deny_unknown_fields`, `version = 1`) into one validated [`ServerConfig`]. The run itself is
//! configured by [`RunOptions`](crate::run_config::RunOptions) as for `cursus run`.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

use super::tls::TlsFiles;
use crate::run_config::{read_config_file, ConfigError};

/// The default largest gRPC message (4 MiB; policies travel in 1 MiB chunks).
pub const DEFAULT_MAX_MESSAGE_BYTES: usize = 4 << 20;

/// Server settings as given; every field optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServerOptions {
    /// File format version; must be 1 (files only).
    pub version: Option<u32>,
    /// Address to listen on; default `127.0.0.1:50051` (`:0` picks a free port).
    pub listen: Option<SocketAddr>,
    /// File holding the shared token (the token itself comes from a flag or `CURSUS_TOKEN`).
    pub token_file: Option<PathBuf>,
    /// PEM certificate chain for TLS; TLS is on when this and `tls_key` are set.
    pub tls_cert: Option<PathBuf>,
    /// PEM private key for TLS.
    pub tls_key: Option<PathBuf>,
    /// Seconds without a call after which a worker is dead and its jobs reassigned; default 10.
    pub worker_timeout: Option<f64>,
    /// Seconds the run waits with no live worker before failing; default 60.
    pub no_worker_grace: Option<f64>,
    /// Seconds between status lines; default 10.
    pub status_interval: Option<f64>,
    /// Largest gRPC message in bytes, either direction; default 4 MiB, at least 2 MiB.
    pub max_message_bytes: Option<usize>,
}

impl ServerOptions {
    /// Reads a TOML file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        read_config_file(path, |options: &ServerOptions| options.version)
    }

    /// `self` with every field that `over` sets replaced (flags over file).
    pub fn overridden_by(self, over: ServerOptions) -> ServerOptions {
        ServerOptions {
            version: over.version.or(self.version),
            listen: over.listen.or(self.listen),
            token_file: over.token_file.or(self.token_file),
            tls_cert: over.tls_cert.or(self.tls_cert),
            tls_key: over.tls_key.or(self.tls_key),
            worker_timeout: over.worker_timeout.or(self.worker_timeout),
            no_worker_grace: over.no_worker_grace.or(self.no_worker_grace),
            status_interval: over.status_interval.or(self.status_interval),
            max_message_bytes: over.max_message_bytes.or(self.max_message_bytes),
        }
    }
}

/// Validated server settings.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Where to listen.
    pub listen: SocketAddr,
    /// The shared token.
    pub token: String,
    /// TLS, if configured.
    pub tls: Option<TlsFiles>,
    /// Worker timeout.
    pub worker_timeout: Duration,
    /// Grace period with no live worker.
    pub no_worker_grace: Duration,
    /// Status line period.
    pub status_interval: Duration,
    /// Largest gRPC message.
    pub max_message_bytes: usize,
}

impl ServerConfig {
    /// Applies defaults and validates; `token` is the flag or environment value, if any.
    pub fn resolve(options: ServerOptions, token: Option<String>) -> Result<Self, ConfigError> {
        let invalid = |field: &'static str, reason: String| ConfigError::Invalid { field, reason };
        let token = match cursus_proto::token::resolve_token(token, options.token_file.as_deref()) {
            Ok(token) => token,
            Err(cursus_proto::token::TokenError::Read { path, source }) => {
                return Err(ConfigError::ReadFile { path, source })
            }
            Err(missing) => return Err(invalid("token", missing.to_string())),
        };
        if token.is_empty() || token.contains(char::is_whitespace) {
            return Err(invalid(
                "token",
                "must be non-empty and without white space".into(),
            ));
        }
        let tls = match (options.tls_cert, options.tls_key) {
            (Some(certificate), Some(key)) => Some(TlsFiles { certificate, key }),
            (None, None) => None,
            _ => return Err(invalid("tls", "give both --tls-cert and --tls-key".into())),
        };
        let seconds = |field: &'static str, value: Option<f64>, default: f64| {
            let value = value.unwrap_or(default);
            if value.is_finite() && value > 0.0 {
                Ok(Duration::from_secs_f64(value))
            } else {
                Err(invalid(
                    field,
                    format!("{value} must be a positive number of seconds"),
                ))
            }
        };
        let max_message_bytes = options
            .max_message_bytes
            .unwrap_or(DEFAULT_MAX_MESSAGE_BYTES);
        if max_message_bytes < 2 << 20 {
            return Err(invalid(
                "max-message-bytes",
                format!("{max_message_bytes} is below the minimum of 2 MiB (policies travel in 1 MiB chunks)"),
            ));
        }
        Ok(ServerConfig {
            listen: options
                .listen
                .unwrap_or_else(|| "127.0.0.1:50051".parse().expect("a valid address")),
            token,
            tls,
            worker_timeout: seconds("worker-timeout", options.worker_timeout, 10.0)?,
            no_worker_grace: seconds("no-worker-grace", options.no_worker_grace, 60.0)?,
            status_interval: seconds("status-interval", options.status_interval, 10.0)?,
            max_message_bytes,
        })
    }

    /// How often workers heartbeat: a third of the timeout.
    pub fn heartbeat_interval(&self) -> Duration {
        (self.worker_timeout / 3).max(Duration::from_millis(10))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_is_required_and_flags_override_the_file() {
        let error = ServerConfig::resolve(ServerOptions::default(), None).unwrap_err();
        assert!(error.to_string().contains("token"), "{error}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("coordinator.toml");
        std::fs::write(
            &path,
            "version = 1\nworker_timeout = 3\nlisten = \"127.0.0.1:0\"\n",
        )
        .unwrap();
        let options = ServerOptions::from_file(&path)
            .unwrap()
            .overridden_by(ServerOptions {
                worker_timeout: Some(2.0),
                ..Default::default()
            });
        let config = ServerConfig::resolve(options, Some("t".into())).unwrap();
        assert_eq!(config.worker_timeout, Duration::from_secs(2));
        assert_eq!(config.listen.port(), 0);
        assert_eq!(config.heartbeat_interval(), Duration::from_secs(2) / 3);
    }

    #[test]
    fn bad_values_name_the_field() {
        let with = |options: ServerOptions| {
            ServerConfig::resolve(options, Some("t".into()))
                .unwrap_err()
                .to_string()
        };
        assert!(with(ServerOptions {
            worker_timeout: Some(0.0),
            ..Default::default()
        })
        .starts_with("worker-timeout:"));
        assert!(with(ServerOptions {
            max_message_bytes: Some(1000),
            ..Default::default()
        })
        .starts_with("max-message-bytes:"));
        assert!(with(ServerOptions {
            tls_cert: Some("c.pem".into()),
            ..Default::default()
        })
        .starts_with("tls:"));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, "version = 1\nworker_timout = 3\n").unwrap();
        assert!(ServerOptions::from_file(&path)
            .unwrap_err()
            .to_string()
            .contains("worker_timout"));
    }
}
