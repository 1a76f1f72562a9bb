//! The worker's configuration: flags merged over an optional TOML file (`deny_unknown_fields`,
//! `version = 1`) into one validated [`WorkerConfig`].

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

/// The configuration file version this build reads.
pub const WORKER_CONFIG_VERSION: u32 = 1;

/// Worker settings as given; every field optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkerOptions {
    /// File format version; must be 1 (files only).
    pub version: Option<u32>,
    /// The coordinator's URL, e.g. `http://127.0.0.1:50051` (`https://` with TLS). Required.
    pub coordinator: Option<String>,
    /// File holding the shared token (the token itself: flag or `CURSUS_TOKEN`).
    pub token_file: Option<PathBuf>,
    /// PEM CA certificate to trust for TLS.
    pub tls_ca: Option<PathBuf>,
    /// Server name to check in the coordinator's certificate; default: the URL's host.
    pub tls_domain: Option<String>,
    /// Evaluations run at once; default 1.
    pub slots: Option<usize>,
    /// Name shown in the coordinator's logs; default `<host name>-<pid>`.
    pub name: Option<String>,
    /// Bytes of recently used policies kept; default 512 MiB.
    pub policy_cache_bytes: Option<u64>,
    /// Seconds a draining worker may finish its jobs before handing them back; default 30.
    pub drain_grace: Option<f64>,
    /// Keep serving after a run ends (wait for the next coordinator run); default false.
    pub stay: Option<bool>,
    /// Largest gRPC message in bytes; default 4 MiB.
    pub max_message_bytes: Option<usize>,
}

/// Why the worker configuration is unusable.
#[derive(Debug, thiserror::Error)]
pub enum WorkerConfigError {
    /// A file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid.
    #[error("configuration file {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A value is out of range.
    #[error("{field}: {reason}")]
    Invalid {
        /// The flag or field.
        field: &'static str,
        /// Why.
        reason: String,
    },
}

impl WorkerOptions {
    /// Reads a TOML file.
    pub fn from_file(path: &Path) -> Result<Self, WorkerConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| WorkerConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let options: WorkerOptions =
            toml::from_str(&text).map_err(|error| WorkerConfigError::Parse {
                path: path.to_path_buf(),
                message: error.to_string(),
            })?;
        if options.version != Some(WORKER_CONFIG_VERSION) {
            return Err(WorkerConfigError::Invalid {
                field: "version",
                reason: format!(
                    "{}: version must be {WORKER_CONFIG_VERSION}, found {:?}",
                    path.display(),
                    options.version
                ),
            });
        }
        Ok(options)
    }

    /// `self` with every field that `over` sets replaced (flags over file).
    pub fn overridden_by(self, over: WorkerOptions) -> WorkerOptions {
        WorkerOptions {
            version: over.version.or(self.version),
            coordinator: over.coordinator.or(self.coordinator),
            token_file: over.token_file.or(self.token_file),
            tls_ca: over.tls_ca.or(self.tls_ca),
            tls_domain: over.tls_domain.or(self.tls_domain),
            slots: over.slots.or(self.slots),
            name: over.name.or(self.name),
            policy_cache_bytes: over.policy_cache_bytes.or(self.policy_cache_bytes),
            drain_grace: over.drain_grace.or(self.drain_grace),
            stay: over.stay.or(self.stay),
            max_message_bytes: over.max_message_bytes.or(self.max_message_bytes),
        }
    }
}

/// TLS settings of the connection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClientTls {
    /// CA certificate (PEM) file.
    pub ca_certificate: PathBuf,
    /// The name to check, if not the URL's host.
    pub domain: Option<String>,
}

/// A validated worker configuration.
#[derive(Debug, Clone)]
pub struct WorkerConfig {
    /// The coordinator's URL.
    pub coordinator: String,
    /// The shared token.
    pub token: String,
    /// TLS, if configured.
    pub tls: Option<ClientTls>,
    /// Evaluations at once.
    pub slots: usize,
    /// The worker's name.
    pub name: String,
    /// Policy store bound in bytes.
    pub policy_cache_bytes: u64,
    /// Drain grace period.
    pub drain_grace: Duration,
    /// Keep serving after a run ends.
    pub stay: bool,
    /// Largest gRPC message.
    pub max_message_bytes: usize,
    /// How long one poll may wait at the coordinator.
    pub poll_wait: Duration,
}

impl WorkerConfig {
    /// Applies defaults and validates; `token` is the flag or environment value, if any.
    pub fn resolve(
        options: WorkerOptions,
        token: Option<String>,
    ) -> Result<Self, WorkerConfigError> {
        let invalid =
            |field: &'static str, reason: String| WorkerConfigError::Invalid { field, reason };
        let coordinator = options.coordinator.ok_or_else(|| {
            invalid(
                "coordinator",
                "the coordinator's URL is required, e.g. http://127.0.0.1:50051".into(),
            )
        })?;
        if !(coordinator.starts_with("http://") || coordinator.starts_with("https://")) {
            return Err(invalid(
                "coordinator",
                format!("`{coordinator}` must start with http:// or https://"),
            ));
        }
        let token = match cursus_proto::token::resolve_token(token, options.token_file.as_deref()) {
            Ok(token) => token,
            Err(cursus_proto::token::TokenError::Read { path, source }) => {
                return Err(WorkerConfigError::Read { path, source })
            }
            Err(missing) => return Err(invalid("token", missing.to_string())),
        };
        let slots = options.slots.unwrap_or(1);
        if slots == 0 || slots > 1024 {
            return Err(invalid(
                "slots",
                format!("{slots} must be between 1 and 1024"),
            ));
        }
        let drain_grace = options.drain_grace.unwrap_or(30.0);
        if !(drain_grace.is_finite() && drain_grace >= 0.0) {
            return Err(invalid(
                "drain-grace",
                format!("{drain_grace} must be a number of seconds >= 0"),
            ));
        }
        let max_message_bytes = options.max_message_bytes.unwrap_or(4 << 20);
        if max_message_bytes < 2 << 20 {
            return Err(invalid(
                "max-message-bytes",
                format!("{max_message_bytes} is below the minimum of 2 MiB"),
            ));
        }
        Ok(WorkerConfig {
            tls: options.tls_ca.map(|ca_certificate| ClientTls {
                ca_certificate,
                domain: options.tls_domain,
            }),
            coordinator,
            token,
            slots,
            name: options.name.unwrap_or_else(default_worker_name),
            policy_cache_bytes: options.policy_cache_bytes.unwrap_or(512 << 20),
            drain_grace: Duration::from_secs_f64(drain_grace),
            stay: options.stay.unwrap_or(false),
            max_message_bytes,
            poll_wait: Duration::from_secs(2),
        })
    }
}

/// `<host name>-<pid>`: unique across containers and nodes (where every worker may be pid 1).
fn default_worker_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|name| name.trim().to_string())
        .unwrap_or_default();
    let host = if host.is_empty() {
        "worker".to_string()
    } else {
        host
    };
    format!("{host}-{}", std::process::id())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_errors() {
        let options = WorkerOptions {
            coordinator: Some("http://127.0.0.1:1".into()),
            ..Default::default()
        };
        let config = WorkerConfig::resolve(options.clone(), Some("t".into())).unwrap();
        assert_eq!((config.slots, config.stay), (1, false));
        let error = WorkerConfig::resolve(options.clone(), None)
            .unwrap_err()
            .to_string();
        assert!(error.starts_with("token:"), "{error}");
        let error = WorkerConfig::resolve(
            WorkerOptions {
                slots: Some(0),
                ..options.clone()
            },
            Some("t".into()),
        )
        .unwrap_err()
        .to_string();
        assert!(error.starts_with("slots:"), "{error}");
        let error = WorkerConfig::resolve(
            WorkerOptions {
                coordinator: Some("127.0.0.1:1".into()),
                ..options
            },
            Some("t".into()),
        )
        .unwrap_err()
        .to_string();
        assert!(error.contains("http://"), "{error}");
    }

    #[test]
    fn the_file_is_checked_and_flags_win() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("worker.toml");
        std::fs::write(&path, "version = 1\nslots = 3\nname = \"a\"\n").unwrap();
        let merged = WorkerOptions::from_file(&path)
            .unwrap()
            .overridden_by(WorkerOptions {
                name: Some("b".into()),
                ..Default::default()
            });
        assert_eq!((merged.slots, merged.name.as_deref()), (Some(3), Some("b")));
        std::fs::write(&path, "version = 1\nslot = 3\n").unwrap();
        assert!(WorkerOptions::from_file(&path)
            .unwrap_err()
            .to_string()
            .contains("slot"));
    }
}
