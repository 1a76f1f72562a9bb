//! `cursus experiment --listen`: the experiment with every evaluation served to workers over gRPC
//! (design.md §8, "Experiments served to workers"). The coordinator's service runs on the
//! listener ([`ClusterRuntime`]) for the whole experiment, as one run of the workers' (run id
//! `experiment-<id>`); its evaluator — the cluster's — takes the tree nodes of every seed, the
//! test phases and the verification re-tests and re-scorings ([`run_experiment_on`]). Workers
//! join and leave as for `cursus coordinator`, with the same token, TLS, connection and failure
//! rules (design.md §6.1). When the experiment is over, the workers are told so (the finish
//! linger of design.md §10); on SIGTERM they are told that this coordinator is stopping, and the
//! same command started again resumes from the cache and the test-phase store.
//!
//! One deviation: the rounds of the `verified-fresh-targets` selection rule score on target
//! configurations the workers' task set does not hold, so they run on this machine's threads
//! (`--workers`), with the same results.

use cursus_common::entry_future::LocalEntryFuture;
use cursus_coordinator::grpc::config::ServerConfig;
use cursus_coordinator::grpc::server::ClusterRuntime;
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;
use tracing::info;

use super::ExperimentReport;
use super::{experiment_run_id, run_experiment_on, ExperimentConfig, ExperimentError};

/// Runs the experiment with its evaluations on the workers that join `listener`, then tells them
/// that the run is over (or, once `shutdown` fired, that this coordinator is stopping) and stops
/// serving. `on_end` is called with the result as soon as it is known, before the finish linger,
/// so that what it reports does not wait for the workers. Boxed, so that the experiment is
/// compiled here ([`LocalEntryFuture`]).
pub fn serve_experiment<'a>(
    config: &'a ExperimentConfig,
    server: &'a ServerConfig,
    listener: TcpListener,
    shutdown: CancellationToken,
    on_end: Box<OnEnd<'a>>,
) -> LocalEntryFuture<'a, Result<ExperimentReport, ExperimentError>> {
    Box::pin(serve(config, server, listener, shutdown, on_end))
}

/// What [`serve_experiment`] calls with the result as soon as it is known.
pub type OnEnd<'a> = dyn FnOnce(&Result<ExperimentReport, ExperimentError>) + Send + 'a;

async fn serve(
    config: &ExperimentConfig,
    server: &ServerConfig,
    listener: TcpListener,
    shutdown: CancellationToken,
    on_end: Box<OnEnd<'_>>,
) -> Result<ExperimentReport, ExperimentError> {
    let run_id = experiment_run_id(config);
    let interrupted = shutdown.clone();
    let runtime = ClusterRuntime::start(&config.run, &run_id, server, listener, shutdown);
    info!(experiment = %config.id, run = %run_id, "experiment served to workers");
    let result = run_experiment_on(config, &runtime.evaluator).await;
    let stopping = result.is_err() && interrupted.is_cancelled();
    runtime.end(stopping, || on_end(&result)).await;
    result
}
