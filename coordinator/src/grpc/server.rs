//! The coordinator process's library side (mini-redis style): [`serve`] runs the gRPC server
//! (coordinator service behind the token check, plus the gRPC health service) on a bound listener
//! until `shutdown`, with HTTP/2 keep-alive and the connection limits of
//! [`incoming`](super::incoming); [`run_coordinator`] runs one whole search with a
//! [`GrpcEvaluator`], the server, a periodic status line and, if asked for, the metrics endpoint
//! ([`crate::metrics`]), then tells workers either that the
//! run is over (it completed, or failed on its own: a node failed on every attempt, the cache or
//! the results file failed) or that this coordinator is stopping (SIGTERM: the same command
//! started again resumes the run from the cache, so its workers stay).
//!
//! The end of a run, in order: the results file is written, polls start answering that the run
//! is over, the caller reports the result ([`run_coordinator_reporting`]'s `on_end`: the command
//! prints its summary or error), and only then the server lingers, answering `run_finished` for `--finish-linger` seconds so that workers that
//! come late (a rerun that finished from the cache before its workers connected) exit 0 at once.
//! The linger ends sooner once every worker of a run that gave its workers jobs has left (workers
//! leave when told the run is over). The result never waits for the linger.

use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use cursus_common::entry_future::EntryFuture;
use cursus_proto::v1::coordinator_server::CoordinatorServer;
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;
use tonic::service::interceptor::InterceptedService;
use tracing::{info, warn};

use super::auth::TokenCheck;
use super::cluster::{Cluster, ClusterState};
use super::config::ServerConfig;
use super::evaluator::{GrpcEvaluator, WaitPolicy};
use super::incoming::accept_loop;
use super::service::{CoordinatorService, RunDescription, ServiceLimits};
use crate::driver::speculation::SpeculationPolicy;
use crate::driver::Progress;
use crate::metrics::endpoint::MetricsListener;
use crate::metrics::exposition::{RunLabels, RunMetrics};
use crate::run::{run_id, run_sled, RunError, RunEvent, RunReport};
use crate::run_config::RunConfig;
use crate::run_status::{log_status, report_every, RunStatus};
use cursus_cache::PolicyCache;

/// The largest child policy a worker may return (the policy codec's payload limit).
pub const MAX_POLICY_BYTES: u64 = cursus_common::agent::codec::MAX_PAYLOAD_LENGTH;
/// How long stopping polls are still answered after SIGTERM, so that workers learn that this
/// coordinator goes away (and keep their results for the restarted one).
const STOP_LINGER: Duration = Duration::from_millis(500);
/// How often the finish linger looks whether every worker has left.
const LINGER_CHECK: Duration = Duration::from_millis(20);
/// How long the server may take to close its connections after the run.
const SERVER_STOP_GRACE: Duration = Duration::from_secs(2);

/// Why the coordinator failed.
#[derive(Debug, thiserror::Error)]
pub enum CoordinatorError {
    /// The gRPC server failed.
    #[error("gRPC server: {0}")]
    Transport(#[from] tonic::transport::Error),
    /// The run failed.
    #[error(transparent)]
    Run(#[from] RunError),
}

/// Serves the coordinator service and the health service on `listener` until `shutdown`.
pub async fn serve(
    listener: TcpListener,
    service: CoordinatorService,
    config: &ServerConfig,
    shutdown: CancellationToken,
) -> Result<(), CoordinatorError> {
    let (health_reporter, health_service) = tonic_health::server::health_reporter();
    health_reporter
        .set_serving::<CoordinatorServer<CoordinatorService>>()
        .await;
    let coordinator = CoordinatorServer::new(service)
        .max_decoding_message_size(config.max_message_bytes)
        .max_encoding_message_size(config.max_message_bytes);
    let connections = config.connections;
    let mut builder = tonic::transport::Server::builder()
        .http2_keepalive_interval(Some(connections.keepalive_interval))
        .http2_keepalive_timeout(Some(connections.keepalive_timeout));
    if let Some(tls) = &config.tls {
        builder = builder.tls_config(tls.server_config(connections.handshake_timeout))?;
    }
    let stop_accepting = shutdown.child_token();
    let incoming = accept_loop(listener, connections, stop_accepting.clone());
    let served = builder
        .add_service(health_service)
        .add_service(InterceptedService::new(
            coordinator,
            TokenCheck::new(&config.token),
        ))
        .serve_with_incoming_shutdown(incoming, shutdown.cancelled())
        .await;
    stop_accepting.cancel();
    served?;
    Ok(())
}

/// A running coordinator service: the cluster state, the gRPC server on its listener, and the
/// evaluator that dispatches jobs to the workers that join. [`ClusterRuntime::finish`] tells the
/// workers the run is over and stops the server.
pub struct ClusterRuntime {
    /// Worker registry and job queue.
    pub cluster: Arc<Cluster>,
    /// The evaluator the driver (or the tree evaluation) dispatches through.
    pub evaluator: GrpcEvaluator,
    run_id: String,
    finish_linger: Duration,
    stopping: CancellationToken,
    server_stop: CancellationToken,
    server: tokio::task::JoinHandle<Result<(), CoordinatorError>>,
}

impl ClusterRuntime {
    /// Starts serving `run`'s task set and settings on `listener`.
    pub fn start(
        run: &RunConfig,
        run_id: &str,
        config: &ServerConfig,
        listener: TcpListener,
        shutdown: CancellationToken,
    ) -> Self {
        let incarnation = incarnation();
        let cluster = Cluster::of(
            ClusterState::new(incarnation.clone(), config.worker_timeout)
                .with_evaluation_timeout(config.evaluation_timeout),
        );
        let task_set = Arc::new(run.task_set.clone());
        let stopping = CancellationToken::new();
        let service = CoordinatorService::new(
            cluster.clone(),
            RunDescription {
                run_id: run_id.to_string(),
                task_set: task_set.clone(),
                settings: run.settings.clone(),
            },
            ServiceLimits {
                heartbeat_interval: config.heartbeat_interval(),
                max_poll_wait: Duration::from_secs(5),
                max_policy_bytes: MAX_POLICY_BYTES,
            },
        )
        .stopping_on(stopping.clone());
        let server_stop = CancellationToken::new();
        let server = {
            let config = config.clone();
            let server_stop = server_stop.clone();
            tokio::spawn(async move { serve(listener, service, &config, server_stop).await })
        };
        info!(run = %run_id, coordinator = %incarnation, worker_timeout = config.worker_timeout.as_secs_f64(), evaluation_timeout = config.evaluation_timeout.as_secs_f64(), stall_timeout = config.stall_timeout.as_secs_f64(), "coordinator started");
        let evaluator = GrpcEvaluator::new(
            cluster.clone(),
            task_set,
            run_id.to_string(),
            WaitPolicy {
                no_worker_grace: config.no_worker_grace,
                stall_timeout: config.stall_timeout,
                check_interval: (config.worker_timeout / 4)
                    .clamp(Duration::from_millis(20), Duration::from_secs(1)),
            },
            shutdown,
        );
        Self {
            cluster,
            evaluator,
            run_id: run_id.to_string(),
            finish_linger: config.finish_linger,
            stopping,
            server_stop,
            server,
        }
    }

    /// Tells polling workers that this coordinator goes away before the run is over (they keep
    /// their results and reconnect), then stops the server (bounded wait).
    pub async fn stop(self) {
        self.announce_stopping();
        self.stop_announced().await;
    }

    /// From now on, polls answer that this coordinator is stopping.
    pub fn announce_stopping(&self) {
        info!(run = %self.run_id, "telling workers that this coordinator is stopping");
        self.stopping.cancel();
        self.cluster.with(|state| state.finish());
    }

    /// After [`ClusterRuntime::announce_stopping`]: answers a moment longer, then stops the
    /// server (bounded wait).
    pub async fn stop_announced(self) {
        tokio::time::sleep(STOP_LINGER).await;
        self.close().await;
    }

    /// Tells workers the run is over — those polling now, and those that come within the finish
    /// linger (`--finish-linger`) — then stops the server (bounded wait).
    pub async fn finish(self) {
        self.announce_finished();
        self.finish_announced().await;
    }

    /// From now on, polls answer that the run is over.
    pub fn announce_finished(&self) {
        self.cluster.with(|state| state.finish());
        info!(run = %self.run_id, linger_seconds = self.finish_linger.as_secs_f64(), "telling workers that the run is over");
    }

    /// After [`ClusterRuntime::announce_finished`]: the finish linger, then the server stops
    /// (bounded wait). The linger ends sooner once every worker has left, if workers did this
    /// run's jobs: with none (the run finished from the cache before they came), it lasts its
    /// whole time, for the workers on their way.
    pub async fn finish_announced(self) {
        let worked = self.cluster.with(|state| state.counts().completed > 0);
        let deadline = tokio::time::Instant::now() + self.finish_linger;
        loop {
            let now = tokio::time::Instant::now();
            if now >= deadline
                || (worked && self.cluster.with(|state| state.counts().workers_alive == 0))
            {
                break;
            }
            tokio::time::sleep(LINGER_CHECK.min(deadline - now)).await;
        }
        self.close().await;
    }

    /// Ends the run for the workers: tells them that this coordinator is stopping (`stopping`:
    /// SIGTERM before the run was over, and the same command resumes it) or that the run is
    /// over; then calls `report` (the workers are told, so what it says is the run's last
    /// word); then lingers or stops as [`ClusterRuntime::stop`] and [`ClusterRuntime::finish`].
    pub async fn end(self, stopping: bool, report: impl FnOnce()) {
        if stopping {
            self.announce_stopping();
        } else {
            self.announce_finished();
        }
        report();
        if stopping {
            self.stop_announced().await;
        } else {
            self.finish_announced().await;
        }
    }

    /// Stops the server, waiting a bounded time for its connections to close.
    async fn close(self) {
        self.server_stop.cancel();
        let run_id = self.run_id;
        // A connection whose peer stopped responding never closes gracefully: wait a bounded time.
        match tokio::time::timeout(SERVER_STOP_GRACE, self.server).await {
            Ok(Ok(Ok(()))) => {}
            Ok(Ok(Err(error))) => warn!(run = %run_id, %error, "gRPC server ended with an error"),
            Ok(Err(error)) => warn!(run = %run_id, %error, "gRPC server task failed"),
            Err(_) => warn!(run = %run_id, "connections still open after the run: closing them"),
        }
    }
}

/// What a coordinator listens on, bound before the run starts: the gRPC server's listener and,
/// with `--metrics-listen`, the metrics endpoint's.
#[derive(Debug)]
pub struct Listeners {
    /// The workers' gRPC server.
    pub grpc: TcpListener,
    /// The metrics endpoint, if asked for ([`crate::metrics`]).
    pub metrics: Option<MetricsListener>,
}

/// Runs the configured search with its evaluations on the workers that join `listener`, logging a
/// status line every `config.status_interval`; tells workers when the run is over.
pub async fn run_coordinator(
    run: &RunConfig,
    config: &ServerConfig,
    speculation: SpeculationPolicy,
    listener: TcpListener,
    shutdown: CancellationToken,
    on_commit: impl FnMut(Progress<'_>) + Send,
) -> Result<RunReport, CoordinatorError> {
    let listeners = Listeners {
        grpc: listener,
        metrics: None,
    };
    run_coordinator_reporting(
        run,
        config,
        speculation,
        listeners,
        shutdown,
        Box::new(on_commit),
        Box::new(|_| {}),
    )
    .await
}

/// [`run_coordinator`] on `listeners`, calling `on_end` with the run's result as soon as it is
/// known (the results file written, or the run failed) and the workers are told (polls answer
/// from then on), before the server lingers: what `on_end` reports does not wait for the linger,
/// and is the run's last word in the log. The metrics endpoint, if any, serves the run's status
/// (the `status` line's) and the cluster's counts until the linger is over. Boxed, so that the
/// served run is compiled here ([`EntryFuture`]).
pub fn run_coordinator_reporting<'a>(
    run: &'a RunConfig,
    config: &'a ServerConfig,
    speculation: SpeculationPolicy,
    listeners: Listeners,
    shutdown: CancellationToken,
    on_commit: Box<OnCommit<'a>>,
    on_end: Box<OnEnd<'a>>,
) -> EntryFuture<'a, Result<RunReport, CoordinatorError>> {
    Box::pin(serve_run(
        run,
        config,
        speculation,
        listeners,
        shutdown,
        on_commit,
        on_end,
    ))
}

/// What [`run_coordinator_reporting`] calls on every committed node.
pub type OnCommit<'a> = dyn FnMut(Progress<'_>) + Send + 'a;

/// What [`run_coordinator_reporting`] calls with the run's result as soon as it is known.
pub type OnEnd<'a> = dyn FnOnce(&Result<RunReport, RunError>) + Send + 'a;

async fn serve_run(
    run: &RunConfig,
    config: &ServerConfig,
    speculation: SpeculationPolicy,
    listeners: Listeners,
    shutdown: CancellationToken,
    mut on_commit: Box<OnCommit<'_>>,
    on_end: Box<OnEnd<'_>>,
) -> Result<RunReport, CoordinatorError> {
    let run_id = run_id(run);
    let interrupted = shutdown.clone();
    let runtime = ClusterRuntime::start(run, &run_id, config, listeners.grpc, shutdown);
    let standing = Arc::new(Mutex::new(RunStatus::new(run.budget)));
    let metrics = listeners.metrics.map(|listener| {
        let figures = RunMetrics::new(RunLabels::of(run, &run_id), standing.clone())
            .with_cluster(runtime.cluster.clone());
        tokio::spawn(listener.serve(figures))
    });
    let status = {
        let cluster = runtime.cluster.clone();
        let run_id = run_id.clone();
        let unit = run.unit.name();
        tokio::spawn(report_every(
            config.status_interval,
            standing.clone(),
            move |reading| {
                let counts = cluster.with(|state| state.counts());
                log_status(&run_id, unit, reading, Some(counts))
            },
        ))
    };
    let on_event = Box::new(|event: RunEvent<'_>| {
        standing
            .lock()
            .expect("status lock")
            .record_event(&event, &run.task_set);
        if let RunEvent::Committed(progress) = event {
            on_commit(progress);
        }
    });
    let open_cache = Box::new(|| PolicyCache::open(&run.cache_dir));
    let result = run_sled(run, open_cache, &runtime.evaluator, speculation, on_event).await;
    status.abort();
    let trained_past_budget = result
        .as_ref()
        .ok()
        .map(|report| report.speculation.overhead);
    standing
        .lock()
        .expect("status lock")
        .record_end(trained_past_budget);
    // After SIGTERM the same command resumes the run from the cache, and the workers should still
    // be there; a run that completed or failed on its own is over for them. They are told before
    // the result is reported (so that its report is the last word), and the linger comes after.
    let stopping = result.is_err() && interrupted.is_cancelled();
    runtime.end(stopping, || on_end(&result)).await;
    if let Some(metrics) = metrics {
        metrics.abort();
    }
    Ok(result?)
}

/// An id prefix that differs between coordinator processes (time and pid).
fn incarnation() -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |elapsed| elapsed.as_nanos() as u64);
    format!("{:x}", nanos ^ (u64::from(std::process::id()) << 40))
}
