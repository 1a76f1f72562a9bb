//! `report.md`: what a reviewer reads. Its first section is the summary `cursus experiment` prints;
//! then the verdict on each of the dissertation's chapter-6 claims ([`super::claims`]), Table 6.1
//! beside the dissertation's numbers, every figure embedded (relative links to the SVG files beside
//! it, so it reads in a browser and in a markdown viewer), the paired comparisons, the ranking with
//! its ties, the jumpstart, the capped source trainings per seed, the settings and the run time;
//! with `--verify-seeds K ≥ 1`, section 10: the verified test scores (design.md §8), the share of
//! the achievable gain of each compared generator and the split of its gap, and with K ≥ 2 the
//! held-out reference and the noise floor.

use std::fmt::Write as _;

use super::claims::{claims, interval_text, ClaimVerdict};
use super::config::generator_names;
use super::figures::Figure;
use super::paired_statistics::{
    bootstrap_interval, Verdict, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, MIN_PAIRED_SEEDS,
};
use super::reference_noise::NoiseComponents;
use super::seed_report::{BOTTOM_CURRICULA, TOP_CURRICULA};
use super::seed_verification::{VERIFY_TEST_SALT, VERIFY_TRAIN_SALT};
use super::statistics::MeanStd;
use super::test_phase::TEST_SEED_SALT;
use super::verification_aggregate::{Interval, VerificationAggregate};
use super::ExperimentReport;

fn pm(stats: &MeanStd) -> String {
    if stats.count == 0 {
        "—".into()
    } else {
        format!("{:.2} ± {:.2}", stats.mean, stats.std)
    }
}

/// A markdown table: its header row, its separator row, one row per item of `rows` (a cell per
/// column), and the blank line that ends it.
fn table(md: &mut String, columns: &[&str], rows: impl IntoIterator<Item = Vec<String>>) {
    let _ = writeln!(md, "| {} |", columns.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(columns.len()));
    for row in rows {
        let _ = writeln!(md, "| {} |", row.join(" | "));
    }
    let _ = writeln!(md);
}

/// `1-50` for consecutive seeds, else the list.
pub fn seed_list(seeds: &[u64]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut index = 0;
    while index < seeds.len() {
        let start = index;
        while index + 1 < seeds.len() && seeds[index + 1] == seeds[index] + 1 {
            index += 1;
        }
        parts.push(if index > start {
            format!("{}-{}", seeds[start], seeds[index])
        } else {
            seeds[start].to_string()
        });
        index += 1;
    }
    parts.join(",")
}

fn verdict_words(first: &str, second: &str, better: &str, verdict: Verdict) -> String {
    let (higher, lower) = match verdict {
        Verdict::FirstHigher => (first, second),
        Verdict::SecondHigher => (second, first),
        _ => return verdict.phrase().to_string(),
    };
    if better == "higher" {
        format!("**{higher} better**")
    } else {
        format!("**{lower} better** (lower)")
    }
}

/// The report's markdown.
pub fn render_report(report: &ExperimentReport, figures: &[Figure]) -> String {
    let config = &report.config;
    let run = &config.run;
    let aggregates = &report.aggregates;
    let domain = run.task_set.kind.name();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Chapter 6 reproduction: {domain}, {} seeds\n",
        report.seeds.len()
    );
    let _ = writeln!(
        md,
        "Experiment `{}`, written by `cursus experiment`. Dissertation: Dunn (2021), *Efficient Curriculum Generation*, chapter 6; protocol: design.md §8 (`docs/experiments.md`).\n",
        config.id
    );

    let _ = writeln!(md, "## 1. Summary\n\n```text\n{report}```\n");

    let _ = writeln!(md, "## 2. The dissertation's claims\n");
    let _ = writeln!(
        md,
        "A claim that one generator beats another counts as reproduced only when the 95 % bootstrap interval of the per-seed difference (paired by seed: every generator of a seed replays the same tree) excludes 0; with fewer than {MIN_PAIRED_SEEDS} seeds no difference is called.\n"
    );
    let all_claims = claims(report);
    table(
        &mut md,
        &["where", "claim", "measured here", "verdict"],
        all_claims.iter().map(|claim| {
            vec![
                claim.source.to_string(),
                format!("“{}”", claim.quote),
                claim.measured.replace('|', "\\|"),
                format!("**{}**", claim.verdict.phrase()),
            ]
        }),
    );
    let tally: Vec<String> = ClaimVerdict::ALL
        .iter()
        .map(|&verdict| {
            let count = all_claims
                .iter()
                .filter(|claim| claim.verdict == verdict)
                .count();
            format!("{count} {}", verdict.phrase())
        })
        .collect();
    let _ = writeln!(md, "{}.\n", tally.join(", "));

    let _ = writeln!(
        md,
        "## 3. Table 6.1: evaluations until the estimated best was found\n"
    );
    let table_6_1 = aggregates.table_6_1.iter().map(|row| {
        let results = || {
            report
                .seeds
                .iter()
                .filter_map(|seed| seed.generator(&row.generator))
        };
        let values: Vec<f64> = results()
            .map(|result| result.evaluations_until_best as f64)
            .collect();
        let interval = if values.is_empty() {
            "—".to_string()
        } else {
            let (low, high) = bootstrap_interval(&values);
            format!("[{low:.1}, {high:.1}]")
        };
        let cost = MeanStd::of(results().map(|result| result.cost_until_best as f64));
        let dissertation = match (row.dissertation_count, row.dissertation_percent) {
            (Some(count), Some(percent)) => format!("{count:.2} ({percent:.2} %)"),
            _ => "—".into(),
        };
        vec![
            row.generator.clone(),
            pm(&row.evaluations),
            interval,
            format!("{:.1} %", row.percent_of_tree),
            dissertation,
            pm(&cost),
        ]
    });
    let share = format!("% of {}", aggregates.tree_size);
    let budget = format!("budget until best ({})", run.unit.name());
    table(
        &mut md,
        &[
            "generator",
            "ours: mean ± std",
            "95 % interval of the mean",
            &share,
            "dissertation",
            &budget,
        ],
        table_6_1,
    );

    let _ = writeln!(md, "## 4. Figures\n");
    for figure in figures {
        let _ = writeln!(
            md,
            "### Figure {}\n\n![{}]({})\n\n{}\n",
            figure.number, figure.caption, figure.file, figure.caption
        );
    }

    let _ = writeln!(md, "## 5. Paired comparisons of the compared generators\n");
    let _ = writeln!(
        md,
        "Difference = first − second per seed; mean and 95 % percentile bootstrap interval ({BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED:#018x}). Areas are the mean over the grid budgets of the returned curriculum's score.\n"
    );
    table(
        &mut md,
        &[
            "quantity",
            "first",
            "second",
            "mean difference [95 % interval]",
            "verdict",
        ],
        aggregates.paired.iter().map(|row| {
            vec![
                format!("{} ({} is better)", row.quantity, row.better),
                row.first.clone(),
                row.second.clone(),
                interval_text(&row.difference),
                verdict_words(&row.first, &row.second, row.better, row.difference.verdict),
            ]
        }),
    );

    let _ = writeln!(md, "## 6. All generators ranked, ties stated\n");
    let _ = writeln!(
        md,
        "By the per-seed train-phase utility area (mean over the grid budgets), highest first. Generators whose per-seed areas are identical on every seed share a rank: they are tied, and the order within a tie means nothing (figure 6.4's top 3 and `generator_ranking.csv` break such ties by `Generator::all()` order).\n"
    );
    table(
        &mut md,
        &["rank", "generator", "train area", "identical to"],
        aggregates.ranking_ties.iter().map(|tied| {
            vec![
                tied.rank.to_string(),
                tied.generator.clone(),
                format!("{:.3}", tied.train_area),
                tied.identical_to.join(", "),
            ]
        }),
    );

    if !aggregates.jumpstart_references.is_empty() {
        let _ = writeln!(
            md,
            "## 7. Jumpstart (Eq. 3.2), beside regret\n\nMean return of the first {} test episodes, of the curriculum returned at the fixed budget {} {}; the test score (regret metric, g = 0) beside it.\n",
            config.jumpstart_episodes,
            config.fixed_budget,
            run.unit.name()
        );
        let generators = aggregates.fixed_budget_results.iter().map(|result| {
            vec![
                result.generator.clone(),
                pm(&result.jumpstart),
                pm(&result.test),
            ]
        });
        let references = aggregates.jumpstart_references.iter().map(|(name, value)| {
            let test = aggregates
                .references
                .iter()
                .find(|line| {
                    line.phase == super::seed_report::Phase::Test && line.reference == name.as_str()
                })
                .map_or("—".to_string(), |line| pm(&line.score));
            vec![format!("({name} test-phase curriculum)"), pm(value), test]
        });
        table(
            &mut md,
            &["curriculum", "jumpstart", "test score"],
            generators.chain(references),
        );
    }

    let _ = writeln!(
        md,
        "## 8. Source trainings that hit the episode cap\n\nOne source training = one configuration of a node's appended task trained to convergence (design.md §9.4); capped = it reached the episode cap ({} episodes) before converging.\n",
        run.settings.convergence.max_episodes
    );
    table(
        &mut md,
        &[
            "seed",
            "source trainings",
            "capped",
            "nodes with a capped training",
        ],
        report.seeds.iter().map(|seed| {
            vec![
                seed.seed.to_string(),
                seed.source_trainings.to_string(),
                seed.capped_trainings.to_string(),
                format!(
                    "{} of {}",
                    seed.nodes_with_capped_training,
                    seed.nodes.len()
                ),
            ]
        }),
    );

    let _ = writeln!(md, "## 9. Settings and run time\n");
    let settings: Vec<(&str, String)> = vec![
        ("domain", domain.to_string()),
        (
            "task set",
            format!("{} (digest {})", run.task_set.origin, run.task_set.digest),
        ),
        ("sources", run.task_set.source_names.join(", ")),
        ("max curriculum length L", run.max_length.to_string()),
        ("tree size", aggregates.tree_size.to_string()),
        ("seeds", format!("{} ({})", seed_list(&config.seeds), config.seeds.len())),
        ("generators", config.generators.len().to_string()),
        ("compared", generator_names(&config.compared).join(", ")),
        ("budget unit", run.unit.name().to_string()),
        (
            "budget grid",
            aggregates
                .grid_budgets
                .iter()
                .map(|b| b.to_string())
                .collect::<Vec<_>>()
                .join(", "),
        ),
        (
            "fixed budget (figs. 6.6/6.8)",
            format!("{} {}", config.fixed_budget, run.unit.name()),
        ),
        (
            "E (train-phase episodes per target training task)",
            run.settings.target_episodes.to_string(),
        ),
        (
            "E_test (test-phase episodes per target test task)",
            run.settings.test_episodes.to_string(),
        ),
        ("jumpstart N", config.jumpstart_episodes.to_string()),
        (
            "test seed",
            format!("mix_seed(node_seed(run_seed, prefix), {TEST_SEED_SALT:#018x})"),
        ),
        (
            "figure 6.3 categories",
            format!("all, top {TOP_CURRICULA}, bottom {BOTTOM_CURRICULA}"),
        ),
        (
            "statistics",
            format!("mean ± sample std (n − 1); paired 95 % bootstrap, {BOOTSTRAP_RESAMPLES} resamples; no claim below {MIN_PAIRED_SEEDS} seeds"),
        ),
        ("workers", run.workers.to_string()),
        (
            "nodes trained / from the cache",
            format!(
                "{} / {}",
                report.trained(),
                report.seeds.iter().map(|s| s.cache_hits).sum::<usize>()
            ),
        ),
        (
            "test phases computed / from the test-phase store",
            format!(
                "{} / {}",
                report.seeds.iter().map(|s| s.tested).sum::<usize>(),
                report.seeds.iter().map(|s| s.test_hits).sum::<usize>()
            ),
        ),
        (
            "wall time",
            format!(
                "{:.1} s{} (tree {:.1} s, replays {:.1} s, test phase {:.1} s, summed over seeds)",
                report.seconds,
                report
                    .cpu_seconds
                    .map_or_else(String::new, |cpu| format!(", {cpu:.1} CPU-s in this process")),
                report.seeds.iter().map(|s| s.seconds.tree).sum::<f64>(),
                report.seeds.iter().map(|s| s.seconds.replay).sum::<f64>(),
                report.seeds.iter().map(|s| s.seconds.test).sum::<f64>()
            ),
        ),
    ];
    let mut settings = settings;
    if let Some(verify) = config.verify {
        settings.push((
            "verified test scores",
            format!(
                "K = {} fresh seeds, M = {}; test seed mix_seed(run_seed, {VERIFY_TEST_SALT:#x} + j), training seed mix_seed(run_seed, {VERIFY_TRAIN_SALT:#x} + j), j = 1..K; {:.1} s summed over seeds",
                verify.seeds,
                verify.candidates,
                report
                    .seeds
                    .iter()
                    .filter_map(|seed| seed.verification.as_ref())
                    .map(|verification| verification.seconds)
                    .sum::<f64>()
            ),
        ));
    }
    table(
        &mut md,
        &["setting", "value"],
        settings
            .into_iter()
            .map(|(name, value)| vec![name.to_string(), value]),
    );
    if let Some(verification) = &aggregates.verification {
        verification_section(&mut md, report, verification);
        let rules = &report.config.rules;
        if !rules.is_empty() {
            let rows = super::rule_comparison::rule_rows(verification, rules);
            md.push_str(&super::rule_comparison::report_section(
                &rows,
                rules,
                verification.noise.as_ref(),
            ));
            md.push('\n');
        }
    }
    let _ = writeln!(
        md,
        "The data behind every number: `experiment.json` and the CSV files beside this report (`docs/experiments.md` lists their columns)."
    );
    md
}

/// `0.623 [0.512, 0.731]`.
pub fn share_text(share: &Interval) -> String {
    if share.value.is_nan() {
        "—".into()
    } else {
        format!("{:.3} [{:.3}, {:.3}]", share.value, share.low, share.high)
    }
}

/// `+1234.5 [1000.2, 1500.9]`.
fn mean_text(value: &Interval) -> String {
    if value.value.is_nan() {
        "—".into()
    } else {
        format!("{:+.1} [{:.1}, {:.1}]", value.value, value.low, value.high)
    }
}

/// Section 10's paragraph on the held-out reference and the noise floor (K ≥ 2, design.md §8).
fn held_out_paragraph(
    md: &mut String,
    verification: &VerificationAggregate,
    held_out: &MeanStd,
    noise: &NoiseComponents,
) {
    let in_sample = verification.best.mean - verification.empty.mean;
    let _ = writeln!(
        md,
        "**How much of V(B) is B's luck.** The held-out best B₋ⱼ is chosen on the other K − 1 re-tests and scored by re-test j alone (design.md §8): its gain over the empty curriculum is H = {:.1} per seed on average, against V(B) − V(empty) = {:.1}; the true achievable gain lies between, so a share against V(B) errs low and one against H errs high (second column). Within a seed, one re-test has noise σ_e = {:.1} (after the round effect that the common random numbers share), while the non-empty candidates' true test scores spread by σ_c = {:.1}. With K = {} re-tests over {} seeds, a paired comparison of two answers detects a true difference of about {:.1} (80 % power, 5 % level: 2.8·√(2/K)·σ_e/√n); to detect σ_c it would need K ≈ {}.\n",
        held_out.mean,
        in_sample,
        noise.retest_sd,
        noise.candidate_sd,
        noise.verify_seeds,
        noise.seeds,
        noise.detectable_difference,
        if noise.seeds_for_candidate_sd.is_finite() {
            format!("{:.0}", noise.seeds_for_candidate_sd.ceil())
        } else {
            "∞ (no spread measured)".to_string()
        },
    );
}

/// Section 10: the verified test scores (design.md §8), only with `--verify-seeds K ≥ 1`.
fn verification_section(
    md: &mut String,
    report: &ExperimentReport,
    verification: &VerificationAggregate,
) {
    let config = &report.config;
    let m = verification.verify_candidates;
    let _ = writeln!(
        md,
        "## 10. Verified test scores: share of the achievable gain\n\nPer seed, each compared generator's answer at the fixed budget ({} {}), the empty curriculum, the top M = {m} curricula by the first test phase and the top {m} by search score ({:.1} candidates per seed on average) were tested again with K = {} fresh test seeds, `mix_seed(run_seed, {VERIFY_TEST_SALT:#x} + j)`, common to the seed's candidates and used by no search or first test phase, and re-scored on the target training tasks with K fresh seeds, `mix_seed(run_seed, {VERIFY_TRAIN_SALT:#x} + j)`. V = the mean of the K re-tests; B = the verified best (highest V), T = the candidate of highest verified training score. Share of the achievable gain = Σ_s (V(answer) − V(empty)) / Σ_s (V(B) − V(empty)), 95 % bootstrap interval resampling seeds (paired, {BOOTSTRAP_RESAMPLES} resamples). B is the maximum of noisy means, biased upwards, so shares err low (with K ≥ 2 the paragraph below says by how much).\n",
        config.fixed_budget,
        config.run.unit.name(),
        verification.candidates.mean,
        verification.verify_seeds,
    );
    let held_out = verification
        .held_out_gain
        .as_ref()
        .zip(verification.noise.as_ref());
    if let Some((held_out, noise)) = held_out {
        held_out_paragraph(md, verification, held_out, noise);
    }
    let mut columns = vec!["", "value [95 % interval]"];
    if held_out.is_some() {
        columns.push("against the held-out best (errs high)");
    }
    columns.push("seeds");
    table(
        md,
        &columns,
        verification.rows.iter().map(|row| {
            let mut cells = vec![
                format!("share of the achievable gain: {}", row.series),
                share_text(&row.share),
            ];
            if held_out.is_some() {
                cells.push(
                    row.held_out_share
                        .as_ref()
                        .map_or_else(|| "—".into(), share_text),
                );
            }
            cells.push(row.seeds.to_string());
            cells
        }),
    );
    let _ = writeln!(
        md,
        "The gap to the verified best, V(B) − V(answer), splits into the train/test mismatch V(B) − V(T) (even a noise-free search on the target training tasks would pick T) and the noise V(T) − V(answer) (the search's noisy scores picked another curriculum than T); means over seeds with 95 % bootstrap intervals.\n"
    );
    table(
        md,
        &[
            "series",
            "verified test score",
            "gap to the verified best",
            "train/test mismatch V(B) − V(T)",
            "noise V(T) − V(answer)",
        ],
        verification.rows.iter().map(|row| {
            vec![
                row.series.clone(),
                pm(&row.verified_test),
                mean_text(&row.gap),
                mean_text(&row.mismatch),
                mean_text(&row.noise),
            ]
        }),
    );
    let (computed, from_store) = report
        .seeds
        .iter()
        .filter_map(|seed| seed.verification.as_ref())
        .fold((0, 0), |(c, s), v| (c + v.computed, s + v.from_store));
    table(
        md,
        &["reference", "value"],
        [
            vec!["verified best V(B)".to_string(), pm(&verification.best)],
            vec![
                "verified empty V(empty)".to_string(),
                pm(&verification.empty),
            ],
            vec!["V(T)".to_string(), pm(&verification.best_train)],
            vec![
                "the first test phase's best, its in-seed score (the unverified reference)"
                    .to_string(),
                pm(&verification.first_test_best_in_seed),
            ],
            vec![
                "rank of B by the first test phase".to_string(),
                format!(
                    "mean {:.1}, largest {}; outside the top M = {m} in {} of {} seeds",
                    verification.best_first_test_rank.mean,
                    verification.best_first_test_rank_max,
                    verification.best_outside_top_test,
                    verification.best_first_test_rank.count
                ),
            ],
            vec![
                "re-tests and re-scorings computed / from the store".to_string(),
                format!("{computed} / {from_store}"),
            ],
        ],
    );
    let _ = writeln!(
        md,
        "Per seed: `verified_per_seed.csv` (V(answer), V(empty), V(B), V(T) of every series) and `verified_candidates.csv` (every candidate's K re-tests and re-scorings); over seeds: `achievable_gain.csv`.\n"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_are_compact() {
        assert_eq!(seed_list(&[1, 2, 3, 7, 9, 10]), "1-3,7,9-10");
        assert_eq!(seed_list(&[5]), "5");
        assert_eq!(seed_list(&[]), "");
    }

    #[test]
    fn verdicts_name_the_better_generator() {
        assert_eq!(
            verdict_words("A", "B", "lower", Verdict::FirstHigher),
            "**B better** (lower)"
        );
        assert_eq!(
            verdict_words("A", "B", "higher", Verdict::FirstHigher),
            "**A better**"
        );
        assert_eq!(
            verdict_words("A", "B", "higher", Verdict::Identical),
            "identical on every seed"
        );
    }
}
