//! The five heuristics of design.md §4, the estimate for nodes not yet evaluated, and the ranking.
//!
//! | name              | value of node n = parent p + last task m                                    |
//! |-------------------|-----------------------------------------------------------------------------|
//! | Regret            | score(n)                                                                    |
//! | RegretChange      | (score(n) − score(p)) / max(\|score(p)\|, 1)                                |
//! | PolicyChange      | fraction of visited states whose greedy action differs between p's and n's |
//! | SourceTaskUtility | U(m), U(t) = mean score of the evaluated nodes containing t; +∞ if none    |
//! | CurriculumUtility | mean of U(t) over the tasks t of n; +∞ if any U(t) is unknown               |
//!
//! - The first three are *measured* on evaluated nodes. For a node not yet evaluated, their value is
//!   the mean of the same heuristic's values over the *shallowest* evaluated nodes whose last task is
//!   also m, and +∞ if there is none (optimism: an untried task is tried first).
//! - The last two are computed from the history H for evaluated and unevaluated nodes alike.
//! - Ranking: highest value first; ties break by lower last-task index, then by lexicographic prefix.
//!   Values are recomputed from the current H each time a ranking is made.
//!
//! The root has no parent and no last task. Its values are: Regret = score(root); RegretChange = 0,
//! PolicyChange = 0 (nothing was appended, so nothing changed; the root's reported policy-change value
//! is ignored); SourceTaskUtility = CurriculumUtility = 0 (it holds no task). It never enters an
//! estimate (it has no last task), and every traversal ranks it only alone (the first expansion), so
//! these choices never decide an order.
//!
//! H itself (the measured values and the aggregates the estimates and U are read from) lives in
//! [`super::history`].

use std::cmp::Ordering;
use std::fmt;

use cursus_common::curriculum::Curriculum;

use super::history::Measure;
use super::tree::SearchTree;

/// The five heuristics of design.md §4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HeuristicKind {
    Regret,
    RegretChange,
    PolicyChange,
    SourceTaskUtility,
    CurriculumUtility,
}

impl HeuristicKind {
    /// Every heuristic, in the order of design.md §4's table.
    pub const ALL: [HeuristicKind; 5] = [
        HeuristicKind::Regret,
        HeuristicKind::RegretChange,
        HeuristicKind::PolicyChange,
        HeuristicKind::SourceTaskUtility,
        HeuristicKind::CurriculumUtility,
    ];

    /// The name used in generator names (`Regret`, `SourceTaskUtility`, ...).
    pub fn name(self) -> &'static str {
        match self {
            HeuristicKind::Regret => "Regret",
            HeuristicKind::RegretChange => "RegretChange",
            HeuristicKind::PolicyChange => "PolicyChange",
            HeuristicKind::SourceTaskUtility => "SourceTaskUtility",
            HeuristicKind::CurriculumUtility => "CurriculumUtility",
        }
    }

    /// The measure behind a measured heuristic (Regret, RegretChange, PolicyChange); `None` for
    /// the two utilities, which are computed from H directly.
    pub fn measure(self) -> Option<Measure> {
        match self {
            HeuristicKind::Regret => Some(Measure::Regret),
            HeuristicKind::RegretChange => Some(Measure::RegretChange),
            HeuristicKind::PolicyChange => Some(Measure::PolicyChange),
            HeuristicKind::SourceTaskUtility | HeuristicKind::CurriculumUtility => None,
        }
    }

    /// The value of `node` from the current history of `tree`.
    pub fn value(self, tree: &SearchTree, node: &Curriculum) -> f64 {
        let statistics = tree.statistics();
        match self {
            HeuristicKind::Regret | HeuristicKind::RegretChange | HeuristicKind::PolicyChange => {
                let measure = self.measure().expect("a measured heuristic");
                match tree.measured(node) {
                    Some(measured) => measured.of(measure),
                    None => statistics.estimate(measure, node),
                }
            }
            HeuristicKind::SourceTaskUtility => match node.last() {
                None => 0.0,
                Some(last_task) => statistics.task_utility(last_task).unwrap_or(f64::INFINITY),
            },
            HeuristicKind::CurriculumUtility => {
                if node.is_empty() {
                    return 0.0;
                }
                let mut total = 0.0;
                for &task in node.tasks() {
                    match statistics.task_utility(task) {
                        Some(utility) => total += utility,
                        None => return f64::INFINITY,
                    }
                }
                total / node.len() as f64
            }
        }
    }

    /// `candidates`, best-ranked first, by values computed once from the current history.
    pub fn rank(
        self,
        tree: &SearchTree,
        candidates: impl IntoIterator<Item = Curriculum>,
    ) -> Vec<Curriculum> {
        let mut valued: Vec<(f64, Curriculum)> = candidates
            .into_iter()
            .map(|node| (self.value(tree, &node), node))
            .collect();
        valued.sort_by(|(value_a, a), (value_b, b)| ranking_order(*value_a, a, *value_b, b));
        valued.into_iter().map(|(_, node)| node).collect()
    }

    /// The best-ranked of `candidates` (`None` if there are none), in O(candidates · L).
    pub fn best<'a>(
        self,
        tree: &SearchTree,
        candidates: impl IntoIterator<Item = &'a Curriculum>,
    ) -> Option<&'a Curriculum> {
        candidates
            .into_iter()
            .map(|node| (self.value(tree, node), node))
            .min_by(|(value_a, a), (value_b, b)| ranking_order(*value_a, a, *value_b, b))
            .map(|(_, node)| node)
    }
}

impl fmt::Display for HeuristicKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// `Less` when `a` ranks before `b`: higher value first, then lower last-task index, then
/// lexicographically smaller prefix. Distinct curricula never compare `Equal`.
fn ranking_order(value_a: f64, a: &Curriculum, value_b: f64, b: &Curriculum) -> Ordering {
    value_b
        .partial_cmp(&value_a)
        .expect("heuristic values are never NaN: scores and policy changes are finite")
        .then_with(|| a.last().cmp(&b.last()))
        .then_with(|| a.tasks().cmp(b.tasks()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::history::NodeValue;
    use cursus_common::curriculum::TaskIndex;

    fn node(tasks: &[TaskIndex]) -> Curriculum {
        Curriculum::from_tasks(tasks.to_vec()).unwrap()
    }

    fn value(score: f64, policy_change: f64) -> NodeValue {
        NodeValue {
            score,
            policy_change,
        }
    }

    /// 3 sources, L = 3, with root 10, [0] 5, [1] −4, [0,1] 7 and [1,0,2] 100 evaluated.
    fn small_tree() -> SearchTree {
        let mut tree = SearchTree::new(3, 3);
        tree.record_evaluation(Curriculum::root(), value(10.0, 0.9));
        tree.record_evaluation(node(&[0]), value(5.0, 0.25));
        tree.record_evaluation(node(&[1]), value(-4.0, 0.5));
        tree.record_evaluation(node(&[0, 1]), value(7.0, 0.125));
        tree.record_evaluation(node(&[1, 0]), value(-2.0, 0.75));
        tree.record_evaluation(node(&[1, 0, 2]), value(100.0, 1.0));
        tree
    }

    /// The measured heuristics, and the two utilities.
    const MEASURED: [HeuristicKind; 3] = [
        HeuristicKind::Regret,
        HeuristicKind::RegretChange,
        HeuristicKind::PolicyChange,
    ];
    const UTILITIES: [HeuristicKind; 2] = [
        HeuristicKind::SourceTaskUtility,
        HeuristicKind::CurriculumUtility,
    ];

    /// The values of `heuristics` on `tree`, each as a function of a node's tasks.
    fn values_on<const N: usize>(
        tree: &SearchTree,
        heuristics: [HeuristicKind; N],
    ) -> [impl Fn(&[TaskIndex]) -> f64 + '_; N] {
        heuristics.map(|heuristic| move |tasks: &[TaskIndex]| heuristic.value(tree, &node(tasks)))
    }

    #[test]
    fn measured_values_follow_the_table() {
        let tree = small_tree();
        let [regret, change, policy] = values_on(&tree, MEASURED);
        assert_eq!(regret(&[0, 1]), 7.0);
        // (5 − 10) / max(|10|, 1) and (−2 − (−4)) / max(|−4|, 1).
        assert_eq!(change(&[0]), -0.5);
        assert_eq!(change(&[1, 0]), 0.5);
        assert_eq!(policy(&[1]), 0.5);
        // The root: score for Regret, 0 for the changes whatever it reported.
        assert_eq!(regret(&[]), 10.0);
        assert_eq!(change(&[]), 0.0);
        assert_eq!(policy(&[]), 0.0);
    }

    #[test]
    fn estimates_use_the_shallowest_nodes_with_the_same_last_task() {
        let tree = small_tree();
        let [regret, change, policy] = values_on(&tree, MEASURED);
        // Last task 0: [0] (depth 1) is shallower than [1,0] (depth 2).
        assert_eq!(regret(&[2, 0]), 5.0);
        assert_eq!(change(&[2, 0]), -0.5);
        assert_eq!(policy(&[2, 0]), 0.25);
        // Last task 1: [1] at depth 1, not [0,1].
        assert_eq!(regret(&[2, 1]), -4.0);
        assert_eq!(regret(&[2, 0, 1]), -4.0);
        // Last task 2: only [1,0,2] at depth 3.
        assert_eq!(regret(&[0, 2]), 100.0);
        assert_eq!(policy(&[0, 2]), 1.0);
    }

    #[test]
    fn estimates_are_means_over_the_shallowest_depth() {
        let mut tree = small_tree();
        tree.record_evaluation(node(&[2]), value(1.0, 0.0));
        tree.record_evaluation(node(&[2, 1]), value(3.0, 0.0));
        // Last task 1 at depth 1: [1] only; at depth 2 [0,1] and [2,1] — depth 1 wins.
        assert_eq!(HeuristicKind::Regret.value(&tree, &node(&[0, 2, 1])), -4.0);
        // Last task 2 at depth 1: [2] is now shallower than [1,0,2].
        assert_eq!(HeuristicKind::Regret.value(&tree, &node(&[0, 2])), 1.0);
        let mut tree = SearchTree::new(3, 3);
        tree.record_evaluation(Curriculum::root(), value(0.0, 0.0));
        tree.record_evaluation(node(&[0]), value(0.0, 0.0));
        tree.record_evaluation(node(&[1]), value(0.0, 0.0));
        tree.record_evaluation(node(&[0, 2]), value(3.0, 0.5));
        tree.record_evaluation(node(&[1, 2]), value(6.0, 0.25));
        assert_eq!(HeuristicKind::Regret.value(&tree, &node(&[2])), 4.5);
        assert_eq!(HeuristicKind::PolicyChange.value(&tree, &node(&[2])), 0.375);
    }

    #[test]
    fn untried_last_tasks_are_infinitely_optimistic() {
        let tree = small_tree();
        let mut fresh = SearchTree::new(3, 3);
        fresh.record_evaluation(Curriculum::root(), value(0.0, 0.0));
        for heuristic in MEASURED {
            assert_eq!(heuristic.value(&fresh, &node(&[2])), f64::INFINITY);
            assert!(heuristic.value(&tree, &node(&[2])).is_finite());
        }
    }

    #[test]
    fn task_utilities_average_every_node_containing_the_task() {
        let tree = small_tree();
        let [utility, curriculum] = values_on(&tree, UTILITIES);
        // U(0) = mean(5, 7, −2, 100) = 27.5; U(1) = mean(−4, 7, −2, 100) = 25.25; U(2) = 100.
        assert_eq!(utility(&[0]), 27.5);
        assert_eq!(utility(&[2, 1]), 25.25);
        assert_eq!(utility(&[0, 2]), 100.0);
        assert_eq!(curriculum(&[0, 1]), (27.5 + 25.25) / 2.0);
        assert_eq!(curriculum(&[1, 0, 2]), (27.5 + 25.25 + 100.0) / 3.0);
        let mut fresh = SearchTree::new(3, 3);
        fresh.record_evaluation(Curriculum::root(), value(0.0, 0.0));
        fresh.record_evaluation(node(&[0]), value(1.0, 0.0));
        let [utility, curriculum] = values_on(&fresh, UTILITIES);
        assert_eq!(utility(&[0, 1]), f64::INFINITY);
        assert_eq!(utility(&[1, 0]), 1.0);
        assert_eq!(curriculum(&[1, 0]), f64::INFINITY);
        assert_eq!(curriculum(&[0]), 1.0);
    }

    #[test]
    fn ranking_breaks_ties_by_last_task_then_prefix() {
        let mut tree = SearchTree::new(4, 3);
        tree.record_evaluation(Curriculum::root(), value(0.0, 0.0));
        // Nothing with a last task is evaluated: every candidate is +∞ for Regret.
        let candidates = vec![
            node(&[2, 1]),
            node(&[3]),
            node(&[0, 1]),
            node(&[1, 0]),
            node(&[2]),
        ];
        let ranked = HeuristicKind::Regret.rank(&tree, candidates.clone());
        assert_eq!(
            ranked,
            vec![
                node(&[1, 0]),
                node(&[0, 1]),
                node(&[2, 1]),
                node(&[2]),
                node(&[3])
            ]
        );
        assert_eq!(
            HeuristicKind::Regret.best(&tree, &candidates),
            Some(&node(&[1, 0]))
        );
        tree.record_evaluation(node(&[3]), value(2.0, 0.0));
        tree.record_evaluation(node(&[1]), value(-1.0, 0.0));
        // Now last task 3 is worth 2 and last task 1 is worth −1; 0 and 2 stay +∞.
        let ranked = HeuristicKind::Regret.rank(&tree, candidates.clone());
        assert_eq!(
            ranked,
            vec![
                node(&[1, 0]),
                node(&[2]),
                node(&[3]),
                node(&[0, 1]),
                node(&[2, 1])
            ]
        );
        assert_eq!(
            HeuristicKind::Regret.best(&tree, Vec::<&Curriculum>::new()),
            None
        );
    }
}
