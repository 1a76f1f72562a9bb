//! The standing of a running search, as the periodic `status` log line shows it (on `cursus run`
//! off a terminal, and on the coordinator): evaluations, budget spent and left, the cost trained
//! but not committed yet (`trained_uncommitted`: results waiting for an earlier node of their
//! batch and, with speculation, nodes trained before the search asked for them), the rate of spend,
//! the estimated time to the budget's end, and the best curriculum and score so far.
//!
//! The same standing is what the metrics endpoint serves (`--metrics-listen`,
//! [`crate::metrics`]): it reads a [`StatusReading`] at each scrape, so the two never disagree.
//!
//! The rate is the budget spent per second of wall time since the run started (cached nodes count
//! as spent at once, so a warm start runs ahead of the rate of training). The ETA is the budget
//! left at that rate; an unlimited budget, or nothing spent yet, has none.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use cursus_common::task_set::TaskSet;
use tracing::info;

use crate::driver::Progress;
use crate::grpc::cluster::ClusterCounts;
use crate::run::RunEvent;
use crate::verification::RoundReport;

/// What the search has done so far.
#[derive(Debug, Clone)]
pub struct RunStatus {
    started: Instant,
    budget: Option<u64>,
    evaluations: usize,
    spent: u64,
    trained_uncommitted: u64,
    best: Option<(String, f64)>,
    /// The last verification round that ended, and R (design.md §5.2); `None` while searching.
    verification_round: Option<(usize, usize)>,
    /// Whether the run's result is known (it finished or failed).
    ended: bool,
}

/// One reading of a [`RunStatus`], with the derived rate and ETA.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusReading {
    /// Evaluations committed.
    pub evaluations: usize,
    /// Budget spent (cumulative cost of the committed nodes).
    pub spent: u64,
    /// The budget δ; `None` when unlimited.
    pub budget: Option<u64>,
    /// Budget left; `None` when unlimited.
    pub budget_left: Option<u64>,
    /// Cost (budget unit) of the nodes trained but not committed yet.
    pub trained_uncommitted: u64,
    /// Seconds since the run started.
    pub elapsed_seconds: f64,
    /// Budget units spent per second.
    pub rate: f64,
    /// Seconds until the budget is spent at `rate`; `None` when unlimited or nothing is spent yet.
    pub eta_seconds: Option<f64>,
    /// The best curriculum so far as a JSON list of task names ([`TaskSet::label`](cursus_common::task_set::TaskSet::label)).
    pub best_curriculum: Option<String>,
    /// Its score.
    pub best_score: Option<f64>,
    /// Once the search is over and the verification runs: the last round that ended, and R.
    pub verification_round: Option<(usize, usize)>,
    /// Whether the run's result is known (it finished or failed).
    pub ended: bool,
}

impl RunStatus {
    /// A run with `budget` (`None` = unlimited) starting now.
    pub fn new(budget: Option<u64>) -> Self {
        Self::started_at(budget, Instant::now())
    }

    /// A run with `budget` that started at `started`.
    pub fn started_at(budget: Option<u64>, started: Instant) -> Self {
        Self {
            started,
            budget,
            evaluations: 0,
            spent: 0,
            trained_uncommitted: 0,
            best: None,
            verification_round: None,
            ended: false,
        }
    }

    /// Takes in the run's end: its result is known. `trained_past_budget`, for a run that
    /// finished, is what it trained and never committed ([`SpeculationReport::overhead`](crate::driver::SpeculationReport::overhead):
    /// speculated, or evaluated with the last batch past the budget), which replaces
    /// [`StatusReading::trained_uncommitted`] from now on.
    pub fn record_end(&mut self, trained_past_budget: Option<u64>) {
        self.ended = true;
        if let Some(trained) = trained_past_budget {
            self.trained_uncommitted = trained;
        }
    }

    /// Takes in what a run reports: a commit, or a verification round.
    pub fn record_event(&mut self, event: &RunEvent<'_>, task_set: &TaskSet) {
        match event {
            RunEvent::Committed(progress) => self.record(progress, task_set),
            RunEvent::VerificationRound(round) => self.record_round(round),
        }
    }

    /// Takes in one verification round: the spend includes the kept rounds.
    pub fn record_round(&mut self, round: &RoundReport) {
        self.spent = round.spent;
        self.trained_uncommitted = 0;
        self.verification_round = Some((round.round, round.rounds));
    }

    /// Takes in one commit.
    pub fn record(&mut self, progress: &Progress<'_>, task_set: &TaskSet) {
        self.evaluations = progress.evaluations;
        self.spent = progress.node.cumulative_cost;
        self.trained_uncommitted = progress.trained_uncommitted;
        let best_changed = self
            .best
            .as_ref()
            .is_none_or(|(_, score)| *score != progress.best_score);
        if best_changed {
            self.best = Some((task_set.label(progress.best_node), progress.best_score));
        }
    }

    /// The standing at `now`.
    pub fn reading(&self, now: Instant) -> StatusReading {
        let elapsed_seconds = now.saturating_duration_since(self.started).as_secs_f64();
        let rate = if elapsed_seconds > 0.0 {
            self.spent as f64 / elapsed_seconds
        } else {
            0.0
        };
        let budget_left = self.budget.map(|budget| budget.saturating_sub(self.spent));
        let eta_seconds = budget_left
            .filter(|_| rate > 0.0)
            .map(|left| left as f64 / rate);
        StatusReading {
            evaluations: self.evaluations,
            spent: self.spent,
            budget: self.budget,
            budget_left,
            trained_uncommitted: self.trained_uncommitted,
            elapsed_seconds,
            rate,
            eta_seconds,
            best_curriculum: self.best.as_ref().map(|(names, _)| names.clone()),
            best_score: self.best.as_ref().map(|(_, score)| *score),
            verification_round: self.verification_round,
            ended: self.ended,
        }
    }
}

/// Logs the `status` line: the run's standing and, on the coordinator, the cluster's counts
/// (`None` for a local run, whose line then has no cluster fields).
pub fn log_status(
    run_id: &str,
    unit: &str,
    reading: &StatusReading,
    cluster: Option<ClusterCounts>,
) {
    info!(
        run = %run_id,
        evaluations = reading.evaluations,
        completed = cluster.map(|counts| counts.completed),
        in_flight = cluster.map(|counts| counts.running),
        queued = cluster.map(|counts| counts.queued),
        workers_alive = cluster.map(|counts| counts.workers_alive),
        spent = reading.spent,
        budget_left = reading.budget_left,
        trained_uncommitted = reading.trained_uncommitted,
        unit,
        rate = reading.rate,
        eta_seconds = reading.eta_seconds,
        best_curriculum = reading.best_curriculum.as_deref(),
        best_score = reading.best_score,
        verification_round = reading.verification_round.map(|(round, _)| round),
        verification_rounds = reading.verification_round.map(|(_, rounds)| rounds),
        "status"
    );
}

/// Calls `report` with a reading of `status` every `interval` (the first one interval after the
/// start), until the task is aborted.
pub async fn report_every(
    interval: Duration,
    status: Arc<Mutex<RunStatus>>,
    mut report: impl FnMut(&StatusReading),
) {
    let mut ticker = tokio::time::interval(interval);
    ticker.tick().await;
    loop {
        ticker.tick().await;
        let reading = status.lock().expect("status lock").reading(Instant::now());
        report(&reading);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::driver::CommittedNode;
    use cursus_common::curriculum::Curriculum;
    use cursus_common::node_result::NodeResult;
    use cursus_common::registry::DomainKind;

    fn commit(cumulative_cost: u64) -> CommittedNode {
        CommittedNode {
            node: Curriculum::root(),
            result: NodeResult {
                score: 1.0,
                ..NodeResult::default()
            },
            cost: cumulative_cost,
            cumulative_cost,
            from_cache: false,
        }
    }

    #[test]
    fn rate_and_eta_follow_from_the_spend_and_the_budget() {
        let task_set = TaskSet::shipped(DomainKind::Synthetic);
        let started = Instant::now();
        let mut status = RunStatus::started_at(Some(1_000), started);
        let before = status.reading(started);
        assert_eq!(before.eta_seconds, None, "nothing spent: no rate, no ETA");
        assert_eq!(before.best_curriculum, None);
        let best = Curriculum::root().child(1).unwrap();
        status.record(
            &Progress {
                node: &commit(250),
                evaluations: 3,
                budget: Some(1_000),
                best_score: 2.5,
                best_node: &best,
                trained_uncommitted: 40,
            },
            &task_set,
        );
        // 250 spent in 5 s: 50 per second; the 750 left take 15 s.
        let reading = status.reading(started + Duration::from_secs(5));
        assert_eq!(reading.evaluations, 3);
        assert_eq!(
            (reading.budget, reading.budget_left),
            (Some(1_000), Some(750))
        );
        assert_eq!(reading.trained_uncommitted, 40);
        assert!((reading.rate - 50.0).abs() < 1e-9, "{reading:?}");
        assert!((reading.eta_seconds.unwrap() - 15.0).abs() < 1e-9);
        assert_eq!(reading.best_curriculum.as_deref(), Some("[\"b\"]"));
        assert_eq!(reading.best_score, Some(2.5));
        let mut unlimited = RunStatus::started_at(None, started);
        unlimited.record(
            &Progress {
                node: &commit(250),
                evaluations: 1,
                budget: None,
                best_score: 2.5,
                best_node: &best,
                trained_uncommitted: 40,
            },
            &task_set,
        );
        let reading = unlimited.reading(started + Duration::from_secs(5));
        assert_eq!((reading.budget_left, reading.eta_seconds), (None, None));
    }

    #[test]
    fn a_verification_round_moves_the_spend_and_names_the_round() {
        let task_set = TaskSet::shipped(DomainKind::Synthetic);
        let started = Instant::now();
        let mut status = RunStatus::started_at(Some(1_000), started);
        let best = Curriculum::root();
        status.record(
            &Progress {
                node: &commit(600),
                evaluations: 4,
                budget: Some(1_000),
                best_score: 2.5,
                best_node: &best,
                trained_uncommitted: 10,
            },
            &task_set,
        );
        assert_eq!(status.reading(started).verification_round, None);
        status.record_event(
            &RunEvent::VerificationRound(RoundReport {
                round: 1,
                rounds: 4,
                kept: true,
                spent: 750,
            }),
            &task_set,
        );
        let reading = status.reading(started + Duration::from_secs(5));
        assert_eq!(reading.verification_round, Some((1, 4)));
        assert_eq!((reading.spent, reading.budget_left), (750, Some(250)));
        assert_eq!(reading.evaluations, 4, "the search's count stays");
        assert_eq!(reading.trained_uncommitted, 0);
        assert!(!reading.ended);
        // The run's end: what it trained past the budget replaces the uncommitted cost.
        status.record_end(Some(55));
        let ended = status.reading(started + Duration::from_secs(6));
        assert!(ended.ended);
        assert_eq!(ended.trained_uncommitted, 55);
        assert_eq!((ended.spent, ended.budget), (750, Some(1_000)));
        // A failed run has no such figure: the last one stays.
        let mut failed = RunStatus::started_at(Some(1_000), started);
        failed.record_end(None);
        assert!(failed.reading(started).ended);
        assert_eq!(failed.reading(started).trained_uncommitted, 0);
    }
}
