//! `cursus run`: flags, progress display (a bar on a terminal, a periodic `status` log line
//! otherwise) and the final summary around `cursus_coordinator::run`. The summary goes to stdout:
//! four text lines (five with speculation: its overhead; three more with verification: the
//! verified answer and whether it is distinguishable from the runner-up and from the empty
//! curriculum), or one JSON object with `--log-format json` (logs always go to stderr).
//! With `--metrics-listen ADDR` the run's standing is also served for Prometheus while it runs
//! (`cursus_coordinator::metrics`). SIGINT or SIGTERM ends the search as a shutdown (the committed nodes flushed to the cache):
//! one line says so and how many nodes a rerun resumes from, exit code 130.

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use clap::Args;
use cursus_coordinator::driver::speculation::{parse_cap, Speculation, SpeculationPolicy};
use cursus_coordinator::driver::SearchOutcome;
use cursus_coordinator::interruptible::Interruptible;
use cursus_coordinator::local_evaluator::LocalEvaluator;
use cursus_coordinator::metrics::endpoint::MetricsListener;
use cursus_coordinator::metrics::exposition::{RunLabels, RunMetrics};
use cursus_coordinator::run::{run_id, run_local, RunError, RunEvent, RunReport};
use cursus_coordinator::run_config::{ConfigError, RunConfig, RunOptions};
use cursus_coordinator::run_status::{log_status, report_every, RunStatus};
use cursus_coordinator::verification::{Comparison, Verification};
use indicatif::{ProgressBar, ProgressStyle};

use crate::{logging, shutdown_signal};
use cursus_common::config_file::{self, ConfigFile, Overlay};
use cursus_common::help_heading as heading;

/// Default seconds between status lines.
const DEFAULT_STATUS_INTERVAL: f64 = 10.0;
/// Default seconds to wait for a policy cache another process holds.
const DEFAULT_CACHE_WAIT: f64 = 5.0;
/// The longest status interval (a day).
const MAX_STATUS_INTERVAL: f64 = 86_400.0;
/// The longest cache wait (a week).
const MAX_CACHE_WAIT: f64 = 604_800.0;

/// Options of `cursus run`: the run's (shared with `cursus coordinator`) and the local display's.
#[derive(Debug, Args)]
pub struct RunCommandArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Seconds between status lines when stderr is not a terminal [default: 10] [range: 0.001..=86400].
    #[arg(long, help_heading = heading::LOGGING)]
    status_interval: Option<f64>,
    /// Seconds to wait for a policy cache another run holds, taking turns (the wait is logged) [default: 5] [range: 5..=604800].
    #[arg(long, help_heading = heading::CACHE_AND_OUTPUT)]
    cache_wait: Option<f64>,
    #[command(flatten)]
    speculation: SpeculationArgs,
    /// Serve the run's figures for Prometheus at http://ADDR/metrics while it runs (evaluations, budget spent and left, rate), no TLS or token; port 0 picks a free one (logged as `serving metrics address=...`) [default: off].
    #[arg(long, value_name = "ADDR", help_heading = heading::MONITORING)]
    metrics_listen: Option<SocketAddr>,
}

/// The speculation flags (`cursus run` and `cursus coordinator`; results never depend on them).
#[derive(Debug, Args)]
pub struct SpeculationArgs {
    /// Evaluate nodes the search will likely ask for next on otherwise idle workers: off, auto (every idle worker) or N (at most N at once); results do not depend on it, the compute spent beyond the budget does [default: off].
    #[arg(long, value_parser = parse_speculation, help_heading = heading::EVALUATION)]
    speculation: Option<Speculation>,
    /// Stop starting speculative evaluations once the cost trained but not committed reaches this share of the budget (e.g. 0.5) [default: no cap] [range: 0..=100].
    #[arg(long, value_parser = parse_share, help_heading = heading::EVALUATION)]
    speculation_cap: Option<f64>,
}

impl SpeculationArgs {
    /// The policy of these flags.
    pub(crate) fn policy(&self) -> SpeculationPolicy {
        SpeculationPolicy {
            speculation: self.speculation.unwrap_or_default(),
            cap: self.speculation_cap,
        }
    }
}

fn parse_speculation(text: &str) -> Result<Speculation, String> {
    text.parse().map_err(|error| format!("{error}"))
}

fn parse_share(text: &str) -> Result<f64, String> {
    parse_cap(text).map_err(|error| format!("{error}"))
}

/// Options of `cursus run` (each overrides the same field of `--config`).
#[derive(Debug, Args)]
pub struct RunArgs {
    /// TOML configuration file (fields as the flags, plus `version = 1` and `[evaluation]`).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    options: RunOptions,
}

impl RunArgs {
    /// The validated run configuration of these flags over `--config` (also used by `cursus coordinator`).
    pub(crate) fn run_config(&self) -> Result<RunConfig, ConfigError> {
        let options = match &self.config {
            Some(path) => RunOptions::from_file(path)?.overridden_by(self.options.clone()),
            None => self.options.clone(),
        };
        RunConfig::resolve(options)
    }
}

/// Runs `cursus run`.
pub fn run(args: RunCommandArgs, log_format: &str) -> ExitCode {
    let interactive = std::io::stderr().is_terminal() && log_format == "text";
    logging::init(log_format, if interactive { "warn" } else { "info" });
    let config = match args.run.run_config() {
        Ok(config) => config,
        Err(error) => return fail(&error),
    };
    if !config.task_set.kind.domain().evaluated_in_process() {
        let served = config.task_set.served_domain();
        return fail(&format!(
            "domain: `{}` (version {}) is evaluated by the workers that declare it, not in this process: start `cursus coordinator` with the same flags and your workers (docs/external-tasks.md)",
            served.name, served.version
        ));
    }
    let interval = config_file::seconds(
        "status-interval",
        args.status_interval,
        DEFAULT_STATUS_INTERVAL,
        0.001,
        MAX_STATUS_INTERVAL,
    );
    let cache_wait = config_file::seconds(
        "cache-wait",
        args.cache_wait,
        DEFAULT_CACHE_WAIT,
        DEFAULT_CACHE_WAIT,
        MAX_CACHE_WAIT,
    );
    let (interval, cache_wait) = match (interval, cache_wait) {
        (Ok(interval), Ok(cache_wait)) => (interval, cache_wait),
        (Err(error), _) | (_, Err(error)) => return fail(&error),
    };
    let bar = interactive.then(|| progress_bar(config.budget));
    let status = Arc::new(Mutex::new(RunStatus::new(config.budget)));
    let runtime = crate::runtime::new();
    // Bound before the run starts, so that a bad address fails before any work.
    let metrics = match args.metrics_listen {
        Some(address) => match runtime.block_on(MetricsListener::bind(address)) {
            Ok(listener) => Some(listener),
            Err(error) => return fail(&error),
        },
        None => None,
    };
    if let (Some(listener), true) = (&metrics, interactive) {
        // The log, where the address is otherwise, shows only warnings on a terminal.
        eprintln!("serving metrics at http://{}/metrics", listener.address());
    }
    let result = runtime.block_on(async {
        let metrics = metrics.map(|listener| {
            let labels = RunLabels::of(&config, &run_id(&config));
            tokio::spawn(listener.serve(RunMetrics::new(labels, status.clone())))
        });
        // Off a terminal the bar is replaced by a periodic status line.
        let ticker = (!interactive).then(|| {
            let run_id = run_id(&config);
            let unit = config.unit.name();
            tokio::spawn(report_every(interval, status.clone(), move |reading| {
                log_status(&run_id, unit, reading, None)
            }))
        });
        let speculation = args.speculation.policy();
        let evaluator = Interruptible::new(
            LocalEvaluator::for_run(&config),
            shutdown_signal::on_termination(),
        );
        let on_event = Box::new(|event: RunEvent<'_>| {
            status
                .lock()
                .expect("status lock")
                .record_event(&event, &config.task_set);
            if let Some(bar) = &bar {
                show_on_bar(bar, &event, config.budget);
            }
        });
        let result = run_local(&config, cache_wait, &evaluator, speculation, on_event).await;
        if let Some(ticker) = ticker {
            ticker.abort();
        }
        let trained_past_budget = result
            .as_ref()
            .ok()
            .map(|report| report.speculation.overhead);
        status
            .lock()
            .expect("status lock")
            .record_end(trained_past_budget);
        if let Some(metrics) = metrics {
            metrics.abort();
        }
        result
    });
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    match result {
        Ok(report) => {
            print_summary(&config, &report);
            ExitCode::SUCCESS
        }
        Err(error) if error.is_interrupted() => {
            let committed = status
                .lock()
                .expect("status lock")
                .reading(Instant::now())
                .evaluations;
            logging::print_error(&format!(
                "interrupted: the cache at {} keeps the {committed} node(s) committed so far; run the same command again to resume from them",
                config.cache_dir.display()
            ));
            ExitCode::from(INTERRUPTED)
        }
        Err(error) => {
            print_failure(&error);
            ExitCode::from(2)
        }
    }
}

/// Prints why a run failed ([`logging::print_error`]) and, for one that failed on its own (its
/// files written, the results file marked failed), where its results are: a `results:` line on
/// stdout, or in JSON mode one object (`"message": "summary"`, `"status": "failed"`).
pub(crate) fn print_failure(error: &RunError) {
    logging::print_error(error);
    let RunError::Failed(failed) = error else {
        return;
    };
    let files = &failed.files;
    if logging::is_json() {
        let summary = serde_json::json!({
            "message": "summary",
            "status": "failed",
            "error": failed.error.to_string(),
            "evaluations": failed.evaluations,
            "results": files.results.display().to_string(),
            "csv": files.csv.display().to_string(),
            "figure": files.figure.display().to_string(),
        });
        println!("{summary}");
    } else {
        println!(
            "results:         {} (marked failed, with the {} evaluations committed before the failure)",
            files.results.display(),
            failed.evaluations
        );
    }
}

/// The exit code of a run ended by SIGINT or SIGTERM (128 + SIGINT, as a shell reports it).
const INTERRUPTED: u8 = 130;

/// Prints the end-of-run summary (best curriculum, score, spend, results files) on stdout: four
/// text lines, or one JSON object in JSON mode.
/// The progress bar after `event`: the spend as its position, and as its message the search's
/// evaluations and best score, or the verification round that ended.
fn show_on_bar(bar: &ProgressBar, event: &RunEvent<'_>, budget: Option<u64>) {
    let (spent, message) = match event {
        RunEvent::Committed(progress) => (
            progress.node.cumulative_cost,
            format!(
                "{} evaluations, best {:.2}",
                progress.evaluations, progress.best_score
            ),
        ),
        RunEvent::VerificationRound(round) => (
            round.spent,
            format!(
                "verifying: round {} of at most {} {}",
                round.round,
                round.rounds,
                if round.kept { "kept" } else { "did not fit" }
            ),
        ),
    };
    bar.set_position(spent.min(budget.unwrap_or(u64::MAX)));
    bar.set_message(message);
}

pub(crate) fn print_summary(config: &RunConfig, report: &RunReport) {
    if logging::is_json() {
        println!("{}", summary_json(config, report));
    } else {
        print_summary_text(config, report);
    }
}

/// The summary as one JSON object: `best_curriculum` (task names) and `score` are null when not
/// even the root fitted the budget, `budget` is null when unlimited.
fn summary_json(config: &RunConfig, report: &RunReport) -> serde_json::Value {
    let outcome = &report.outcome;
    let best = outcome.trace.best_within(u64::MAX);
    let mut summary = serde_json::json!({
        "message": "summary",
        "run": report.run_id,
        "best_curriculum": best.map(|point| config.task_set.names_of(&point.best_node)),
        "score": best.map(|point| point.best_score),
        "spent": outcome.spent(),
        "budget": config.budget,
        "unit": config.unit.name(),
        "evaluations": outcome.committed.len(),
        "trained": outcome.trained,
        "cache_hits": outcome.cache_hits,
        "trained_past_budget": report.speculation.overhead,
        "results": report.results_path.display().to_string(),
        "csv": report.csv_path.display().to_string(),
        "figure": report.figure_path.display().to_string(),
    });
    if let Some(verification) = &report.verification {
        summary["spent"] = (outcome.spent() + verification.spent).into();
        summary["verification"] = verification_json(config, verification);
    }
    summary
}

/// The summary's `verification` object: the answer (task names, null if nothing was committed),
/// its verified mean and interval (null without kept rounds, or fewer than two), the rounds kept,
/// their cost, and the two comparisons (null when absent).
fn verification_json(config: &RunConfig, verification: &Verification) -> serde_json::Value {
    let answer = verification.answer();
    let estimate = answer.and_then(|answer| answer.estimate);
    let comparison = |comparison: &Option<Comparison>| {
        comparison.map(|comparison| {
            serde_json::json!({
                "curriculum": config.task_set.names_of(&verification.candidates[comparison.other].candidate.node),
                "mean_difference": comparison.difference.mean,
                "interval": comparison.difference.interval.map(|(low, high)| [low, high]),
                "distinguishable": comparison.distinguishable,
            })
        })
    };
    serde_json::json!({
        "answer": answer.map(|answer| config.task_set.names_of(&answer.candidate.node)),
        "verified_mean": estimate.map(|estimate| estimate.mean),
        "interval": estimate.and_then(|estimate| estimate.interval).map(|(low, high)| [low, high]),
        "rounds_kept": verification.rounds_kept,
        "spent": verification.spent,
        "versus_runner_up": comparison(&verification.versus_runner_up),
        "versus_empty": comparison(&verification.versus_empty),
    })
}

/// A curriculum as the summary writes it.
fn curriculum_text(names: &[String]) -> String {
    if names.is_empty() {
        "(none: train on the target directly)".to_string()
    } else {
        names.join(" -> ")
    }
}

/// The four-line text summary (with verification: the search's best is labelled as such, and
/// three lines say the verified answer and how it compares).
fn print_summary_text(config: &RunConfig, report: &RunReport) {
    let outcome = &report.outcome;
    let unit = config.unit.name();
    let verification = report.verification.as_ref();
    match outcome.trace.best_within(u64::MAX) {
        Some(point) => {
            let curriculum = curriculum_text(&config.task_set.names_of(&point.best_node));
            println!("best curriculum: {curriculum}");
            if verification.is_some() {
                println!(
                    "score:           {:.3} (the search's own score, before verification)",
                    point.best_score
                );
            } else {
                println!("score:           {:.3}", point.best_score);
            }
        }
        None => println!("best curriculum: none (the budget does not cover evaluating the root)"),
    }
    if let Some(verification) = verification {
        print_verification_text(config, verification);
    }
    let budget = config
        .budget
        .map_or("unlimited".to_string(), |b| b.to_string());
    let speculation = &report.speculation;
    let speculating = speculation.policy.speculation != Speculation::Off;
    let evaluations = format!(
        "{} evaluations ({} trained, {} from cache{})",
        outcome.committed.len(),
        outcome.trained,
        outcome.cache_hits,
        not_counted_text(outcome, speculating)
    );
    match verification {
        None => println!(
            "spent:           {} of {budget} {unit} in {evaluations}",
            outcome.spent(),
        ),
        Some(verification) => println!(
            "spent:           {} of {budget} {unit}: the search {} in {evaluations}, the verification {}",
            outcome.spent() + verification.spent,
            outcome.spent(),
            verification.spent
        ),
    }
    if speculating {
        println!(
            "speculation:     {} {unit} trained but not committed ({} nodes; {} of {} speculative evaluations committed)",
            speculation.overhead,
            speculation.overhead_nodes,
            speculation.speculative_committed,
            speculation.speculative_starts
        );
    }
    println!("results:         {}", report.results_path.display());
}

/// Why the nodes trained or read from the cache outnumber the evaluations, in words (`""` when
/// they do not): they were trained past the budget — the node that did not fit, and the rest of
/// its batch, evaluated while it was — or, with speculation, also speculated on and never asked
/// for. None of them is charged to the budget.
fn not_counted_text(outcome: &SearchOutcome, speculating: bool) -> String {
    let not_counted =
        (outcome.trained + outcome.cache_hits).saturating_sub(outcome.committed.len());
    match not_counted {
        0 => String::new(),
        _ if speculating => format!(
            "; {not_counted} of them not counted: speculated ahead or past the budget"
        ),
        1 if outcome.budget_exhausted => {
            "; 1 of them past the budget, not counted: the node that did not fit".to_string()
        }
        _ if outcome.budget_exhausted => format!(
            "; {not_counted} of them past the budget, not counted: the node that did not fit and the rest of its batch"
        ),
        _ => format!("; {not_counted} of them not counted"),
    }
}

/// The verification's three summary lines: the verified answer with its mean and interval, and
/// whether it is distinguishable from the runner-up and from the empty curriculum.
fn print_verification_text(config: &RunConfig, verification: &Verification) {
    let Some(answer) = verification.answer() else {
        println!("verified answer: none (nothing was committed)");
        return;
    };
    let curriculum = curriculum_text(&config.task_set.names_of(&answer.candidate.node));
    let rounds = verification.rounds_kept;
    match answer.estimate {
        None => println!(
            "verified answer: {curriculum} (no verification round fitted the budget: the search's best, unverified)"
        ),
        Some(estimate) => println!(
            "verified answer: {curriculum} (verified mean {:.3}{}, {rounds} round(s){})",
            estimate.mean,
            interval_text(estimate.interval),
            if verification.settings.horizon.is_search() {
                ""
            } else {
                " at the test horizon"
            }
        ),
    }
    let versus = |label: &str, comparison: Option<Comparison>, absent: &str| match comparison {
        None => println!("{label}{absent}"),
        Some(comparison) => {
            let other = &verification.candidates[comparison.other].candidate.node;
            let other = if other.is_empty() {
                "the empty curriculum".to_string()
            } else {
                curriculum_text(&config.task_set.names_of(other))
            };
            let verdict = if comparison.distinguishable {
                "distinguishable"
            } else {
                "not distinguishable"
            };
            println!(
                "{label}{verdict} from {other} (difference {:+.3}{})",
                comparison.difference.mean,
                interval_text(comparison.difference.interval)
            );
        }
    };
    let (runner_up_absent, empty_absent) = if rounds == 0 {
        (
            "not compared (no round kept)",
            "not compared (no round kept)",
        )
    } else {
        (
            "none (a single candidate)",
            "the answer is the empty curriculum",
        )
    };
    versus(
        "vs runner-up:    ",
        verification.versus_runner_up,
        runner_up_absent,
    );
    versus("vs empty:        ", verification.versus_empty, empty_absent);
}

/// `, 95 % interval [low, high]`, or `` without an interval (fewer than two rounds).
fn interval_text(interval: Option<(f64, f64)>) -> String {
    interval.map_or(String::new(), |(low, high)| {
        format!(", 95 % interval [{low:.3}, {high:.3}]")
    })
}

fn progress_bar(budget: Option<u64>) -> ProgressBar {
    let bar = ProgressBar::new(budget.unwrap_or(0));
    let template = if budget.is_some() {
        "{elapsed_precise} [{bar:30}] {pos}/{len} spent, eta {eta}  {msg}"
    } else {
        "{elapsed_precise} {pos} spent  {msg}"
    };
    bar.set_style(
        ProgressStyle::with_template(template)
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}

/// Reports `error` ([`logging::print_error`]) and returns exit code 2.
pub(crate) fn fail(error: &dyn std::fmt::Display) -> ExitCode {
    logging::print_error(error);
    ExitCode::from(2)
}
