//! The short text summary `cursus experiment` prints: Table 6.1 beside the dissertation's values,
//! the top-3 generators (with their ties), the compared generators and the references at the fixed
//! budget (test score and jumpstart), the count of capped source trainings and, with
//! `--verify-seeds`, each compared generator's share of the achievable gain. It is also the first
//! section of `report.md`.

use std::fmt;

use super::aggregate::TOP_GENERATORS;
use super::report::share_text;
use super::seed_report::Phase;
use super::statistics::MeanStd;
use super::ExperimentReport;

fn pm(stats: &MeanStd) -> String {
    if stats.count == 0 {
        "—".into()
    } else {
        format!("{:.2} ± {:.2}", stats.mean, stats.std)
    }
}

impl fmt::Display for ExperimentReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let config = &self.config;
        let run = &config.run;
        let aggregates = &self.aggregates;
        writeln!(
            f,
            "experiment {}: {} ({} sources, L = {}), {} seeds, {} generators, budget unit {}",
            config.id,
            run.task_set.kind.name(),
            run.task_set.source_count(),
            run.max_length,
            self.seeds.len(),
            config.generators.len(),
            run.unit.name()
        )?;
        writeln!(
            f,
            "tree: {} nodes; {} trained in this run, {} from the cache; wall time {:.1} s{}",
            aggregates.tree_size,
            self.trained(),
            self.seeds.iter().map(|s| s.cache_hits).sum::<usize>(),
            self.seconds,
            self.cpu_seconds.map_or_else(String::new, |cpu| format!(
                ", {cpu:.1} CPU-s in this process"
            ))
        )?;
        writeln!(
            f,
            "learning steps over the whole tree: {} in the evaluations, {} in the test phase",
            self.seeds.iter().map(|s| s.tree_steps).sum::<u64>(),
            self.seeds.iter().map(|s| s.test_steps).sum::<u64>()
        )?;
        writeln!(
            f,
            "test phase: {} nodes tested in this run, {} from the test-phase store; source trainings that hit the episode cap: {} of {}",
            self.seeds.iter().map(|s| s.tested).sum::<usize>(),
            self.seeds.iter().map(|s| s.test_hits).sum::<usize>(),
            self.seeds.iter().map(|s| s.capped_trainings).sum::<u64>(),
            self.seeds.iter().map(|s| s.source_trainings).sum::<u64>()
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "Table 6.1: evaluations until the estimated best was found"
        )?;
        writeln!(
            f,
            "  {:<28} {:>18} {:>8}   {:>18}",
            "generator", "ours (mean ± std)", "% tree", "dissertation"
        )?;
        for row in aggregates.table_6_1.iter().take(config.compared.len()) {
            let dissertation = match (row.dissertation_count, row.dissertation_percent) {
                (Some(count), Some(percent)) => format!("{count:.2} ({percent:.2}%)"),
                _ => "—".into(),
            };
            writeln!(
                f,
                "  {:<28} {:>18} {:>7.2}%   {:>18}",
                row.generator,
                pm(&row.evaluations),
                row.percent_of_tree,
                dissertation
            )?;
        }
        writeln!(f)?;
        writeln!(
            f,
            "top {TOP_GENERATORS} generators (mean train utility over the budget grid):"
        )?;
        for ranked in aggregates.ranking.iter().take(TOP_GENERATORS) {
            writeln!(
                f,
                "  {}. {:<28} train area {:.3}, final train {:.3}, final test {}",
                ranked.rank,
                ranked.generator,
                ranked.train_area,
                ranked.train_final,
                if ranked.test_final.is_nan() {
                    "—".into()
                } else {
                    format!("{:.3}", ranked.test_final)
                }
            )?;
        }
        // Each group of identical generators once (every member of a group lists the others).
        let mut groups: Vec<Vec<&str>> = Vec::new();
        let top_ties: Vec<String> = aggregates
            .ranking_ties
            .iter()
            .filter(|tied| tied.rank <= TOP_GENERATORS && !tied.identical_to.is_empty())
            .filter_map(|tied| {
                let mut group: Vec<&str> = std::iter::once(tied.generator.as_str())
                    .chain(tied.identical_to.iter().map(String::as_str))
                    .collect();
                group.sort_unstable();
                if groups.contains(&group) {
                    return None;
                }
                groups.push(group);
                Some(format!(
                    "{} = {}",
                    tied.generator,
                    tied.identical_to.join(" = ")
                ))
            })
            .collect();
        if !top_ties.is_empty() {
            writeln!(
                f,
                "  ties (identical on every seed; list order breaks them above): {}",
                top_ties.join("; ")
            )?;
        }
        writeln!(f)?;
        writeln!(
            f,
            "at the fixed budget {} {}:",
            config.fixed_budget,
            run.unit.name()
        )?;
        writeln!(
            f,
            "  {:<28} {:>20} {:>20} {:>18}",
            "",
            "train",
            "test",
            format!("jumpstart ({})", config.jumpstart_episodes)
        )?;
        for result in &aggregates.fixed_budget_results {
            writeln!(
                f,
                "  {:<28} {:>20} {:>20} {:>18}",
                result.generator,
                pm(&result.train),
                pm(&result.test),
                pm(&result.jumpstart)
            )?;
        }
        for reference in ["best", "worst", "empty"] {
            let of = |phase| {
                aggregates
                    .references
                    .iter()
                    .find(|line| line.phase == phase && line.reference == reference)
                    .map_or("—".to_string(), |line| pm(&line.score))
            };
            let jumpstart = aggregates
                .jumpstart_references
                .iter()
                .find(|(name, _)| name.as_str() == reference)
                .map_or("—".to_string(), |(_, value)| pm(value));
            writeln!(
                f,
                "  {:<28} {:>20} {:>20} {:>18}",
                format!("({reference} curriculum)"),
                of(Phase::Train),
                of(Phase::Test),
                jumpstart
            )?;
        }
        if !aggregates
            .references
            .iter()
            .any(|line| line.phase == Phase::Test)
        {
            writeln!(
                f,
                "  note: the {} domain has no target test tasks: the test phase was skipped",
                run.task_set.kind.name()
            )?;
        }
        writeln!(f)?;
        if let Some(verification) = &aggregates.verification {
            writeln!(
                f,
                "verified test scores (K = {} fresh seeds, M = {}; B = verified best, T = best verified training score):",
                verification.verify_seeds, verification.verify_candidates
            )?;
            writeln!(
                f,
                "  {:<34} {:>26}   gap to B = mismatch + noise",
                "", "share of the achievable gain"
            )?;
            for row in &verification.rows {
                writeln!(
                    f,
                    "  {:<34} {:>26}   {:.1} = {:.1} + {:.1}",
                    row.series,
                    share_text(&row.share),
                    row.gap.value,
                    row.mismatch.value,
                    row.noise.value
                )?;
            }
            writeln!(
                f,
                "  V(B) {}, V(empty) {}, V(T) {}; the first test phase's best scored {} in-seed",
                pm(&verification.best),
                pm(&verification.empty),
                pm(&verification.best_train),
                pm(&verification.first_test_best_in_seed)
            )?;
            if let (Some(held_out), Some(noise)) =
                (&verification.held_out_gain, &verification.noise)
            {
                writeln!(
                    f,
                    "  noise floor: one re-test σ_e {:.1}, the candidates' true spread σ_c {:.1}; two answers are told apart from a difference of ≈ {:.1} (80 % power, {} seeds); the held-out best gains {:.1} per seed against V(B)'s {:.1} (report.md §10 gives the shares against it, which err high)",
                    noise.retest_sd,
                    noise.candidate_sd,
                    noise.detectable_difference,
                    noise.seeds,
                    held_out.mean,
                    verification.best.mean - verification.empty.mean
                )?;
            }
            writeln!(f)?;
        }
        writeln!(f, "output: {}", config.output_dir.display())
    }
}
