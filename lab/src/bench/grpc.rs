//! Section 6 of `cursus bench`, the distributed layer, as library functions returning figures (the
//! report prints them):
//! - the per-evaluation overhead of gRPC on the synthetic domain (evaluations are instant, so the
//!   time is the layer's): a coordinator server on 127.0.0.1:0 in this process and in-process
//!   workers (the same `cursus_worker::run_worker` as `cursus worker`, each evaluating on its own
//!   evaluation thread), timed from the first to the last committed node, so start-up and the
//!   end-of-run linger are left out;
//! - the parallel efficiency of the full Block Dude tree, depth by depth, on 2 `cursus worker`
//!   processes against 1, timed from the moment every worker has registered.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use cursus_common::registry::DomainKind;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_worker::{run_worker, WorkerConfig};
use tokio_util::sync::CancellationToken;

use cursus_common::node_result::BudgetUnit;
use cursus_coordinator::driver::speculation::SpeculationPolicy;
use cursus_coordinator::grpc::config::{
    ConnectionSettings, ServerConfig, DEFAULT_MAX_MESSAGE_BYTES,
};
use cursus_coordinator::grpc::evaluator::GrpcEvaluator;
use cursus_coordinator::grpc::server::{run_coordinator, CoordinatorError};
use cursus_coordinator::local_evaluator::LocalEvaluator;
use cursus_coordinator::run::RunEvent;
use cursus_coordinator::run_config::RunConfig;

/// One timed run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RunTiming {
    /// Nodes committed.
    pub evaluations: usize,
    /// Seconds from the first to the last commit.
    pub seconds: f64,
}

impl RunTiming {
    /// Microseconds per evaluation (between the first and the last commit).
    pub fn micros_per_evaluation(&self) -> f64 {
        self.seconds * 1e6 / (self.evaluations.saturating_sub(1).max(1)) as f64
    }

    /// Evaluations per second.
    pub fn evaluations_per_second(&self) -> f64 {
        (self.evaluations.saturating_sub(1)) as f64 / self.seconds.max(1e-9)
    }
}

/// The gRPC overhead figures of the synthetic domain.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OverheadFigures {
    /// The same tree on one local thread (no gRPC).
    pub local: RunTiming,
    /// Over gRPC with one worker.
    pub one_worker: RunTiming,
    /// Over gRPC with two workers.
    pub two_workers: RunTiming,
}

impl OverheadFigures {
    /// gRPC's extra time per node with one worker, in microseconds.
    pub fn overhead_micros_per_evaluation(&self) -> f64 {
        self.one_worker.micros_per_evaluation() - self.local.micros_per_evaluation()
    }
}

/// Parallel efficiency of a full Block Dude tree.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EfficiencyFigures {
    /// One worker.
    pub one_worker: RunTiming,
    /// Two workers.
    pub two_workers: RunTiming,
}

impl EfficiencyFigures {
    /// t(1) / (2 · t(2)).
    pub fn parallel_efficiency(&self) -> f64 {
        self.one_worker.seconds / (2.0 * self.two_workers.seconds)
    }
}

/// A benchmark that could not run.
#[derive(Debug, thiserror::Error)]
pub enum GrpcBenchError {
    /// The coordinator failed.
    #[error(transparent)]
    Coordinator(#[from] CoordinatorError),
    /// The local run failed.
    #[error(transparent)]
    Run(#[from] cursus_coordinator::run::RunError),
    /// The bench could not bind a loopback port or use its scratch directory.
    #[error("bench set-up: {0}")]
    Io(#[from] std::io::Error),
    /// The tree evaluation failed.
    #[error(transparent)]
    Driver(#[from] cursus_coordinator::driver::DriverError),
    /// The policy cache could not be opened.
    #[error(transparent)]
    Cache(#[from] cursus_cache::CacheError),
    /// The worker processes did not all register in time.
    #[error("only {alive} of {expected} worker processes registered within 20 s")]
    WorkersMissing {
        /// Registered workers.
        alive: usize,
        /// Started workers.
        expected: usize,
    },
}

/// A synthetic task set with `sources` sources (a tree of `tree_size(sources, max_length)` nodes).
pub fn synthetic_task_set(sources: usize) -> TaskSet {
    let names: Vec<String> = (0..sources).map(|i| format!("s{i}")).collect();
    let mut content = format!("sources {}\npolicy-bytes 256\n", names.join(" "));
    for (index, name) in names.iter().enumerate() {
        content.push_str(&format!("utility {name} {}\n", (index as f64 * 0.37).sin()));
    }
    TaskSet::parse(DomainKind::Synthetic, "bench:synthetic", content)
        .expect("the generated synthetic set is valid")
}

fn scratch_dir(label: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |elapsed| elapsed.as_nanos());
    std::env::temp_dir().join(format!(
        "cursus-bench-{label}-{}-{nanos}",
        std::process::id()
    ))
}

fn unlimited_run(task_set: TaskSet, max_length: usize, scratch: &std::path::Path) -> RunConfig {
    let settings = EvaluationSettings::default_for(task_set.kind);
    RunConfig {
        task_set,
        settings,
        generator: "SourceTaskUtilityLazyDFS"
            .parse()
            .expect("a valid generator name"),
        budget: None,
        unit: BudgetUnit::Steps,
        max_length,
        seed: 1,
        workers: 1,
        cache_dir: scratch.join("cache"),
        output: Some(scratch.join("results.json")),
        verification: cursus_coordinator::verification::VerificationSettings::OFF,
    }
}

/// Records the time of the first and the last commit.
#[derive(Default)]
struct CommitClock {
    first: Option<Instant>,
    last: Option<Instant>,
    count: usize,
}

impl CommitClock {
    fn tick(&mut self) {
        let now = Instant::now();
        self.first.get_or_insert(now);
        self.last = Some(now);
        self.count += 1;
    }

    fn timing(&self) -> RunTiming {
        let seconds = match (self.first, self.last) {
            (Some(first), Some(last)) => (last - first).as_secs_f64(),
            _ => 0.0,
        };
        RunTiming {
            evaluations: self.count,
            seconds,
        }
    }
}

/// Times `run` on one local thread.
pub async fn time_local(run: &RunConfig) -> Result<RunTiming, GrpcBenchError> {
    let clock = Mutex::new(CommitClock::default());
    let evaluator = LocalEvaluator::for_run(run);
    let open_cache = || cursus_cache::PolicyCache::open(&run.cache_dir);
    cursus_coordinator::run::run(
        run,
        open_cache,
        &evaluator,
        SpeculationPolicy::OFF,
        |event| {
            if let RunEvent::Committed(_) = event {
                clock.lock().expect("clock").tick()
            }
        },
    )
    .await?;
    let timing = clock.lock().expect("clock").timing();
    Ok(timing)
}

/// The coordinator's server settings in the gRPC benches: plain loopback, token `token`, a status
/// line too rare to show.
fn bench_server(listen: SocketAddr, token: &str) -> ServerConfig {
    ServerConfig {
        listen,
        token: token.to_string(),
        tls: None,
        worker_timeout: Duration::from_secs(10),
        no_worker_grace: Duration::from_secs(30),
        status_interval: Duration::from_secs(3600),
        evaluation_timeout: Duration::from_secs(1800),
        stall_timeout: Duration::from_secs(7200),
        max_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
        finish_linger: Duration::from_millis(500),
        connections: ConnectionSettings::default(),
        metrics_listen: None,
    }
}

/// Times `run` over gRPC on loopback with `workers` in-process workers of one slot each.
pub async fn time_grpc(run: &RunConfig, workers: usize) -> Result<RunTiming, GrpcBenchError> {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let address = listener.local_addr()?;
    let token = "bench".to_string();
    let server = bench_server(address, &token);
    let stop_workers = CancellationToken::new();
    let mut handles = Vec::with_capacity(workers);
    for index in 0..workers {
        let config = WorkerConfig {
            coordinator: format!("http://{address}"),
            token: token.clone(),
            tls: None,
            slots: 1,
            name: format!("bench-{index}"),
            policy_cache_bytes: 256 << 20,
            drain_grace: Duration::from_secs(1),
            give_up_after: Duration::from_secs(60),
            stay: false,
            max_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
            poll_wait: Duration::from_secs(2),
        };
        handles.push(tokio::spawn(run_worker(config, stop_workers.clone())));
    }
    let clock = Arc::new(Mutex::new(CommitClock::default()));
    let result = {
        let clock = clock.clone();
        run_coordinator(
            run,
            &server,
            SpeculationPolicy::OFF,
            listener,
            CancellationToken::new(),
            move |_| clock.lock().expect("clock").tick(),
        )
        .await
    };
    stop_workers.cancel();
    for handle in handles {
        let _ = handle.await;
    }
    result?;
    let timing = clock.lock().expect("clock").timing();
    Ok(timing)
}

/// Runs of each configuration of the synthetic overhead bench; the median is reported (single
/// runs of a fraction of a second moved by ±50 % on the shared development machine).
pub const SYNTHETIC_REPEATS: usize = 3;

/// The synthetic overhead bench: a full tree of `sources` sources and depth `max_length`, locally
/// and over gRPC with 1 and 2 workers; each the median of [`SYNTHETIC_REPEATS`] runs, the
/// configurations interleaved so that a slow moment of the machine does not hit one alone.
pub async fn synthetic_overhead(
    sources: usize,
    max_length: usize,
) -> Result<OverheadFigures, GrpcBenchError> {
    let mut timings: [Vec<RunTiming>; 3] = Default::default();
    for _ in 0..SYNTHETIC_REPEATS {
        for (workers, runs) in timings.iter_mut().enumerate() {
            let scratch = scratch_dir("synthetic");
            let run = unlimited_run(synthetic_task_set(sources), max_length, &scratch);
            let timing = if workers == 0 {
                time_local(&run).await
            } else {
                time_grpc(&run, workers).await
            };
            let _ = std::fs::remove_dir_all(&scratch);
            runs.push(timing?);
        }
    }
    let [local, one_worker, two_workers] = timings.map(median);
    Ok(OverheadFigures {
        local,
        one_worker,
        two_workers,
    })
}

/// The run of median time.
fn median(mut runs: Vec<RunTiming>) -> RunTiming {
    runs.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
    runs[runs.len() / 2]
}

/// The full shipped Block Dude tree (586 nodes), evaluated depth by depth (one batch per depth, as
/// the experiments do) over gRPC by 1 and by 2 `cursus worker` *processes* started from
/// `cursus_binary`, one slot each. Timed from the moment every worker has registered to the last
/// result stored; the coordinator runs in this process on loopback.
pub async fn block_dude_tree_on_worker_processes(
    cursus_binary: &std::path::Path,
) -> Result<EfficiencyFigures, GrpcBenchError> {
    let mut timings = Vec::with_capacity(2);
    for workers in [1usize, 2] {
        let scratch = scratch_dir("blockdude-processes");
        let run = unlimited_run(TaskSet::shipped(DomainKind::BlockDude), 3, &scratch);
        let timing = tree_on_worker_processes(cursus_binary, &run, workers).await;
        let _ = std::fs::remove_dir_all(&scratch);
        timings.push(timing?);
    }
    Ok(EfficiencyFigures {
        one_worker: timings[0],
        two_workers: timings[1],
    })
}

async fn tree_on_worker_processes(
    cursus_binary: &std::path::Path,
    run: &RunConfig,
    workers: usize,
) -> Result<RunTiming, GrpcBenchError> {
    on_worker_processes(
        cursus_binary,
        run,
        "bench-tree",
        workers,
        async |evaluator| {
            let cache = cursus_cache::PolicyCache::open(&run.cache_dir)?;
            let context = cursus_coordinator::driver::SearchContext {
                task_set: &run.task_set,
                settings: &run.settings,
                cache: &cache,
                evaluator,
                run_id: "bench-tree",
            };
            let started = Instant::now();
            let tree =
                crate::tree_evaluation::evaluate_tree_by_depth(&context, run.max_length, run.seed)
                    .await?;
            Ok(RunTiming {
                evaluations: tree.nodes.len(),
                seconds: started.elapsed().as_secs_f64(),
            })
        },
    )
    .await
}

/// Serves `run` (as run `run_id`) on loopback from this process to `workers` `cursus worker`
/// processes started from `cursus_binary` (one slot each), runs `body` on the cluster's evaluator
/// once every worker has registered, then ends the run and waits for the processes (killing any
/// that has not left 5 s later).
pub async fn on_worker_processes<T, E: From<GrpcBenchError>>(
    cursus_binary: &std::path::Path,
    run: &RunConfig,
    run_id: &str,
    workers: usize,
    body: impl AsyncFnOnce(&GrpcEvaluator) -> Result<T, E>,
) -> Result<T, E> {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .map_err(GrpcBenchError::from)?;
    let address = listener.local_addr().map_err(GrpcBenchError::from)?;
    let server = bench_server(address, "bench");
    let runtime = cursus_coordinator::grpc::server::ClusterRuntime::start(
        run,
        run_id,
        &server,
        listener,
        CancellationToken::new(),
    );
    let mut children = Vec::with_capacity(workers);
    for index in 0..workers {
        let child = std::process::Command::new(cursus_binary)
            .args([
                "worker",
                "--coordinator",
                &format!("http://{address}"),
                "--slots",
                "1",
            ])
            .args(["--name", &format!("bench-process-{index}")])
            .env("CURSUS_TOKEN", "bench")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn();
        match child {
            Ok(child) => children.push(child),
            Err(error) => {
                runtime.finish().await;
                stop_processes(children).await;
                return Err(GrpcBenchError::from(error).into());
            }
        }
    }
    let deadline = Instant::now() + Duration::from_secs(20);
    let alive = loop {
        let alive = runtime.cluster.with(|state| state.counts().workers_alive);
        if alive >= workers || Instant::now() > deadline {
            break alive;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let result = if alive < workers {
        Err(GrpcBenchError::WorkersMissing {
            alive,
            expected: workers,
        }
        .into())
    } else {
        body(&runtime.evaluator).await
    };
    runtime.finish().await;
    stop_processes(children).await;
    result
}

/// Waits up to 5 s for each worker process to leave, then kills it.
async fn stop_processes(children: Vec<std::process::Child>) {
    for mut child in children {
        if tokio::time::timeout(Duration::from_secs(5), async {
            while child.try_wait().ok().flatten().is_none() {
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        })
        .await
        .is_err()
        {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn the_overhead_bench_measures_whole_trees() {
        let figures = synthetic_overhead(4, 2).await.unwrap();
        let tree = cursus_common::curriculum::tree_size(4, 2);
        for timing in [figures.local, figures.one_worker, figures.two_workers] {
            assert_eq!(timing.evaluations, tree);
            assert!(timing.seconds > 0.0 && timing.micros_per_evaluation() > 0.0);
        }
    }
}
