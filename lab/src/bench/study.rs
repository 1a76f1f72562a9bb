//! Section 8: the chapter-6 study on workers (issue 23, item 5). Its seeds are independent, so
//! with enough seeds in flight (`cursus experiment --seeds-in-flight N`) its speed-up over worker
//! processes should be close to linear:
//! - **measured**: `cursus experiment --domain keycorridor --seeds 1-2 --seeds-in-flight 2` served
//!   to 1 and to 2 `cursus worker` processes (a coordinator in this process, as `cursus
//!   experiment --listen`), and on this process's threads with 1 and 2 threads, each from an empty
//!   cache, timed from the moment every worker has registered to the written report;
//! - **simulated**: the recorded 50-seed KeyCorridor study ([`RecordedStudy`], a `nodes.csv` of
//!   `cursus experiment --domain keycorridor --seeds 1-50`) rerun by the real experiment code on W
//!   simulated workers ([`SimulatedCluster`], virtual time) with N seeds in flight, every job
//!   lasting its recorded steps ÷ the learner's measured rate.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use cursus_common::registry::DomainKind;
use cursus_coordinator::local_evaluator::LocalEvaluator;
use cursus_coordinator::run_config::RunOptions;
use serde::Serialize;

use super::grpc::{on_worker_processes, GrpcBenchError};
use super::recorded_study::{RecordedStudy, RecordedStudyError};
use super::simulated_cluster::{root_child_policy, SimulatedCluster};
use crate::experiment::{
    experiment_run_id, run_experiment_on, ExperimentConfig, ExperimentError, ExperimentOptions,
};

/// The simulated worker counts; the first is the speed-up base.
pub const SIMULATED_WORKERS: [usize; 4] = [1, 2, 8, 32];
/// The simulated seeds in flight.
pub const SIMULATED_SEEDS_IN_FLIGHT: [usize; 4] = [1, 2, 8, 32];
/// The seeds of the measured experiment.
pub const MEASURED_SEEDS: &str = "1-2";
/// The recorded study shipped in `bench/`.
pub const RECORDED_STUDY_FILE: &str = "keycorridor-50-nodes.csv";

/// Why the section could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyBenchError {
    /// The recorded study is unusable.
    #[error(transparent)]
    Recorded(#[from] RecordedStudyError),
    /// An experiment failed (measured or simulated).
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// The experiment's configuration was refused.
    #[error(transparent)]
    Config(#[from] cursus_coordinator::run_config::ConfigError),
    /// A scratch directory, a port or a worker process could not be had.
    #[error("study bench set-up: {0}")]
    Io(#[from] std::io::Error),
    /// The root's child policy could not be computed.
    #[error(transparent)]
    Evaluation(#[from] cursus_common::evaluation::EvaluationError),
    /// The simulated experiment did not evaluate and test exactly the recorded nodes.
    #[error("the simulated experiment trained {trained} and tested {tested} nodes, the recording holds {recorded}")]
    Incomplete {
        /// Nodes trained.
        trained: usize,
        /// Nodes tested.
        tested: usize,
        /// Nodes recorded.
        recorded: usize,
    },
    /// The worker processes could not serve the experiment.
    #[error(transparent)]
    Processes(#[from] GrpcBenchError),
}

/// The measured experiment: wall seconds each way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeasuredStudy {
    /// One `cursus worker` process.
    pub one_worker: f64,
    /// Two `cursus worker` processes.
    pub two_workers: f64,
    /// One local thread.
    pub one_thread: f64,
    /// Two local threads.
    pub two_threads: f64,
}

impl MeasuredStudy {
    /// t(1 worker) ÷ t(2 workers).
    pub fn worker_speedup(&self) -> f64 {
        self.one_worker / self.two_workers
    }

    /// t(1 worker) ÷ t(1 thread): what serving costs.
    pub fn served_over_local(&self) -> f64 {
        self.one_worker / self.one_thread
    }
}

/// One simulated experiment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimulatedStudyRun {
    /// W.
    pub workers: usize,
    /// N.
    pub seeds_in_flight: usize,
    /// Virtual seconds until the last job finished.
    pub seconds: f64,
    /// Seconds at W = 1 ÷ `seconds`.
    pub speedup: f64,
    /// Worker-seconds busy ÷ (W × `seconds`).
    pub utilisation: f64,
}

/// Section 8's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyReport {
    /// The measured experiment (`None` without the `cursus` executable).
    pub measured: Option<MeasuredStudy>,
    /// The recorded study replayed.
    pub recorded_file: String,
    /// Its seeds.
    pub seeds: usize,
    /// Its nodes over all seeds (each evaluated and tested once).
    pub nodes: usize,
    /// Its evaluation steps and test-phase steps.
    pub steps: (u64, u64),
    /// The learner's rate the durations assume, steps per second.
    pub steps_per_second: f64,
    /// Every W × N.
    pub runs: Vec<SimulatedStudyRun>,
}

/// The recorded study: `explicit`, or [`RECORDED_STUDY_FILE`] in `bench_dir`.
pub fn recorded_study_path(explicit: Option<&Path>, bench_dir: &Path) -> PathBuf {
    explicit.map_or_else(|| bench_dir.join(RECORDED_STUDY_FILE), Path::to_path_buf)
}

/// Runs the section: the measured experiment when `cursus_binary` is given, then the simulation
/// of `recorded` at `steps_per_second` (KeyCorridor's learner).
pub async fn study_section(
    cursus_binary: Option<&Path>,
    recorded: &Path,
    steps_per_second: f64,
) -> Result<StudyReport, StudyBenchError> {
    // The recording first: a file that cannot be replayed is refused before minutes of measuring.
    let probe = keycorridor_config("1", 1, Path::new("."))?;
    let study = RecordedStudy::read(
        recorded,
        &probe.run.task_set,
        steps_per_second,
        probe.run.settings.test_episodes as usize,
    )?;
    let measured = match cursus_binary {
        Some(binary) => Some(measure_study(binary).await?),
        None => None,
    };
    let runs = simulate_study(&study, &SIMULATED_WORKERS, &SIMULATED_SEEDS_IN_FLIGHT).await?;
    Ok(StudyReport {
        measured,
        recorded_file: recorded.display().to_string(),
        seeds: study.seeds.len(),
        nodes: study.node_count(),
        steps: study.steps(),
        steps_per_second: study.steps_per_second,
        runs,
    })
}

/// The KeyCorridor experiment of `seeds` with its cache and output under `scratch`.
fn keycorridor_config(
    seeds: &str,
    seeds_in_flight: usize,
    scratch: &Path,
) -> Result<ExperimentConfig, StudyBenchError> {
    let mut config = ExperimentConfig::resolve_served(
        RunOptions {
            domain: Some(DomainKind::KeyCorridor.name().to_string()),
            cache_dir: Some(scratch.join("cache")),
            workers: Some(1),
            ..RunOptions::default()
        },
        ExperimentOptions {
            seeds: Some(seeds.to_string()),
            output: Some(scratch.join("out")),
            ..ExperimentOptions::default()
        },
    )?;
    config.seeds_in_flight = seeds_in_flight;
    Ok(config)
}

/// Every W of `workers` × N of `seeds_in_flight` (N ≤ the seeds; W = 1 once), each a real
/// experiment over `study`'s seeds on a simulated cluster from an empty cache.
pub async fn simulate_study(
    study: &RecordedStudy,
    workers: &[usize],
    seeds_in_flight: &[usize],
) -> Result<Vec<SimulatedStudyRun>, StudyBenchError> {
    let seeds = study
        .seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(",");
    let recording = Arc::new(study.clone());
    let probe = keycorridor_config("1", 1, Path::new("."))?;
    let policy = root_child_policy(&probe.run.task_set, &probe.run.settings)?;
    let mut runs = Vec::new();
    let mut base = None;
    for &w in workers {
        for &n in seeds_in_flight {
            if n > study.seeds.len() || (w == 1 && n > seeds_in_flight[0]) {
                continue;
            }
            let scratch = tempfile::tempdir()?;
            let config = keycorridor_config(&seeds, n, scratch.path())?;
            let cluster = SimulatedCluster::new(w, Arc::clone(&recording), Arc::clone(&policy));
            let report = run_experiment_on(&config, &cluster).await?;
            let tested: usize = report.seeds.iter().map(|seed| seed.tested).sum();
            if report.trained() != study.node_count() || tested != study.node_count() {
                return Err(StudyBenchError::Incomplete {
                    trained: report.trained(),
                    tested,
                    recorded: study.node_count(),
                });
            }
            let clock = cluster.clock();
            let base_seconds = *base.get_or_insert(clock.now);
            runs.push(SimulatedStudyRun {
                workers: w,
                seeds_in_flight: n,
                seconds: clock.now,
                speedup: base_seconds / clock.now.max(f64::MIN_POSITIVE),
                utilisation: clock.busy_seconds / (w as f64 * clock.now.max(f64::MIN_POSITIVE)),
            });
        }
    }
    Ok(runs)
}

/// The measured experiment on 1 and 2 worker processes, then on 1 and 2 local threads.
async fn measure_study(cursus_binary: &Path) -> Result<MeasuredStudy, StudyBenchError> {
    let one_worker = served_seconds(cursus_binary, 1).await?;
    let two_workers = served_seconds(cursus_binary, 2).await?;
    let one_thread = local_seconds(1).await?;
    let two_threads = local_seconds(2).await?;
    Ok(MeasuredStudy {
        one_worker,
        two_workers,
        one_thread,
        two_threads,
    })
}

async fn local_seconds(threads: usize) -> Result<f64, StudyBenchError> {
    let scratch = tempfile::tempdir()?;
    let config = keycorridor_config(MEASURED_SEEDS, 2, scratch.path())?;
    let run = &config.run;
    let evaluator = LocalEvaluator::new(
        Arc::new(run.task_set.clone()),
        run.settings.clone(),
        threads,
    );
    let started = Instant::now();
    run_experiment_on(&config, &evaluator).await?;
    Ok(started.elapsed().as_secs_f64())
}

/// The experiment served to `workers` `cursus worker` processes, timed from their registration.
async fn served_seconds(cursus_binary: &Path, workers: usize) -> Result<f64, StudyBenchError> {
    let scratch = tempfile::tempdir()?;
    let config = keycorridor_config(MEASURED_SEEDS, 2, scratch.path())?;
    let run_id = experiment_run_id(&config);
    on_worker_processes(
        cursus_binary,
        &config.run,
        &run_id,
        workers,
        async |evaluator| {
            let started = Instant::now();
            run_experiment_on(&config, evaluator).await?;
            Ok(started.elapsed().as_secs_f64())
        },
    )
    .await
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tree_evaluation::nodes_at_depth;
    use std::fmt::Write;

    /// A recorded KeyCorridor study of seeds 1 and 2 (5 sources, L = 3: 86 nodes each) at 1
    /// step per second: node [t1, …, tk] of seed s trains 10·s + Σ (t + 1) steps and tests
    /// 100·s + k steps.
    fn recorded(dir: &Path) -> (PathBuf, FxDurations) {
        let task_set = keycorridor_config("1", 1, dir).unwrap().run.task_set;
        let mut csv = String::from(
            "seed,curriculum,depth,train_score,test_score,cost,steps,episodes,test_steps\n",
        );
        let mut durations = FxDurations::default();
        for seed in [1u64, 2] {
            for depth in 0..=3 {
                for node in nodes_at_depth(5, depth) {
                    let train =
                        10 * seed + node.tasks().iter().map(|&t| u64::from(t) + 1).sum::<u64>();
                    let test = 100 * seed + depth as u64;
                    let names: Vec<&str> = node
                        .tasks()
                        .iter()
                        .map(|&t| task_set.source_names[t as usize].as_str())
                        .collect();
                    writeln!(
                        csv,
                        "{seed},{},{depth},1,2,{train},{train},1,{test}",
                        names.join(">")
                    )
                    .unwrap();
                    durations.push((seed, depth, train as f64, test as f64));
                }
            }
        }
        let path = dir.join("nodes.csv");
        std::fs::write(&path, csv).unwrap();
        (path, durations)
    }

    /// (seed, depth, training seconds, test seconds) of every recorded node.
    type FxDurations = Vec<(u64, usize, f64, f64)>;

    #[tokio::test]
    async fn the_real_experiment_runs_on_the_virtual_clock_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let (path, durations) = recorded(dir.path());
        let probe = keycorridor_config("1", 1, dir.path()).unwrap();
        let study = RecordedStudy::read(&path, &probe.run.task_set, 1.0, 7).unwrap();
        assert_eq!((study.seeds.clone(), study.node_count()), (vec![1, 2], 172));
        let runs = simulate_study(&study, &[1, 2, 1000], &[1, 2])
            .await
            .unwrap();
        let shape: Vec<(usize, usize)> = runs
            .iter()
            .map(|r| (r.workers, r.seeds_in_flight))
            .collect();
        assert_eq!(shape, vec![(1, 1), (2, 1), (2, 2), (1000, 1), (1000, 2)]);
        // One worker runs every job in turn.
        let total: f64 = durations
            .iter()
            .map(|&(_, _, train, test)| train + test)
            .sum();
        assert_eq!(runs[0].seconds, total);
        assert_eq!((runs[0].speedup, runs[0].utilisation), (1.0, 1.0));
        // Unlimited workers: each seed takes its depths one after the other (a batch per depth,
        // design.md §8), each as long as its longest node, then its test phase, as long as its
        // longest test; with 2 seeds in flight the seeds overlap and the longer one decides.
        let seed_time = |seed: u64| {
            let longest = |depth: Option<usize>, pick: fn(&(u64, usize, f64, f64)) -> f64| {
                durations
                    .iter()
                    .filter(|d| d.0 == seed && depth.is_none_or(|depth| d.1 == depth))
                    .map(pick)
                    .fold(0.0, f64::max)
            };
            (0..=3)
                .map(|depth| longest(Some(depth), |d| d.2))
                .sum::<f64>()
                + longest(None, |d| d.3)
        };
        assert_eq!(runs[3].seconds, seed_time(1) + seed_time(2));
        assert_eq!(runs[4].seconds, seed_time(1).max(seed_time(2)));
        // Two workers with both seeds in flight keep both busy almost all the time.
        assert!(
            runs[2].seconds < runs[1].seconds && runs[2].utilisation > 0.95,
            "{runs:?}"
        );
        assert!(runs
            .iter()
            .all(|run| run.seconds * run.workers as f64 >= total - 1e-9));
    }

    #[test]
    fn a_recorded_study_that_is_not_a_nodes_csv_is_refused_by_line() {
        let dir = tempfile::tempdir().unwrap();
        let task_set = keycorridor_config("1", 1, dir.path()).unwrap().run.task_set;
        let path = dir.path().join("nodes.csv");
        let read = |text: &str| {
            std::fs::write(&path, text).unwrap();
            RecordedStudy::read(&path, &task_set, 1.0, 1)
                .unwrap_err()
                .to_string()
        };
        let header =
            "seed,curriculum,depth,train_score,test_score,cost,steps,episodes,test_steps\n";
        let error = read("seed,curriculum,train_score,test_score,steps\n1,,1,2,3\n");
        assert!(error.contains("line 1: no column `test_steps`"), "{error}");
        let error = read(&format!("{header}1,nope,0,1,2,3,3,1,4\n"));
        assert!(error.contains("line 2: `nope` is not a source"), "{error}");
        let error = read(&format!("{header}1,,0,1,2,3,3,1,4\n1,,0,1,2,3,3,1,4\n"));
        assert!(
            error.contains("line 3: seed 1, node ")
                && error.ends_with("its node seed is recorded twice"),
            "{error}"
        );
        let error = read(&format!("{header}1,,0,1,,3,3,1,4\n"));
        assert!(
            error.contains("line 2: test_score `` is not a finite number"),
            "{error}"
        );
        let error = read(header);
        assert!(error.contains("no node is recorded"), "{error}");
        let missing =
            RecordedStudy::read(&dir.path().join("absent.csv"), &task_set, 1.0, 1).unwrap_err();
        assert!(
            missing
                .to_string()
                .starts_with("cannot read the recorded study"),
            "{missing}"
        );
    }
}
