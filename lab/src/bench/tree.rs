//! Section 4: the full Block Dude tree (shipped 9 sources / `pit`, L = 3: 586 nodes) with 1 and 2
//! local workers, a fresh sled cache each time, two ways:
//!
//! - **LazyDFS**: the driver's `run_search` with SourceTaskUtilityLazyDFS and no budget. A
//!   traversal hands out one batch per expansion (≤ 9 nodes here, and the root alone), so
//!   workers idle at the end of each batch;
//! - **LazyDFS, speculating**: the same search with `--speculation auto`: idle workers evaluate
//!   the nodes the search will likely ask for next, so no batch barrier idles them (same nodes,
//!   same order of commits);
//! - **by depth**: [`evaluate_tree_by_depth`], all nodes of a depth in one batch (1, 9, 72, 504) —
//!   what the experiments use to fill the cache before replaying every generator against it.
//!
//! Speed-up is the 1-worker wall time over the n-worker wall time of the same method; parallel
//! efficiency is the speed-up over n.

use std::path::Path;
use std::time::Instant;

use cursus_common::curriculum::Curriculum;
use cursus_common::registry::DomainKind;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use serde::Serialize;

use super::BenchError;
use crate::local_search::LocalSearch;
use crate::tree_evaluation::evaluate_tree_by_depth;
use cursus_cache::{PolicyCache, PolicyStore};
use cursus_common::node_result::BudgetUnit;
use cursus_coordinator::driver::{run_search, Speculation, SpeculationPolicy};
use cursus_search::SearchSpec;

/// L of the tree.
pub const MAX_LENGTH: usize = 3;
/// The run seed of every tree run.
pub const RUN_SEED: u64 = 1;
/// The traversal-driven method's generator.
pub const LAZY_DFS_GENERATOR: &str = "SourceTaskUtilityLazyDFS";

/// How the tree is walked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TreeMethod {
    /// `run_search` with SourceTaskUtilityLazyDFS, unlimited.
    LazyDfs,
    /// The same with `--speculation auto`.
    LazyDfsSpeculating,
    /// `evaluate_tree_by_depth`: one batch per depth.
    ByDepth,
}

impl TreeMethod {
    /// The name printed in the report.
    pub fn label(self) -> &'static str {
        match self {
            TreeMethod::LazyDfs => "SourceTaskUtilityLazyDFS, unlimited",
            TreeMethod::LazyDfsSpeculating => "the same, --speculation auto",
            TreeMethod::ByDepth => "depth by depth (one batch per depth)",
        }
    }
}

/// One timed walk of the tree.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TreeRun {
    /// How.
    pub method: TreeMethod,
    /// Local evaluation threads.
    pub workers: usize,
    /// Nodes evaluated (all trained: the cache starts empty).
    pub nodes: usize,
    /// Wall seconds.
    pub seconds: f64,
    /// 1-worker seconds / these seconds (same method).
    pub speedup: f64,
    /// Speed-up / workers.
    pub parallel_efficiency: f64,
}

/// Section 4's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreeReport {
    /// Every run, LazyDFS first, each method in increasing worker count.
    pub runs: Vec<TreeRun>,
}

/// The runs, and the cache of the 1-worker depth-by-depth run (the whole tree) for section 5.
pub struct TreeSection {
    /// The figures.
    pub report: TreeReport,
    /// A cache holding every node of the tree.
    pub full_cache: tempfile::TempDir,
    /// Every node of the tree.
    pub nodes: Vec<Curriculum>,
}

/// The shipped Block Dude set and its default settings.
pub fn block_dude_setup() -> (TaskSet, EvaluationSettings) {
    (
        TaskSet::shipped(DomainKind::BlockDude),
        EvaluationSettings::default_for(DomainKind::BlockDude),
    )
}

/// Times both methods with each worker count in `worker_counts` (the first is the speed-up base).
pub async fn measure_tree(worker_counts: &[usize]) -> Result<TreeSection, BenchError> {
    let (task_set, settings) = block_dude_setup();
    let mut runs = Vec::new();
    let mut full_cache = None;
    for method in [
        TreeMethod::LazyDfs,
        TreeMethod::LazyDfsSpeculating,
        TreeMethod::ByDepth,
    ] {
        let mut base_seconds = None;
        for &workers in worker_counts {
            let directory = tempfile::tempdir().map_err(BenchError::TempDir)?;
            let (nodes, seconds) =
                walk_tree(&task_set, &settings, method, workers, directory.path()).await?;
            let speedup = *base_seconds.get_or_insert(seconds) / seconds;
            runs.push(TreeRun {
                method,
                workers,
                nodes: nodes.len(),
                seconds,
                speedup,
                parallel_efficiency: speedup / workers as f64,
            });
            if method == TreeMethod::ByDepth && full_cache.is_none() {
                full_cache = Some((directory, nodes));
            }
        }
    }
    let (full_cache, nodes) = full_cache.ok_or(BenchError::NoWorkerCounts)?;
    Ok(TreeSection {
        report: TreeReport { runs },
        full_cache,
        nodes,
    })
}

/// One walk of the tree with a new cache in `cache_dir`; returns the nodes evaluated and the wall
/// seconds (cache opening excluded, final flush included).
pub async fn walk_tree(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    method: TreeMethod,
    workers: usize,
    cache_dir: &Path,
) -> Result<(Vec<Curriculum>, f64), BenchError> {
    let cache = PolicyCache::open(cache_dir)?;
    let local = LocalSearch::new(task_set, settings, workers);
    let context = local.context(&cache, "bench-tree");
    let started = Instant::now();
    let nodes = match method {
        TreeMethod::LazyDfs | TreeMethod::LazyDfsSpeculating => {
            let spec = SearchSpec {
                generator: LAZY_DFS_GENERATOR.parse().expect("a valid generator name"),
                max_length: MAX_LENGTH,
                budget: None,
                unit: BudgetUnit::Steps,
                run_seed: RUN_SEED,
            };
            let speculation = match method {
                TreeMethod::LazyDfsSpeculating => Speculation::Auto,
                _ => Speculation::Off,
            };
            let policy = SpeculationPolicy {
                speculation,
                cap: None,
            };
            let report = run_search(&context, &spec, policy, |_| {}).await?;
            report
                .outcome
                .committed
                .into_iter()
                .map(|node| node.node)
                .collect()
        }
        TreeMethod::ByDepth => evaluate_tree_by_depth(&context, MAX_LENGTH, RUN_SEED)
            .await?
            .nodes
            .into_iter()
            .map(|(node, _)| node)
            .collect(),
    };
    cache.flush().await?;
    Ok((nodes, started.elapsed().as_secs_f64()))
}
