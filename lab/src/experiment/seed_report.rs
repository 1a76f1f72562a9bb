//! The per-seed numbers of the figures, read off one [`SeedRun`]:
//! - for each generator and each budget δ of the grid: the returned curriculum (the best train
//!   score among the evaluations finished within δ, design.md §5 "Result"), its train and test score;
//!   and the evaluations until the tree's best train-score node was found (Table 6.1);
//! - the reference points of each phase: best, worst and empty curriculum over the whole tree
//!   (best/worst over every node, the empty curriculum included; ties to the first in tree order),
//!   plus the test score of the train phase's best node ("estimated best");
//! - source-task utility (figure 6.3) in each phase: for source t and a category of curricula, the
//!   mean score of the curricula of the category that contain t. Curricula = the non-empty nodes;
//!   categories: all, the top 30 and the bottom 90 by that phase's score (ties in tree order;
//!   fewer if the tree is smaller). The dissertation uses the test phase (1400 episodes);
//! - the jumpstart (Eq. 3.2) of each returned curriculum's test phase, beside its test score;
//! - how many source trainings (configurations) of the tree hit the episode cap.

use cursus_common::curriculum::{Curriculum, TaskIndex};
use serde::Serialize;

use super::seed_run::{PhaseSeconds, SeedRun, TreeNode};
use super::seed_verification::SeedVerification;
use cursus_search::Generator;

/// Size of figure 6.3's "top" category.
pub const TOP_CURRICULA: usize = 30;
/// Size of figure 6.3's "bottom" category.
pub const BOTTOM_CURRICULA: usize = 90;

/// A training or test phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Scores of the search (target training set, E episodes).
    Train,
    /// Scores of the test phase (target test set, E_test episodes).
    Test,
}

impl Phase {
    /// `train` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Train => "train",
            Phase::Test => "test",
        }
    }
}

/// One node as written to the results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeRow {
    /// Task indices in training order.
    pub curriculum: Vec<TaskIndex>,
    /// Train score.
    pub train_score: f64,
    /// Test score, if the domain has a test phase.
    pub test_score: Option<f64>,
    /// Cost in the budget unit.
    pub cost: u64,
    /// Source + target steps of the evaluation.
    pub steps: u64,
    /// Source + target episodes of the evaluation.
    pub episodes: u64,
    /// Steps of the test phase (0 without one).
    pub test_steps: u64,
    /// Test-phase jumpstart (mean return of the first N test episodes).
    pub test_jumpstart: Option<f64>,
    /// Configurations of the appended task whose training hit the episode cap.
    pub capped_configurations: u32,
}

/// A reference curriculum and its score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReferencePoint {
    /// The curriculum.
    pub curriculum: Vec<TaskIndex>,
    /// Its score in the phase.
    pub score: f64,
}

/// Best, worst and empty curriculum of one phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct References {
    /// The phase.
    pub phase: Phase,
    /// Highest score.
    pub best: ReferencePoint,
    /// Lowest score.
    pub worst: ReferencePoint,
    /// The empty curriculum (no source training).
    pub empty: ReferencePoint,
}

/// A generator's result at one budget.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BudgetResult {
    /// δ.
    pub budget: u64,
    /// Evaluations finished within δ.
    pub evaluations: usize,
    /// The returned curriculum; `None` if δ does not cover the root.
    pub curriculum: Option<Vec<TaskIndex>>,
    /// Its train score.
    pub train_score: Option<f64>,
    /// Its test score.
    pub test_score: Option<f64>,
    /// Its test-phase jumpstart.
    pub test_jumpstart: Option<f64>,
}

/// One generator in one seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GeneratorSeedResult {
    /// The generator.
    pub generator: Generator,
    /// Evaluations of the unlimited replay (the tree's size when every node is reachable).
    pub evaluations: usize,
    /// Its cost (the tree's total cost).
    pub total_cost: u64,
    /// 1-based position in the trace where the tree's best train score was first reached.
    pub evaluations_until_best: usize,
    /// Cumulative cost (budget unit) when the tree's best train score was first reached.
    pub cost_until_best: u64,
    /// The result at each budget of the grid (fixed budget included).
    pub at_budgets: Vec<BudgetResult>,
}

impl GeneratorSeedResult {
    /// The result at `budget`, if it is one of [`Self::at_budgets`].
    pub fn at(&self, budget: u64) -> Option<&BudgetResult> {
        self.at_budgets.iter().find(|at| at.budget == budget)
    }
}

/// Figure 6.3's value for one (phase, category, source).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceUtility {
    /// The phase whose scores rank and average.
    pub phase: Phase,
    /// `all`, `top30` or `bottom90`.
    pub category: &'static str,
    /// The source task index.
    pub source: TaskIndex,
    /// Curricula of the category containing the source.
    pub curricula: usize,
    /// Their mean score; `None` if there are none.
    pub utility: Option<f64>,
}

/// A test-phase learning curve (figures 6.6/6.8).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LearningCurve {
    /// A compared generator's name, `untrained` or `worst`.
    pub series: String,
    /// The curriculum.
    pub curriculum: Vec<TaskIndex>,
    /// Mean return of each test episode over the test tasks.
    pub curve: Vec<f64>,
}

/// Everything of one seed, as written to the results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedReport {
    /// The run seed.
    pub seed: u64,
    /// The cache namespace of its tree.
    pub namespace: String,
    /// Nodes trained in this run (0 when cached).
    pub trained: usize,
    /// Nodes read from the cache.
    pub cache_hits: usize,
    /// Nodes whose test phase this run computed.
    pub tested: usize,
    /// Nodes whose test phase was read from the test-phase store.
    pub test_hits: usize,
    /// Source trainings (one per configuration of each node's appended task) that hit the
    /// episode cap, over the whole tree.
    pub capped_trainings: u64,
    /// Source trainings over the whole tree (configurations trained).
    pub source_trainings: u64,
    /// Nodes with at least one capped training.
    pub nodes_with_capped_training: usize,
    /// The tree's total cost.
    pub tree_cost: u64,
    /// Learning steps of the tree's evaluations, source and target (the whole tree, whether
    /// trained in this run or read from the cache).
    pub tree_steps: u64,
    /// Learning steps of the test phase over the whole tree (0 without one).
    pub test_steps: u64,
    /// Wall times.
    pub seconds: PhaseSeconds,
    /// The first node (tree order) of highest train score: the "estimated best" of Table 6.1.
    pub estimated_best: Vec<TaskIndex>,
    /// Its test score.
    pub estimated_best_test_score: Option<f64>,
    /// Reference points of each phase.
    pub references: Vec<References>,
    /// Each generator.
    pub generators: Vec<GeneratorSeedResult>,
    /// Figure 6.3.
    pub source_utility: Vec<SourceUtility>,
    /// Figures 6.6/6.8: untrained, worst, and each compared generator at the fixed budget.
    pub learning_curves: Vec<LearningCurve>,
    /// Every node.
    pub nodes: Vec<NodeRow>,
    /// The verified test scores (`--verify-seeds K ≥ 1`; absent from the JSON otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verification: Option<SeedVerification>,
}

impl SeedReport {
    /// The result of the generator named `name`, if this seed replayed it.
    pub fn generator(&self, name: &str) -> Option<&GeneratorSeedResult> {
        self.generators
            .iter()
            .find(|result| result.generator.to_string() == name)
    }
}

/// How many configurations training on `node`'s appended task means (0 for the root).
pub type ConfigurationsOf<'a> = &'a dyn Fn(&Curriculum) -> u64;

fn score_in(node: &TreeNode, phase: Phase) -> Option<f64> {
    match phase {
        Phase::Train => Some(node.result.score),
        Phase::Test => node.test_score,
    }
}

/// The first node of maximal (`highest`) or minimal score in `phase`.
fn extreme(run: &SeedRun, phase: Phase, highest: bool) -> Option<&TreeNode> {
    let mut found: Option<(&TreeNode, f64)> = None;
    for node in &run.nodes {
        let Some(score) = score_in(node, phase) else {
            continue;
        };
        let better = match found {
            None => true,
            Some((_, current)) if highest => score > current,
            Some((_, current)) => score < current,
        };
        if better {
            found = Some((node, score));
        }
    }
    found.map(|(node, _)| node)
}

fn reference(node: &TreeNode, phase: Phase) -> ReferencePoint {
    ReferencePoint {
        curriculum: node.node.tasks().to_vec(),
        score: score_in(node, phase).expect("a scored node"),
    }
}

/// The phases with scores in this run.
pub fn phases(run: &SeedRun) -> Vec<Phase> {
    let mut phases = vec![Phase::Train];
    if run.nodes.iter().all(|node| node.test_score.is_some()) && !run.nodes.is_empty() {
        phases.push(Phase::Test);
    }
    phases
}

/// Figure 6.3's values of one phase.
pub fn source_utility(run: &SeedRun, phase: Phase, source_count: usize) -> Vec<SourceUtility> {
    let mut ranked: Vec<(&Curriculum, f64)> = run
        .nodes
        .iter()
        .filter(|node| !node.node.is_empty())
        .filter_map(|node| Some((&node.node, score_in(node, phase)?)))
        .collect();
    // Stable sort: ties keep tree order.
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let bottom_start = ranked.len().saturating_sub(BOTTOM_CURRICULA);
    let categories: [(&'static str, &[(&Curriculum, f64)]); 3] = [
        ("all", &ranked),
        ("top30", &ranked[..ranked.len().min(TOP_CURRICULA)]),
        ("bottom90", &ranked[bottom_start..]),
    ];
    let mut rows = Vec::new();
    for (category, members) in categories {
        for source in 0..source_count as TaskIndex {
            let scores: Vec<f64> = members
                .iter()
                .filter(|(node, _)| node.contains(source))
                .map(|(_, score)| *score)
                .collect();
            rows.push(SourceUtility {
                phase,
                category,
                source,
                curricula: scores.len(),
                utility: (!scores.is_empty())
                    .then(|| scores.iter().sum::<f64>() / scores.len() as f64),
            });
        }
    }
    rows
}

/// Reads the figures' per-seed numbers off `run` for the budgets `budgets`.
pub fn seed_report(
    run: &SeedRun,
    budgets: &[u64],
    compared: &[Generator],
    fixed_budget: u64,
    source_count: usize,
    configurations_of: ConfigurationsOf<'_>,
) -> SeedReport {
    let phases = phases(run);
    let estimated_best = extreme(run, Phase::Train, true).expect("the tree has a root");
    let references = phases
        .iter()
        .map(|&phase| References {
            phase,
            best: reference(extreme(run, phase, true).expect("scored"), phase),
            worst: reference(extreme(run, phase, false).expect("scored"), phase),
            empty: reference(run.node(&Curriculum::root()).expect("the root"), phase),
        })
        .collect();
    let test_of = |node: &Curriculum| run.node(node).and_then(|node| node.test_score);
    let jumpstart_of = |node: &Curriculum| run.node(node).and_then(|node| node.test_jumpstart);
    let generators = run
        .traces
        .iter()
        .map(|(generator, trace)| {
            let best_score = estimated_best.result.score;
            let best_index = trace
                .points()
                .iter()
                .position(|point| point.score >= best_score);
            let evaluations_until_best = best_index.map_or(0, |index| index + 1);
            let cost_until_best =
                best_index.map_or(0, |index| trace.points()[index].cumulative_cost);
            GeneratorSeedResult {
                generator: *generator,
                evaluations: trace.points().len(),
                total_cost: trace
                    .points()
                    .last()
                    .map_or(0, |point| point.cumulative_cost),
                evaluations_until_best,
                cost_until_best,
                at_budgets: budgets
                    .iter()
                    .map(|&budget| {
                        let best = trace.best_within(budget);
                        BudgetResult {
                            budget,
                            evaluations: trace.evaluations_within(budget),
                            curriculum: best.map(|point| point.node.tasks().to_vec()),
                            train_score: best.map(|point| point.score),
                            test_score: best.and_then(|point| test_of(&point.node)),
                            test_jumpstart: best.and_then(|point| jumpstart_of(&point.node)),
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    let source_utility = phases
        .iter()
        .flat_map(|&phase| source_utility(run, phase, source_count))
        .collect();
    let mut learning_curves = Vec::new();
    let mut curve = |series: String, node: &Curriculum| {
        if let Some(curve) = run.curves.get(node) {
            learning_curves.push(LearningCurve {
                series,
                curriculum: node.tasks().to_vec(),
                curve: curve.clone(),
            });
        }
    };
    for (generator, trace) in &run.traces {
        if compared.contains(generator) {
            if let Some(point) = trace.best_within(fixed_budget) {
                curve(generator.to_string(), &point.node);
            }
        }
    }
    curve("untrained".into(), &Curriculum::root());
    if let Some(worst) = run.worst_test_node() {
        curve("worst".into(), &worst.node);
    }
    SeedReport {
        seed: run.seed,
        namespace: run.namespace.clone(),
        trained: run.trained,
        cache_hits: run.cache_hits,
        tested: run.tested,
        test_hits: run.test_hits,
        capped_trainings: run
            .nodes
            .iter()
            .map(|node| u64::from(node.result.capped_configurations))
            .sum(),
        source_trainings: run
            .nodes
            .iter()
            .map(|node| configurations_of(&node.node))
            .sum(),
        nodes_with_capped_training: run
            .nodes
            .iter()
            .filter(|node| node.result.capped_configurations > 0)
            .count(),
        tree_cost: run.total_cost(),
        tree_steps: run
            .nodes
            .iter()
            .map(|node| node.result.source_steps + node.result.target_steps)
            .sum(),
        test_steps: run.nodes.iter().map(|node| node.test_steps).sum(),
        seconds: run.seconds,
        estimated_best: estimated_best.node.tasks().to_vec(),
        estimated_best_test_score: estimated_best.test_score,
        references,
        generators,
        source_utility,
        learning_curves,
        nodes: run
            .nodes
            .iter()
            .map(|node| NodeRow {
                curriculum: node.node.tasks().to_vec(),
                train_score: node.result.score,
                test_score: node.test_score,
                cost: node.cost,
                steps: node.result.source_steps + node.result.target_steps,
                episodes: node.result.source_episodes + node.result.target_episodes,
                test_steps: node.test_steps,
                test_jumpstart: node.test_jumpstart,
                capped_configurations: node.result.capped_configurations,
            })
            .collect(),
        verification: run.verification.clone(),
    }
}

#[cfg(test)]
mod tests {
    use rustc_hash::FxHashMap;

    use super::*;
    use cursus_common::node_result::NodeResult;
    use cursus_search::AnytimeTrace;

    fn tree_node(tasks: &[TaskIndex], train: f64, test: f64) -> TreeNode {
        TreeNode {
            node: Curriculum::from_tasks(tasks.to_vec()).unwrap(),
            result: NodeResult {
                score: train,
                ..NodeResult::default()
            },
            cost: 10,
            test_score: Some(test),
            test_steps: 0,
            test_jumpstart: Some(test / 10.0),
        }
    }

    /// root 0/5, [0] 3/1, [1] 1/4, [0,1] 2/2, [1,0] 4/0 (train/test).
    fn run() -> SeedRun {
        let nodes = vec![
            tree_node(&[], 0.0, 5.0),
            tree_node(&[0], 3.0, 1.0),
            tree_node(&[1], 1.0, 4.0),
            tree_node(&[0, 1], 2.0, 2.0),
            tree_node(&[1, 0], 4.0, 0.0),
        ];
        let mut trace = AnytimeTrace::new();
        for node in &nodes {
            trace.record(node.node.clone(), node.result.score, node.cost);
        }
        SeedRun {
            seed: 1,
            namespace: "n".into(),
            nodes,
            trained: 0,
            cache_hits: 5,
            tested: 5,
            test_hits: 0,
            traces: vec![("RegretBFS".parse().unwrap(), trace)],
            curves: FxHashMap::default(),
            seconds: PhaseSeconds {
                tree: 0.0,
                replay: 0.0,
                test: 0.0,
            },
            verification: None,
        }
    }

    #[test]
    fn source_utility_averages_the_curricula_containing_each_source() {
        let rows = source_utility(&run(), Phase::Train, 2);
        let value = |category: &str, source: TaskIndex| {
            rows.iter()
                .find(|row| row.category == category && row.source == source)
                .map(|row| (row.curricula, row.utility))
                .unwrap()
        };
        // Source 0 is in [0], [0,1], [1,0]: (3 + 2 + 4) / 3; the root is not a candidate.
        assert_eq!(value("all", 0), (3, Some(3.0)));
        assert_eq!(value("all", 1), (3, Some(7.0 / 3.0)));
        // Four candidates: top30 and bottom90 hold all of them.
        assert_eq!(value("top30", 0), value("all", 0));
        assert_eq!(value("bottom90", 1), value("all", 1));
    }

    #[test]
    fn references_and_budget_results_follow_the_result_rule() {
        let report = seed_report(&run(), &[25, 50], &[], 50, 2, &|node: &Curriculum| {
            node.len().min(1) as u64
        });
        assert_eq!(report.source_trainings, 4);
        assert_eq!(report.capped_trainings, 0);
        assert_eq!(report.estimated_best, vec![1, 0]);
        assert_eq!(report.estimated_best_test_score, Some(0.0));
        let test = report
            .references
            .iter()
            .find(|r| r.phase == Phase::Test)
            .unwrap();
        assert_eq!(
            (test.best.score, test.worst.score, test.empty.score),
            (5.0, 0.0, 5.0)
        );
        let generator = &report.generators[0];
        assert_eq!(generator.evaluations_until_best, 5);
        // Five nodes of cost 10 each: the best ([1, 0]) is the fifth.
        assert_eq!(generator.cost_until_best, 50);
        // δ = 25 covers two evaluations (root, [0]): [0] is returned.
        let at_25 = &generator.at_budgets[0];
        assert_eq!(
            (
                at_25.evaluations,
                at_25.curriculum.clone(),
                at_25.test_score
            ),
            (2, Some(vec![0]), Some(1.0))
        );
        assert_eq!(generator.at_budgets[1].curriculum, Some(vec![1, 0]));
    }
}
