//! The coordinator's server settings: flags merged over an optional TOML file
//! (`deny_unknown_fields`, `version = 1`) into one validated [`ServerConfig`]. The run itself is
//! configured by [`RunOptions`](crate::run_config::RunOptions) as for `cursus run`. TLS files are
//! read and checked here ([`TlsFiles::load`]), so that a bad file fails at start. Every number
//! has a range (the field docs, `docs/configuration.md`; [`ConnectionSettings`] for the connection
//! limits); one out of it fails with the field, the value and the range, so no conversion to a
//! `Duration` can overflow. [`ServerConfig::check_task_set`] refuses, before the coordinator
//! listens, a task set whose FetchTaskSet reply would not fit in `--max-message-bytes` (no worker
//! could fetch it, so every job would be handed back for ever).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use cursus_common::task_set::TaskSet;
use prost::Message;
use serde::Deserialize;

use super::cluster::DEFAULT_EVALUATION_TIMEOUT;
use super::tls::{ServerTls, TlsFiles};
use crate::run_config::ConfigError;
use cursus_common::config_file::{self, InvalidField};

/// The default largest gRPC message (4 MiB; policies travel in 1 MiB chunks).
pub const DEFAULT_MAX_MESSAGE_BYTES: usize = 4 << 20;

/// The smallest accepted largest gRPC message: 2 MiB (a 1 MiB policy chunk and its frame).
pub const MIN_MAX_MESSAGE_BYTES: usize = 2 << 20;

/// The largest accepted largest gRPC message: 1 GiB.
pub const MAX_MAX_MESSAGE_BYTES: usize = 1 << 30;

/// How long, by default, a coordinator whose run is over still tells workers so: 5 s.
pub const DEFAULT_FINISH_LINGER_SECONDS: f64 = 5.0;

/// The longest accepted finish linger, in seconds: 10 minutes.
pub const MAX_FINISH_LINGER_SECONDS: f64 = 600.0;

/// Shortest accepted period, in seconds (worker timeout, grace, status interval): 1 ms.
pub const MIN_SECONDS: f64 = 0.001;

/// Longest accepted worker timeout and status interval, in seconds: one day.
pub const MAX_INTERVAL_SECONDS: f64 = 86_400.0;

/// Longest accepted no-worker grace and evaluation timeout, in seconds: one week.
pub const MAX_GRACE_SECONDS: f64 = 604_800.0;

/// Longest accepted stall timeout, in seconds: four weeks (4 × the longest evaluation timeout).
pub const MAX_STALL_SECONDS: f64 = 2_419_200.0;

/// The default stall timeout is this many evaluation timeouts: a node timing out on all its
/// attempts ends the run first, with the more precise message (design.md §6.1).
pub const STALL_TIMEOUT_PER_EVALUATION_TIMEOUT: u32 = 4;

cursus_common::options_struct! {
    /// Server settings as given, every field optional: the server flags of `cursus coordinator`
    /// and the fields of its `--server-config` file are this one struct (flags override the file).
    #[derive(Debug, Clone, Default, PartialEq, Deserialize, clap::Args)]
    #[serde(deny_unknown_fields)]
    pub struct ServerOptions {
        /// Address to listen on [default: 127.0.0.1:50051]; port 0 picks a free one (logged as `listening address=...`).
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub listen: Option<SocketAddr>,
        /// File holding the shared token (or the token itself: --token or CURSUS_TOKEN).
        #[arg(long, help_heading = cursus_common::help_heading::TLS_AND_AUTH)]
        pub token_file: Option<PathBuf>,
        /// PEM certificate chain: serve TLS (with --tls-key); checked at start with the key.
        #[arg(long, help_heading = cursus_common::help_heading::TLS_AND_AUTH)]
        pub tls_cert: Option<PathBuf>,
        /// PEM private key of --tls-cert.
        #[arg(long, help_heading = cursus_common::help_heading::TLS_AND_AUTH)]
        pub tls_key: Option<PathBuf>,
        /// Seconds without a call after which a worker is dead and its jobs are reassigned [default: 10] [range: 0.001..=86400].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub worker_timeout: Option<f64>,
        /// Seconds the run waits with no live worker before failing [default: 60] [range: 0.001..=604800].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub no_worker_grace: Option<f64>,
        /// Seconds one attempt at a node may run before its job goes to another worker, counted as a failed attempt (the third ends the run) [default: 1800] [range: 0.001..=604800].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub evaluation_timeout: Option<f64>,
        /// Seconds without any node completing, while jobs wait, after which the run fails [default: 4 x --evaluation-timeout] [range: 0.001..=2419200].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub stall_timeout: Option<f64>,
        /// Largest gRPC message in bytes, either direction; the task file travels in one, so a larger one is refused at start [default: 4194304] [range: 2097152..=1073741824].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub max_message_bytes: Option<usize>,
        /// Seconds a coordinator whose run is over (finished, from the cache too, or failed) still answers workers that it is, after printing its result, so that late ones exit 0 at once; it ends sooner once every worker that did jobs has left [default: 5] [range: 0..=600].
        #[arg(long, help_heading = cursus_common::help_heading::CLUSTER)]
        pub finish_linger: Option<f64>,
        /// Connections served at once, 1 to 65536; more wait in the listen queue [default: 1024].
        #[arg(long, help_heading = cursus_common::help_heading::CONNECTIONS)]
        pub max_connections: Option<usize>,
        /// Seconds a connection may send nothing before it is closed, 1 to 86400, more than --keepalive-interval [default: 60].
        #[arg(long, help_heading = cursus_common::help_heading::CONNECTIONS)]
        pub idle_timeout: Option<f64>,
        /// Seconds from accepting a connection to its first bytes and TLS handshake, 0.1 to 300 [default: 10].
        #[arg(long, help_heading = cursus_common::help_heading::CONNECTIONS)]
        pub handshake_timeout: Option<f64>,
        /// Seconds of silence before the server pings a connection (HTTP/2 keep-alive), 0.1 to 3600 [default: 20].
        #[arg(long, help_heading = cursus_common::help_heading::CONNECTIONS)]
        pub keepalive_interval: Option<f64>,
        /// Seconds a keep-alive ping may go unanswered before the connection is closed, 0.1 to 3600 [default: 10].
        #[arg(long, help_heading = cursus_common::help_heading::CONNECTIONS)]
        pub keepalive_timeout: Option<f64>,
        /// Seconds of idleness before TCP keep-alive probes, 1 to 7200 [default: 60].
        #[arg(long, help_heading = cursus_common::help_heading::CONNECTIONS)]
        pub tcp_keepalive: Option<f64>,
        /// Seconds between status lines [default: 10] [range: 0.001..=86400].
        #[arg(long, help_heading = cursus_common::help_heading::LOGGING)]
        pub status_interval: Option<f64>,
        /// Serve the run's figures for Prometheus at http://ADDR/metrics (evaluations, budget spent and left, rate, workers, jobs, failures), no TLS or token; port 0 picks a free one (logged as `serving metrics address=...`) [default: off].
        #[arg(long, value_name = "ADDR", help_heading = cursus_common::help_heading::MONITORING)]
        pub metrics_listen: Option<SocketAddr>,
    }
}

/// How the server treats connections (validated; [`ServerOptions`] documents each field).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConnectionSettings {
    /// Connections served at once.
    pub max_connections: usize,
    /// A connection that sends nothing for this long is closed.
    pub idle_timeout: Duration,
    /// The first bytes (and the TLS handshake) must come within this.
    pub handshake_timeout: Duration,
    /// HTTP/2 keep-alive ping interval.
    pub keepalive_interval: Duration,
    /// HTTP/2 keep-alive ping timeout.
    pub keepalive_timeout: Duration,
    /// TCP keep-alive idle time.
    pub tcp_keepalive: Duration,
}

impl Default for ConnectionSettings {
    fn default() -> Self {
        ConnectionSettings {
            max_connections: 1024,
            idle_timeout: Duration::from_secs(60),
            handshake_timeout: Duration::from_secs(10),
            keepalive_interval: Duration::from_secs(20),
            keepalive_timeout: Duration::from_secs(10),
            tcp_keepalive: Duration::from_secs(60),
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
    /// TLS, if configured: the files, read and checked.
    pub tls: Option<ServerTls>,
    /// Worker timeout.
    pub worker_timeout: Duration,
    /// Grace period with no live worker.
    pub no_worker_grace: Duration,
    /// Status line period.
    pub status_interval: Duration,
    /// The evaluation deadline of one attempt (design.md §6.1).
    pub evaluation_timeout: Duration,
    /// No job completing for this long, while jobs wait, fails the run (design.md §6.1).
    pub stall_timeout: Duration,
    /// Largest gRPC message.
    pub max_message_bytes: usize,
    /// How long workers are still told that the run is over, after it (`--finish-linger`).
    pub finish_linger: Duration,
    /// Connection limits and timeouts.
    pub connections: ConnectionSettings,
    /// Where the metrics endpoint listens (`--metrics-listen`), if anywhere.
    pub metrics_listen: Option<SocketAddr>,
}

impl ServerConfig {
    /// Applies defaults and validates (reading and checking the TLS files); `token` is the flag or
    /// environment value, if any.
    pub fn resolve(options: ServerOptions, token: Option<String>) -> Result<Self, ConfigError> {
        let invalid = |field: &'static str, reason: String| {
            ConfigError::Invalid(InvalidField { field, reason })
        };
        let token = match cursus_proto::token::resolve_token(token, options.token_file.as_deref()) {
            Ok(token) => token,
            Err(missing @ cursus_proto::token::TokenError::Missing) => {
                return Err(invalid("token", missing.to_string()))
            }
            Err(unreadable) => return Err(ConfigError::Token(unreadable)),
        };
        if token.is_empty() || token.contains(char::is_whitespace) {
            return Err(invalid(
                "token",
                "must be non-empty and without white space".into(),
            ));
        }
        let connections = connection_settings(&options)?;
        let tls = match (options.tls_cert, options.tls_key) {
            (Some(certificate), Some(key)) => {
                let files = TlsFiles { certificate, key };
                Some(
                    files
                        .load()
                        .map_err(|error| invalid("tls", error.to_string()))?,
                )
            }
            (None, None) => None,
            _ => return Err(invalid("tls", "give both --tls-cert and --tls-key".into())),
        };
        let seconds = |field, value, default, max| {
            config_file::seconds(field, value, default, MIN_SECONDS, max)
        };
        let max_message_bytes = options
            .max_message_bytes
            .unwrap_or(DEFAULT_MAX_MESSAGE_BYTES);
        if !(MIN_MAX_MESSAGE_BYTES..=MAX_MAX_MESSAGE_BYTES).contains(&max_message_bytes) {
            return Err(invalid(
                "max-message-bytes",
                format!("{max_message_bytes} is out of range: expected bytes in {MIN_MAX_MESSAGE_BYTES}..={MAX_MAX_MESSAGE_BYTES} (2 MiB, as policies travel in 1 MiB chunks, to 1 GiB)"),
            ));
        }
        let evaluation_timeout = seconds(
            "evaluation-timeout",
            options.evaluation_timeout,
            DEFAULT_EVALUATION_TIMEOUT.as_secs_f64(),
            MAX_GRACE_SECONDS,
        )?;
        let stall_timeout = seconds(
            "stall-timeout",
            options.stall_timeout,
            (evaluation_timeout * STALL_TIMEOUT_PER_EVALUATION_TIMEOUT).as_secs_f64(),
            MAX_STALL_SECONDS,
        )?;
        Ok(ServerConfig {
            listen: options
                .listen
                .unwrap_or_else(|| "127.0.0.1:50051".parse().expect("a valid address")),
            token,
            tls,
            worker_timeout: seconds(
                "worker-timeout",
                options.worker_timeout,
                10.0,
                MAX_INTERVAL_SECONDS,
            )?,
            no_worker_grace: seconds(
                "no-worker-grace",
                options.no_worker_grace,
                60.0,
                MAX_GRACE_SECONDS,
            )?,
            status_interval: seconds(
                "status-interval",
                options.status_interval,
                10.0,
                MAX_INTERVAL_SECONDS,
            )?,
            evaluation_timeout,
            stall_timeout,
            max_message_bytes,
            finish_linger: config_file::seconds(
                "finish-linger",
                options.finish_linger,
                DEFAULT_FINISH_LINGER_SECONDS,
                0.0,
                MAX_FINISH_LINGER_SECONDS,
            )?,
            connections,
            metrics_listen: options.metrics_listen,
        })
    }

    /// Checks that `task_set` can be fetched by workers: its encoded FetchTaskSet reply (the whole
    /// task file, which has no chunked form) must fit in [`ServerConfig::max_message_bytes`];
    /// otherwise the error names the size, the limit and the flag to raise.
    pub fn check_task_set(&self, task_set: &TaskSet) -> Result<(), ConfigError> {
        let reply_bytes = cursus_proto::convert::task_set_content(task_set).encoded_len();
        if reply_bytes <= self.max_message_bytes {
            return Ok(());
        }
        Err(ConfigError::Invalid(InvalidField {
            field: "max-message-bytes",
            reason: format!(
                "the task set {} takes {reply_bytes} bytes as a FetchTaskSet reply, more than the limit of {} bytes, so no worker could fetch it: give --max-message-bytes {reply_bytes} or more (at most {MAX_MAX_MESSAGE_BYTES})",
                task_set.origin, self.max_message_bytes
            ),
        }))
    }

    /// How often workers heartbeat: a third of the timeout.
    pub fn heartbeat_interval(&self) -> Duration {
        (self.worker_timeout / 3).max(Duration::from_millis(10))
    }
}

fn connection_settings(options: &ServerOptions) -> Result<ConnectionSettings, ConfigError> {
    let defaults = ConnectionSettings::default();
    let max_connections = options.max_connections.unwrap_or(defaults.max_connections);
    if !(1..=65_536).contains(&max_connections) {
        return Err(ConfigError::Invalid(InvalidField {
            field: "max-connections",
            reason: format!("{max_connections} must be between 1 and 65536"),
        }));
    }
    let settings = ConnectionSettings {
        max_connections,
        idle_timeout: config_file::seconds(
            "idle-timeout",
            options.idle_timeout,
            defaults.idle_timeout.as_secs_f64(),
            1.0,
            86_400.0,
        )?,
        handshake_timeout: config_file::seconds(
            "handshake-timeout",
            options.handshake_timeout,
            defaults.handshake_timeout.as_secs_f64(),
            0.1,
            300.0,
        )?,
        keepalive_interval: config_file::seconds(
            "keepalive-interval",
            options.keepalive_interval,
            defaults.keepalive_interval.as_secs_f64(),
            0.1,
            3600.0,
        )?,
        keepalive_timeout: config_file::seconds(
            "keepalive-timeout",
            options.keepalive_timeout,
            defaults.keepalive_timeout.as_secs_f64(),
            0.1,
            3600.0,
        )?,
        tcp_keepalive: config_file::seconds(
            "tcp-keepalive",
            options.tcp_keepalive,
            defaults.tcp_keepalive.as_secs_f64(),
            1.0,
            7200.0,
        )?,
    };
    if settings.idle_timeout <= settings.keepalive_interval {
        return Err(ConfigError::Invalid(InvalidField {
            field: "idle-timeout",
            reason: format!(
                "{} s must be more than --keepalive-interval ({} s): an idle client shows it is alive by answering the keep-alive pings",
                settings.idle_timeout.as_secs_f64(),
                settings.keepalive_interval.as_secs_f64()
            ),
        }));
    }
    Ok(settings)
}

#[cfg(test)]
mod tests;
