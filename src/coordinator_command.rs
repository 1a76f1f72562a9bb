//! `cursus coordinator`: serves workers over gRPC and runs the same search as `cursus run`, with
//! the evaluations on the workers. Prints the same summary and writes the same results file. The
//! server settings (TLS files included) are checked before it listens: a bad one exits 2 at once,
//! and so does a task set too large for `--max-message-bytes`, or a `--metrics-listen` address
//! that cannot be bound.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_common::config_file::{ConfigFile, Overlay};
use cursus_common::help_heading as heading;
use cursus_coordinator::grpc::config::{ServerConfig, ServerOptions};
use cursus_coordinator::grpc::config_warnings::log_warnings;
use cursus_coordinator::grpc::server::{run_coordinator_reporting, CoordinatorError, Listeners};
use cursus_coordinator::metrics::endpoint::MetricsListener;
use cursus_coordinator::run::RunError;
use tracing::info;

use crate::run_command::{fail, print_failure, print_summary, RunArgs, SpeculationArgs};
use crate::{logging, shutdown_signal};

/// Options of `cursus coordinator`: the run's (as `cursus run`) and the server's. Five run flags
/// also read an environment variable when they are not given (a container sets them; unset, the
/// coordinator's own defaults apply, the domain's task file and budget included), as `--token`
/// reads `CURSUS_TOKEN`.
#[derive(Debug, Args)]
#[command(
    mut_arg("domain", |arg| arg.env("CURSUS_DOMAIN")),
    mut_arg("tasks", |arg| arg.env("CURSUS_TASKS")),
    mut_arg("seed", |arg| arg.env("CURSUS_SEED")),
    mut_arg("budget", |arg| arg.env("CURSUS_BUDGET")),
    mut_arg("generator", |arg| arg.env("CURSUS_GENERATOR"))
)]
pub struct CoordinatorArgs {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    speculation: SpeculationArgs,
    /// TOML file with the server settings (fields as these flags, plus `version = 1`).
    #[arg(long)]
    server_config: Option<PathBuf>,
    /// The shared token workers must present.
    #[arg(long, env = "CURSUS_TOKEN", hide_env_values = true, help_heading = heading::TLS_AND_AUTH)]
    token: Option<String>,
    #[command(flatten)]
    server: ServerOptions,
}

impl CoordinatorArgs {
    fn server_config(&self) -> Result<ServerConfig, cursus_coordinator::run_config::ConfigError> {
        let options = match &self.server_config {
            Some(path) => ServerOptions::from_file(path)?.overridden_by(self.server.clone()),
            None => self.server.clone(),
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
    // Workers fetch the task file in one message: one over the limit would never reach them.
    if let Err(error) = server_config.check_task_set(&run_config.task_set) {
        return fail(&error);
    }
    let runtime = crate::runtime::new();
    let result = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(server_config.listen)
            .await
            .map_err(|error| format!("cannot listen on {}: {error}", server_config.listen))?;
        let address = listener
            .local_addr()
            .map_err(|error| format!("cannot read the bound address: {error}"))?;
        info!(address = %address, tls = server_config.tls.is_some(), "listening");
        // Bound before the run starts, so that a bad address fails before any work.
        let metrics = match server_config.metrics_listen {
            Some(address) => Some(
                MetricsListener::bind(address)
                    .await
                    .map_err(|error| error.to_string())?,
            ),
            None => None,
        };
        log_warnings(&server_config);
        let shutdown = shutdown_signal::on_termination();
        let speculation = args.speculation.policy();
        // The result is printed as soon as it is known; the workers are told afterwards (the
        // finish linger), so neither the summary nor an error waits for them.
        run_coordinator_reporting(
            &run_config,
            &server_config,
            speculation,
            Listeners {
                grpc: listener,
                metrics,
            },
            shutdown,
            Box::new(|_| {}),
            Box::new(|result| match result {
                Ok(report) => print_summary(&run_config, report),
                Err(error) => report_failure(&run_config, error),
            }),
        )
        .await
        .map(|_| ())
        .map_err(|error| match error {
            // Reported by `on_end` already.
            CoordinatorError::Run(_) => String::new(),
            other => other.to_string(),
        })
    });
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) if message.is_empty() => ExitCode::from(2),
        Err(message) => fail(&message),
    }
}

/// Prints why the run failed (after SIGTERM: that its results are stored and how to resume) and,
/// for a run that failed on its own, where its results file marked failed is.
fn report_failure(run_config: &cursus_coordinator::run_config::RunConfig, error: &RunError) {
    if error.is_interrupted() {
        logging::print_error(&format!(
            "interrupted: every result so far is stored in {}; run the same command again to resume",
            run_config.cache_dir.display()
        ))
    } else {
        print_failure(error)
    }
}
