//! `cursus run`: one search on local worker threads, with the sled cache, ending in a results file.

use std::path::PathBuf;
use std::sync::Arc;

use cursus_common::task_set::hex;
use sha2::{Digest, Sha256};
use tracing::info;

use crate::cache::{CacheError, Namespace, PolicyCache};
use crate::driver::{run_search, DriverError, Progress, SearchContext, SearchOutcome, SearchSpec};
use crate::evaluator::Evaluator;
use crate::local_evaluator::LocalEvaluator;
use crate::results::{check_writable, results_file, write_results};
use crate::run_config::RunConfig;

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The reproducible run id.
    pub run_id: String,
    /// The search spec.
    pub spec: SearchSpec,
    /// The search's end.
    pub outcome: SearchOutcome,
    /// Where the results file was written.
    pub results_path: PathBuf,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The cache failed.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// The search failed.
    #[error(transparent)]
    Driver(#[from] DriverError),
    /// The results file could not be written.
    #[error("cannot write the results file {path}: {source}")]
    Results {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The search spec of a configuration.
pub fn search_spec(config: &RunConfig) -> SearchSpec {
    SearchSpec {
        generator: config.generator,
        max_length: config.max_length,
        budget: config.budget,
        unit: config.unit,
        run_seed: config.seed,
    }
}

/// A run id that is the same for the same settings: hash of the namespace and the search spec.
pub fn run_id(config: &RunConfig) -> String {
    let namespace = Namespace::of(&config.task_set, &config.settings, config.seed);
    let spec = serde_json::to_string(&search_spec(config)).expect("plain data");
    let digest = Sha256::digest(format!("{namespace}/{spec}").as_bytes());
    hex(&digest[..6])
}

/// Runs the configured search on local threads; `on_commit` sees each committed node.
pub async fn run_local(
    config: &RunConfig,
    on_commit: impl FnMut(Progress<'_>),
) -> Result<RunReport, RunError> {
    let task_set = Arc::new(config.task_set.clone());
    let evaluator = LocalEvaluator::new(task_set, config.settings, config.workers);
    run_with_evaluator(config, &evaluator, on_commit).await
}

/// Runs the configured search with any evaluator (local threads, gRPC workers): checks that the
/// results file can be written, opens the cache, searches, flushes, writes the results file.
pub async fn run_with_evaluator<E: Evaluator>(
    config: &RunConfig,
    evaluator: &E,
    on_commit: impl FnMut(Progress<'_>),
) -> Result<RunReport, RunError> {
    let run_id = run_id(config);
    let spec = search_spec(config);
    let results_path = config
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!(".cursus/results/{run_id}.json")));
    check_writable(&results_path).map_err(|source| RunError::Results {
        path: results_path.clone(),
        source,
    })?;
    info!(
        run = %run_id,
        domain = config.task_set.kind.name(),
        tasks = %config.task_set.origin,
        generator = %config.generator,
        budget = ?config.budget,
        unit = config.unit.name(),
        max_length = config.max_length,
        seed = config.seed,
        parallelism = evaluator.parallelism(),
        cache = %config.cache_dir.display(),
        settings = %serde_json::to_string(&config.settings).expect("plain data"),
        "run started"
    );
    let cache = PolicyCache::open(&config.cache_dir)?;
    let task_set = &config.task_set;
    let context = SearchContext {
        task_set,
        settings: &config.settings,
        cache: &cache,
        evaluator,
        run_id: &run_id,
    };
    let outcome = run_search(&context, &spec, on_commit).await?;
    let file = results_file(&run_id, task_set, &spec, &config.settings, &outcome);
    write_results(&results_path, &file).map_err(|source| RunError::Results {
        path: results_path.clone(),
        source,
    })?;
    info!(run = %run_id, evaluations = outcome.committed.len(), spent = outcome.spent(), trained = outcome.trained, cache_hits = outcome.cache_hits, results = %results_path.display(), "run finished");
    Ok(RunReport {
        run_id,
        spec,
        outcome,
        results_path,
    })
}
