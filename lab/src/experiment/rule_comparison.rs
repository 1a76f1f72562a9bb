//! The selection rules of `cursus experiment --rules` ([`super::selection_rule`]) compared with
//! SourceTaskUtilityLazyDFS, the generator each is a variant of (design.md §5.2, §8): each rule's
//! share of the achievable gain beside SourceTaskUtilityLazyDFS's, the paired difference
//! V(rule) − V(SourceTaskUtilityLazyDFS) with its 95 % bootstrap interval over seeds and the verdict
//! it gives, the report's section on the rules and `selection_rules.csv`.

use serde::Serialize;

use super::paired_statistics::bootstrap_interval;
use super::reference_noise::NoiseComponents;
use super::selection_rule::{SelectionRule, BASE_GENERATOR, RULE_TOP};
use super::verification_aggregate::{GainRow, Interval, VerificationAggregate};

/// How a rule's answer compares with SourceTaskUtilityLazyDFS's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// The paired 95 % interval is above 0.
    Beats,
    /// The interval contains 0.
    NotDistinguishable,
    /// The interval is below 0.
    Worse,
}

impl Verdict {
    /// From a paired interval of V(rule) − V(base).
    pub fn of(interval: &Interval) -> Verdict {
        if interval.low > 0.0 {
            Verdict::Beats
        } else if interval.high < 0.0 {
            Verdict::Worse
        } else {
            Verdict::NotDistinguishable
        }
    }

    /// As the report writes it.
    pub fn text(&self) -> &'static str {
        match self {
            Verdict::Beats => "beats",
            Verdict::NotDistinguishable => "not distinguishable",
            Verdict::Worse => "worse",
        }
    }
}

/// One rule's row of the comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RuleRow {
    /// The rule's series name (`rule:<name>`).
    pub rule: String,
    /// Its share of the achievable gain (from the verified table's row).
    pub share: Interval,
    /// SourceTaskUtilityLazyDFS's share, beside it.
    pub base_share: Interval,
    /// Seeds where both have an answer.
    pub seeds: usize,
    /// Mean V(rule answer) − V(SourceTaskUtilityLazyDFS answer), paired 95 % bootstrap interval.
    pub versus_base: Interval,
    /// From `versus_base`.
    pub verdict: Verdict,
    /// Seeds where the two answers are the same curriculum.
    pub same_answer: usize,
    /// Per seed: (seed, V(rule) − V(base)).
    pub per_seed: Vec<(u64, f64)>,
}

/// The rows of every rule present in the verified table, with SourceTaskUtilityLazyDFS's row
/// as the base; empty when the base was not compared.
pub fn rule_rows(verification: &VerificationAggregate, rules: &[SelectionRule]) -> Vec<RuleRow> {
    let row = |name: &str| verification.rows.iter().find(|row| row.series == name);
    let Some(base) = row(BASE_GENERATOR) else {
        return Vec::new();
    };
    rules
        .iter()
        .filter_map(|rule| row(&rule.series()).map(|ours| rule_row(ours, base)))
        .collect()
}

fn rule_row(ours: &GainRow, base: &GainRow) -> RuleRow {
    let pairs: Vec<(u64, f64, bool)> = ours
        .per_seed
        .iter()
        .filter_map(|mine| {
            let theirs = base
                .per_seed
                .iter()
                .find(|theirs| theirs.seed == mine.seed)?;
            Some((
                mine.seed,
                mine.answer - theirs.answer,
                mine.candidate == theirs.candidate,
            ))
        })
        .collect();
    let differences: Vec<f64> = pairs.iter().map(|pair| pair.1).collect();
    let versus_base = if differences.is_empty() {
        Interval {
            value: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
        }
    } else {
        let (low, high) = bootstrap_interval(&differences);
        Interval {
            value: differences.iter().sum::<f64>() / differences.len() as f64,
            low,
            high,
        }
    };
    RuleRow {
        rule: ours.series.clone(),
        share: ours.share,
        base_share: base.share,
        seeds: pairs.len(),
        verdict: Verdict::of(&versus_base),
        versus_base,
        same_answer: pairs.iter().filter(|pair| pair.2).count(),
        per_seed: pairs.iter().map(|pair| (pair.0, pair.1)).collect(),
    }
}

/// The report's section on the rules (markdown), after the verified test scores; with the noise
/// components (K ≥ 2), the difference the comparison could detect.
pub fn report_section(
    rows: &[RuleRow],
    rules: &[SelectionRule],
    noise: Option<&NoiseComponents>,
) -> String {
    let mut md = String::from(
        "## 11. Selection rules: verified test score of the answer at the fixed budget\n\n",
    );
    md.push_str(&format!(
        "Each rule is SourceTaskUtilityLazyDFS with design.md §5.2's verification at the end of the run (N = {RULE_TOP}, F = 0.2, R = 4, exactly `cursus run --verify-top {RULE_TOP}`): `verified` scores its rounds as the search does; `verified-test-horizon` scores them with the test horizon (`target_episodes = test_episodes`) on the target training tasks, charged at its real cost (`--verify-horizon test`); `verified-fresh-targets` scores them on fresh configurations of the target class (as many as the search scores on, none of the task file's), with the search's horizon. Its answer joined the verified candidates above, so its V is from the same K fresh test seeds. \"vs {BASE_GENERATOR}\" is the mean over seeds of V(rule answer) − V({BASE_GENERATOR} answer) with its paired 95 % bootstrap interval; verdict: beats (interval above 0), worse (below 0), not distinguishable.\n\n"
    ));
    md.push_str(&format!(
        "| rule | share of the achievable gain | {BASE_GENERATOR}'s share | vs {BASE_GENERATOR} | 95 % interval | verdict | same answer | seeds |\n|---|---|---|---|---|---|---|---|\n"
    ));
    for row in rows {
        md.push_str(&format!(
            "| {} | {:.3} [{:.3}, {:.3}] | {:.3} [{:.3}, {:.3}] | {:+.1} | [{:+.1}, {:+.1}] | {} | {} | {} |\n",
            row.rule,
            row.share.value,
            row.share.low,
            row.share.high,
            row.base_share.value,
            row.base_share.low,
            row.base_share.high,
            row.versus_base.value,
            row.versus_base.low,
            row.versus_base.high,
            row.verdict.text(),
            row.same_answer,
            row.seeds,
        ));
    }
    if rows.len() < rules.len() {
        md.push_str(&format!(
            "\n{} rule(s) without a row: {BASE_GENERATOR} was not compared or no seed had an answer.\n",
            rules.len() - rows.len()
        ));
    }
    if let Some(noise) = noise {
        md.push_str(&format!(
            "\nWhat these verdicts can tell: on the seeds where the two answers differ, V(rule) − V({BASE_GENERATOR}) carries re-test noise of standard deviation √(2/K)·σ_e = {:.1} per seed (K = {}, σ_e = {:.1}), so over {} seeds a true mean difference of about {:.1} is detected with 80 % power; the candidates' true test scores spread by σ_c = {:.1} within a seed. A rule whose true advantage is smaller than that is reported not distinguishable.\n",
            (2.0 / f64::from(noise.verify_seeds)).sqrt() * noise.retest_sd,
            noise.verify_seeds,
            noise.retest_sd,
            noise.seeds,
            noise.detectable_difference,
            noise.candidate_sd,
        ));
    }
    md.push_str("\nPer seed: `selection_rules.csv`.\n");
    md
}

/// `selection_rules.csv`: one row per (rule, seed).
pub fn per_seed_csv(rows: &[RuleRow], verification: &VerificationAggregate) -> String {
    let mut csv = String::from("rule,seed,verified_answer,verified_base_answer,difference\n");
    for row in rows {
        let ours = verification.rows.iter().find(|r| r.series == row.rule);
        let base = verification
            .rows
            .iter()
            .find(|r| r.series == BASE_GENERATOR);
        for &(seed, difference) in &row.per_seed {
            let of = |gain: Option<&GainRow>| {
                gain.and_then(|gain| gain.per_seed.iter().find(|s| s.seed == seed))
                    .map_or(f64::NAN, |s| s.answer)
            };
            csv.push_str(&format!(
                "{},{seed},{},{},{difference}\n",
                row.rule,
                of(ours),
                of(base)
            ));
        }
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdict_reads_the_interval() {
        let at = |low, high| Interval {
            value: 0.0,
            low,
            high,
        };
        assert_eq!(Verdict::of(&at(1.0, 2.0)), Verdict::Beats);
        assert_eq!(Verdict::of(&at(-1.0, 2.0)), Verdict::NotDistinguishable);
        assert_eq!(Verdict::of(&at(-2.0, -1.0)), Verdict::Worse);
    }
}
