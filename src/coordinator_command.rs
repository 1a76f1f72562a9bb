//! `cursus coordinator`: serves workers over gRPC and runs the same search as `cursus run`, with
//! the evaluations on the workers. Prints the same summary and writes the same results file. The
//! server settings (TLS files included) are checked before it listens: a bad one exits 2 at once.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_coordinator::driver::DriverError;
use cursus_coordinator::evaluator::EvaluatorError;
use cursus_coordinator::grpc::config::{ServerConfig, ServerOptions};
use cursus_coordinator::grpc::server::{run_coordinator, CoordinatorError};
use cursus_coordinator::run::RunError;
use tracing::info;

use crate::run_command::{fail, print_summary, RunArgs, SpeculationArgs};
use crate::{logging, shutdown_signal};

/// Options of `cursus coordinator`: the run's (as `cursus run`) and the server's.
#[derive(Debug, Args)]
pub struct CoordinatorArgs {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    speculation: SpeculationArgs,
    /// TOML file with the server settings (fields as these flags, plus `version = 1`).
    #[arg(long)]
    server_config: Option<PathBuf>,
    /// Address to listen on [default: 127.0.0.1:50051]; port 0 picks a free one (logged as `listening address=...`).
    #[arg(long)]
    listen: Option<SocketAddr>,
    /// The shared token workers must present.
    #[arg(long, env = "CURSUS_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// File holding the shared token.
    #[arg(long)]
    token_file: Option<PathBuf>,
    /// PEM certificate chain: serve TLS (with --tls-key); checked at start with the key.
    #[arg(long)]
    tls_cert: Option<PathBuf>,
    /// PEM private key of --tls-cert.
    #[arg(long)]
    tls_key: Option<PathBuf>,
    /// Seconds without a call after which a worker is dead and its jobs are reassigned [default: 10] [range: 0.001..=86400].
    #[arg(long)]
    worker_timeout: Option<f64>,
    /// Seconds the run waits with no live worker before failing [default: 60] [range: 0.001..=604800].
    #[arg(long)]
    no_worker_grace: Option<f64>,
    /// Seconds between status lines [default: 10] [range: 0.001..=86400].
    #[arg(long)]
    status_interval: Option<f64>,
    /// Largest gRPC message in bytes [default: 4194304] [range: 2097152..=1073741824].
    #[arg(long)]
    max_message_bytes: Option<usize>,
    /// Connections served at once, 1 to 65536; more wait in the listen queue [default: 1024].
    #[arg(long)]
    max_connections: Option<usize>,
    /// Seconds a connection may send nothing before it is closed, 1 to 86400, more than --keepalive-interval [default: 60].
    #[arg(long)]
    idle_timeout: Option<f64>,
    /// Seconds from accepting a connection to its first bytes and TLS handshake, 0.1 to 300 [default: 10].
    #[arg(long)]
    handshake_timeout: Option<f64>,
    /// Seconds of silence before the server pings a connection (HTTP/2 keep-alive), 0.1 to 3600 [default: 20].
    #[arg(long)]
    keepalive_interval: Option<f64>,
    /// Seconds a keep-alive ping may go unanswered before the connection is closed, 0.1 to 3600 [default: 10].
    #[arg(long)]
    keepalive_timeout: Option<f64>,
    /// Seconds of idleness before TCP keep-alive probes, 1 to 7200 [default: 60].
    #[arg(long)]
    tcp_keepalive: Option<f64>,
}

impl CoordinatorArgs {
    fn server_config(&self) -> Result<ServerConfig, cursus_coordinator::run_config::ConfigError> {
        let flags = ServerOptions {
            version: None,
            listen: self.listen,
            token_file: self.token_file.clone(),
            tls_cert: self.tls_cert.clone(),
            tls_key: self.tls_key.clone(),
            worker_timeout: self.worker_timeout,
            no_worker_grace: self.no_worker_grace,
            status_interval: self.status_interval,
            max_message_bytes: self.max_message_bytes,
            max_connections: self.max_connections,
            idle_timeout: self.idle_timeout,
            handshake_timeout: self.handshake_timeout,
            keepalive_interval: self.keepalive_interval,
            keepalive_timeout: self.keepalive_timeout,
            tcp_keepalive: self.tcp_keepalive,
        };
        let options = match &self.server_config {
            Some(path) => ServerOptions::from_file(path)?.overridden_by(flags),
            None => flags,
        };
        ServerConfig::resolve(options, self.token.clone())
    }
}

/// Runs `cursus coordinator`.
pub fn run(args: CoordinatorArgs, log_format: &str) -> ExitCode {
    logging::init(log_format, "info");
    let run_config = match args.run.run_config() {
        Ok(config) => config,
        Err(error) => return fail(&error),
    };
    let server_config = match args.server_config() {
        Ok(config) => config,
        Err(error) => return fail(&error),
    };
    let runtime = crate::runtime::new();
    let result = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(server_config.listen)
            .await
            .map_err(|error| format!("cannot listen on {}: {error}", server_config.listen))?;
        let address = listener
            .local_addr()
            .map_err(|error| format!("cannot read the bound address: {error}"))?;
        info!(address = %address, tls = server_config.tls.is_some(), "listening");
        let shutdown = shutdown_signal::on_termination();
        let speculation = args.speculation.policy();
        run_coordinator(&run_config, &server_config, speculation, listener, shutdown, |_| {})
            .await
            .map_err(|error| match error {
                CoordinatorError::Run(RunError::Driver(DriverError::Evaluator(
                    EvaluatorError::Shutdown,
                ))) => format!(
                    "interrupted: every result so far is stored in {}; run the same command again to resume",
                    run_config.cache_dir.display()
                ),
                other => other.to_string(),
            })
    });
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    match result {
        Ok(report) => {
            print_summary(&run_config, &report);
            ExitCode::SUCCESS
        }
        Err(error) => fail(&error),
    }
}
