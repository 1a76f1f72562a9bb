//! `cursus experiment`: flags → `cursus_lab::experiment::run_experiment` (local threads) or, with
//! `--listen` (or a `--server-config` file), `serve_experiment` (the coordinator's workers) → the
//! summary on stdout. Progress logs (per seed and phase) go to stderr at info level; the driver's
//! per-node lines are kept at warn. The server settings are checked before anything starts, as
//! `cursus coordinator` checks them.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_common::config_file::{ConfigFile, Overlay};
use cursus_common::help_heading as heading;
use cursus_coordinator::grpc::config::{ServerConfig, ServerOptions};
use cursus_coordinator::grpc::config_warnings::log_warnings;
use cursus_coordinator::run_config::RunOptions;
use cursus_lab::experiment::served::serve_experiment;
use cursus_lab::experiment::{run_experiment, ExperimentConfig, ExperimentOptions};
use tracing::{info, warn};

use crate::task_args::TaskArgs;
use crate::{logging, shutdown_signal};

/// Options of `cursus experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// TOML configuration file of the run settings (as `cursus run --config`).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    problem: TaskArgs,
    /// Budget unit: steps or episodes [default: episodes for Block Dude, steps otherwise].
    #[arg(long, help_heading = heading::SEARCH)]
    budget_unit: Option<String>,
    /// Local evaluation threads (tree and test phase) [default: all cores, at most 256] [range: 1..=256].
    #[arg(long, help_heading = heading::EVALUATION)]
    workers: Option<usize>,
    /// Policy cache directory [default: .cursus/cache].
    #[arg(long, help_heading = heading::CACHE_AND_OUTPUT)]
    cache_dir: Option<PathBuf>,
    #[command(flatten)]
    experiment: ExperimentOptions,
    /// TOML file with the server settings of `--listen` (as `cursus coordinator --server-config`).
    #[arg(long, help_heading = heading::CLUSTER)]
    server_config: Option<PathBuf>,
    /// The shared token workers must present (with `--listen`).
    #[arg(long, env = "CURSUS_TOKEN", hide_env_values = true, help_heading = heading::TLS_AND_AUTH)]
    token: Option<String>,
    /// With `--listen HOST:PORT`, every evaluation and test goes to the workers that join (`cursus
    /// worker`, Python `cursus-worker`), as for `cursus coordinator`; without it, local threads.
    #[command(flatten)]
    server: ServerOptions,
}

impl ExperimentArgs {
    /// The run settings the experiment shares with `cursus run`, as the flags give them.
    fn run_options(&self) -> RunOptions {
        RunOptions {
            domain: self.problem.domain.clone(),
            tasks: self.problem.tasks.clone(),
            sources: self.problem.sources.clone(),
            budget_unit: self.budget_unit.clone(),
            max_length: self.problem.max_length,
            workers: self.workers,
            cache_dir: self.cache_dir.clone(),
            ..Default::default()
        }
    }
}

/// Runs `cursus experiment`.
pub fn experiment(args: ExperimentArgs, log_format: &str) -> ExitCode {
    logging::init(log_format, "warn,cursus_lab::experiment=info");
    let run_options = match &args.config {
        Some(path) => match RunOptions::from_file(path) {
            Ok(file) => file.overridden_by(args.run_options()),
            Err(error) => return fail(&error),
        },
        None => args.run_options(),
    };
    let served = args.server.listen.is_some() || args.server_config.is_some();
    if !served {
        let config = match ExperimentConfig::resolve(run_options, args.experiment) {
            Ok(config) => config,
            Err(error) => return fail(&error),
        };
        let runtime = crate::runtime::new();
        return match runtime.block_on(run_experiment(&config)) {
            Ok(report) => {
                print!("{report}");
                ExitCode::SUCCESS
            }
            Err(error) => fail(&error),
        };
    }
    let config = match ExperimentConfig::resolve_served(run_options, args.experiment) {
        Ok(config) => config,
        Err(error) => return fail(&error),
    };
    let options = match &args.server_config {
        Some(path) => match ServerOptions::from_file(path) {
            Ok(file) => file.overridden_by(args.server.clone()),
            Err(error) => return fail(&error),
        },
        None => args.server.clone(),
    };
    let server = match ServerConfig::resolve(options, args.token.clone()) {
        Ok(server) => server,
        Err(error) => return fail(&error),
    };
    if let Err(error) = server.check_task_set(&config.run.task_set) {
        return fail(&error);
    }
    if args.server.status_interval.is_some() {
        warn!("--status-interval is used by `cursus coordinator` only: cursus experiment logs each seed and phase instead");
    }
    serve(&config, &server)
}

/// Runs the experiment served to workers on `server.listen`; prints the summary as soon as it is
/// known (before the workers' finish linger).
fn serve(config: &ExperimentConfig, server: &ServerConfig) -> ExitCode {
    let runtime = crate::runtime::new();
    let result = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(server.listen)
            .await
            .map_err(|error| format!("cannot listen on {}: {error}", server.listen))?;
        let address = listener
            .local_addr()
            .map_err(|error| format!("cannot read the bound address: {error}"))?;
        info!(address = %address, tls = server.tls.is_some(), "listening");
        log_warnings(server);
        if server.metrics_listen.is_some() {
            warn!("--metrics-listen is served by `cursus coordinator` only: cursus experiment reports its progress in its log");
        }
        let shutdown = shutdown_signal::on_termination();
        let on_end = Box::new(|result: &Result<_, _>| {
            if let Ok(report) = result {
                print!("{report}");
            }
        });
        serve_experiment(config, server, listener, shutdown, on_end)
        .await
        .map_err(|error| error.to_string())
    });
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    match result {
        Ok(_) => ExitCode::SUCCESS,
        Err(message) => fail(&message),
    }
}

fn fail(error: &dyn std::fmt::Display) -> ExitCode {
    eprintln!("error: {error}");
    ExitCode::from(2)
}
