//! `cursus run`: one search on local worker threads, against a policy store (the sled cache; the
//! in-memory twin in tests), ending in a results file with the evaluations as CSV and the anytime
//! trace as SVG beside it. With `--verify-top N` the search runs with the budget less the
//! verification's reserve, and the verification follows it before the files are written
//! ([`crate::verification`], design.md §5.2). A search that fails (not one interrupted by SIGTERM,
//! which the same command resumes) still writes them, the results file marked failed with the
//! error and every node committed before it ([`RunError::Failed`]); so does a run whose
//! verification fails after a finished search (the whole search, no verification block).

use std::path::{Path, PathBuf};
use std::time::Instant;

use cursus_common::entry_future::EntryFuture;
use cursus_common::task_set::hex;
use sha2::{Digest, Sha256};
use tracing::{info, warn};

use crate::any_evaluator::AnyEvaluator;
use crate::driver::{
    run_search, CommittedNode, DriverError, Progress, SearchContext, SearchOutcome,
    SpeculationPolicy, SpeculationReport,
};
use crate::evaluator::Evaluator;
use crate::evaluator::EvaluatorError;
use crate::interruptible::Interruptible;
use crate::local_evaluator::LocalEvaluator;
use crate::results::{marked_failed, outcome_before_failure, results_file, with_verification};
use crate::run_config::RunConfig;
use crate::verification::{verify, RoundReport, Verification, VerificationError};
use cursus_cache::{CacheError, Namespace, PolicyCache, PolicyStore};
use cursus_results::{check_writable, write_run_files, ResultsFile, RunFiles, WriteError};
use cursus_search::SearchSpec;

/// What a run reports as it goes, for progress displays: each committed node of the search,
/// then each verification round (design.md §5.2).
#[derive(Debug)]
pub enum RunEvent<'a> {
    /// A node committed by the search.
    Committed(Progress<'a>),
    /// A verification round ended.
    VerificationRound(RoundReport),
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The reproducible run id.
    pub run_id: String,
    /// The search spec.
    pub spec: SearchSpec,
    /// The search's end.
    pub outcome: SearchOutcome,
    /// The verification, if `--verify-top` asked for one.
    pub verification: Option<Verification>,
    /// What speculation did and cost.
    pub speculation: SpeculationReport,
    /// Seconds from the start of the search until its result was known.
    pub result_seconds: f64,
    /// Where the results file was written.
    pub results_path: PathBuf,
    /// Where the evaluations were written as CSV.
    pub csv_path: PathBuf,
    /// Where the anytime trace figure was written.
    pub figure_path: PathBuf,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The policy cache could not be opened.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// The results file, its CSV or SVG companion, could not be written (or the figure drawn).
    #[error(transparent)]
    Results(#[from] WriteError),
    /// The search or the verification after it failed on its own (not interrupted); its files
    /// were written, the results file marked failed with the error and the nodes committed before
    /// it.
    #[error(transparent)]
    Failed(Box<FailedRun>),
    /// The search or the verification after it ended without a results file: it was interrupted
    /// ([`RunError::is_interrupted`]; the same command resumes the run), or it failed and its
    /// results file could not be written either (when it could, the error is
    /// [`RunError::Failed`]).
    #[error(transparent)]
    Unwritten(#[from] RunFailure),
}

impl RunError {
    /// True if the run was interrupted (SIGTERM or Ctrl-C: the evaluator shut down) rather than
    /// failed: its committed results are in the cache, and the same command resumes it.
    pub fn is_interrupted(&self) -> bool {
        matches!(
            self,
            RunError::Unwritten(
                RunFailure::Search(DriverError::Evaluator(EvaluatorError::Shutdown))
                    | RunFailure::Verification(VerificationError::Evaluator(
                        EvaluatorError::Shutdown
                    ))
            )
        )
    }
}

/// What ended a search or the verification after it: a failure of its own ([`RunError::Failed`],
/// or [`RunError::Unwritten`] when its results file could not be written either), or an
/// interruption ([`RunError::Unwritten`]).
#[derive(Debug, thiserror::Error)]
pub enum RunFailure {
    /// The search failed.
    #[error(transparent)]
    Search(#[from] DriverError),
    /// The verification after a finished search failed (design.md §5.2); the search's results
    /// are in the cache, so the same command redoes only the verification.
    #[error(transparent)]
    Verification(#[from] VerificationError),
}

/// A search that failed, and the files it left.
#[derive(Debug, thiserror::Error)]
#[error("{error}")]
pub struct FailedRun {
    /// Why the run failed: in the search, or in the verification after it.
    pub error: RunFailure,
    /// How many nodes were committed before (they are in the results file).
    pub evaluations: usize,
    /// Where the files were written.
    pub files: RunFiles,
}

/// The search spec of a configuration (its budget the whole δ; the search itself runs with
/// [`VerificationSettings::search_budget`](crate::verification::VerificationSettings::search_budget)).
pub fn search_spec(config: &RunConfig) -> SearchSpec {
    SearchSpec {
        generator: config.generator,
        max_length: config.max_length,
        budget: config.budget,
        unit: config.unit,
        run_seed: config.seed,
    }
}

/// A run id that is the same for the same settings: hash of the namespace and the search spec,
/// and of the verification settings when verification is on (so that the id of a run without it
/// is what it was before verification existed).
pub fn run_id(config: &RunConfig) -> String {
    let namespace = Namespace::of(&config.task_set, &config.settings, config.seed);
    let spec = serde_json::to_string(&search_spec(config)).expect("plain data");
    let mut hashed = format!("{namespace}/{spec}");
    if config.verification.is_on() {
        let verification = serde_json::to_string(&config.verification).expect("plain data");
        hashed.push_str(&format!("/verification/{verification}"));
    }
    let digest = Sha256::digest(hashed.as_bytes());
    hex(&digest[..6])
}

/// [`run`] as `cursus run` calls it: the sled cache at `config.cache_dir` (waiting up to
/// `cache_wait` for another process that holds it) and local threads. Boxed, so that the search
/// is compiled here ([`EntryFuture`]).
pub fn run_local<'a>(
    config: &'a RunConfig,
    cache_wait: std::time::Duration,
    evaluator: &'a Interruptible<LocalEvaluator>,
    speculation: SpeculationPolicy,
    on_event: Box<OnEvent<'a>>,
) -> EntryFuture<'a, Result<RunReport, RunError>> {
    let open_cache = Box::new(move || PolicyCache::open_waiting(&config.cache_dir, cache_wait));
    Box::pin(run_sled(
        config,
        open_cache,
        evaluator,
        speculation,
        on_event,
    ))
}

/// What [`run_local`] calls on each committed node and each verification round.
pub type OnEvent<'a> = dyn FnMut(RunEvent<'_>) + Send + 'a;

/// How [`run_sled`] opens the sled cache.
pub(crate) type OpenSled<'a> = dyn FnOnce() -> Result<PolicyCache, CacheError> + Send + 'a;

/// [`run`] on the sled cache, for `cursus run` and the coordinator: one instance of the search
/// for both ([`AnyEvaluator`]), compiled here.
pub(crate) async fn run_sled<E: Evaluator>(
    config: &RunConfig,
    open_cache: Box<OpenSled<'_>>,
    evaluator: &E,
    speculation: SpeculationPolicy,
    on_event: Box<OnEvent<'_>>,
) -> Result<RunReport, RunError> {
    let evaluator = AnyEvaluator::new(evaluator);
    run(config, open_cache, &evaluator, speculation, on_event).await
}

/// Runs the configured search with any policy store and any evaluator (local threads,
/// [`LocalEvaluator::for_run`](crate::local_evaluator::LocalEvaluator::for_run); gRPC workers):
/// checks that the results file can be written, opens the store with `open_cache` once the run
/// has started (`cursus run` and the coordinator open the sled cache at `config.cache_dir`,
/// which may wait there for another process that holds it:
/// [`PolicyCache::open_waiting`](cursus_cache::PolicyCache::open_waiting)), searches (speculating
/// as `speculation` allows: the results are the same, only time and the overhead differ),
/// verifies when asked (design.md §5.2), flushes, writes the results file and, beside it, the
/// evaluations as CSV and the anytime trace as SVG. `on_event` sees each committed node and each
/// verification round.
pub async fn run<S: PolicyStore, E: Evaluator>(
    config: &RunConfig,
    open_cache: impl FnOnce() -> Result<S, CacheError>,
    evaluator: &E,
    speculation: SpeculationPolicy,
    mut on_event: impl FnMut(RunEvent<'_>),
) -> Result<RunReport, RunError> {
    let started = Instant::now();
    let run_id = run_id(config);
    let spec = search_spec(config);
    let results_path = config
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!(".cursus/results/{run_id}.json")));
    check_writable(&results_path).map_err(|source| WriteError::Io {
        path: results_path.clone(),
        source,
    })?;
    info!(
        run = %run_id,
        domain = config.task_set.kind.name(),
        tasks = %config.task_set.origin,
        generator = %config.generator,
        budget = config.budget,
        unit = config.unit.name(),
        max_length = config.max_length,
        seed = config.seed,
        parallelism = evaluator.parallelism(),
        speculation = %speculation.speculation,
        speculation_cap = speculation.cap,
        cache = %config.cache_dir.display(),
        settings = %serde_json::to_string(&config.settings).expect("plain data"),
        "run started"
    );
    let cache = open_cache()?;
    let task_set = &config.task_set;
    let context = SearchContext {
        task_set,
        settings: &config.settings,
        cache: &cache,
        evaluator,
        run_id: &run_id,
    };
    // What a failed search's results file holds (a copy of each committed node).
    let mut committed: Vec<CommittedNode> = Vec::new();
    // design.md §5.2.1: the search leaves the verification's reserve.
    let search_only = SearchSpec {
        budget: config.verification.search_budget(config.budget),
        ..spec
    };
    let searched = run_search(&context, &search_only, speculation, |progress| {
        committed.push(progress.node.clone());
        on_event(RunEvent::Committed(progress));
    })
    .await;
    let title = format!(
        "{}: {} (run {run_id})",
        task_set.kind.name(),
        config.generator
    );
    let searched = match searched {
        Ok(searched) => searched,
        // Interrupted: the same command resumes the run, which is not over.
        Err(error @ DriverError::Evaluator(EvaluatorError::Shutdown)) => {
            return Err(RunFailure::Search(error).into())
        }
        Err(error) => {
            let outcome = outcome_before_failure(committed);
            let file = marked_failed(
                results_file(
                    &run_id,
                    task_set,
                    &spec,
                    &config.settings,
                    &outcome,
                    // What speculation cost is not known for a failed run: no block.
                    &SpeculationReport::default(),
                ),
                &error,
            );
            let files = (results_path.as_path(), title.as_str(), config.unit.name());
            return Err(failed(files, &file, &run_id, &outcome, error.into()));
        }
    };
    let outcome = searched.outcome;
    let verification = if config.verification.is_on() {
        let on_round = |round| on_event(RunEvent::VerificationRound(round));
        match verify(&context, config.verification, &spec, &outcome, on_round).await {
            Ok(verification) => Some(verification),
            // Interrupted: as in the search, the same command resumes the run.
            Err(error @ VerificationError::Evaluator(EvaluatorError::Shutdown)) => {
                return Err(RunFailure::Verification(error).into())
            }
            // The search is complete: its file holds all of it, marked failed, no verification.
            Err(error) => {
                let file = marked_failed(
                    results_file(
                        &run_id,
                        task_set,
                        &spec,
                        &config.settings,
                        &outcome,
                        &searched.speculation,
                    ),
                    &error,
                );
                let files = (results_path.as_path(), title.as_str(), config.unit.name());
                return Err(failed(files, &file, &run_id, &outcome, error.into()));
            }
        }
    } else {
        None
    };
    let mut file = results_file(
        &run_id,
        task_set,
        &spec,
        &config.settings,
        &outcome,
        &searched.speculation,
    );
    if let Some(verification) = &verification {
        file = with_verification(file, task_set, verification);
    }
    let files = write_run_files(&results_path, &file, &title, config.unit.name())?;
    let verified = verification.as_ref().and_then(Verification::answer);
    let verified_interval = verified.and_then(|answer| answer.estimate?.interval);
    let best = outcome.trace.best_within(u64::MAX);
    let best_curriculum = best.map(|point| task_set.label(&point.best_node));
    info!(
        run = %run_id,
        evaluations = outcome.committed.len(),
        spent = file.spent,
        budget = config.budget,
        unit = config.unit.name(),
        trained = outcome.trained,
        cache_hits = outcome.cache_hits,
        trained_past_budget = searched.speculation.overhead,
        best_curriculum = best_curriculum.as_deref(),
        best_score = best.map(|point| point.best_score),
        verification_spent = verification.as_ref().map(|verification| verification.spent),
        verified_curriculum = verified.map(|answer| task_set.label(&answer.candidate.node)),
        verified_mean = verified.and_then(|answer| answer.estimate.map(|estimate| estimate.mean)),
        verified_low = verified_interval.map(|(low, _)| low),
        verified_high = verified_interval.map(|(_, high)| high),
        distinguishable_from_runner_up = verification.as_ref().and_then(|verification| verification.versus_runner_up.map(|comparison| comparison.distinguishable)),
        distinguishable_from_empty = verification.as_ref().and_then(|verification| verification.versus_empty.map(|comparison| comparison.distinguishable)),
        seconds = started.elapsed().as_secs_f64(),
        results = %files.results.display(),
        csv = %files.csv.display(),
        figure = %files.figure.display(),
        "run finished"
    );
    Ok(RunReport {
        run_id,
        spec,
        outcome,
        verification,
        speculation: searched.speculation,
        result_seconds: searched.result_seconds,
        results_path: files.results,
        csv_path: files.csv,
        figure_path: files.figure,
    })
}

/// Writes the files of a run that failed with `error` after committing `outcome`'s nodes (`file`
/// is marked failed) and returns the run's error: [`RunError::Failed`], or, if the files cannot
/// be written, the error itself (the write failure logged).
fn failed(
    (path, title, unit): (&Path, &str, &str),
    file: &ResultsFile<'_>,
    run_id: &str,
    outcome: &SearchOutcome,
    error: RunFailure,
) -> RunError {
    match write_run_files(path, file, title, unit) {
        Ok(files) => {
            info!(run = %run_id, evaluations = outcome.committed.len(), results = %files.results.display(), error = %one_line(&error.to_string()), "run failed: its results file is marked failed");
            RunError::Failed(Box::new(FailedRun {
                error,
                evaluations: outcome.committed.len(),
                files,
            }))
        }
        Err(write) => {
            warn!(run = %run_id, error = %write, "the results file of the failed run could not be written");
            RunError::Unwritten(error)
        }
    }
}

/// `text` on one log line: its line breaks, carriage returns and tabs escaped (`\n`, `\r`, `\t`).
/// A run's error keeps a worker's traceback on lines of its own for the final message
/// (`NodeFailure`, which has escaped every other control character), but
/// a log line must not break.
fn one_line(text: &str) -> String {
    text.replace('\n', "\\n")
        .replace('\r', "\\r")
        .replace('\t', "\\t")
}
