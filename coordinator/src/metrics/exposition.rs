//! The run's figures in the Prometheus text format (version 0.0.4), as `GET /metrics` serves them
//! ([`super::endpoint`]). Nothing is counted here: each scrape takes a reading of the run's
//! [`RunStatus`] (the standing the `status` line shows) and, on the coordinator, the cluster's
//! [`ClusterCounts`], and writes it with `prometheus-client` ([`render`]). Budget figures are in
//! the run's budget unit (the `unit` label of `cursus_run_info`).
//!
//! ```text
//! metric                                  type     from
//! cursus_run_info{run,domain,generator,unit} gauge 1; the run's id and settings
//! cursus_run_ended                        gauge    1 once the run's result is known (finished or failed)
//! cursus_elapsed_seconds                  gauge    wall time since the run started
//! cursus_evaluations_committed_total      counter  nodes committed by the search
//! cursus_budget_spent_total               counter  budget spent (with verification: its kept rounds too)
//! cursus_budget                           gauge    the budget δ (absent when unlimited)
//! cursus_budget_left                      gauge    budget left (absent when unlimited)
//! cursus_spend_rate                       gauge    budget spent per second since the start
//! cursus_eta_seconds                      gauge    budget left at that rate (absent when unknown)
//! cursus_best_score                       gauge    the best score so far (absent before the first commit)
//! cursus_trained_uncommitted              gauge    cost trained but not committed: results waiting for an
//!                                                  earlier node, speculative work; once the run has ended,
//!                                                  the cost trained past the budget
//! cursus_verification_round               gauge    the last verification round that ended (when verifying)
//! cursus_verification_rounds              gauge    R, the most rounds the verification runs (when verifying)
//! coordinator only:
//! cursus_workers_alive                    gauge    live workers serving the run's domain
//! cursus_worker_slots_alive               gauge    their evaluation slots
//! cursus_jobs_queued                      gauge    jobs waiting for a worker (or held ahead of its slots)
//! cursus_jobs_in_flight                   gauge    jobs running on a worker
//! cursus_jobs_completed_total             counter  jobs completed
//! cursus_attempts_failed_total            counter  failed attempts (design.md §6.1)
//! cursus_workers_lost_total               counter  workers lost (silent) or dropped (invalid results)
//! ```

use std::sync::{Arc, Mutex};
use std::time::Instant;

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{
    DescriptorEncoder, EncodeCounterValue, EncodeGaugeValue, EncodeMetric,
};
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::metrics::info::Info;
use prometheus_client::registry::Registry;

use crate::grpc::cluster::{Cluster, ClusterCounts};
use crate::run_config::RunConfig;
use crate::run_status::{RunStatus, StatusReading};

/// The `Content-Type` of [`render`]'s text.
pub const CONTENT_TYPE: &str = prometheus_client::encoding::prometheus_text::CONTENT_TYPE;

/// What names a run on every scrape (the labels of `cursus_run_info`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunLabels {
    /// The reproducible run id.
    pub run: String,
    /// The domain's name.
    pub domain: String,
    /// The generator.
    pub generator: String,
    /// The budget unit (`steps`, `episodes`).
    pub unit: String,
}

impl RunLabels {
    /// The labels of the run `run_id` of `config`.
    pub fn of(config: &RunConfig, run_id: &str) -> Self {
        RunLabels {
            run: run_id.to_string(),
            domain: config.task_set.kind.name().to_string(),
            generator: config.generator.to_string(),
            unit: config.unit.name().to_string(),
        }
    }
}

/// One scrape's figures: a reading of the run's status and, on the coordinator, the cluster's
/// counts.
#[derive(Debug, Clone)]
pub struct Figures {
    /// The run.
    pub labels: RunLabels,
    /// Its standing.
    pub reading: StatusReading,
    /// The cluster's counts (`None` for a local run).
    pub cluster: Option<ClusterCounts>,
}

/// Where the figures come from: the run's status, shared with its `status` line, and, on the
/// coordinator, its cluster.
#[derive(Debug, Clone)]
pub struct RunMetrics {
    labels: RunLabels,
    status: Arc<Mutex<RunStatus>>,
    cluster: Option<Arc<Cluster>>,
}

impl RunMetrics {
    /// The figures of a local run: `status` only.
    pub fn new(labels: RunLabels, status: Arc<Mutex<RunStatus>>) -> Self {
        RunMetrics {
            labels,
            status,
            cluster: None,
        }
    }

    /// These figures with the counts of `cluster` (the coordinator's workers and jobs).
    pub fn with_cluster(self, cluster: Arc<Cluster>) -> Self {
        RunMetrics {
            cluster: Some(cluster),
            ..self
        }
    }

    /// The figures at `now`.
    pub fn figures(&self, now: Instant) -> Figures {
        let reading = self.status.lock().expect("status lock").reading(now);
        Figures {
            labels: self.labels.clone(),
            reading,
            cluster: self
                .cluster
                .as_ref()
                .map(|cluster| cluster.with(|state| state.counts())),
        }
    }

    /// The figures now, as Prometheus text.
    pub fn render(&self) -> String {
        render(&self.figures(Instant::now()))
    }
}

/// `figures` in the Prometheus text format (version 0.0.4).
pub fn render(figures: &Figures) -> String {
    let mut registry = Registry::default();
    registry.register_collector(Box::new(figures.clone()));
    let mut text = String::new();
    prometheus_client::encoding::prometheus_text::encode(&mut text, &registry)
        .expect("writing to a String cannot fail");
    text
}

impl Collector for Figures {
    fn encode(&self, mut encoder: DescriptorEncoder<'_>) -> Result<(), std::fmt::Error> {
        let out = &mut encoder;
        let labels = &self.labels;
        let info = Info::new(vec![
            ("run", labels.run.clone()),
            ("domain", labels.domain.clone()),
            ("generator", labels.generator.clone()),
            ("unit", labels.unit.clone()),
        ]);
        info.encode(out.encode_descriptor(
            "cursus_run",
            "The run: its id, domain, generator and budget unit (the unit of every budget figure)",
            None,
            info.metric_type(),
        )?)?;
        let reading = &self.reading;
        gauge(
            out,
            "cursus_run_ended",
            "1 once the run's result is known (it finished or failed), else 0",
            u64::from(reading.ended),
        )?;
        gauge(
            out,
            "cursus_elapsed_seconds",
            "Seconds since the run started",
            reading.elapsed_seconds,
        )?;
        counter(
            out,
            "cursus_evaluations_committed",
            "Evaluations (nodes) committed by the search",
            reading.evaluations as u64,
        )?;
        counter(
            out,
            "cursus_budget_spent",
            "Budget spent: the cost of the committed nodes, and of the kept verification rounds",
            reading.spent,
        )?;
        if let Some(budget) = reading.budget {
            gauge(out, "cursus_budget", "The budget (delta)", budget)?;
        }
        if let Some(left) = reading.budget_left {
            gauge(out, "cursus_budget_left", "Budget left", left)?;
        }
        gauge(
            out,
            "cursus_spend_rate",
            "Budget spent per second of wall time since the run started",
            reading.rate,
        )?;
        if let Some(eta) = reading.eta_seconds {
            gauge(
                out,
                "cursus_eta_seconds",
                "Seconds until the budget is spent at the current rate",
                eta,
            )?;
        }
        if let Some(score) = reading.best_score {
            gauge(out, "cursus_best_score", "The best score so far", score)?;
        }
        gauge(
            out,
            "cursus_trained_uncommitted",
            "Cost trained but not committed (results waiting for an earlier node, speculative evaluations); once the run has ended, the cost trained past the budget",
            reading.trained_uncommitted,
        )?;
        if let Some((round, rounds)) = reading.verification_round {
            gauge(
                out,
                "cursus_verification_round",
                "The last verification round that ended",
                round as u64,
            )?;
            gauge(
                out,
                "cursus_verification_rounds",
                "R, the most rounds the verification runs",
                rounds as u64,
            )?;
        }
        if let Some(counts) = self.cluster {
            encode_cluster(out, counts)?;
        }
        Ok(())
    }
}

/// The coordinator's figures: its workers, its jobs and their failures.
fn encode_cluster(
    out: &mut DescriptorEncoder<'_>,
    counts: ClusterCounts,
) -> Result<(), std::fmt::Error> {
    gauge(
        out,
        "cursus_workers_alive",
        "Live workers serving the run's domain",
        counts.workers_alive as u64,
    )?;
    gauge(
        out,
        "cursus_worker_slots_alive",
        "Evaluation slots of the live workers",
        counts.slots_alive as u64,
    )?;
    gauge(
        out,
        "cursus_jobs_queued",
        "Jobs waiting for a worker, or held ahead of a worker's busy slots",
        counts.queued as u64,
    )?;
    gauge(
        out,
        "cursus_jobs_in_flight",
        "Jobs running on a worker",
        counts.running as u64,
    )?;
    counter(
        out,
        "cursus_jobs_completed",
        "Jobs completed by workers",
        counts.completed,
    )?;
    counter(
        out,
        "cursus_attempts_failed",
        "Failed attempts: failed evaluations, attempts past the evaluation deadline, jobs of lost or dropped workers",
        counts.failed_attempts,
    )?;
    counter(
        out,
        "cursus_workers_lost",
        "Workers lost (silent for the worker timeout) or dropped (invalid results)",
        counts.workers_lost,
    )
}

fn gauge(
    out: &mut DescriptorEncoder<'_>,
    name: &str,
    help: &str,
    value: impl EncodeGaugeValue,
) -> Result<(), std::fmt::Error> {
    let metric = ConstGauge::new(value);
    metric.encode(out.encode_descriptor(name, help, None, metric.metric_type())?)
}

fn counter(
    out: &mut DescriptorEncoder<'_>,
    name: &str,
    help: &str,
    value: impl EncodeCounterValue,
) -> Result<(), std::fmt::Error> {
    let metric = ConstCounter::new(value);
    metric.encode(out.encode_descriptor(name, help, None, metric.metric_type())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels() -> RunLabels {
        RunLabels {
            run: "0123456789ab".into(),
            domain: "synthetic".into(),
            generator: "SourceTaskUtilityLazyDFS".into(),
            unit: "steps".into(),
        }
    }

    fn reading() -> StatusReading {
        StatusReading {
            evaluations: 3,
            spent: 250,
            budget: Some(1_000),
            budget_left: Some(750),
            trained_uncommitted: 40,
            elapsed_seconds: 5.0,
            rate: 50.0,
            eta_seconds: Some(15.0),
            best_curriculum: Some("[\"b\"]".into()),
            best_score: Some(2.5),
            verification_round: None,
            ended: false,
        }
    }

    #[test]
    fn a_coordinators_figures_render_as_prometheus_text() {
        let figures = Figures {
            labels: labels(),
            reading: reading(),
            cluster: Some(ClusterCounts {
                workers_alive: 2,
                slots_alive: 3,
                queued: 4,
                running: 1,
                completed: 7,
                failed_attempts: 1,
                workers_lost: 1,
            }),
        };
        let text = render(&figures);
        // Each figure once, as its HELP, TYPE and sample lines; counters with `_total`, the info
        // metric with `_info` and its labels.
        let expected = [
            "# TYPE cursus_run_info gauge\ncursus_run_info{run=\"0123456789ab\",domain=\"synthetic\",generator=\"SourceTaskUtilityLazyDFS\",unit=\"steps\"} 1\n",
            "# TYPE cursus_run_ended gauge\ncursus_run_ended 0\n",
            "# TYPE cursus_elapsed_seconds gauge\ncursus_elapsed_seconds 5.0\n",
            "# TYPE cursus_evaluations_committed_total counter\ncursus_evaluations_committed_total 3\n",
            "# TYPE cursus_budget_spent_total counter\ncursus_budget_spent_total 250\n",
            "# TYPE cursus_budget gauge\ncursus_budget 1000\n",
            "# TYPE cursus_budget_left gauge\ncursus_budget_left 750\n",
            "# TYPE cursus_spend_rate gauge\ncursus_spend_rate 50.0\n",
            "# TYPE cursus_eta_seconds gauge\ncursus_eta_seconds 15.0\n",
            "# TYPE cursus_best_score gauge\ncursus_best_score 2.5\n",
            "# TYPE cursus_trained_uncommitted gauge\ncursus_trained_uncommitted 40\n",
            "# TYPE cursus_workers_alive gauge\ncursus_workers_alive 2\n",
            "# TYPE cursus_worker_slots_alive gauge\ncursus_worker_slots_alive 3\n",
            "# TYPE cursus_jobs_queued gauge\ncursus_jobs_queued 4\n",
            "# TYPE cursus_jobs_in_flight gauge\ncursus_jobs_in_flight 1\n",
            "# TYPE cursus_jobs_completed_total counter\ncursus_jobs_completed_total 7\n",
            "# TYPE cursus_attempts_failed_total counter\ncursus_attempts_failed_total 1\n",
            "# TYPE cursus_workers_lost_total counter\ncursus_workers_lost_total 1\n",
        ];
        for block in expected {
            assert!(text.contains(block), "{block:?} in:\n{text}");
        }
        assert!(
            text.contains("# HELP cursus_budget_left Budget left\n"),
            "{text}"
        );
        // 18 metrics, each with one HELP, one TYPE and one sample line.
        assert_eq!(text.lines().count(), 18 * 3, "{text}");
        assert!(
            !text.contains("cursus_verification_round"),
            "no verification: no round"
        );
    }

    #[test]
    fn a_local_run_has_no_cluster_figures_and_absent_values_are_left_out() {
        let reading = StatusReading {
            budget: None,
            budget_left: None,
            eta_seconds: None,
            best_curriculum: None,
            best_score: None,
            verification_round: Some((2, 4)),
            ended: true,
            ..reading()
        };
        let text = render(&Figures {
            labels: labels(),
            reading,
            cluster: None,
        });
        assert!(text.contains("\ncursus_run_ended 1\n"), "{text}");
        assert!(text.contains("\ncursus_verification_round 2\n"), "{text}");
        assert!(text.contains("\ncursus_verification_rounds 4\n"), "{text}");
        for absent in [
            "cursus_budget ",
            "cursus_budget_left",
            "cursus_eta_seconds",
            "cursus_best_score",
            "cursus_workers_alive",
            "cursus_jobs_queued",
        ] {
            assert!(!text.contains(absent), "{absent} in:\n{text}");
        }
        // run_info, ended, elapsed, evaluations, spent, rate, trained_uncommitted, 2 rounds.
        assert_eq!(text.lines().count(), 9 * 3, "{text}");
    }
}
