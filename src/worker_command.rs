//! `cursus worker`: joins a coordinator and evaluates nodes until the run finishes (or, with
//! `--stay`, until stopped). SIGTERM drains: running jobs finish or are handed back within the
//! grace period, then the worker leaves. The exit codes are the worker contract of
//! `cursus_worker` (crate docs), repeated in `--help`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use cursus_common::config_file::{ConfigFile, Overlay};
use cursus_common::help_heading as heading;
use cursus_worker::config::{WorkerConfig, WorkerOptions};
use cursus_worker::run_worker;

use crate::run_command::fail;
use crate::{logging, shutdown_signal};

/// Options of `cursus worker`.
#[derive(Debug, Args)]
#[command(after_help = "\
Exit codes:
  0  the coordinator said the run is over (finished, from its cache too, or failed)
  2  bad usage or configuration (a flag or file field out of range, no token, a bad --tls-ca file)
  3  no coordinator answered for --give-up-after seconds (the clock restarts at every answer)
  4  refused for good: wrong token, other protocol version, or a TLS handshake that cannot succeed
     (certificate not trusted, http:// against a TLS coordinator or https:// against plain text)
  5  drained: stopped by SIGTERM/SIGINT before the run was finished (jobs finished within
     --drain-grace or handed back, then left)

A coordinator stopping before its run is over (SIGTERM) does not end the worker: it keeps its
results and reconnects, and serves the restarted coordinator.")]
pub struct WorkerArgs {
    /// TOML file with the worker settings (fields as these flags, plus `version = 1`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The shared token.
    #[arg(long, env = "CURSUS_TOKEN", hide_env_values = true, help_heading = heading::TLS_AND_AUTH)]
    token: Option<String>,
    #[command(flatten)]
    options: WorkerOptions,
}

impl WorkerArgs {
    fn worker_config(&self) -> Result<WorkerConfig, cursus_worker::config::WorkerConfigError> {
        let options = match &self.config {
            Some(path) => WorkerOptions::from_file(path)?.overridden_by(self.options.clone()),
            None => self.options.clone(),
        };
        WorkerConfig::resolve(options, self.token.clone())
    }
}

/// Runs `cursus worker`.
pub fn run(args: WorkerArgs, log_format: &str) -> ExitCode {
    logging::init(log_format, "info");
    let config = match args.worker_config() {
        Ok(config) => config,
        Err(error) => return fail(&error),
    };
    let runtime = crate::runtime::new();
    let result = runtime.block_on(async {
        let shutdown = shutdown_signal::on_termination();
        run_worker(config, shutdown).await
    });
    // An evaluation handed back may still run on its (detached) evaluation thread, and a call may
    // still be in flight: exit without waiting for either.
    runtime.shutdown_timeout(std::time::Duration::from_millis(100));
    match result {
        Ok(exit) => ExitCode::from(exit.exit_code()),
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::from(error.exit_code())
        }
    }
}
