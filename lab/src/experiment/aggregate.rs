//! Aggregates over run seeds (mean ± sample std, [`MeanStd`]) — the data of the figures:
//! - utility vs budget (6.4, 6.5, 6.7): per generator, phase and budget, the returned curriculum's
//!   score;
//! - the generator ranking of figure 6.4: generators ordered by their *train-phase utility area*
//!   — the mean, over the grid budgets (the fixed budget left out unless it is on the grid), of the
//!   seed-mean train score of the returned curriculum (a budget where no seed has a result is
//!   skipped) — highest first; ties by the seed-mean train score at the largest grid budget, then by
//!   `Generator::all()` order. The test phase is never used to pick (it is not fed back);
//! - reference lines: best, worst, empty (and the estimated best's test score) per phase;
//! - Table 6.1: evaluations until the estimated best, count and % of the tree;
//! - figure 6.3: source-task utility per phase and category;
//! - figures 6.6/6.8: per-episode learning curves, per series;
//! - the ranking with its ties stated ([`TiedRank`]: generators whose per-seed train areas are
//!   identical share a rank) and paired comparisons of every two compared generators
//!   ([`PairedRow`], `paired_statistics`), so a difference is called only when it is not noise;
//! - with `--verify-seeds K`, the share of the achievable gain and its gap split
//!   ([`VerificationAggregate`], `verification`, design.md §8).

use cursus_common::curriculum::TaskIndex;
use cursus_common::registry::DomainKind;
use serde::Serialize;

use super::config::{generator_names, VerifySettings};
use super::dissertation::dissertation_row;
use super::paired_statistics::{compare_paired, rank_with_ties, PairedDifference};
use super::seed_report::{Phase, SeedReport};
use super::statistics::MeanStd;
use super::verification_aggregate::{aggregate_verification, VerificationAggregate};
use cursus_search::Generator;

/// How many generators figure 6.4 shows.
pub const TOP_GENERATORS: usize = 3;

/// One point of a utility-vs-budget curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BudgetPoint {
    /// δ.
    pub budget: u64,
    /// The returned curriculum's score over seeds.
    pub score: MeanStd,
    /// Evaluations finished within δ, over seeds.
    pub evaluations: MeanStd,
}

/// A generator's utility-vs-budget curve in one phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BudgetCurve {
    /// The generator.
    pub generator: String,
    /// The phase.
    pub phase: Phase,
    /// One point per budget (grid and fixed budget).
    pub points: Vec<BudgetPoint>,
}

/// A generator's place in the ranking of figure 6.4.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RankedGenerator {
    /// 1 = best.
    pub rank: usize,
    /// The generator.
    pub generator: String,
    /// The ranking value: mean train utility over the grid budgets.
    pub train_area: f64,
    /// Seed-mean train score at the largest grid budget.
    pub train_final: f64,
    /// The same area in the test phase (for information; NaN without a test phase).
    pub test_area: f64,
    /// Seed-mean test score at the largest grid budget.
    pub test_final: f64,
}

/// A generator's rank with ties stated: generators with identical per-seed train areas share it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TiedRank {
    /// Competition rank (1, 1, 3, ...).
    pub rank: usize,
    /// The generator.
    pub generator: String,
    /// Mean over seeds of the per-seed train area.
    pub train_area: f64,
    /// The other generators whose per-seed train areas equal this one's on every seed.
    pub identical_to: Vec<String>,
}

/// A paired comparison of two generators on one per-seed quantity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedRow {
    /// The quantity (`evaluations_until_best`, `train_area`, `test_at_fixed_budget`, ...).
    pub quantity: &'static str,
    /// Whether higher or lower values are better.
    pub better: &'static str,
    /// The first generator (the difference is first − second).
    pub first: String,
    /// The second generator.
    pub second: String,
    /// Mean difference, interval and verdict.
    pub difference: PairedDifference,
}

/// A reference line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReferenceLine {
    /// The phase.
    pub phase: Phase,
    /// `best`, `worst`, `empty` or (test phase) `estimated-best`.
    pub reference: &'static str,
    /// Its score over seeds.
    pub score: MeanStd,
}

/// One row of Table 6.1.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvaluationsUntilBest {
    /// The generator.
    pub generator: String,
    /// Evaluations until the estimated best, over seeds.
    pub evaluations: MeanStd,
    /// The mean as a percentage of the tree.
    pub percent_of_tree: f64,
    /// The tree's size.
    pub tree_size: usize,
    /// The dissertation's count, if it reports this generator for this domain.
    pub dissertation_count: Option<f64>,
    /// The dissertation's percentage.
    pub dissertation_percent: Option<f64>,
}

/// Figure 6.3's bar for one (phase, category, source).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceUtilityBar {
    /// The phase.
    pub phase: Phase,
    /// `all`, `top30` or `bottom90`.
    pub category: &'static str,
    /// The source index.
    pub source: TaskIndex,
    /// The source's name.
    pub source_name: String,
    /// Utility over the seeds where the source occurs in the category.
    pub utility: MeanStd,
    /// Curricula of the category containing the source, over seeds.
    pub curricula: MeanStd,
}

/// One learning curve over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurveAggregate {
    /// A compared generator, `untrained` or `worst`.
    pub series: String,
    /// Per test episode (0-based), over seeds.
    pub episodes: Vec<MeanStd>,
}

/// A compared generator at the fixed budget.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FixedBudgetResult {
    /// The generator.
    pub generator: String,
    /// Train score of its curriculum.
    pub train: MeanStd,
    /// Test score of its curriculum.
    pub test: MeanStd,
    /// Test-phase jumpstart (Eq. 3.2) of its curriculum.
    pub jumpstart: MeanStd,
}

/// Every aggregate of the experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aggregates {
    /// The grid budgets (evenly spaced or given).
    pub grid_budgets: Vec<u64>,
    /// The fixed budget.
    pub fixed_budget: u64,
    /// Nodes in the tree.
    pub tree_size: usize,
    /// Every generator's utility-vs-budget curve, per phase.
    pub utility_vs_budget: Vec<BudgetCurve>,
    /// Every generator, ranked (figure 6.4 shows the first three).
    pub ranking: Vec<RankedGenerator>,
    /// Reference lines.
    pub references: Vec<ReferenceLine>,
    /// Table 6.1, for every generator (compared ones first, in the order given).
    pub table_6_1: Vec<EvaluationsUntilBest>,
    /// Figure 6.3.
    pub source_utility: Vec<SourceUtilityBar>,
    /// Figures 6.6/6.8.
    pub learning_curves: Vec<CurveAggregate>,
    /// The compared generators at the fixed budget.
    pub fixed_budget_results: Vec<FixedBudgetResult>,
    /// Test-phase jumpstart of the best, worst and empty curriculum of the test phase.
    pub jumpstart_references: Vec<(String, MeanStd)>,
    /// Every generator ranked by per-seed train area, ties stated.
    pub ranking_ties: Vec<TiedRank>,
    /// Paired comparisons of every two compared generators.
    pub paired: Vec<PairedRow>,
    /// The verified test scores (`--verify-seeds K ≥ 1`; absent from the JSON otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verification: Option<VerificationAggregate>,
}

/// What the aggregation needs besides the seed reports.
#[derive(Debug, Clone)]
pub struct AggregationInput<'a> {
    /// The domain (for the dissertation's numbers).
    pub domain: DomainKind,
    /// Source names, by index.
    pub source_names: &'a [String],
    /// The grid budgets.
    pub grid_budgets: &'a [u64],
    /// The fixed budget.
    pub fixed_budget: u64,
    /// The replayed generators, in `Generator::all()` order.
    pub generators: &'a [Generator],
    /// The compared generators.
    pub compared: &'a [Generator],
    /// Nodes in the tree.
    pub tree_size: usize,
    /// K and M of the verified test scores; `None`: off.
    pub verify: Option<VerifySettings>,
}

/// A per-seed quantity of the paired comparisons.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeedQuantity {
    /// Table 6.1: evaluations until the estimated best (lower is better).
    EvaluationsUntilBest,
    /// Budget spent until the estimated best (lower is better).
    CostUntilBest,
    /// Mean over the grid of the train score of the returned curriculum.
    Area(Phase),
    /// Score of the returned curriculum at the fixed budget.
    AtFixedBudget(Phase),
    /// Test-phase jumpstart of the curriculum returned at the fixed budget.
    JumpstartAtFixedBudget,
}

impl SeedQuantity {
    /// Every quantity compared.
    pub const ALL: [SeedQuantity; 7] = [
        SeedQuantity::EvaluationsUntilBest,
        SeedQuantity::CostUntilBest,
        SeedQuantity::Area(Phase::Train),
        SeedQuantity::Area(Phase::Test),
        SeedQuantity::AtFixedBudget(Phase::Train),
        SeedQuantity::AtFixedBudget(Phase::Test),
        SeedQuantity::JumpstartAtFixedBudget,
    ];

    /// Its name in the outputs.
    pub fn name(self) -> &'static str {
        match self {
            SeedQuantity::EvaluationsUntilBest => "evaluations_until_best",
            SeedQuantity::CostUntilBest => "cost_until_best",
            SeedQuantity::Area(Phase::Train) => "train_area",
            SeedQuantity::Area(Phase::Test) => "test_area",
            SeedQuantity::AtFixedBudget(Phase::Train) => "train_at_fixed_budget",
            SeedQuantity::AtFixedBudget(Phase::Test) => "test_at_fixed_budget",
            SeedQuantity::JumpstartAtFixedBudget => "jumpstart_at_fixed_budget",
        }
    }

    /// `higher` or `lower`: which is better.
    pub fn better(self) -> &'static str {
        match self {
            SeedQuantity::EvaluationsUntilBest | SeedQuantity::CostUntilBest => "lower",
            _ => "higher",
        }
    }
}

/// The value of `quantity` for `generator` in one seed.
pub fn seed_value(
    report: &SeedReport,
    generator: &str,
    quantity: SeedQuantity,
    grid_budgets: &[u64],
    fixed_budget: u64,
) -> Option<f64> {
    let result = report.generator(generator)?;
    match quantity {
        SeedQuantity::EvaluationsUntilBest => Some(result.evaluations_until_best as f64),
        SeedQuantity::CostUntilBest => Some(result.cost_until_best as f64),
        SeedQuantity::Area(phase) => {
            let values: Vec<f64> = grid_budgets
                .iter()
                .filter_map(|&budget| score_at(report, generator, budget, phase))
                .collect();
            (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
        }
        SeedQuantity::AtFixedBudget(phase) => score_at(report, generator, fixed_budget, phase),
        SeedQuantity::JumpstartAtFixedBudget => result.at(fixed_budget)?.test_jumpstart,
    }
}

/// The per-seed values of `quantity` for `generator`, in seed order.
pub fn seed_values(
    reports: &[SeedReport],
    generator: &str,
    quantity: SeedQuantity,
    grid_budgets: &[u64],
    fixed_budget: u64,
) -> Vec<Option<f64>> {
    reports
        .iter()
        .map(|report| seed_value(report, generator, quantity, grid_budgets, fixed_budget))
        .collect()
}

fn score_at(report: &SeedReport, generator: &str, budget: u64, phase: Phase) -> Option<f64> {
    let at = report.generator(generator)?.at(budget)?;
    match phase {
        Phase::Train => at.train_score,
        Phase::Test => at.test_score,
    }
}

/// Aggregates the seed reports (at least one).
pub fn aggregate(reports: &[SeedReport], input: &AggregationInput<'_>) -> Aggregates {
    let has_test = reports
        .iter()
        .all(|report| report.references.iter().any(|r| r.phase == Phase::Test));
    let phases: Vec<Phase> = if has_test {
        vec![Phase::Train, Phase::Test]
    } else {
        vec![Phase::Train]
    };
    let mut all_budgets: Vec<u64> = input.grid_budgets.to_vec();
    all_budgets.push(input.fixed_budget);
    all_budgets.sort_unstable();
    all_budgets.dedup();

    let mut utility_vs_budget = Vec::new();
    for generator in input.generators {
        let name = generator.to_string();
        for &phase in &phases {
            let points = all_budgets
                .iter()
                .map(|&budget| BudgetPoint {
                    budget,
                    score: MeanStd::of_present(
                        reports.iter().map(|r| score_at(r, &name, budget, phase)),
                    ),
                    evaluations: MeanStd::of_present(reports.iter().map(|report| {
                        Some(report.generator(&name)?.at(budget)?.evaluations as f64)
                    })),
                })
                .collect();
            utility_vs_budget.push(BudgetCurve {
                generator: name.clone(),
                phase,
                points,
            });
        }
    }

    let area_and_final = |name: &str, phase: Phase| -> (f64, f64) {
        let Some(curve) = utility_vs_budget
            .iter()
            .find(|curve| curve.generator == name && curve.phase == phase)
        else {
            return (f64::NAN, f64::NAN);
        };
        let on_grid: Vec<f64> = curve
            .points
            .iter()
            .filter(|point| input.grid_budgets.contains(&point.budget))
            .map(|point| point.score.mean)
            .collect();
        let present: Vec<f64> = on_grid.iter().copied().filter(|v| !v.is_nan()).collect();
        let area = if present.is_empty() {
            f64::NAN
        } else {
            present.iter().sum::<f64>() / present.len() as f64
        };
        (area, on_grid.last().copied().unwrap_or(f64::NAN))
    };
    let mut ranking: Vec<RankedGenerator> = input
        .generators
        .iter()
        .map(|generator| {
            let name = generator.to_string();
            let (train_area, train_final) = area_and_final(&name, Phase::Train);
            let (test_area, test_final) = area_and_final(&name, Phase::Test);
            RankedGenerator {
                rank: 0,
                generator: name,
                train_area,
                train_final,
                test_area,
                test_final,
            }
        })
        .collect();
    // Stable sort keeps Generator::all() order for full ties; NaN (no result) goes last.
    let key = |value: f64| {
        if value.is_nan() {
            f64::NEG_INFINITY
        } else {
            value
        }
    };
    ranking.sort_by(|a, b| {
        key(b.train_area)
            .total_cmp(&key(a.train_area))
            .then(key(b.train_final).total_cmp(&key(a.train_final)))
    });
    for (index, ranked) in ranking.iter_mut().enumerate() {
        ranked.rank = index + 1;
    }

    let mut references = Vec::new();
    for &phase in &phases {
        let of = |pick: fn(&super::seed_report::References) -> f64| {
            MeanStd::of(reports.iter().filter_map(|report| {
                report
                    .references
                    .iter()
                    .find(|r| r.phase == phase)
                    .map(pick)
            }))
        };
        references.push(ReferenceLine {
            phase,
            reference: "best",
            score: of(|r| r.best.score),
        });
        references.push(ReferenceLine {
            phase,
            reference: "worst",
            score: of(|r| r.worst.score),
        });
        references.push(ReferenceLine {
            phase,
            reference: "empty",
            score: of(|r| r.empty.score),
        });
        if phase == Phase::Test {
            references.push(ReferenceLine {
                phase,
                reference: "estimated-best",
                score: MeanStd::of_present(reports.iter().map(|r| r.estimated_best_test_score)),
            });
        }
    }

    let mut table_order: Vec<Generator> = input.compared.to_vec();
    table_order.extend(
        input
            .generators
            .iter()
            .filter(|g| !input.compared.contains(g)),
    );
    let table_6_1 = table_order
        .iter()
        .map(|generator| {
            let name = generator.to_string();
            let evaluations = MeanStd::of_present(reports.iter().map(|report| {
                report
                    .generator(&name)
                    .map(|result| result.evaluations_until_best as f64)
            }));
            let dissertation = dissertation_row(input.domain, &name);
            EvaluationsUntilBest {
                generator: name,
                percent_of_tree: 100.0 * evaluations.mean / input.tree_size as f64,
                evaluations,
                tree_size: input.tree_size,
                dissertation_count: dissertation.map(|row| row.count),
                dissertation_percent: dissertation.map(|row| row.percent),
            }
        })
        .collect();

    let mut source_utility = Vec::new();
    if let Some(first) = reports.first() {
        for row in &first.source_utility {
            let matching = |report: &SeedReport| {
                report
                    .source_utility
                    .iter()
                    .find(|other| {
                        other.phase == row.phase
                            && other.category == row.category
                            && other.source == row.source
                    })
                    .cloned()
            };
            source_utility.push(SourceUtilityBar {
                phase: row.phase,
                category: row.category,
                source: row.source,
                source_name: input
                    .source_names
                    .get(row.source as usize)
                    .cloned()
                    .unwrap_or_default(),
                utility: MeanStd::of_present(
                    reports.iter().map(|r| matching(r).and_then(|m| m.utility)),
                ),
                curricula: MeanStd::of_present(
                    reports
                        .iter()
                        .map(|r| matching(r).map(|m| m.curricula as f64)),
                ),
            });
        }
    }

    let mut series = generator_names(input.compared);
    series.extend(["untrained".to_string(), "worst".to_string()]);
    let learning_curves = series
        .into_iter()
        .filter_map(|name| {
            let curves: Vec<&Vec<f64>> = reports
                .iter()
                .filter_map(|report| {
                    report
                        .learning_curves
                        .iter()
                        .find(|curve| curve.series == name)
                        .map(|curve| &curve.curve)
                })
                .collect();
            let length = curves.iter().map(|curve| curve.len()).max()?;
            let episodes = (0..length)
                .map(|episode| MeanStd::of(curves.iter().filter_map(|c| c.get(episode).copied())))
                .collect();
            Some(CurveAggregate {
                series: name,
                episodes,
            })
        })
        .collect();

    let fixed_budget_results = input
        .compared
        .iter()
        .map(|generator| {
            let name = generator.to_string();
            let of = |phase| {
                MeanStd::of_present(
                    reports
                        .iter()
                        .map(|r| score_at(r, &name, input.fixed_budget, phase)),
                )
            };
            let jumpstart = MeanStd::of_present(seed_values(
                reports,
                &name,
                SeedQuantity::JumpstartAtFixedBudget,
                input.grid_budgets,
                input.fixed_budget,
            ));
            FixedBudgetResult {
                train: of(Phase::Train),
                test: of(Phase::Test),
                jumpstart,
                generator: name,
            }
        })
        .collect();

    let jumpstart_of = |report: &SeedReport, curriculum: &[TaskIndex]| {
        report
            .nodes
            .iter()
            .find(|node| node.curriculum == curriculum)
            .and_then(|node| node.test_jumpstart)
    };
    let jumpstart_references = if has_test {
        ["best", "worst", "empty"]
            .iter()
            .map(|&name| {
                let values = reports.iter().map(|report| {
                    let references = report.references.iter().find(|r| r.phase == Phase::Test)?;
                    let point = match name {
                        "best" => &references.best,
                        "worst" => &references.worst,
                        _ => &references.empty,
                    };
                    jumpstart_of(report, &point.curriculum)
                });
                (name.to_string(), MeanStd::of_present(values))
            })
            .collect()
    } else {
        Vec::new()
    };

    let areas: Vec<Vec<Option<f64>>> = input
        .generators
        .iter()
        .map(|generator| {
            seed_values(
                reports,
                &generator.to_string(),
                SeedQuantity::Area(Phase::Train),
                input.grid_budgets,
                input.fixed_budget,
            )
        })
        .collect();
    let ranking_ties = rank_with_ties(&areas)
        .into_iter()
        .map(|(rank, index)| {
            let present: Vec<f64> = areas[index].iter().flatten().copied().collect();
            TiedRank {
                rank,
                generator: input.generators[index].to_string(),
                train_area: if present.is_empty() {
                    f64::NAN
                } else {
                    present.iter().sum::<f64>() / present.len() as f64
                },
                identical_to: (0..areas.len())
                    .filter(|&other| other != index && areas[other] == areas[index])
                    .map(|other| input.generators[other].to_string())
                    .collect(),
            }
        })
        .collect();

    let mut paired = Vec::new();
    for quantity in SeedQuantity::ALL {
        let test_quantity = matches!(
            quantity,
            SeedQuantity::Area(Phase::Test)
                | SeedQuantity::AtFixedBudget(Phase::Test)
                | SeedQuantity::JumpstartAtFixedBudget
        );
        if test_quantity && !has_test {
            continue;
        }
        for (position, first) in input.compared.iter().enumerate() {
            for second in &input.compared[position + 1..] {
                let values = |generator: &Generator| {
                    seed_values(
                        reports,
                        &generator.to_string(),
                        quantity,
                        input.grid_budgets,
                        input.fixed_budget,
                    )
                };
                paired.push(PairedRow {
                    quantity: quantity.name(),
                    better: quantity.better(),
                    first: first.to_string(),
                    second: second.to_string(),
                    difference: compare_paired(&values(first), &values(second)),
                });
            }
        }
    }

    Aggregates {
        grid_budgets: input.grid_budgets.to_vec(),
        fixed_budget: input.fixed_budget,
        tree_size: input.tree_size,
        utility_vs_budget,
        ranking,
        references,
        table_6_1,
        source_utility,
        learning_curves,
        fixed_budget_results,
        jumpstart_references,
        ranking_ties,
        paired,
        verification: aggregate_verification(reports, input.compared, input.verify),
    }
}
