//! The worker's configuration: flags merged over an optional TOML file (`deny_unknown_fields`,
//! `version = 1`) into one validated [`WorkerConfig`]. Every number is range-checked here, and an
//! error names the flag (or file field) and the range.

use std::path::PathBuf;
use std::time::Duration;

use cursus_common::config_file::{self, ConfigFileError, InvalidField};
use serde::Deserialize;

cursus_common::options_struct! {
    /// Worker settings as given, every field optional: the flags of `cursus worker` and the
    /// fields of its `--config` file are this one struct (flags override the file).
    #[derive(Debug, Clone, Default, PartialEq, Deserialize, clap::Args)]
    #[serde(deny_unknown_fields)]
    pub struct WorkerOptions {
        /// The coordinator's URL, e.g. http://127.0.0.1:50051 (https:// with TLS). Required.
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub coordinator: Option<String>,
        /// File holding the shared token (or the token itself: --token or CURSUS_TOKEN).
        #[arg(long, help_heading = cursus_common::help_heading::TLS_AND_AUTH)]
        pub token_file: Option<PathBuf>,
        /// PEM CA certificate to trust (TLS).
        #[arg(long, help_heading = cursus_common::help_heading::TLS_AND_AUTH)]
        pub tls_ca: Option<PathBuf>,
        /// Name to expect in the coordinator's certificate [default: the URL's host].
        #[arg(long, help_heading = cursus_common::help_heading::TLS_AND_AUTH)]
        pub tls_domain: Option<String>,
        /// Evaluations run at once, 1 to 256 [default: 1].
        #[arg(long, help_heading = cursus_common::help_heading::EVALUATION)]
        pub slots: Option<usize>,
        /// Name shown in the coordinator's logs [default: <host name>-<pid>].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub name: Option<String>,
        /// Bytes of recently used policies kept, 1 MiB to 1 TiB [default: 536870912].
        #[arg(long, help_heading = cursus_common::help_heading::EVALUATION)]
        pub policy_cache_bytes: Option<u64>,
        /// Seconds a draining worker may finish its jobs before handing them back, 0 to 86400 [default: 30].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub drain_grace: Option<f64>,
        /// Seconds without an answer from any coordinator before giving up with exit code 3, 0.1 to 604800 [default: 300]; the clock restarts whenever a coordinator answers.
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub give_up_after: Option<f64>,
        /// Keep serving after a run ends (wait for the next coordinator, within --give-up-after).
        #[arg(long, num_args = 0, default_missing_value = "true", help_heading = cursus_common::help_heading::CLUSTER)]
        pub stay: Option<bool>,
        /// Largest gRPC message in bytes, either direction, 2 MiB to 1 GiB [default: 1073741824, the most a coordinator's --max-message-bytes allows, so that the coordinator's flag alone decides].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub max_message_bytes: Option<usize>,
    }
}

/// The default largest gRPC message, either direction: 1 GiB, the largest a coordinator's
/// `--max-message-bytes` may be, so that a worker accepts every message its coordinator is allowed
/// to send (the task file travels in one) and raising the coordinator's flag is enough. Limits are
/// checked on each message as it arrives; nothing of this size is reserved.
pub const DEFAULT_MAX_MESSAGE_BYTES: usize = 1 << 30;

/// Why the worker configuration is unusable.
#[derive(Debug, thiserror::Error)]
pub enum WorkerConfigError {
    /// The token file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The configuration file cannot be read, is not valid TOML of the expected shape, or is not
    /// version 1.
    #[error(transparent)]
    File(#[from] ConfigFileError),
    /// A value is out of range (names the flag or field).
    #[error(transparent)]
    Invalid(#[from] InvalidField),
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
    /// Bytes of recent policies kept.
    pub policy_cache_bytes: u64,
    /// Drain grace period.
    pub drain_grace: Duration,
    /// How long the worker keeps trying when no coordinator answers.
    pub give_up_after: Duration,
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
        let invalid = |field: &'static str, reason: String| {
            WorkerConfigError::Invalid(InvalidField { field, reason })
        };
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
        if coordinator.starts_with("https://") && options.tls_ca.is_none() {
            return Err(invalid(
                "tls-ca",
                format!("`{coordinator}` is https:// but no --tls-ca is given: pass --tls-ca FILE, the PEM certificate of the CA that signed the coordinator's (this worker does not use the system's certificate roots)"),
            ));
        }
        let token = match cursus_proto::token::resolve_token(token, options.token_file.as_deref()) {
            Ok(token) => token,
            Err(cursus_proto::token::TokenError::Read { path, source }) => {
                return Err(WorkerConfigError::Read { path, source })
            }
            Err(missing) => return Err(invalid("token", missing.to_string())),
        };
        if token.is_empty() || !token.bytes().all(|byte| byte.is_ascii_graphic()) {
            return Err(invalid(
                "token",
                "must be printable ASCII without white space".into(),
            ));
        }
        let slots = options.slots.unwrap_or(1);
        if !(1..=MAX_SLOTS).contains(&slots) {
            return Err(invalid(
                "slots",
                format!("{slots} must be between 1 and {MAX_SLOTS}"),
            ));
        }
        let drain_grace =
            config_file::seconds("drain-grace", options.drain_grace, 30.0, 0.0, 86_400.0)?;
        let give_up_after = config_file::seconds(
            "give-up-after",
            options.give_up_after,
            300.0,
            0.1,
            604_800.0,
        )?;
        let policy_cache_bytes = options.policy_cache_bytes.unwrap_or(512 << 20);
        if !(1 << 20..=1 << 40).contains(&policy_cache_bytes) {
            return Err(invalid(
                "policy-cache-bytes",
                format!("{policy_cache_bytes} must be between 1 MiB (1048576) and 1 TiB (1099511627776)"),
            ));
        }
        let max_message_bytes = options
            .max_message_bytes
            .unwrap_or(DEFAULT_MAX_MESSAGE_BYTES);
        if !(2 << 20..=1 << 30).contains(&max_message_bytes) {
            return Err(invalid(
                "max-message-bytes",
                format!(
                    "{max_message_bytes} must be between 2 MiB (2097152) and 1 GiB (1073741824)"
                ),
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
            policy_cache_bytes,
            drain_grace,
            give_up_after,
            stay: options.stay.unwrap_or(false),
            max_message_bytes,
            poll_wait: Duration::from_secs(2),
        })
    }
}

/// The most evaluation slots (threads) one worker runs.
pub const MAX_SLOTS: usize = 256;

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
    use cursus_common::config_file::{ConfigFile, Overlay};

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
    fn https_without_a_ca_fails_at_once_naming_the_flag() {
        let options = WorkerOptions {
            coordinator: Some("https://coordinator.example:50051".into()),
            ..Default::default()
        };
        let error = WorkerConfig::resolve(options.clone(), Some("t".into()))
            .unwrap_err()
            .to_string();
        assert!(
            error.starts_with(
                "tls-ca: `https://coordinator.example:50051` is https:// but no --tls-ca is given"
            ),
            "{error}"
        );
        let with_ca = WorkerOptions {
            tls_ca: Some("ca.pem".into()),
            ..options
        };
        assert!(WorkerConfig::resolve(with_ca, Some("t".into())).is_ok());
    }

    #[test]
    fn every_number_is_range_checked_with_the_field_named() {
        let base = WorkerOptions {
            coordinator: Some("http://127.0.0.1:1".into()),
            ..Default::default()
        };
        let error = |options: WorkerOptions| {
            WorkerConfig::resolve(options, Some("t".into()))
                .unwrap_err()
                .to_string()
        };
        // 1e20 s used to reach `Duration::from_secs_f64` and panic.
        for (options, field) in [
            (
                WorkerOptions {
                    drain_grace: Some(1e20),
                    ..base.clone()
                },
                "drain-grace:",
            ),
            (
                WorkerOptions {
                    drain_grace: Some(-1.0),
                    ..base.clone()
                },
                "drain-grace:",
            ),
            (
                WorkerOptions {
                    give_up_after: Some(f64::NAN),
                    ..base.clone()
                },
                "give-up-after:",
            ),
            (
                WorkerOptions {
                    give_up_after: Some(0.0),
                    ..base.clone()
                },
                "give-up-after:",
            ),
            (
                WorkerOptions {
                    slots: Some(257),
                    ..base.clone()
                },
                "slots:",
            ),
            (
                WorkerOptions {
                    policy_cache_bytes: Some(1000),
                    ..base.clone()
                },
                "policy-cache-bytes:",
            ),
            (
                WorkerOptions {
                    max_message_bytes: Some(usize::MAX),
                    ..base.clone()
                },
                "max-message-bytes:",
            ),
        ] {
            let message = error(options);
            assert!(message.starts_with(field), "{message}");
        }
        let config = WorkerConfig::resolve(
            WorkerOptions {
                give_up_after: Some(2.5),
                slots: Some(256),
                ..base
            },
            Some("t".into()),
        )
        .unwrap();
        assert_eq!(config.give_up_after, Duration::from_millis(2500));
        assert_eq!(config.slots, 256);
    }

    #[test]
    fn the_file_is_checked_and_flags_win() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("worker.toml");
        std::fs::write(
            &path,
            "version = 1\nslots = 3\nname = \"a\"\ngive_up_after = 7\n",
        )
        .unwrap();
        let merged = WorkerOptions::from_file(&path)
            .unwrap()
            .overridden_by(WorkerOptions {
                name: Some("b".into()),
                ..Default::default()
            });
        assert_eq!((merged.slots, merged.name.as_deref()), (Some(3), Some("b")));
        assert_eq!(merged.give_up_after, Some(7.0));
        std::fs::write(&path, "version = 1\nslot = 3\n").unwrap();
        assert!(WorkerOptions::from_file(&path)
            .unwrap_err()
            .to_string()
            .contains("slot"));
        // The same reader and message as every other command (it said `found Some(2)`).
        std::fs::write(&path, "version = 2\n").unwrap();
        assert_eq!(
            WorkerOptions::from_file(&path).unwrap_err().to_string(),
            format!("version: {}: version must be 1, found 2", path.display())
        );
    }
}
