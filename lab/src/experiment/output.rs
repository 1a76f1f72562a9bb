//! The output directory: `experiment.json` (settings, per-seed data, aggregates) and one CSV per
//! figure or table, with a header row, comma separated, `.`-decimal numbers, empty fields for
//! missing values (NaN / none), curricula as task names joined by `>` (empty = no curriculum).
//! `docs/experiments.md` lists the columns. Besides the data: the figures as SVG
//! ([`super::figures`]) and `report.md` ([`super::report`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::aggregate::TOP_GENERATORS;
use super::config::{generator_names, Design, ExperimentConfig};
use super::error::ExperimentError;
use super::figures::write_figures;
use super::paired_statistics::{BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, MIN_PAIRED_SEEDS};
use super::report::render_report;
use super::seed_report::{SeedReport, BOTTOM_CURRICULA, TOP_CURRICULA};
use super::seed_verification::{CANDIDATE_RULE, VERIFY_TEST_SALT, VERIFY_TRAIN_SALT};
use super::statistics::MeanStd;
use super::test_phase::TEST_SEED_SALT;
use super::verification_aggregate::{Interval, VerificationAggregate};
use super::{Aggregates, ExperimentReport};

/// Version of the `experiment.json` layout.
pub const EXPERIMENT_FILE_VERSION: u32 = 1;

/// The settings block of `experiment.json`.
#[derive(Debug, Serialize)]
struct SettingsRecord<'a> {
    id: &'a str,
    domain: &'static str,
    tasks: &'a str,
    task_set_digest: &'a str,
    sources: &'a [String],
    evaluation: &'a cursus_common::settings::EvaluationSettings,
    budget_unit: &'static str,
    max_length: usize,
    #[serde(flatten)]
    design: Design<'a>,
    workers: usize,
    cache_dir: String,
    test_seed_rule: String,
    top_curricula: usize,
    bottom_curricula: usize,
    ranking_rule: &'static str,
    jumpstart_episodes: u32,
    bootstrap: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    verification: Option<VerificationRecord>,
}

/// The verified test scores' settings in `experiment.json` (absent when off).
#[derive(Debug, Serialize)]
struct VerificationRecord {
    verify_seeds: u32,
    verify_candidates: usize,
    test_seed_rule: String,
    train_seed_rule: String,
    candidates: &'static str,
}

/// `experiment.json`.
#[derive(Debug, Serialize)]
struct ExperimentFile<'a> {
    format_version: u32,
    settings: SettingsRecord<'a>,
    seconds: f64,
    /// CPU-seconds of this process (absent if the OS refused the clock).
    #[serde(skip_serializing_if = "Option::is_none")]
    cpu_seconds: Option<f64>,
    aggregates: &'a Aggregates,
    seeds: &'a [SeedReport],
}

fn settings_record(config: &ExperimentConfig) -> SettingsRecord<'_> {
    let run = &config.run;
    SettingsRecord {
        id: &config.id,
        domain: run.task_set.kind.name(),
        tasks: &run.task_set.origin,
        task_set_digest: &run.task_set.digest,
        sources: &run.task_set.source_names,
        evaluation: &run.settings,
        budget_unit: run.unit.name(),
        max_length: run.max_length,
        design: Design::new(
            &config.seeds,
            &config.generators,
            &config.compared,
            &config.grid,
            config.fixed_budget,
        ),
        workers: run.workers,
        cache_dir: run.cache_dir.display().to_string(),
        test_seed_rule: format!(
            "mix_seed(node_seed(run_seed, prefix), {TEST_SEED_SALT:#018x})"
        ),
        top_curricula: TOP_CURRICULA,
        bottom_curricula: BOTTOM_CURRICULA,
        ranking_rule: "mean over the grid budgets of the seed-mean train score, highest first; ties by the train score at the largest grid budget",
        jumpstart_episodes: config.jumpstart_episodes,
        bootstrap: format!(
            "paired by seed, 95% percentile bootstrap of the mean difference, {BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED:#018x}, no claim below {MIN_PAIRED_SEEDS} seeds"
        ),
        verification: config.verify.map(|verify| VerificationRecord {
            verify_seeds: verify.seeds,
            verify_candidates: verify.candidates,
            test_seed_rule: format!("mix_seed(run_seed, {VERIFY_TEST_SALT:#x} + j), j = 1..K"),
            train_seed_rule: format!("mix_seed(run_seed, {VERIFY_TRAIN_SALT:#x} + j), j = 1..K"),
            candidates: CANDIDATE_RULE,
        }),
    }
}

/// A number for a CSV field: empty when NaN.
fn number(value: f64) -> String {
    if value.is_nan() {
        String::new()
    } else {
        format!("{value}")
    }
}

fn optional(value: Option<f64>) -> String {
    value.map_or(String::new(), number)
}

fn stats(stats: &MeanStd) -> String {
    format!(
        "{},{},{}",
        number(stats.mean),
        number(stats.std),
        stats.count
    )
}

/// One CSV file's text.
struct Csv {
    text: String,
}

impl Csv {
    fn new(header: &str) -> Self {
        Csv {
            text: format!("{header}\n"),
        }
    }

    fn row(&mut self, fields: &[String]) {
        let _ = writeln!(self.text, "{}", fields.join(","));
    }
}

fn curriculum_names(report: &ExperimentReport, tasks: &[u16]) -> String {
    tasks
        .iter()
        .map(|&task| {
            report
                .config
                .run
                .task_set
                .source_names
                .get(task as usize)
                .cloned()
                .unwrap_or_else(|| task.to_string())
        })
        .collect::<Vec<_>>()
        .join(">")
}

/// Every CSV file: (file name, text).
pub fn csv_files(report: &ExperimentReport) -> Vec<(&'static str, String)> {
    let aggregates = &report.aggregates;
    let compared = generator_names(&report.config.compared);
    let top: Vec<&str> = aggregates
        .ranking
        .iter()
        .take(TOP_GENERATORS)
        .map(|ranked| ranked.generator.as_str())
        .collect();

    let mut table = Csv::new("generator,evaluations_mean,evaluations_std,seeds,percent_of_tree,tree_size,dissertation_count,dissertation_percent");
    for row in &aggregates.table_6_1 {
        table.row(&[
            row.generator.clone(),
            stats(&row.evaluations),
            number(row.percent_of_tree),
            row.tree_size.to_string(),
            optional(row.dissertation_count),
            optional(row.dissertation_percent),
        ]);
    }

    let mut utility =
        Csv::new("phase,category,source,source_name,utility_mean,utility_std,seeds,curricula_mean");
    for bar in &aggregates.source_utility {
        utility.row(&[
            bar.phase.name().into(),
            bar.category.into(),
            bar.source.to_string(),
            bar.source_name.clone(),
            stats(&bar.utility),
            number(bar.curricula.mean),
        ]);
    }

    let budget_header =
        "generator,phase,budget,on_grid,score_mean,score_std,seeds,evaluations_mean";
    let mut all = Csv::new(budget_header);
    let mut top_csv = Csv::new(&format!("rank,{budget_header}"));
    let mut compared_csv = Csv::new(budget_header);
    for curve in &aggregates.utility_vs_budget {
        for point in &curve.points {
            let fields = vec![
                curve.generator.clone(),
                curve.phase.name().into(),
                point.budget.to_string(),
                aggregates.grid_budgets.contains(&point.budget).to_string(),
                stats(&point.score),
                number(point.evaluations.mean),
            ];
            all.row(&fields);
            if let Some(rank) = top.iter().position(|name| *name == curve.generator) {
                let mut ranked = vec![(rank + 1).to_string()];
                ranked.extend(fields.iter().cloned());
                top_csv.row(&ranked);
            }
            if compared.contains(&curve.generator) {
                compared_csv.row(&fields);
            }
        }
    }

    let mut references = Csv::new("phase,reference,score_mean,score_std,seeds");
    for line in &aggregates.references {
        references.row(&[
            line.phase.name().into(),
            line.reference.into(),
            stats(&line.score),
        ]);
    }

    let mut ranking = Csv::new("rank,generator,train_area,train_final,test_area,test_final");
    for ranked in &aggregates.ranking {
        ranking.row(&[
            ranked.rank.to_string(),
            ranked.generator.clone(),
            number(ranked.train_area),
            number(ranked.train_final),
            number(ranked.test_area),
            number(ranked.test_final),
        ]);
    }

    let mut curves = Csv::new("series,episode,return_mean,return_std,seeds");
    for curve in &aggregates.learning_curves {
        for (episode, value) in curve.episodes.iter().enumerate() {
            curves.row(&[
                curve.series.clone(),
                (episode + 1).to_string(),
                stats(value),
            ]);
        }
    }

    let mut per_seed =
        Csv::new("seed,generator,budget,evaluations,curriculum,train_score,test_score");
    for seed in &report.seeds {
        for result in &seed.generators {
            for at in &result.at_budgets {
                per_seed.row(&[
                    seed.seed.to_string(),
                    result.generator.to_string(),
                    at.budget.to_string(),
                    at.evaluations.to_string(),
                    at.curriculum
                        .as_deref()
                        .map_or(String::new(), |tasks| curriculum_names(report, tasks)),
                    optional(at.train_score),
                    optional(at.test_score),
                ]);
            }
        }
    }

    let mut nodes =
        Csv::new("seed,curriculum,depth,train_score,test_score,cost,steps,episodes,test_steps");
    for seed in &report.seeds {
        for node in &seed.nodes {
            nodes.row(&[
                seed.seed.to_string(),
                curriculum_names(report, &node.curriculum),
                node.curriculum.len().to_string(),
                number(node.train_score),
                optional(node.test_score),
                node.cost.to_string(),
                node.steps.to_string(),
                node.episodes.to_string(),
                node.test_steps.to_string(),
            ]);
        }
    }

    let mut paired =
        Csv::new("quantity,better,first,second,mean_difference,ci_low,ci_high,seeds,verdict");
    for row in &aggregates.paired {
        paired.row(&[
            row.quantity.into(),
            row.better.into(),
            row.first.clone(),
            row.second.clone(),
            number(row.difference.mean),
            number(row.difference.low),
            number(row.difference.high),
            row.difference.seeds.to_string(),
            row.difference.verdict.phrase().into(),
        ]);
    }

    let mut ties = Csv::new("rank,generator,train_area,identical_to");
    for tied in &aggregates.ranking_ties {
        ties.row(&[
            tied.rank.to_string(),
            tied.generator.clone(),
            number(tied.train_area),
            tied.identical_to.join(" "),
        ]);
    }

    let mut capped = Csv::new(
        "seed,source_trainings,capped_trainings,nodes_with_capped_training,nodes,tested,test_from_store",
    );
    for seed in &report.seeds {
        capped.row(&[
            seed.seed.to_string(),
            seed.source_trainings.to_string(),
            seed.capped_trainings.to_string(),
            seed.nodes_with_capped_training.to_string(),
            seed.nodes.len().to_string(),
            seed.tested.to_string(),
            seed.test_hits.to_string(),
        ]);
    }

    let mut jumpstart = Csv::new("series,jumpstart_mean,jumpstart_std,seeds,episodes");
    for result in &aggregates.fixed_budget_results {
        if result.jumpstart.count > 0 {
            jumpstart.row(&[
                result.generator.clone(),
                stats(&result.jumpstart),
                report.config.jumpstart_episodes.to_string(),
            ]);
        }
    }
    for (name, value) in &aggregates.jumpstart_references {
        jumpstart.row(&[
            format!("({name} curriculum)"),
            stats(value),
            report.config.jumpstart_episodes.to_string(),
        ]);
    }

    let mut files = vec![
        ("table_6_1.csv", table.text),
        ("figure_6_3_source_utility.csv", utility.text),
        ("figure_6_4_top3.csv", top_csv.text),
        ("figure_6_5_6_7_compared.csv", compared_csv.text),
        ("figure_6_6_6_8_learning_curves.csv", curves.text),
        ("references.csv", references.text),
        ("generator_ranking.csv", ranking.text),
        ("utility_vs_budget.csv", all.text),
        ("per_seed_results.csv", per_seed.text),
        ("nodes.csv", nodes.text),
        ("paired_comparisons.csv", paired.text),
        ("ranking_with_ties.csv", ties.text),
        ("capped_trainings.csv", capped.text),
        ("jumpstart.csv", jumpstart.text),
    ];
    if let Some(verification) = &aggregates.verification {
        files.extend(verification_files(report, verification));
        let rules = &report.config.rules;
        if !rules.is_empty() {
            let rows = super::rule_comparison::rule_rows(verification, rules);
            files.push((
                "selection_rules.csv",
                super::rule_comparison::per_seed_csv(&rows, verification),
            ));
        }
    }
    files
}

/// The CSV files of the verified test scores (design.md §8), written only with `--verify-seeds`.
fn verification_files(
    report: &ExperimentReport,
    verification: &VerificationAggregate,
) -> Vec<(&'static str, String)> {
    let mut gain = Csv::new("series,share,share_low,share_high,seeds,verified_test_mean,verified_test_std,gap_mean,gap_low,gap_high,mismatch_mean,mismatch_low,mismatch_high,noise_mean,noise_low,noise_high,held_out_share,held_out_share_low,held_out_share_high");
    let interval = |value: &Interval| {
        format!(
            "{},{},{}",
            number(value.value),
            number(value.low),
            number(value.high)
        )
    };
    for row in &verification.rows {
        gain.row(&[
            row.series.clone(),
            interval(&row.share),
            row.seeds.to_string(),
            number(row.verified_test.mean),
            number(row.verified_test.std),
            interval(&row.gap),
            interval(&row.mismatch),
            interval(&row.noise),
            row.held_out_share
                .as_ref()
                .map_or_else(|| ",,".to_string(), interval),
        ]);
    }
    let mut per_seed =
        Csv::new("seed,series,curriculum,verified_answer,verified_empty,verified_best,verified_best_train,best,best_train");
    let mut candidates = Csv::new("seed,curriculum,roles,search_score,first_test_score,verified_test,verified_train,test_scores,train_scores");
    let join = |values: &[f64]| {
        values
            .iter()
            .map(|value| number(*value))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for seed in &report.seeds {
        let Some(verified) = &seed.verification else {
            continue;
        };
        let name = |index: usize| curriculum_names(report, &verified.candidates[index].curriculum);
        for row in &verification.rows {
            let Some(gain) = row.per_seed.iter().find(|gain| gain.seed == seed.seed) else {
                continue;
            };
            per_seed.row(&[
                seed.seed.to_string(),
                row.series.clone(),
                name(gain.candidate),
                number(gain.answer),
                number(gain.empty),
                number(gain.best),
                number(gain.best_train),
                name(verified.best),
                name(verified.best_train),
            ]);
        }
        for candidate in &verified.candidates {
            candidates.row(&[
                seed.seed.to_string(),
                curriculum_names(report, &candidate.curriculum),
                candidate.roles.join(" "),
                number(candidate.search_score),
                number(candidate.first_test_score),
                number(candidate.verified_test),
                number(candidate.verified_train),
                join(&candidate.test_scores),
                join(&candidate.train_scores),
            ]);
        }
    }
    vec![
        ("achievable_gain.csv", gain.text),
        ("verified_per_seed.csv", per_seed.text),
        ("verified_candidates.csv", candidates.text),
    ]
}

fn write(path: &Path, contents: &[u8]) -> Result<(), ExperimentError> {
    std::fs::write(path, contents).map_err(|source| ExperimentError::Output {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `experiment.json` and the CSV files into the configured directory; returns their paths.
pub fn write_output(report: &ExperimentReport) -> Result<Vec<PathBuf>, ExperimentError> {
    let directory = &report.config.output_dir;
    std::fs::create_dir_all(directory).map_err(|source| ExperimentError::Output {
        path: directory.clone(),
        source,
    })?;
    let file = ExperimentFile {
        format_version: EXPERIMENT_FILE_VERSION,
        settings: settings_record(&report.config),
        seconds: report.seconds,
        cpu_seconds: report.cpu_seconds,
        aggregates: &report.aggregates,
        seeds: &report.seeds,
    };
    let json_path = directory.join("experiment.json");
    write(
        &json_path,
        &serde_json::to_vec(&file).expect("plain data serialises"),
    )?;
    let mut paths = vec![json_path];
    for (name, text) in csv_files(report) {
        let path = directory.join(name);
        write(&path, text.as_bytes())?;
        paths.push(path);
    }
    let figures = write_figures(report, directory)?;
    paths.extend(figures.iter().map(|figure| directory.join(&figure.file)));
    let report_path = directory.join("report.md");
    write(&report_path, render_report(report, &figures).as_bytes())?;
    paths.push(report_path);
    Ok(paths)
}
