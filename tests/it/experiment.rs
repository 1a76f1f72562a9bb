//! `cursus experiment` end to end: on the synthetic domain (no test phase) and on Block Dude with
//! three sources (a 16-node tree, short test phase): every generator's trace covers the whole tree;
//! evaluations-until-best is the position of the tree's best node in the trace; every returned
//! curriculum fits its budget and is the best within it; aggregates equal hand-computed means; a
//! second run trains nothing; the CSV files are written with their headers.

use cursus_common::registry::DomainKind;
use cursus_common::settings::EvaluationSettings;
use cursus_coordinator::run_config::RunOptions;
use cursus_lab::experiment::statistics::MeanStd;
use cursus_lab::experiment::{
    run_experiment, ExperimentConfig, ExperimentOptions, ExperimentReport,
};

use crate::support;
use crate::support::assert_contains_each;

fn config(run: RunOptions, options: ExperimentOptions) -> ExperimentConfig {
    ExperimentConfig::resolve(run, options).unwrap()
}

fn run(config: &ExperimentConfig) -> ExperimentReport {
    tokio::runtime::Runtime::new()
        .unwrap()
        .block_on(run_experiment(config))
        .unwrap()
}

fn synthetic(dir: &std::path::Path, seeds: &str) -> ExperimentConfig {
    config(
        RunOptions {
            domain: Some("synthetic".into()),
            workers: Some(2),
            cache_dir: Some(dir.join("cache")),
            ..Default::default()
        },
        ExperimentOptions {
            seeds: Some(seeds.into()),
            output: Some(dir.join("out")),
            ..Default::default()
        },
    )
}

/// Block Dude with three sources (a 16-node tree), short learning and test phases of
/// `target_episodes` and `test_episodes`, two workers, `seeds`, a fixed budget of 2k steps and
/// `options` for the rest.
fn block_dude_three_sources(
    dir: &std::path::Path,
    target_episodes: u64,
    test_episodes: u64,
    options: ExperimentOptions,
) -> ExperimentConfig {
    let mut evaluation = EvaluationSettings::default_for(DomainKind::BlockDude);
    evaluation.test_episodes = test_episodes;
    evaluation.target_episodes = target_episodes;
    config(
        RunOptions {
            sources: Some(vec!["4".into(), "pit_min".into(), "step".into()]),
            workers: Some(2),
            cache_dir: Some(dir.join("cache")),
            evaluation: Some(evaluation.into()),
            ..Default::default()
        },
        ExperimentOptions {
            fixed_budget: Some("2k".into()),
            output: Some(dir.join("out")),
            ..options
        },
    )
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn synthetic_traces_cover_the_tree_and_results_respect_budgets() {
    let dir = tempfile::tempdir().unwrap();
    let config = synthetic(dir.path(), "1-3");
    let report = run(&config);
    let tree_size = report.aggregates.tree_size;
    assert_eq!(tree_size, 86);
    assert_eq!(report.trained(), 3 * 86);
    assert_eq!(report.aggregates.grid_budgets.len(), 20);
    for seed in &report.seeds {
        assert_eq!(seed.nodes.len(), tree_size);
        assert_eq!(seed.generators.len(), 25);
        let best_score = seed
            .nodes
            .iter()
            .map(|node| node.train_score)
            .fold(f64::NEG_INFINITY, f64::max);
        let node_score = |tasks: &[u16]| {
            seed.nodes
                .iter()
                .find(|node| node.curriculum == tasks)
                .unwrap()
                .train_score
        };
        assert_eq!(node_score(&seed.estimated_best), best_score);
        for result in &seed.generators {
            // The trace ends with the whole tree, at the tree's total cost.
            assert_eq!(result.evaluations, tree_size, "{}", result.generator);
            assert_eq!(result.total_cost, seed.tree_cost);
            assert!(result.evaluations_until_best >= 1);
            for at in &result.at_budgets {
                let Some(curriculum) = &at.curriculum else {
                    continue;
                };
                // Budget respected and best within it: replay the committed order from nodes.csv data.
                assert!(at.evaluations >= 1 && at.evaluations <= tree_size);
                assert_eq!(at.train_score, Some(node_score(curriculum)));
                assert!(at.train_score.unwrap() <= best_score);
            }
            // At the largest grid budget (≥ the tree's cost) the generator returns the tree's best.
            let last = result.at_budgets.iter().max_by_key(|at| at.budget).unwrap();
            if last.budget >= seed.tree_cost {
                assert_eq!(last.train_score, Some(best_score));
                assert_eq!(last.evaluations, tree_size);
            }
        }
    }
    // No test phase on the synthetic domain: no test references, a note in the summary.
    assert!(report
        .aggregates
        .references
        .iter()
        .all(|line| line.phase.name() == "train"));
    assert!(report.to_string().contains("no target test tasks"));
}

#[test]
fn evaluations_until_best_and_budgets_match_a_direct_replay() {
    use cursus_cache::PolicyCache;
    use cursus_common::node_result::BudgetUnit;
    use cursus_common::task_set::TaskSet;
    use cursus_coordinator::driver::{run_search, SpeculationPolicy};
    use cursus_lab::local_search::LocalSearch;
    use cursus_search::SearchSpec;

    let dir = tempfile::tempdir().unwrap();
    let config = synthetic(dir.path(), "4");
    let report = run(&config);
    let seed = &report.seeds[0];
    // Replay two generators directly against the same cache and check the experiment's numbers.
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let task_set = TaskSet::shipped(DomainKind::Synthetic);
    let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
    let cache = PolicyCache::open(&dir.path().join("cache")).unwrap();
    let local = LocalSearch::new(&task_set, &settings, 1);
    let context = local.context(&cache, "test");
    for name in [
        "SourceTaskUtilityLazyDFS",
        "RegretBeamSearch",
        "PolicyChangeDFS",
    ] {
        let spec = SearchSpec {
            generator: name.parse().unwrap(),
            max_length: 3,
            budget: None,
            unit: BudgetUnit::Steps,
            run_seed: 4,
        };
        let outcome = runtime
            .block_on(run_search(&context, &spec, SpeculationPolicy::OFF, |_| {}))
            .unwrap()
            .outcome;
        assert_eq!(outcome.trained, 0, "the replay trains nothing");
        let best_tasks = &seed.estimated_best;
        let position = outcome
            .committed
            .iter()
            .position(|node| node.node.tasks() == best_tasks.as_slice())
            .unwrap()
            + 1;
        let result = seed
            .generators
            .iter()
            .find(|result| result.generator.to_string() == name)
            .unwrap();
        assert_eq!(result.evaluations_until_best, position, "{name}");
        for at in &result.at_budgets {
            let within: Vec<&cursus_coordinator::driver::CommittedNode> = outcome
                .committed
                .iter()
                .take_while(|node| node.cumulative_cost <= at.budget)
                .collect();
            assert_eq!(at.evaluations, within.len());
            // The best of the prefix, ties to the earlier evaluation.
            let best = within.iter().fold(
                None,
                |best: Option<&cursus_coordinator::driver::CommittedNode>, node| match best {
                    Some(b) if b.result.score >= node.result.score => Some(b),
                    _ => Some(*node),
                },
            );
            assert_eq!(
                at.curriculum.as_deref(),
                best.map(|node| node.node.tasks()),
                "{name} at {}",
                at.budget
            );
            if let Some(best) = best {
                assert!(best.cumulative_cost <= at.budget);
            }
        }
    }
}

#[test]
fn aggregates_are_the_hand_computed_means_and_a_second_run_trains_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let config = synthetic(dir.path(), "1,2");
    let first = run(&config);
    assert_eq!(first.trained(), 2 * 86);
    let second = run(&config);
    assert_eq!(second.trained(), 0, "the trees come from the cache");
    assert_eq!(
        second.seeds,
        first
            .seeds
            .iter()
            .map(|seed| {
                let mut seed = seed.clone();
                seed.trained = 0;
                seed.cache_hits = 86;
                seed.seconds = second
                    .seeds
                    .iter()
                    .find(|s| s.seed == seed.seed)
                    .unwrap()
                    .seconds;
                seed
            })
            .collect::<Vec<_>>()
    );

    let [a, b] = [&first.seeds[0], &first.seeds[1]];
    let row = first
        .aggregates
        .table_6_1
        .iter()
        .find(|row| row.generator == "RegretBeamSearch")
        .unwrap();
    let until = |seed: &cursus_lab::experiment::SeedReport| {
        seed.generators
            .iter()
            .find(|g| g.generator.to_string() == "RegretBeamSearch")
            .unwrap()
            .evaluations_until_best as f64
    };
    let (x, y) = (until(a), until(b));
    assert!(close(row.evaluations.mean, (x + y) / 2.0));
    assert!(close(row.evaluations.std, (x - y).abs() / 2f64.sqrt()));
    assert!(close(row.percent_of_tree, 100.0 * (x + y) / 2.0 / 86.0));

    let best = |seed: &cursus_lab::experiment::SeedReport| seed.references[0].best.score;
    let line = first
        .aggregates
        .references
        .iter()
        .find(|line| line.reference == "best")
        .unwrap();
    assert_eq!(line.score, MeanStd::of([best(a), best(b)]));
    assert!(close(line.score.mean, (best(a) + best(b)) / 2.0));

    // Figure 6.3, "all" category: mean over seeds of the mean score of curricula containing source 0.
    let utility = |seed: &cursus_lab::experiment::SeedReport| {
        let scores: Vec<f64> = seed
            .nodes
            .iter()
            .filter(|node| node.curriculum.contains(&0))
            .map(|node| node.train_score)
            .collect();
        scores.iter().sum::<f64>() / scores.len() as f64
    };
    let bar = first
        .aggregates
        .source_utility
        .iter()
        .find(|bar| bar.category == "all" && bar.source == 0)
        .unwrap();
    assert!(close(bar.utility.mean, (utility(a) + utility(b)) / 2.0));
    // 5 sources, L = 3: curricula containing task 0 = 1 (length 1) + 2·4 (length 2) + 3·4·3 (length 3).
    assert_eq!(bar.curricula.mean, (1 + 2 * 4 + 3 * 4 * 3) as f64);

    // The ranking is sorted by the documented rule.
    let areas: Vec<f64> = first
        .aggregates
        .ranking
        .iter()
        .map(|r| r.train_area)
        .collect();
    assert!(areas.windows(2).all(|pair| pair[0] >= pair[1]), "{areas:?}");

    // Files: the JSON and every CSV with its header.
    let out = dir.path().join("out");
    let json = support::results(&out.join("experiment.json"));
    assert_eq!(json["settings"]["seeds"], serde_json::json!([1, 2]));
    assert_eq!(json["seeds"].as_array().unwrap().len(), 2);
    let table = std::fs::read_to_string(out.join("table_6_1.csv")).unwrap();
    assert!(table.starts_with("generator,evaluations_mean,"));
    assert_eq!(table.lines().count(), 1 + 25);
    let top = std::fs::read_to_string(out.join("figure_6_4_top3.csv")).unwrap();
    assert_eq!(
        top.lines().count(),
        1 + 3 * 21,
        "3 generators × (20 grid + fixed budget)"
    );
}

#[test]
fn block_dude_with_three_sources_has_a_test_phase_and_learning_curves() {
    let dir = tempfile::tempdir().unwrap();
    let options = ExperimentOptions {
        seeds: Some("1-2".into()),
        ..Default::default()
    };
    let config = block_dude_three_sources(dir.path(), 40, 50, options);
    let report = run(&config);
    assert_eq!(report.aggregates.tree_size, 16);
    for seed in &report.seeds {
        assert!(seed.nodes.iter().all(|node| node.test_score.is_some()));
        let series: Vec<&str> = seed
            .learning_curves
            .iter()
            .map(|c| c.series.as_str())
            .collect();
        assert!(
            series.contains(&"untrained") && series.contains(&"worst"),
            "{series:?}"
        );
        assert!(seed
            .learning_curves
            .iter()
            .all(|curve| curve.curve.len() == 50));
        let untrained = seed
            .learning_curves
            .iter()
            .find(|curve| curve.series == "untrained")
            .unwrap();
        assert!(untrained.curriculum.is_empty());
        // A returned curriculum's test score is that node's test score.
        for result in &seed.generators {
            for at in &result.at_budgets {
                if let Some(curriculum) = &at.curriculum {
                    let node = seed
                        .nodes
                        .iter()
                        .find(|n| &n.curriculum == curriculum)
                        .unwrap();
                    assert_eq!(at.test_score, node.test_score);
                }
            }
        }
    }
    let test_lines: Vec<_> = report
        .aggregates
        .references
        .iter()
        .filter(|line| line.phase.name() == "test")
        .collect();
    assert_eq!(test_lines.len(), 4);
    let curves = &report.aggregates.learning_curves;
    assert!(curves
        .iter()
        .any(|curve| curve.series == "untrained" && curve.episodes.len() == 50));
    let summary = report.to_string();
    assert!(
        summary.contains("Table 6.1") && summary.contains("387.64 (66.15%)"),
        "{summary}"
    );
    let csv =
        std::fs::read_to_string(dir.path().join("out/figure_6_6_6_8_learning_curves.csv")).unwrap();
    assert!(csv.starts_with("series,episode,return_mean,return_std,seeds\n"));
    assert!(csv.contains("\nuntrained,1,"));
}

/// The quick profile (Block Dude, 3 sources, 5 seeds, short phases, small grid): every figure is an
/// SVG drawn by plotters, `report.md` embeds them and carries Table 6.1 with the dissertation's
/// numbers, the claims with verdicts, the paired comparisons and the capped trainings; a rerun
/// reads every test phase from the store (0 tested) and reproduces the report byte for byte but
/// for the wall times.
#[test]
fn the_quick_profile_writes_every_figure_and_the_report_and_a_rerun_reads_the_test_phase() {
    let dir = tempfile::tempdir().unwrap();
    let options = ExperimentOptions {
        seeds: Some("1-5".into()),
        budgets: Some("500,1000,2000,4000".into()),
        ..Default::default()
    };
    let config = block_dude_three_sources(dir.path(), 30, 40, options);
    let first = run(&config);
    let tree = first.aggregates.tree_size;
    assert_eq!(tree, 16);
    assert!(first
        .seeds
        .iter()
        .all(|seed| seed.tested == tree && seed.test_hits == 0));
    let out = dir.path().join("out");
    let report_md = std::fs::read_to_string(out.join("report.md")).unwrap();
    // Block Dude's figures are 6.3, 6.4, 6.5 and 6.6 (6.7/6.8 are KeyCorridor's).
    for file in [
        "figure_6_3_source_utility.svg",
        "figure_6_4_top3.svg",
        "figure_6_5_compared.svg",
        "figure_6_6_learning_curves.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(file)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{file}"
        );
        assert!(svg.contains("<text"), "{file} has axis labels");
        support::svg::assert_readable(file, &svg);
        assert!(
            report_md.contains(&format!("]({file})")),
            "report embeds {file}"
        );
    }
    let utility = std::fs::read_to_string(out.join("figure_6_5_compared.svg")).unwrap();
    // Figure 6.5's labels.
    assert_contains_each(
        &utility,
        &[
            "training budget (episodes)",
            "SourceTaskUtilityLazyDFS",
            "PolicyChangeLazyDFS",
            "best curriculum",
            "worst curriculum",
            "empty curriculum",
        ],
    );
    assert!(report_md.starts_with("# Chapter 6 reproduction: blockdude, 5 seeds"));
    let summary = first.to_string();
    assert!(
        report_md.contains(&summary),
        "the summary is the report's first section"
    );
    assert_contains_each(
        &report_md,
        &[
            "| SourceTaskUtilityLazyDFS |",
            "387.64 (66.15 %)",
            "“our algorithm requires the smallest training budget",
            "## 5. Paired comparisons",
            "## 6. All generators ranked, ties stated",
            "## 8. Source trainings that hit the episode cap",
            "jumpstart",
        ],
    );
    let verdicts = [
        "**reproduced**",
        "**not reproduced**",
        "**inconclusive**",
        "**not testable here**",
    ];
    assert!(verdicts.iter().any(|verdict| report_md.contains(verdict)));
    let paired = std::fs::read_to_string(out.join("paired_comparisons.csv")).unwrap();
    // 4 compared generators: 6 pairs × 7 quantities.
    assert_eq!(paired.lines().count(), 1 + 6 * 7);
    let capped = std::fs::read_to_string(out.join("capped_trainings.csv")).unwrap();
    assert_eq!(capped.lines().count(), 1 + 5);
    // 15 non-root nodes, one configuration each.
    assert!(capped.lines().nth(1).unwrap().starts_with("1,15,"));

    // Its learning steps: the tree's are nodes.csv's steps summed; the test phase had some.
    let node_steps: u64 = csv_rows(&out.join("nodes.csv"))
        .iter()
        .map(|row| row["steps"].parse::<u64>().unwrap())
        .sum();
    let tree_steps: u64 = first.seeds.iter().map(|seed| seed.tree_steps).sum();
    let test_steps: u64 = first.seeds.iter().map(|seed| seed.test_steps).sum();
    assert_eq!(tree_steps, node_steps);
    assert!(test_steps > 0);
    assert!(first.to_string().contains(&format!(
        "learning steps over the whole tree: {tree_steps} in the evaluations, {test_steps} in the test phase"
    )));
    // The CPU-seconds it used (issue 25: the study's projection is checked against them).
    let cpu = first
        .cpu_seconds
        .expect("Linux has CLOCK_PROCESS_CPUTIME_ID");
    assert!(cpu > 0.0, "{cpu}");
    assert!(first
        .to_string()
        .contains(&format!(", {cpu:.1} CPU-s in this process")));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("experiment.json")).unwrap())
            .unwrap();
    assert_eq!(json["cpu_seconds"].as_f64(), Some(cpu));

    let second = run(&config);
    assert_eq!(second.trained(), 0);
    assert!(second
        .seeds
        .iter()
        .all(|seed| seed.tested == 0 && seed.test_hits == tree));
    for (a, b) in first.seeds.iter().zip(&second.seeds) {
        assert_eq!(a.nodes, b.nodes, "stored test phases equal computed ones");
        assert_eq!(a.learning_curves, b.learning_curves);
    }
    // Compared as JSON: NaN (a missing value) is written as null and compares equal.
    assert_eq!(
        serde_json::to_string(&first.aggregates).unwrap(),
        serde_json::to_string(&second.aggregates).unwrap()
    );
}

/// The layout check of the figures finds what a reader found in figure 6.3 as drawn before
/// (c06392a, the 50-seed Block Dude report): source names rotated about their tick and cut, the
/// x-axis title past the bottom edge, and panel (b)'s y ticks reading `46k 46k 46k 46k 47k`.
#[test]
fn the_layout_check_finds_the_faults_of_the_old_figure_6_3() {
    let old = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/figures/figure_6_3_before_c06392a.svg"),
    )
    .unwrap();
    let problems = support::svg::layout_problems(&old);
    assert!(
        problems
            .iter()
            .any(|problem| problem.contains("`46k` repeat")),
        "{problems:#?}"
    );
    assert!(
        problems
            .iter()
            .any(|problem| problem.contains("`source task`") && problem.contains("outside")),
        "{problems:#?}"
    );
}

/// One CSV file as rows of fields keyed by the header's column names.
fn csv_rows(path: &std::path::Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|line| {
            header
                .iter()
                .cloned()
                .zip(line.split(',').map(String::from))
                .collect()
        })
        .collect()
}

/// `--verify-seeds 2` (design.md §8, "Verified test scores") on Block Dude with three sources,
/// seeds 1-3: the report has "share of the achievable gain" rows whose numbers follow from the
/// written per-seed verified scores, and each of those from the candidates' re-tests; the
/// verified scores are deterministic (a fresh cache gives the same numbers) and a rerun reads them
/// from the store; with K = 0 nothing of it is written and every other output is unchanged.
#[test]
fn verified_test_scores_give_shares_that_follow_from_the_per_seed_data() {
    let dir = tempfile::tempdir().unwrap();
    let verified_options = |seeds: Option<u32>| ExperimentOptions {
        seeds: Some("1-3".into()),
        budgets: Some("500,1000,2000".into()),
        verify_seeds: seeds,
        verify_candidates: Some(3),
        ..Default::default()
    };
    let config = block_dude_three_sources(dir.path(), 30, 40, verified_options(Some(2)));
    let first = run(&config);
    let out = dir.path().join("out");
    let report_md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert_contains_each(
        &report_md,
        &[
            "## 10. Verified test scores: share of the achievable gain",
            "| share of the achievable gain: SourceTaskUtilityLazyDFS |",
            "| share of the achievable gain: PolicyChangeLazyDFS |",
            "train/test mismatch V(B) − V(T)",
        ],
    );
    assert!(first.to_string().contains("share of the achievable gain"));
    assert!(
        first
            .to_string()
            .contains("  noise floor: one re-test σ_e "),
        "the printed summary gives the noise floor with K = 2"
    );

    // Every candidate's verified score is the mean of its K = 2 re-tests; V(B) is the highest.
    let candidates = csv_rows(&out.join("verified_candidates.csv"));
    let number = |text: &str| text.parse::<f64>().unwrap();
    for candidate in &candidates {
        let tests: Vec<f64> = candidate["test_scores"].split(' ').map(number).collect();
        assert_eq!(tests.len(), 2);
        assert!(close(
            number(&candidate["verified_test"]),
            (tests[0] + tests[1]) / 2.0
        ));
    }
    let per_seed = csv_rows(&out.join("verified_per_seed.csv"));
    let ours: Vec<_> = per_seed
        .iter()
        .filter(|row| row["series"] == "SourceTaskUtilityLazyDFS")
        .collect();
    assert_eq!(ours.len(), 3, "one row per seed");
    for row in &ours {
        let best = candidates
            .iter()
            .filter(|candidate| candidate["seed"] == row["seed"])
            .map(|candidate| number(&candidate["verified_test"]))
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(number(&row["verified_best"]), best);
    }
    // The share, recomputed from the per-seed data: Σ (V(answer) − V(empty)) / Σ (V(B) − V(empty)).
    let sum = |column: &str| {
        ours.iter()
            .map(|row| number(&row[column]) - number(&row["verified_empty"]))
            .sum::<f64>()
    };
    let share = sum("verified_answer") / sum("verified_best");
    let gain = csv_rows(&out.join("achievable_gain.csv"));
    let row = gain
        .iter()
        .find(|row| row["series"] == "SourceTaskUtilityLazyDFS")
        .unwrap();
    assert!(close(number(&row["share"]), share), "{row:?} vs {share}");
    assert!(number(&row["share_low"]) <= share && share <= number(&row["share_high"]));
    assert!(
        report_md.contains(&format!(
            "| share of the achievable gain: SourceTaskUtilityLazyDFS | {share:.3} ["
        )),
        "the report prints the recomputed share"
    );
    // gap = mismatch + noise.
    assert!(close(
        number(&row["gap_mean"]),
        number(&row["mismatch_mean"]) + number(&row["noise_mean"])
    ));
    // The held-out share (design.md §8), recomputed from the candidates' re-tests: per seed and
    // re-test j, B₋ⱼ = the highest other re-test (K = 2: the other one), scored by re-test j.
    let mut held_out_gain = 0.0;
    for row in &ours {
        let seed: Vec<_> = candidates
            .iter()
            .filter(|candidate| candidate["seed"] == row["seed"])
            .collect();
        let tests = |candidate: &std::collections::HashMap<String, String>| -> Vec<f64> {
            candidate["test_scores"].split(' ').map(number).collect()
        };
        let empty = tests(
            seed.iter()
                .find(|candidate| candidate["roles"].split(' ').any(|role| role == "empty"))
                .unwrap(),
        );
        for j in 0..2 {
            let mut best = tests(seed[0]);
            for candidate in &seed[1..] {
                if tests(candidate)[1 - j] > best[1 - j] {
                    best = tests(candidate);
                }
            }
            held_out_gain += (best[j] - empty[j]) / 2.0;
        }
    }
    let held_out_share = sum("verified_answer") / held_out_gain;
    assert!(
        close(number(&row["held_out_share"]), held_out_share),
        "{row:?} vs {held_out_share}"
    );
    assert!(
        held_out_gain <= sum("verified_best") + 1e-9,
        "the held-out best's gain is at most the in-sample one's (K = 2: B₋₁ maximises re-test 2)"
    );
    assert_contains_each(
        &report_md,
        &[
            "**How much of V(B) is B's luck.**",
            "against the held-out best (errs high)",
            &format!("{held_out_share:.3} ["),
        ],
    );
    // Figure 6.4's test panel draws both verified references beside the in-seed best, readably.
    let top3 = std::fs::read_to_string(out.join("figure_6_4_top3.svg")).unwrap();
    assert_contains_each(
        &top3,
        &[
            "best curriculum, in-seed (",
            "verified best V(B) (",
            "held-out best (",
        ],
    );
    support::svg::assert_readable("figure_6_4_top3.svg", &top3);

    // Deterministic: a fresh cache (the trees trained again) gives the same verified scores.
    let other = tempfile::tempdir().unwrap();
    let again = run(&block_dude_three_sources(
        other.path(),
        30,
        40,
        verified_options(Some(2)),
    ));
    let scores = |report: &ExperimentReport| -> Vec<_> {
        report
            .seeds
            .iter()
            .map(|seed| seed.verification.as_ref().unwrap().candidates.clone())
            .collect()
    };
    assert_eq!(scores(&first), scores(&again));
    assert_eq!(
        serde_json::to_string(&first.aggregates.verification).unwrap(),
        serde_json::to_string(&again.aggregates.verification).unwrap()
    );
    // A rerun on the warm cache reads every re-test and re-scoring from the store.
    let rerun = run(&config);
    for seed in &rerun.seeds {
        let verification = seed.verification.as_ref().unwrap();
        assert_eq!(verification.computed, 0);
        assert_eq!(
            verification.from_store,
            2 * 2 * verification.candidates.len()
        );
    }
    assert_eq!(scores(&first), scores(&rerun));

    // K = 0: the id ignores M, nothing of the verification is written, the rest is unchanged.
    let off_dir = dir.path().join("off");
    let off_config = ExperimentConfig {
        output_dir: off_dir.clone(),
        ..block_dude_three_sources(dir.path(), 30, 40, verified_options(None))
    };
    let unset = block_dude_three_sources(
        dir.path(),
        30,
        40,
        ExperimentOptions {
            verify_candidates: None,
            ..verified_options(None)
        },
    );
    assert_eq!(off_config.id, unset.id, "M does not change the id when off");
    assert_ne!(off_config.id, config.id);
    let off = run(&off_config);
    assert!(off.aggregates.verification.is_none());
    assert!(!off_dir.join("achievable_gain.csv").exists());
    let off_md = std::fs::read_to_string(off_dir.join("report.md")).unwrap();
    assert!(!off_md.contains("share of the achievable gain"));
    let json = std::fs::read_to_string(off_dir.join("experiment.json")).unwrap();
    assert!(
        !json.contains("\"verification\""),
        "no verification keys in the JSON"
    );
    for file in [
        "nodes.csv",
        "per_seed_results.csv",
        "paired_comparisons.csv",
    ] {
        assert_eq!(
            std::fs::read_to_string(off_dir.join(file)).unwrap(),
            std::fs::read_to_string(out.join(file)).unwrap(),
            "{file}"
        );
    }
}

/// `--rules` (issue 22 item 4, design.md §5.2 and §8): each rule's answer is exactly what `cursus
/// run --verify-top 3` returns for the seed, budget and domain; it joins the verified candidates;
/// the report and `selection_rules.csv` give its rows, consistent with the per-seed data; without
/// `--rules` nothing changes.
#[test]
fn selection_rules_answer_as_verify_top_3_and_get_rows_from_the_per_seed_data() {
    let dir = tempfile::tempdir().unwrap();
    let options = |rules: Option<&str>| ExperimentOptions {
        seeds: Some("1-2".into()),
        budgets: Some("4000".into()),
        fixed_budget: Some("6000".into()),
        verify_seeds: Some(2),
        verify_candidates: Some(2),
        rules: rules.map(Into::into),
        output: Some(dir.path().join(if rules.is_some() { "out" } else { "off" })),
        ..Default::default()
    };
    let run_options = || RunOptions {
        sources: Some(vec!["4".into(), "pit_min".into(), "step".into()]),
        workers: Some(2),
        cache_dir: Some(dir.path().join("cache")),
        ..Default::default()
    };
    let with_rules = config(
        run_options(),
        options(Some("verified,verified-test-horizon")),
    );
    let report = run(&with_rules);
    let out = dir.path().join("out");

    // `verified` = `cursus run --verify-top 3` with the same seed, budget and domain, and
    // `verified-test-horizon` = the same with `--verify-horizon test` (design.md §5.2.7).
    let horizons = [("verified", "search"), ("verified-test-horizon", "test")];
    for seed in &report.seeds {
        let verification = seed.verification.as_ref().unwrap();
        for (rule, horizon) in horizons {
            let ours = verification
                .rules
                .iter()
                .find(|answer| answer.rule == rule)
                .expect("an answer of the rule");
            let run_dir = dir.path().join(format!("run-{}-{rule}", seed.seed));
            std::fs::create_dir_all(&run_dir).unwrap();
            let results = run_dir.join("results.json");
            let seed_text = seed.seed.to_string();
            let output = support::cursus(
                &run_dir,
                &[
                    "run",
                    "--sources",
                    "4,pit_min,step",
                    "--budget",
                    "6000",
                    "--budget-unit",
                    "episodes",
                    "--verify-top",
                    "3",
                    "--verify-horizon",
                    horizon,
                    "--seed",
                    &seed_text,
                    "--cache-dir",
                    run_dir.join("cache").to_str().unwrap(),
                    "--output",
                    results.to_str().unwrap(),
                ],
            );
            assert!(output.status.success(), "{}", support::text(&output.stderr));
            let file: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
            let verification_json = &file["verification"];
            // The results file names the tasks; the rule's answer holds their source indices.
            let names = ["4", "pit_min", "step"];
            let named: Vec<&str> = ours
                .curriculum
                .iter()
                .map(|&task| names[usize::from(task)])
                .collect();
            assert_eq!(
                verification_json["answer"],
                serde_json::json!(named),
                "seed {}",
                seed.seed
            );
            assert_eq!(
                verification_json["rounds_kept"].as_u64().unwrap() as usize,
                ours.rounds_kept
            );
            assert_eq!(
                verification_json["spent"].as_u64().unwrap(),
                ours.verification_spent
            );
        }
        // Both rules' answers are verified candidates with their role.
        for rule in ["rule:verified", "rule:verified-test-horizon"] {
            let index = verification.answer(rule).expect("a verified answer");
            let answer = verification
                .rules
                .iter()
                .find(|answer| format!("rule:{}", answer.rule) == rule)
                .unwrap();
            assert_eq!(
                verification.candidates[index].curriculum, answer.curriculum,
                "{rule}"
            );
        }
    }

    // The rows follow from the per-seed data.
    let report_md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert_contains_each(
        &report_md,
        &[
            "## 11. Selection rules",
            "| rule | share of the achievable gain | SourceTaskUtilityLazyDFS's share | vs SourceTaskUtilityLazyDFS | 95 % interval | verdict |",
            "| rule:verified | ",
            "| rule:verified-test-horizon | ",
            "| share of the achievable gain: rule:verified |",
        ],
    );
    let rows = csv_rows(&out.join("selection_rules.csv"));
    assert_eq!(rows.len(), 4, "two rules, two seeds");
    let per_seed = csv_rows(&out.join("verified_per_seed.csv"));
    let number = |text: &str| text.parse::<f64>().unwrap();
    for row in &rows {
        let of = |series: &str| {
            per_seed
                .iter()
                .find(|r| r["series"] == series && r["seed"] == row["seed"])
                .map(|r| number(&r["verified_answer"]))
                .unwrap()
        };
        let difference = of(&row["rule"]) - of("SourceTaskUtilityLazyDFS");
        assert!(close(number(&row["difference"]), difference), "{row:?}");
    }
    for rule in ["rule:verified", "rule:verified-test-horizon"] {
        let mean = rows
            .iter()
            .filter(|row| row["rule"] == rule)
            .map(|row| number(&row["difference"]))
            .sum::<f64>()
            / 2.0;
        assert!(
            report_md.contains(&format!("| {mean:+.1} | [")),
            "{rule}: the mean difference {mean:+.1} in the report"
        );
    }

    // Without `--rules`: the id, the JSON and the report are as before.
    let off_config = config(run_options(), options(None));
    let empty_rules = config(run_options(), options(Some("none")));
    assert_eq!(off_config.id, empty_rules.id);
    assert_ne!(off_config.id, with_rules.id);
    let off = run(&off_config);
    let off_dir = dir.path().join("off");
    assert!(!off_dir.join("selection_rules.csv").exists());
    let off_md = std::fs::read_to_string(off_dir.join("report.md")).unwrap();
    assert!(!off_md.contains("Selection rules"));
    assert!(!std::fs::read_to_string(off_dir.join("experiment.json"))
        .unwrap()
        .contains("\"rules\""));
    for seed in &off.seeds {
        assert!(seed.verification.as_ref().unwrap().rules.is_empty());
    }
    // `--rules` needs `--verify-seeds`.
    let error = ExperimentConfig::resolve(
        run_options(),
        ExperimentOptions {
            verify_seeds: None,
            ..options(Some("verified"))
        },
    )
    .unwrap_err();
    assert!(error.to_string().contains("rules"), "{error}");
}
