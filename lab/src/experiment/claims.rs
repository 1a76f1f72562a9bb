//! The dissertation's chapter-6 claims, each quoted in one line, set against what this experiment
//! measured, with a verdict: reproduced, not reproduced, inconclusive, or not testable here. A
//! claim that one generator beats another is judged by the paired comparison of
//! `paired_statistics` (95 % bootstrap interval of the per-seed difference excluding 0), never by
//! the means alone. Claims about one domain are listed only in that domain's report.
//!
//! The verdict rules (`all_pairs`, `no_pair`, `enough_seeds`): below the seeds a
//! comparison needs ([`MIN_PAIRED_SEEDS`]), a claim that rests on it is **inconclusive**, never
//! reproduced nor not reproduced — with two seeds an interval says nothing, whichever side of 0
//! it lies on. With enough seeds, "A beats B" is reproduced only when every interval lies on the
//! claimed side of 0, and "A is at least as good as B" is not reproduced as soon as one interval
//! lies on the other side.
//!
//! Claims that compare against the tree's best test-phase curriculum (figure 6.4's "converges to a
//! sub-optimal curriculum") are judged against the *verified* best when the experiment verified
//! (`--verify-seeds K ≥ 1`, design.md §8, [`super::verification`]): the first test phase's best is
//! biased upwards.
//!
//! "Our algorithm" is `SourceTaskUtilityLazyDFS`; the baselines are the other compared generators
//! (by default RegretBeamSearch, PolicyChangeDFS and PolicyChangeLazyDFS).

use cursus_common::curriculum::TaskIndex;
use cursus_common::registry::DomainKind;
use serde::Serialize;

use super::aggregate::{seed_values, SeedQuantity};
use super::config::generator_names;
use super::dissertation::table_6_1;
use super::paired_statistics::{
    bootstrap_interval, compare_paired, PairedDifference, Verdict, MIN_PAIRED_SEEDS,
};
use super::seed_report::{Phase, SeedReport, BOTTOM_CURRICULA, TOP_CURRICULA};
use super::seed_verification::SeedVerification;
use super::ExperimentReport;

/// The dissertation's generator.
pub const OURS: &str = "SourceTaskUtilityLazyDFS";

/// A claim's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClaimVerdict {
    /// The measurement supports the claim.
    Reproduced,
    /// It does not.
    NotReproduced,
    /// The experiment could decide it, but has too few seeds to (fewer than
    /// [`MIN_PAIRED_SEEDS`]).
    Inconclusive,
    /// This experiment cannot decide it (and why is in `measured`).
    NotTestable,
}

impl ClaimVerdict {
    /// Every verdict, in the order the report's tally lists them.
    pub const ALL: [ClaimVerdict; 4] = [
        ClaimVerdict::Reproduced,
        ClaimVerdict::NotReproduced,
        ClaimVerdict::Inconclusive,
        ClaimVerdict::NotTestable,
    ];

    /// `reproduced`, `not reproduced`, `inconclusive`, `not testable here`.
    pub fn phrase(self) -> &'static str {
        match self {
            ClaimVerdict::Reproduced => "reproduced",
            ClaimVerdict::NotReproduced => "not reproduced",
            ClaimVerdict::Inconclusive => "inconclusive",
            ClaimVerdict::NotTestable => "not testable here",
        }
    }
}

/// One claim.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    /// Where the dissertation makes it (section or figure).
    pub source: &'static str,
    /// The claim, quoted (shortened with "…").
    pub quote: &'static str,
    /// What was measured here.
    pub measured: String,
    /// The verdict.
    pub verdict: ClaimVerdict,
}

fn verdict_of(supported: bool) -> ClaimVerdict {
    if supported {
        ClaimVerdict::Reproduced
    } else {
        ClaimVerdict::NotReproduced
    }
}

/// A claim that holds when every paired comparison in `verdicts` concludes `claimed` ("ours is
/// higher than every baseline"): inconclusive if any of them has too few seeds.
fn all_pairs(verdicts: &[Verdict], claimed: Verdict) -> ClaimVerdict {
    if verdicts.contains(&Verdict::TooFewSeeds) {
        return ClaimVerdict::Inconclusive;
    }
    verdict_of(verdicts.iter().all(|&verdict| verdict == claimed))
}

/// A claim that fails when any paired comparison in `verdicts` concludes `refuting` ("ours is at
/// least as good as every baseline" fails on one `SecondHigher`): inconclusive if any of them has
/// too few seeds.
fn no_pair(verdicts: &[Verdict], refuting: Verdict) -> ClaimVerdict {
    if verdicts.contains(&Verdict::TooFewSeeds) {
        return ClaimVerdict::Inconclusive;
    }
    verdict_of(!verdicts.contains(&refuting))
}

/// A claim judged from a statistic over `seeds` seeds (a ranking of means, a standard deviation,
/// an interval of a mean): `supported` decides it with at least [`MIN_PAIRED_SEEDS`] seeds, and
/// below that it is inconclusive.
fn enough_seeds(seeds: usize, supported: bool) -> ClaimVerdict {
    if seeds < MIN_PAIRED_SEEDS {
        ClaimVerdict::Inconclusive
    } else {
        verdict_of(supported)
    }
}

/// `+12.3 [4.5, 20.1]` with the seeds count.
pub fn interval_text(difference: &PairedDifference) -> String {
    format!(
        "{:+.2} [{:.2}, {:.2}], {} seeds",
        difference.mean, difference.low, difference.high, difference.seeds
    )
}

struct Context<'a> {
    report: &'a ExperimentReport,
    seeds: &'a [SeedReport],
    grid: &'a [u64],
    fixed: u64,
    has_test: bool,
    compared: Vec<String>,
}

impl Context<'_> {
    fn values(&self, generator: &str, quantity: SeedQuantity) -> Vec<Option<f64>> {
        seed_values(self.seeds, generator, quantity, self.grid, self.fixed)
    }

    fn compare(&self, first: &str, second: &str, quantity: SeedQuantity) -> PairedDifference {
        compare_paired(
            &self.values(first, quantity),
            &self.values(second, quantity),
        )
    }

    fn at_budget(&self, generator: &str, budget: u64) -> Vec<Option<f64>> {
        self.seeds
            .iter()
            .map(|seed| seed.generator(generator)?.at(budget)?.train_score)
            .collect()
    }

    fn baselines(&self) -> Vec<String> {
        self.compared
            .iter()
            .filter(|name| name.as_str() != OURS)
            .cloned()
            .collect()
    }

    fn unit(&self) -> &'static str {
        self.report.config.run.unit.name()
    }

    /// "vs A: +1 [..] (first higher); vs B: …" and the verdict of each comparison, ours − each
    /// baseline.
    fn against_baselines(&self, quantity: SeedQuantity) -> (String, Vec<Verdict>) {
        let mut parts = Vec::new();
        let mut verdicts = Vec::new();
        for baseline in self.baselines() {
            let difference = self.compare(OURS, &baseline, quantity);
            verdicts.push(difference.claim_verdict());
            parts.push(format!(
                "vs {baseline}: {} ({})",
                interval_text(&difference),
                difference.verdict.phrase()
            ));
        }
        (parts.join("; "), verdicts)
    }
}

/// The two sources the dissertation's §6.3 names ("source tasks 4 and 8"), read as the task
/// file's source indices (design.md §9.1 numbers the sources 0..8 the same way).
pub const CLAIMED_SOURCES: [TaskIndex; 2] = [4, 8];

/// Per seed: the share of the `top` best (or the `bottom` worst) test-phase curricula containing
/// a claimed source.
fn share_containing(seed: &SeedReport, top: bool, sources: &[TaskIndex]) -> Option<f64> {
    let mut ranked: Vec<(&Vec<TaskIndex>, f64)> = seed
        .nodes
        .iter()
        .filter(|node| !node.curriculum.is_empty())
        .filter_map(|node| Some((&node.curriculum, node.test_score?)))
        .collect();
    if ranked.is_empty() {
        return None;
    }
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let members: &[(&Vec<TaskIndex>, f64)] = if top {
        &ranked[..ranked.len().min(TOP_CURRICULA)]
    } else {
        &ranked[ranked.len().saturating_sub(BOTTOM_CURRICULA)..]
    };
    let containing = members
        .iter()
        .filter(|(curriculum, _)| curriculum.iter().any(|task| sources.contains(task)))
        .count();
    Some(containing as f64 / members.len() as f64)
}

fn mean_of(values: &[Option<f64>]) -> f64 {
    let present: Vec<f64> = values.iter().flatten().copied().collect();
    present.iter().sum::<f64>() / present.len() as f64
}

/// Every claim that applies to the report's domain, in the dissertation's order.
pub fn claims(report: &ExperimentReport) -> Vec<Claim> {
    let aggregates = &report.aggregates;
    let domain = report.config.run.task_set.kind;
    let context = Context {
        report,
        seeds: &report.seeds,
        grid: &aggregates.grid_budgets,
        fixed: aggregates.fixed_budget,
        has_test: aggregates
            .references
            .iter()
            .any(|line| line.phase == Phase::Test),
        compared: generator_names(&report.config.compared),
    };
    let ours_present = context.compared.iter().any(|name| name == OURS);
    let mut claims = Vec::new();
    if domain == DomainKind::BlockDude {
        source_claims(&context, &mut claims);
    }
    phase_claims(&context, &mut claims);
    if !ours_present {
        claims.push(Claim {
            source: "§6.4–6.5",
            quote: "SourceTaskUtilityLazyDFS … generates superior curricula",
            measured: format!("{OURS} is not among the compared generators (--compare)"),
            verdict: ClaimVerdict::NotTestable,
        });
        return claims;
    }
    generator_claims(&context, domain, &mut claims);
    table_claims(&context, domain, &mut claims);
    claims
}

fn source_claims(context: &Context<'_>, claims: &mut Vec<Claim>) {
    let names = &context.report.config.run.task_set.source_names;
    let claimed: Vec<String> = CLAIMED_SOURCES
        .iter()
        .map(|&task| names.get(task as usize).cloned().unwrap_or_default())
        .collect();
    let phase = if context.has_test {
        Phase::Test
    } else {
        Phase::Train
    };
    let mut bars: Vec<_> = context
        .report
        .aggregates
        .source_utility
        .iter()
        .filter(|bar| bar.phase == phase && bar.category == "all" && bar.utility.count > 0)
        .collect();
    bars.sort_by(|a, b| b.utility.mean.total_cmp(&a.utility.mean));
    let top: Vec<String> = bars
        .iter()
        .take(3)
        .map(|bar| format!("{} ({:.0})", bar.source_name, bar.utility.mean))
        .collect();
    let top_two: Vec<&str> = bars
        .iter()
        .take(2)
        .map(|bar| bar.source_name.as_str())
        .collect();
    let supported = claimed.iter().all(|name| top_two.contains(&name.as_str()));
    claims.push(Claim {
        source: "§6.3, fig. 6.3a",
        quote: "candidate curricula containing source tasks 4 and 8 … on average, perform better than the other candidate curricula",
        measured: format!(
            "sources 4 and 8 of the task file = {}; highest mean {} utility over all curricula: {}",
            claimed.join(", "),
            phase.name(),
            top.join(", ")
        ),
        verdict: if bars.is_empty() {
            ClaimVerdict::NotTestable
        } else {
            enough_seeds(context.seeds.len(), supported)
        },
    });
    if !context.has_test {
        return;
    }
    for (top, source, quote) in [
        (
            true,
            "§6.3, fig. 6.3b",
            "the top 30 performing curricula comprise mostly of these tasks",
        ),
        (
            false,
            "§6.3, fig. 6.3c",
            "the bottom 90 candidate curricula mostly do not comprise of these tasks",
        ),
    ] {
        let shares: Vec<Option<f64>> = context
            .seeds
            .iter()
            .map(|seed| share_containing(seed, top, &CLAIMED_SOURCES))
            .collect();
        let mean = mean_of(&shares);
        let supported = if top { mean > 0.5 } else { mean < 0.5 };
        claims.push(Claim {
            source,
            quote,
            measured: format!(
                "{:.0} % of the {} test-phase curricula contain {} or {} (seed mean)",
                100.0 * mean,
                if top { "top 30" } else { "bottom 90" },
                claimed[0],
                claimed[1]
            ),
            verdict: enough_seeds(context.seeds.len(), supported),
        });
    }
}

fn phase_claims(context: &Context<'_>, claims: &mut Vec<Claim>) {
    let aggregates = &context.report.aggregates;
    let best_train = aggregates
        .references
        .iter()
        .find(|line| line.phase == Phase::Train && line.reference == "best")
        .map_or(f64::NAN, |line| line.score.mean);
    let last = context.grid.last().copied();
    let converged = aggregates
        .utility_vs_budget
        .iter()
        .filter(|curve| curve.phase == Phase::Train)
        .filter(|curve| {
            curve
                .points
                .iter()
                .find(|point| Some(point.budget) == last)
                .is_some_and(|point| point.score.mean == best_train)
        })
        .count();
    let total = context.report.config.generators.len();
    claims.push(Claim {
        source: "§6.4.3, figs. 6.4a/c",
        quote: "during the training phase … each permutation generates curricula of steadily increasing utility until they all converge to the curriculum with optimal utility",
        measured: format!(
            "{converged} of {total} generators return the best train-phase curriculum at the largest grid budget (the full tree's cost: this holds by construction, and the best-so-far curve cannot decrease)"
        ),
        verdict: verdict_of(converged == total),
    });
    if !context.has_test {
        claims.push(Claim {
            source: "§6.4.3, figs. 6.4b/d",
            quote:
                "during the testing phase … each permutation converges to a sub-optimal curriculum",
            measured: "the domain has no target test tasks".into(),
            verdict: ClaimVerdict::NotTestable,
        });
        return;
    }
    let quote = "during the testing phase … each permutation converges to a sub-optimal curriculum";
    if let Some(k) = verified_seeds(context.seeds) {
        // With verified test scores (design.md §8), against the verified best: the in-seed best
        // of the first test phase is biased upwards.
        let of = |pick: fn(&SeedVerification) -> usize| -> Vec<Option<f64>> {
            context
                .seeds
                .iter()
                .map(|seed| {
                    let verification = seed.verification.as_ref()?;
                    Some(verification.test(pick(verification)))
                })
                .collect()
        };
        let difference = compare_paired(&of(|v| v.best), &of(|v| v.estimated_best));
        claims.push(Claim {
            source: "§6.4.3, figs. 6.4b/d",
            quote,
            measured: format!(
                "verified best − the train phase's best (where every generator ends), verified test score (mean of {k} fresh test seeds): {} ({})",
                interval_text(&difference),
                difference.verdict.phrase()
            ),
            verdict: all_pairs(&[difference.claim_verdict()], Verdict::FirstHigher),
        });
        return;
    }
    let best: Vec<Option<f64>> = context
        .seeds
        .iter()
        .map(|seed| {
            seed.references
                .iter()
                .find(|r| r.phase == Phase::Test)
                .map(|r| r.best.score)
        })
        .collect();
    let estimated: Vec<Option<f64>> = context
        .seeds
        .iter()
        .map(|seed| seed.estimated_best_test_score)
        .collect();
    let difference = compare_paired(&best, &estimated);
    claims.push(Claim {
        source: "§6.4.3, figs. 6.4b/d",
        quote,
        measured: format!(
            "best test-phase curriculum − the train phase's best (where every generator ends), test score: {} ({})",
            interval_text(&difference),
            difference.verdict.phrase()
        ),
        verdict: all_pairs(&[difference.claim_verdict()], Verdict::FirstHigher),
    });
}

/// K when every seed has verified test scores (`--verify-seeds K ≥ 1`).
fn verified_seeds(seeds: &[SeedReport]) -> Option<u32> {
    let first = seeds.first()?.verification.as_ref()?.seeds;
    seeds
        .iter()
        .all(|seed| seed.verification.is_some())
        .then_some(first)
}

fn generator_claims(context: &Context<'_>, domain: DomainKind, claims: &mut Vec<Claim>) {
    let aggregates = &context.report.aggregates;
    // Figure 6.4: is ours among the top 3 by train area (ties stated)?
    if let Some(tied) = aggregates
        .ranking_ties
        .iter()
        .find(|tied| tied.generator == OURS)
    {
        let top: Vec<String> = aggregates
            .ranking_ties
            .iter()
            .filter(|other| other.rank <= 3)
            .map(|other| format!("{}={}", other.rank, other.generator))
            .collect();
        claims.push(Claim {
            source: "§6.4.3, fig. 6.4",
            quote: "the SourceTaskUtility heuristic function and LazyDFS traversal strategy is the best performing pair",
            measured: format!(
                "{OURS} ranks {} of {} by train-phase utility area (ties share a rank); ranks 1–3: {}",
                tied.rank,
                aggregates.ranking_ties.len(),
                top.join(", ")
            ),
            verdict: enough_seeds(context.seeds.len(), tied.rank == 1),
        });
    }
    if context.has_test {
        let (mut higher, mut lower, mut same) = (Vec::new(), Vec::new(), 0usize);
        let mut verdicts = Vec::new();
        for generator in &context.report.config.generators {
            let name = generator.to_string();
            if name == OURS {
                continue;
            }
            let difference = context.compare(OURS, &name, SeedQuantity::Area(Phase::Test));
            verdicts.push(difference.claim_verdict());
            match difference.verdict {
                Verdict::FirstHigher => higher.push(name),
                Verdict::SecondHigher => lower.push(name),
                _ => same += 1,
            }
        }
        let others = context.report.config.generators.len() - 1;
        claims.push(Claim {
            source: "§6.4.3, figs. 6.4b/d",
            quote: "The top performing permutation, SourceTaskUtilityLazyDFS, generates superior curricula during the testing phase in both domains",
            measured: format!(
                "test-phase utility area, paired by seed, against the {others} other generators: higher than {}, lower than {}{}, no detectable difference from {same}",
                higher.len(),
                lower.len(),
                if lower.is_empty() { String::new() } else { format!(" ({})", lower.join(", ")) }
            ),
            verdict: all_pairs(&verdicts, Verdict::FirstHigher),
        });
    }
    let (measured, verdicts) = context.against_baselines(SeedQuantity::CostUntilBest);
    claims.push(Claim {
        source: if domain == DomainKind::KeyCorridor {
            "§6.5.3, fig. 6.7a"
        } else {
            "§6.5.2, fig. 6.5a"
        },
        quote: "our algorithm requires the smallest training budget to generate the curriculum with (estimated) maximum utility",
        measured: format!(
            "budget spent until the best train-phase curriculum ({}), ours − baseline: {measured}",
            context.unit()
        ),
        verdict: all_pairs(&verdicts, Verdict::SecondHigher),
    });
    if domain == DomainKind::BlockDude {
        block_dude_claims(context, claims);
    }
    if domain == DomainKind::KeyCorridor {
        keycorridor_claims(context, claims);
    }
    consistency_claim(context, claims);
    if context.has_test {
        let (measured, verdicts) = context.against_baselines(SeedQuantity::Area(Phase::Test));
        claims.push(Claim {
            source: "§6.5.4",
            quote: "our algorithm generates superior or at least equivalent curricula during the testing phase in both domains",
            measured: format!("test-phase utility area, ours − baseline: {measured}"),
            verdict: no_pair(&verdicts, Verdict::SecondHigher),
        });
    }
    let policy_change = "PolicyChangeLazyDFS";
    if context.compared.iter().any(|name| name == policy_change) {
        let quarter = context.grid.len().div_ceil(4).max(1);
        let early = &context.grid[..quarter.min(context.grid.len())];
        let area = |name: &str| -> Vec<Option<f64>> {
            let per_budget: Vec<Vec<Option<f64>>> = early
                .iter()
                .map(|&budget| context.at_budget(name, budget))
                .collect();
            (0..context.seeds.len())
                .map(|seed| {
                    let values: Vec<f64> = per_budget
                        .iter()
                        .filter_map(|values| values[seed])
                        .collect();
                    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
                })
                .collect()
        };
        let difference = compare_paired(&area(policy_change), &area(OURS));
        claims.push(Claim {
            source: "§6.5.4, figs. 6.5/6.7",
            quote: "the PolicyChangeLazyDFS baseline is biased to initially explore and evaluate sub-optimal candidates",
            measured: format!(
                "mean train score over the first {} grid budgets, PolicyChangeLazyDFS − {OURS}: {} ({})",
                early.len(),
                interval_text(&difference),
                difference.verdict.phrase()
            ),
            verdict: all_pairs(&[difference.claim_verdict()], Verdict::SecondHigher),
        });
    }
    claims.push(Claim {
        source: "§3.2",
        quote: "We utilize the regret (Equation 3.1) and jumpstart (Equation 3.2) metrics to evaluate methods in Chapter 6",
        measured: {
            let (measured, _) = context.against_baselines(SeedQuantity::JumpstartAtFixedBudget);
            if context.has_test {
                format!(
                    "the dissertation reports no jumpstart value to compare with; ours (first {} test episodes, fixed budget), ours − baseline: {measured}",
                    context.report.config.jumpstart_episodes
                )
            } else {
                "the domain has no test phase to take a jumpstart from".into()
            }
        },
        verdict: ClaimVerdict::NotTestable,
    });
}

fn block_dude_claims(context: &Context<'_>, claims: &mut Vec<Claim>) {
    let mut worse_anywhere = Vec::new();
    let mut verdicts = Vec::new();
    for baseline in context.baselines() {
        for &budget in context.grid {
            let difference = compare_paired(
                &context.at_budget(OURS, budget),
                &context.at_budget(&baseline, budget),
            );
            verdicts.push(difference.claim_verdict());
            if difference.verdict == Verdict::SecondHigher {
                worse_anywhere.push(format!("{baseline} at {budget}"));
            }
        }
    }
    claims.push(Claim {
        source: "§6.5.2, fig. 6.5a",
        quote: "our algorithm always performs at least as well as the next best baseline",
        measured: if worse_anywhere.is_empty() {
            format!(
                "no baseline has a higher train score than {OURS} at any of the {} grid budgets (paired, 95 %)",
                context.grid.len()
            )
        } else {
            format!("a baseline is higher at: {}", worse_anywhere.join(", "))
        },
        verdict: no_pair(&verdicts, Verdict::SecondHigher),
    });
    let in_range: Vec<u64> = context
        .grid
        .iter()
        .copied()
        .filter(|&budget| (100_000..=200_000).contains(&budget))
        .collect();
    // The next best baseline: the highest train area among the baselines.
    let next_best = context.baselines().into_iter().max_by(|a, b| {
        mean_of(&context.values(a, SeedQuantity::Area(Phase::Train))).total_cmp(&mean_of(
            &context.values(b, SeedQuantity::Area(Phase::Train)),
        ))
    });
    let quote =
        "and outperforms it within a training budget range of around 100 000 and 200 000 steps";
    match next_best {
        Some(next_best) if !in_range.is_empty() => {
            let verdicts: Vec<Verdict> = in_range
                .iter()
                .map(|&budget| {
                    compare_paired(
                        &context.at_budget(OURS, budget),
                        &context.at_budget(&next_best, budget),
                    )
                    .claim_verdict()
                })
                .collect();
            let higher = verdicts
                .iter()
                .filter(|&&verdict| verdict == Verdict::FirstHigher)
                .count();
            claims.push(Claim {
                source: "§6.5.2, fig. 6.5a",
                quote,
                measured: format!(
                    "train score higher than the next best baseline ({next_best}) at {higher} of the {} grid budgets in 100 000–200 000 {}",
                    in_range.len(),
                    context.unit()
                ),
                verdict: if verdicts.contains(&Verdict::TooFewSeeds) {
                    ClaimVerdict::Inconclusive
                } else {
                    verdict_of(2 * higher > in_range.len())
                },
            });
        }
        _ => claims.push(Claim {
            source: "§6.5.2, fig. 6.5a",
            quote,
            measured: format!("no grid budget lies in 100 000–200 000 {}", context.unit()),
            verdict: ClaimVerdict::NotTestable,
        }),
    }
    if context.has_test {
        let mut parts = Vec::new();
        let mut supported = true;
        let mut verdicts = Vec::new();
        for baseline in context.baselines() {
            let difference =
                context.compare(OURS, &baseline, SeedQuantity::AtFixedBudget(Phase::Test));
            verdicts.push(difference.claim_verdict());
            supported &= if baseline == "RegretBeamSearch" {
                difference.verdict != Verdict::SecondHigher
            } else {
                difference.verdict == Verdict::FirstHigher
            };
            parts.push(format!(
                "vs {baseline}: {} ({})",
                interval_text(&difference),
                difference.verdict.phrase()
            ));
        }
        claims.push(Claim {
            source: "§6.5.2, fig. 6.6",
            quote: "a marginal improvement … as compared to the next best baseline, RegretBeamSearch, and significant improvement … compared to the other baselines",
            measured: format!(
                "test score at the fixed budget {} {}, ours − baseline: {}",
                context.fixed,
                context.unit(),
                parts.join("; ")
            ),
            verdict: if verdicts.contains(&Verdict::TooFewSeeds) {
                ClaimVerdict::Inconclusive
            } else {
                verdict_of(supported)
            },
        });
    }
}

fn keycorridor_claims(context: &Context<'_>, claims: &mut Vec<Claim>) {
    if context.has_test {
        let (measured, verdicts) =
            context.against_baselines(SeedQuantity::AtFixedBudget(Phase::Test));
        claims.push(Claim {
            source: "§6.5.3, fig. 6.8",
            quote: "a marginal improvement of the agent training curve when trained with our algorithm's curriculum as compared to the other baseline methods",
            measured: format!(
                "test score at the fixed budget {} {}, ours − baseline: {measured}",
                context.fixed,
                context.unit()
            ),
            verdict: all_pairs(&verdicts, Verdict::FirstHigher),
        });
    }
}

fn consistency_claim(context: &Context<'_>, claims: &mut Vec<Claim>) {
    let aggregates = &context.report.aggregates;
    let mean_std = |name: &str, phase: Phase| {
        aggregates
            .utility_vs_budget
            .iter()
            .find(|curve| curve.generator == name && curve.phase == phase)
            .map_or(f64::NAN, |curve| {
                let values: Vec<f64> = curve
                    .points
                    .iter()
                    .filter(|point| context.grid.contains(&point.budget) && point.score.count > 1)
                    .map(|point| point.score.std)
                    .collect();
                values.iter().sum::<f64>() / values.len() as f64
            })
    };
    let phases: Vec<Phase> = if context.has_test {
        vec![Phase::Train, Phase::Test]
    } else {
        vec![Phase::Train]
    };
    let mut parts = Vec::new();
    let mut smallest_everywhere = true;
    for phase in phases {
        let ours = mean_std(OURS, phase);
        let mut texts = vec![format!("{OURS} {ours:.1}")];
        for baseline in context.baselines() {
            let theirs = mean_std(&baseline, phase);
            smallest_everywhere &= ours < theirs;
            texts.push(format!("{baseline} {theirs:.1}"));
        }
        parts.push(format!("{}: {}", phase.name(), texts.join(", ")));
    }
    claims.push(Claim {
        source: "§6.5.3–6.5.4",
        quote: "our algorithm is the most consistent with the smallest error bars in both training and testing phases",
        measured: format!(
            "mean over the grid of the std over seeds — {} (descriptive: no test of variances)",
            parts.join("; ")
        ),
        verdict: enough_seeds(context.seeds.len(), smallest_everywhere),
    });
}

fn table_claims(context: &Context<'_>, domain: DomainKind, claims: &mut Vec<Claim>) {
    for row in table_6_1(domain) {
        let values: Vec<f64> = context
            .values(row.generator, SeedQuantity::EvaluationsUntilBest)
            .into_iter()
            .flatten()
            .collect();
        if values.is_empty() {
            continue;
        }
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let (low, high) = bootstrap_interval(&values);
        let inside = (low..=high).contains(&row.count);
        claims.push(Claim {
            source: "Table 6.1",
            quote: match row.generator {
                "SourceTaskUtilityLazyDFS" => "SourceTaskUtilityLazyDFS: evaluations until the estimated best was found",
                "RegretBeamSearch" => "RegretBeamSearch: evaluations until the estimated best was found",
                _ => "PolicyChangeDFS: evaluations until the estimated best was found",
            },
            measured: format!(
                "ours {mean:.1} (95 % interval of the mean [{low:.1}, {high:.1}], {} seeds) against the dissertation's {:.2} ({:.2} % of {})",
                values.len(),
                row.count,
                row.percent,
                row.tree_size
            ),
            verdict: enough_seeds(values.len(), inside),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use Verdict::{FirstHigher, Identical, NoDetectableDifference, SecondHigher, TooFewSeeds};

    #[test]
    fn a_win_is_reproduced_only_when_every_pair_is_called_for_it() {
        assert_eq!(
            all_pairs(&[FirstHigher, FirstHigher], FirstHigher),
            ClaimVerdict::Reproduced
        );
        for losing in [NoDetectableDifference, Identical, SecondHigher] {
            assert_eq!(
                all_pairs(&[FirstHigher, losing], FirstHigher),
                ClaimVerdict::NotReproduced,
                "{losing:?}"
            );
        }
        // "Lower cost" claims ask for SecondHigher of ours − baseline.
        assert_eq!(
            all_pairs(&[SecondHigher], SecondHigher),
            ClaimVerdict::Reproduced
        );
    }

    #[test]
    fn a_win_with_too_few_seeds_is_inconclusive_not_refuted() {
        // With 2 seeds every "A beats B" claim used to read "not reproduced".
        assert_eq!(
            all_pairs(&[TooFewSeeds, TooFewSeeds], FirstHigher),
            ClaimVerdict::Inconclusive
        );
        assert_eq!(
            all_pairs(&[FirstHigher, TooFewSeeds], FirstHigher),
            ClaimVerdict::Inconclusive
        );
    }

    #[test]
    fn at_least_as_good_fails_on_one_pair_against_it_and_holds_on_ties() {
        assert_eq!(
            no_pair(
                &[FirstHigher, NoDetectableDifference, Identical],
                SecondHigher
            ),
            ClaimVerdict::Reproduced
        );
        assert_eq!(
            no_pair(&[FirstHigher, SecondHigher], SecondHigher),
            ClaimVerdict::NotReproduced
        );
    }

    #[test]
    fn at_least_as_good_with_too_few_seeds_is_inconclusive_whatever_the_intervals() {
        // The wrong §6.5.4 row: with 2 seeds all three intervals of ours − baseline lay below 0,
        // each comparison was "too few seeds", and the claim read "reproduced".
        let below_zero = compare_paired(&[Some(1.0), Some(2.0)], &[Some(5.0), Some(7.0)]);
        assert!(below_zero.high < 0.0, "{below_zero:?}");
        assert_eq!(below_zero.verdict, TooFewSeeds);
        assert_eq!(
            no_pair(&[below_zero.verdict; 3], SecondHigher),
            ClaimVerdict::Inconclusive
        );
    }

    #[test]
    fn series_identical_on_too_few_seeds_decide_no_claim() {
        // The FrozenLake study's §6.5.4 row: with 2 seeds PolicyChangeLazyDFS and ours were equal
        // on both, the comparison "identical on every seed", and the claim read "not reproduced".
        let identical = compare_paired(&[Some(3.0), Some(4.0)], &[Some(3.0), Some(4.0)]);
        assert_eq!(identical.verdict, Identical);
        assert_eq!(identical.claim_verdict(), TooFewSeeds);
        assert_eq!(
            all_pairs(&[identical.claim_verdict()], SecondHigher),
            ClaimVerdict::Inconclusive
        );
        let seeds = MIN_PAIRED_SEEDS;
        let same: Vec<Option<f64>> = (0..seeds).map(|seed| Some(seed as f64)).collect();
        let enough = compare_paired(&same, &same);
        assert_eq!(enough.claim_verdict(), Identical);
        assert_eq!(
            all_pairs(&[enough.claim_verdict()], SecondHigher),
            ClaimVerdict::NotReproduced
        );
    }

    #[test]
    fn statistics_over_seeds_decide_only_with_enough_seeds() {
        assert_eq!(
            enough_seeds(MIN_PAIRED_SEEDS - 1, true),
            ClaimVerdict::Inconclusive
        );
        assert_eq!(
            enough_seeds(MIN_PAIRED_SEEDS - 1, false),
            ClaimVerdict::Inconclusive
        );
        assert_eq!(
            enough_seeds(MIN_PAIRED_SEEDS, true),
            ClaimVerdict::Reproduced
        );
        assert_eq!(
            enough_seeds(MIN_PAIRED_SEEDS, false),
            ClaimVerdict::NotReproduced
        );
    }

    #[test]
    fn every_verdict_has_its_own_phrase() {
        let phrases: Vec<&str> = ClaimVerdict::ALL.iter().map(|v| v.phrase()).collect();
        assert_eq!(
            phrases,
            [
                "reproduced",
                "not reproduced",
                "inconclusive",
                "not testable here"
            ]
        );
    }
}
