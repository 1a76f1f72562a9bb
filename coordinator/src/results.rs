//! Builds a run's results file ([`cursus_results::ResultsFile`]) from the search's outcome; the
//! file's shape and its writers (JSON, CSV, SVG) are the `cursus-results` crate.

use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;

use cursus_results::{
    BestRecord, ComparisonRecord, EvaluationRecord, ExternalDomainRecord, ResultsFile,
    RunSettingsRecord, RunStatus, SpeculationRecord, VerificationRecord, VerifiedCandidateRecord,
};

use crate::driver::{CommittedNode, SearchOutcome, Speculation, SpeculationReport};
use crate::verification::{Comparison, Verification};
use cursus_search::AnytimeTrace;
use cursus_search::SearchSpec;

/// The speculation block for `report`, `None` with speculation off.
pub fn speculation_record(report: &SpeculationReport) -> Option<SpeculationRecord> {
    (report.policy.speculation != Speculation::Off).then(|| SpeculationRecord {
        setting: report.policy.speculation.to_string(),
        cap: report.policy.cap,
        overhead: report.overhead,
        overhead_nodes: report.overhead_nodes,
        speculative_starts: report.speculative_starts,
        speculative_committed: report.speculative_committed,
    })
}

/// Builds the results file contents.
pub fn results_file<'a>(
    run_id: &'a str,
    task_set: &'a TaskSet,
    spec: &'a SearchSpec,
    settings: &'a EvaluationSettings,
    outcome: &SearchOutcome,
    speculation: &SpeculationReport,
) -> ResultsFile<'a> {
    let points = outcome.trace.points();
    let evaluations = outcome
        .committed
        .iter()
        .zip(points)
        .enumerate()
        .map(|(index, (node, point))| EvaluationRecord {
            index,
            curriculum: task_set.names_of(&node.node),
            result: node.result,
            cost: node.cost,
            cumulative_cost: node.cumulative_cost,
            best_score_so_far: point.best_score,
            from_cache: node.from_cache,
        })
        .collect();
    let best = outcome.trace.best_within(u64::MAX).map(|point| BestRecord {
        curriculum: task_set.names_of(&point.best_node),
        score: point.best_score,
        found_at_evaluation: outcome.trace.evaluations_until_best(u64::MAX).unwrap_or(0),
    });
    ResultsFile {
        cursus_version: env!("CARGO_PKG_VERSION"),
        run_id,
        status: None,
        error: None,
        settings: RunSettingsRecord {
            domain: task_set.kind.name(),
            external_domain: task_set
                .tasks
                .served_domain()
                .map(|served| ExternalDomainRecord {
                    name: served.name,
                    version: served.version,
                }),
            task_set: &task_set.origin,
            task_set_digest: &task_set.digest,
            sources: &task_set.source_names,
            target: &task_set.target_name,
            search: spec,
            evaluation: settings,
        },
        best,
        spent: outcome.spent(),
        budget_exhausted: outcome.budget_exhausted,
        trained: outcome.trained,
        cache_hits: outcome.cache_hits,
        speculation: speculation_record(speculation),
        verification: None,
        evaluations,
    }
}

/// `file` with the verification's block, and its cost added to `spent` (design.md §5.2.6; `best`
/// stays the search's).
pub fn with_verification<'a>(
    file: ResultsFile<'a>,
    task_set: &TaskSet,
    verification: &Verification,
) -> ResultsFile<'a> {
    let names = |index: usize| task_set.names_of(&verification.candidates[index].candidate.node);
    let interval = |interval: Option<(f64, f64)>| interval.map(|(low, high)| [low, high]);
    let comparison = |comparison: &Comparison| ComparisonRecord {
        curriculum: names(comparison.other),
        mean_difference: comparison.difference.mean,
        interval: interval(comparison.difference.interval),
        distinguishable: comparison.distinguishable,
    };
    let record = VerificationRecord {
        top: verification.settings.top,
        share: verification.settings.share,
        rounds: verification.settings.rounds,
        horizon: (!verification.settings.horizon.is_search())
            .then(|| verification.settings.horizon.name()),
        reserved: verification.reserved,
        candidates: verification
            .candidates
            .iter()
            .map(|verified| VerifiedCandidateRecord {
                curriculum: task_set.names_of(&verified.candidate.node),
                search_score: verified.candidate.search_score,
                search_rank: verified.candidate.search_rank,
                round_scores: verified.round_scores.clone(),
                verified_mean: verified.estimate.map(|estimate| estimate.mean),
                interval: interval(verified.estimate.and_then(|estimate| estimate.interval)),
                steps: verified.steps,
                episodes: verified.episodes,
                cost: verified.cost,
            })
            .collect(),
        rounds_kept: verification.rounds_kept,
        spent: verification.spent,
        answer: verification.answer.map(names),
        versus_runner_up: verification.versus_runner_up.as_ref().map(comparison),
        versus_empty: verification.versus_empty.as_ref().map(comparison),
    };
    ResultsFile {
        spent: file.spent.saturating_add(verification.spent),
        verification: Some(record),
        ..file
    }
}

/// The outcome of a search that failed after committing `committed` (in commit order): the
/// anytime trace rebuilt from them, the budget not exhausted, and `trained` and `cache_hits`
/// counting the committed nodes only (the evaluations in flight at the failure are not known).
pub fn outcome_before_failure(committed: Vec<CommittedNode>) -> SearchOutcome {
    let mut trace = AnytimeTrace::new();
    for node in &committed {
        trace.record(node.node.clone(), node.result.score, node.cost);
    }
    let cache_hits = committed.iter().filter(|node| node.from_cache).count();
    SearchOutcome {
        trained: committed.len() - cache_hits,
        cache_hits,
        committed,
        trace,
        budget_exhausted: false,
    }
}

/// `file` marked failed with `error`.
pub fn marked_failed<'a>(file: ResultsFile<'a>, error: &dyn std::fmt::Display) -> ResultsFile<'a> {
    ResultsFile {
        status: Some(RunStatus::Failed),
        error: Some(error.to_string()),
        ..file
    }
}
