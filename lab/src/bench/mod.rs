//! `cursus bench`: measured figures for the project's speed targets, in one run, each beside its
//! target (how to run it and what each figure means: `docs/benchmarks.md`).
//!
//! Sections, one file each, in the order they run:
//! 1. [`learning`]: learning steps/s on one thread, KeyCorridor Q-learning and Block Dude SARSA(λ),
//!    each against its environment alone, and the [`floor_learner`]; from them
//!    [`study_projection`], the projected CPU-seconds of the 50-seed chapter-6 study;
//! 2. [`python_peer`]: the Python MiniGrid peer in its own virtualenv, and the Rust/Python ratio;
//! 3. [`search_overhead`]: the driver's cost per node on the instant synthetic domain;
//! 4. [`tree`]: the full Block Dude tree with 1 and 2 workers, by LazyDFS and depth by depth;
//! 5. [`cache_size`]: that tree's cache on disk against its raw and encoded policy bytes;
//! 6. [`grpc`]: the distributed layer's overhead per node and parallel efficiency, and
//!    [`default_search`]: `cursus run` against a coordinator with one worker process;
//! 7. [`cluster`]: every generator on 1 to 256 simulated workers ([`simulated_cluster`], virtual
//!    time) over the recorded Block Dude and KeyCorridor trees, with speculation;
//! 8. [`study`]: the chapter-6 study on 1 and 2 `cursus worker` processes, and the recorded
//!    50-seed KeyCorridor study ([`recorded_study`]) on 1 to 32 simulated workers.
//!
//! [`clock`] holds the wall and thread-CPU clocks; [`report`] the text rendering.

pub mod cache_size;
pub mod clock;
pub mod cluster;
pub mod default_search;
pub mod floor_learner;
pub mod grpc;
pub mod learning;
pub mod python_peer;
pub mod recorded_study;
pub mod report;
pub mod search_overhead;
pub mod simulated_cluster;
pub mod study;
pub mod study_projection;
pub mod tree;

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use cursus_common::curriculum::Curriculum;
use cursus_common::entry_future::LocalEntryFuture;
use serde::Serialize;

use cache_size::CacheSizeReport;
use cluster::ClusterReport;
use cursus_cache::CacheError;
use cursus_coordinator::driver::DriverError;
use cursus_search::Generator;
use learning::LearningReport;
use python_peer::{PythonPeerOptions, PythonPeerReport};
use search_overhead::SearchOverheadReport;
use study::StudyReport;
use tree::{TreeMethod, TreeReport};

/// One section of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BenchSection {
    /// Learning throughput.
    Learning,
    /// The Python peer.
    Python,
    /// Search overhead per node.
    Search,
    /// The full Block Dude tree.
    Tree,
    /// Cache size.
    Cache,
    /// The distributed layer: gRPC overhead and worker processes.
    Grpc,
    /// The cluster simulator.
    Cluster,
    /// The study on workers, measured and simulated.
    Study,
}

impl BenchSection {
    /// Every section, in run order.
    pub const ALL: [BenchSection; 8] = [
        BenchSection::Learning,
        BenchSection::Python,
        BenchSection::Search,
        BenchSection::Tree,
        BenchSection::Cache,
        BenchSection::Grpc,
        BenchSection::Cluster,
        BenchSection::Study,
    ];

    /// The name used by `--only`.
    pub fn name(self) -> &'static str {
        match self {
            BenchSection::Learning => "learning",
            BenchSection::Python => "python",
            BenchSection::Search => "search",
            BenchSection::Tree => "tree",
            BenchSection::Cache => "cache",
            BenchSection::Grpc => "grpc",
            BenchSection::Cluster => "cluster",
            BenchSection::Study => "study",
        }
    }
}

/// `--only` names no section.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown bench section {0:?}: expected learning, python, search, tree, cache, grpc, cluster or study"
)]
pub struct UnknownSection(pub String);

impl FromStr for BenchSection {
    type Err = UnknownSection;
    fn from_str(name: &str) -> Result<Self, Self::Err> {
        BenchSection::ALL
            .into_iter()
            .find(|section| section.name() == name)
            .ok_or_else(|| UnknownSection(name.to_string()))
    }
}

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Seconds of each fixed-duration measurement (each learner, the Python peer; the pure search
    /// runs for 2/5 of it). The tree sections are fixed work and do not scale.
    pub seconds: f64,
    /// Run only this section (`None`: all).
    pub only: Option<BenchSection>,
    /// The Python peer's virtualenv.
    pub venv_dir: PathBuf,
    /// The directory holding `minigrid_peer.py` (`None`: found, see [`python_peer::locate_bench_dir`]).
    pub bench_dir: Option<PathBuf>,
    /// Worker counts of the tree section; the first is the speed-up base.
    pub tree_workers: Vec<usize>,
    /// The `cursus` executable, to start worker processes in the grpc section (`None`: that part
    /// is skipped).
    pub cursus_binary: Option<PathBuf>,
    /// Where the cluster section keeps the recorded trees' caches (evaluated once, then reused).
    pub recorded_dir: PathBuf,
    /// The recorded study of section 8 (`None`: `keycorridor-50-nodes.csv` in the bench directory).
    pub recorded_study: Option<PathBuf>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            seconds: 5.0,
            only: None,
            venv_dir: PathBuf::from(".cursus/bench-venv"),
            bench_dir: None,
            tree_workers: vec![1, 2],
            cursus_binary: None,
            recorded_dir: PathBuf::from(".cursus/bench"),
            recorded_study: None,
        }
    }
}

impl BenchOptions {
    fn runs(&self, section: BenchSection) -> bool {
        self.only.is_none_or(|only| only == section)
    }

    fn duration(&self) -> Duration {
        Duration::from_secs_f64(self.seconds.max(0.001))
    }
}

/// The machine the figures were measured on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MachineInfo {
    /// CPU model (Linux `/proc/cpuinfo`), or "unknown".
    pub cpu: String,
    /// Logical cores available to this process.
    pub cores: usize,
    /// OS and kernel release.
    pub os: String,
    /// 1, 5 and 15 minute load averages at the start (`/proc/loadavg`), if known.
    pub load_average: Option<String>,
}

impl MachineInfo {
    /// Reads the figures of this machine.
    pub fn current() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|info| {
                info.lines()
                    .find(|line| line.starts_with("model name"))
                    .and_then(|line| line.split_once(':'))
                    .map(|(_, model)| model.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".to_string());
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
        let load_average = std::fs::read_to_string("/proc/loadavg").ok().map(|load| {
            load.split_whitespace()
                .take(3)
                .collect::<Vec<_>>()
                .join(" ")
        });
        Self {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |cores| cores.get()),
            os: format!("{} {}", std::env::consts::OS, kernel.trim()),
            load_average,
        }
    }
}

/// Everything one `cursus bench` measured (sections not run are `None`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// Where.
    pub machine: MachineInfo,
    /// Seconds per fixed-duration measurement.
    pub seconds_per_measurement: f64,
    /// Section 1.
    pub learning: Option<LearningReport>,
    /// Section 2.
    pub python_peer: Option<PythonPeerReport>,
    /// Section 3.
    pub search_overhead: Option<SearchOverheadReport>,
    /// Section 4.
    pub tree: Option<TreeReport>,
    /// Section 5.
    pub cache_size: Option<CacheSizeReport>,
    /// Section 6.
    pub grpc: Option<GrpcBenchReport>,
    /// Section 7.
    pub cluster: Option<ClusterReport>,
    /// Section 8.
    pub study: Option<StudyReport>,
}

/// Section 6: the distributed layer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GrpcBenchReport {
    /// A synthetic tree (instant evaluations) locally and over gRPC with 1 and 2 in-process
    /// workers: its sources…
    pub synthetic_sources: usize,
    /// …and its L.
    pub synthetic_max_length: usize,
    /// Its figures.
    pub overhead: grpc::OverheadFigures,
    /// The full Block Dude tree, depth by depth, on 1 and 2 `cursus worker` processes.
    pub block_dude_processes: Option<grpc::EfficiencyFigures>,
    /// The default search as processes: `cursus run` against a coordinator and one worker.
    pub default_search: Option<default_search::DefaultSearchFigures>,
}

/// Why the benchmark could not finish.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A temporary cache directory could not be made.
    #[error("cannot create a temporary cache directory: {0}")]
    TempDir(std::io::Error),
    /// The cache failed.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// A search or tree evaluation failed.
    #[error(transparent)]
    Driver(#[from] DriverError),
    /// A synthetic node could not be evaluated.
    #[error(transparent)]
    Evaluation(#[from] cursus_common::evaluation::EvaluationError),
    /// A cached policy does not decode.
    #[error("a cached policy does not decode: {0}")]
    PolicyDecode(#[from] cursus_common::agent::codec::PolicyCodecError),
    /// A node of the tree is missing from its cache.
    #[error("node {0} is not in the tree's cache")]
    NodeNotCached(Curriculum),
    /// The distributed benchmark failed.
    #[error(transparent)]
    Grpc(#[from] grpc::GrpcBenchError),
    /// The default search could not be timed as processes.
    #[error(transparent)]
    DefaultSearch(#[from] default_search::DefaultSearchError),
    /// The study section failed.
    #[error(transparent)]
    Study(#[from] study::StudyBenchError),
    /// The bench directory (of the recorded study) was not found.
    #[error(transparent)]
    BenchDir(#[from] python_peer::PythonPeerError),
    /// The tree section was given no worker counts.
    #[error("the tree section needs at least one worker count")]
    NoWorkerCounts,
}

/// Runs the selected sections in order and returns their figures; `on_section` is told as each
/// section starts (for a progress line). Boxed, so that the bench is compiled here
/// ([`LocalEntryFuture`]).
pub fn run_bench<'a>(
    options: &'a BenchOptions,
    on_section: &'a mut (dyn FnMut(BenchSection) + Send),
) -> LocalEntryFuture<'a, Result<BenchReport, BenchError>> {
    Box::pin(bench(options, on_section))
}

async fn bench(
    options: &BenchOptions,
    on_section: &mut (dyn FnMut(BenchSection) + Send),
) -> Result<BenchReport, BenchError> {
    let duration = options.duration();
    let mut report = BenchReport {
        machine: MachineInfo::current(),
        seconds_per_measurement: duration.as_secs_f64(),
        learning: None,
        python_peer: None,
        search_overhead: None,
        tree: None,
        cache_size: None,
        grpc: None,
        cluster: None,
        study: None,
    };
    if options.runs(BenchSection::Learning) {
        on_section(BenchSection::Learning);
        report.learning = Some(learning::measure_learning(duration));
    }
    if options.runs(BenchSection::Python) {
        on_section(BenchSection::Python);
        let rust_rate = key_corridor_rate(&report, duration);
        let peer = PythonPeerOptions {
            bench_dir: options.bench_dir.clone(),
            venv_dir: options.venv_dir.clone(),
            duration,
        };
        report.python_peer = Some(python_peer::python_peer_section(&peer, rust_rate));
    }
    if options.runs(BenchSection::Search) {
        on_section(BenchSection::Search);
        report.search_overhead = Some(
            search_overhead::measure_search_overhead(&Generator::all(), duration.mul_f64(0.4))
                .await?,
        );
    }
    let full_tree = if options.runs(BenchSection::Tree) {
        on_section(BenchSection::Tree);
        let section = tree::measure_tree(&options.tree_workers).await?;
        report.tree = Some(section.report);
        Some((section.full_cache, section.nodes))
    } else if options.runs(BenchSection::Cache) {
        on_section(BenchSection::Cache);
        let (task_set, settings) = tree::block_dude_setup();
        let directory = tempfile::tempdir().map_err(BenchError::TempDir)?;
        let (nodes, _) = tree::walk_tree(
            &task_set,
            &settings,
            TreeMethod::ByDepth,
            2,
            directory.path(),
        )
        .await?;
        Some((directory, nodes))
    } else {
        None
    };
    if let (true, Some((directory, nodes))) = (options.runs(BenchSection::Cache), full_tree) {
        let (task_set, settings) = tree::block_dude_setup();
        report.cache_size = Some(cache_size::measure_cache_size(
            directory.path(),
            &task_set,
            &settings,
            tree::RUN_SEED,
            &nodes,
        )?);
    }
    if options.runs(BenchSection::Grpc) {
        on_section(BenchSection::Grpc);
        // 1100 nodes: long enough to time, short enough to repeat.
        let (synthetic_sources, synthetic_max_length) = (7, 4);
        let overhead = grpc::synthetic_overhead(synthetic_sources, synthetic_max_length).await?;
        let (block_dude_processes, default_search) = match &options.cursus_binary {
            Some(binary) => (
                Some(grpc::block_dude_tree_on_worker_processes(binary).await?),
                Some(default_search::time_default_search(binary)?),
            ),
            None => (None, None),
        };
        report.grpc = Some(GrpcBenchReport {
            synthetic_sources,
            synthetic_max_length,
            overhead,
            block_dude_processes,
            default_search,
        });
    }
    if options.runs(BenchSection::Cluster) {
        on_section(BenchSection::Cluster);
        let rates = match &report.learning {
            Some(learning) => (
                learning.block_dude.throughput.steps_per_cpu_second,
                learning.key_corridor.throughput.steps_per_cpu_second,
            ),
            None => (
                learning::measure_block_dude(RATE_MEASUREMENT)
                    .throughput
                    .steps_per_cpu_second,
                learning::measure_key_corridor(RATE_MEASUREMENT)
                    .throughput
                    .steps_per_cpu_second,
            ),
        };
        report.cluster = Some(cluster::simulate_clusters(rates, &options.recorded_dir).await?);
    }
    if options.runs(BenchSection::Study) {
        on_section(BenchSection::Study);
        let rate = key_corridor_rate(&report, RATE_MEASUREMENT);
        let recorded = match &options.recorded_study {
            Some(path) => path.clone(),
            None => python_peer::locate_bench_dir(options.bench_dir.as_deref())?
                .join(study::RECORDED_STUDY_FILE),
        };
        report.study =
            Some(study::study_section(options.cursus_binary.as_deref(), &recorded, rate).await?);
    }
    Ok(report)
}

/// KeyCorridor's learning steps per CPU second: section 1's figure, or a measurement of
/// `duration` when section 1 did not run.
fn key_corridor_rate(report: &BenchReport, duration: Duration) -> f64 {
    match &report.learning {
        Some(learning) => learning.key_corridor.throughput.steps_per_cpu_second,
        None => {
            learning::measure_key_corridor(duration)
                .throughput
                .steps_per_cpu_second
        }
    }
}

/// How long sections 7 and 8 measure a learner's rate when section 1 did not run.
const RATE_MEASUREMENT: Duration = Duration::from_secs(1);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn section_names_round_trip() {
        for section in BenchSection::ALL {
            assert_eq!(section.name().parse::<BenchSection>(), Ok(section));
        }
        assert_eq!(
            "speed".parse::<BenchSection>(),
            Err(UnknownSection("speed".to_string()))
        );
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn one_section_runs_alone_on_a_tiny_duration() {
        let options = BenchOptions {
            seconds: 0.02,
            only: Some(BenchSection::Learning),
            ..BenchOptions::default()
        };
        let mut started = Vec::new();
        let report = run_bench(&options, &mut |section| started.push(section))
            .await
            .unwrap();
        assert_eq!(started, vec![BenchSection::Learning]);
        let learning = report.learning.as_ref().expect("the learning section ran");
        assert!(learning.key_corridor.throughput.steps > 0);
        assert!(learning.block_dude.throughput.steps > 0);
        assert!(report.python_peer.is_none());
        assert!(report.search_overhead.is_none());
        assert!(report.tree.is_none() && report.cache_size.is_none());
        assert!(report.cluster.is_none() && report.study.is_none());
        assert!(report.machine.cores >= 1);
        let json = serde_json::to_value(&report).unwrap();
        assert!(json["learning"]["block_dude"]["throughput"]["steps_per_cpu_second"].is_number());
        assert!(
            json["learning"]["key_corridor"]["environment_alone"]["steps_per_cpu_second"]
                .is_number()
        );
        assert!(json["tree"].is_null());
    }
}
