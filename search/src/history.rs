//! The search history H of design.md §4, reduced to what the heuristics read: what each evaluated
//! node measured ([`MeasuredValues`]) and running aggregates over all of them
//! ([`HistoryStatistics`]). The search tree keeps it; the heuristics read it.
//!
//! H is kept as incremental aggregates, updated once per evaluation ([`HistoryStatistics::record`]):
//! per task t, the sum and count of scores of nodes containing t (for U); per (last task, depth), the
//! sums of the three measured values and their count (for the estimates). A value is then O(L).

use cursus_common::curriculum::{Curriculum, TaskIndex};

/// What the heuristics need from one node evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeValue {
    /// The node score of design.md §3 (mean summed return over the target training set; higher is better).
    pub score: f64,
    /// Fraction of states visited while training the node whose greedy action changed (ignored for the root).
    pub policy_change: f64,
}

/// The three values design.md §4 measures on an evaluated node (the Regret, RegretChange and
/// PolicyChange heuristics), and estimates for a node not yet evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    Regret,
    RegretChange,
    PolicyChange,
}

/// The three measured heuristic values of one evaluated node, fixed at its evaluation (its parent
/// is always evaluated before it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredValues {
    pub regret: f64,
    pub regret_change: f64,
    pub policy_change: f64,
}

impl MeasuredValues {
    /// The measured values of `node` evaluated to `value`; `parent_score` is `None` for the root.
    pub fn of_evaluation(value: NodeValue, parent_score: Option<f64>) -> Self {
        match parent_score {
            None => MeasuredValues {
                regret: value.score,
                regret_change: 0.0,
                policy_change: 0.0,
            },
            Some(parent_score) => MeasuredValues {
                regret: value.score,
                regret_change: (value.score - parent_score) / parent_score.abs().max(1.0),
                policy_change: value.policy_change,
            },
        }
    }

    /// The value of one measure.
    pub fn of(&self, measure: Measure) -> f64 {
        match measure {
            Measure::Regret => self.regret,
            Measure::RegretChange => self.regret_change,
            Measure::PolicyChange => self.policy_change,
        }
    }
}

/// A running sum and count.
#[derive(Debug, Clone, Copy, Default)]
struct Total {
    sum: f64,
    count: u32,
}

impl Total {
    fn add(&mut self, value: f64) {
        self.sum += value;
        self.count += 1;
    }

    fn mean(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum / self.count as f64)
    }
}

/// Sums of the measured values of the evaluated nodes with one (last task, depth).
#[derive(Debug, Clone, Copy, Default)]
struct MeasuredTotals {
    regret: Total,
    regret_change: Total,
    policy_change: Total,
}

/// The history H, reduced to what the heuristics read.
#[derive(Debug, Clone)]
pub struct HistoryStatistics {
    /// Indexed by task t: scores of the evaluated nodes whose curriculum contains t.
    scores_containing_task: Vec<Total>,
    /// Indexed by [last task m][depth − 1]: measured values of the evaluated nodes ending in m.
    measured_by_last_task_and_depth: Vec<Vec<MeasuredTotals>>,
}

impl HistoryStatistics {
    pub fn new(source_count: usize, max_length: usize) -> Self {
        HistoryStatistics {
            scores_containing_task: vec![Total::default(); source_count],
            measured_by_last_task_and_depth: vec![
                vec![MeasuredTotals::default(); max_length];
                source_count
            ],
        }
    }

    /// Adds one evaluated node to H.
    pub fn record(&mut self, node: &Curriculum, score: f64, measured: MeasuredValues) {
        for &task in node.tasks() {
            self.scores_containing_task[task as usize].add(score);
        }
        let Some(last_task) = node.last() else {
            return;
        };
        let totals = &mut self.measured_by_last_task_and_depth[last_task as usize][node.len() - 1];
        totals.regret.add(measured.regret);
        totals.regret_change.add(measured.regret_change);
        totals.policy_change.add(measured.policy_change);
    }

    /// U(t): the mean score of the evaluated nodes containing `task`; `None` if there is none.
    pub fn task_utility(&self, task: TaskIndex) -> Option<f64> {
        self.scores_containing_task[task as usize].mean()
    }

    /// The estimate of a measure for an unevaluated `node`: the mean over the shallowest
    /// evaluated nodes with the same last task; +∞ if there is none.
    pub fn estimate(&self, measure: Measure, node: &Curriculum) -> f64 {
        let Some(last_task) = node.last() else {
            return f64::INFINITY;
        };
        let shallowest = self.measured_by_last_task_and_depth[last_task as usize]
            .iter()
            .find(|totals| totals.regret.count > 0);
        let Some(totals) = shallowest else {
            return f64::INFINITY;
        };
        let total = match measure {
            Measure::Regret => totals.regret,
            Measure::RegretChange => totals.regret_change,
            Measure::PolicyChange => totals.policy_change,
        };
        total.mean().expect("the shallowest depth has a node")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(tasks: &[TaskIndex]) -> Curriculum {
        Curriculum::from_tasks(tasks.to_vec()).unwrap()
    }

    fn measured(score: f64, parent_score: Option<f64>) -> MeasuredValues {
        MeasuredValues::of_evaluation(
            NodeValue {
                score,
                policy_change: 0.5,
            },
            parent_score,
        )
    }

    #[test]
    fn estimates_read_the_shallowest_depth_and_utilities_every_node_with_the_task() {
        // 2 sources, L = 2: root 10, [0] 4, [1,0] 8 (depth 2, also ending in 0), [1] −2.
        let mut history = HistoryStatistics::new(2, 2);
        history.record(&Curriculum::root(), 10.0, measured(10.0, None));
        history.record(&node(&[0]), 4.0, measured(4.0, Some(10.0)));
        history.record(&node(&[1]), -2.0, measured(-2.0, Some(10.0)));
        history.record(&node(&[1, 0]), 8.0, measured(8.0, Some(-2.0)));
        // A node ending in 0 is estimated from the shallowest depth with such a node, depth 1:
        // [0] = 4 (not the mean with [1,0] at depth 2).
        assert_eq!(history.estimate(Measure::Regret, &node(&[1, 0])), 4.0);
        // RegretChange of [0]: (4 − 10) / 10.
        assert_eq!(history.estimate(Measure::RegretChange, &node(&[0])), -0.6);
        assert_eq!(history.estimate(Measure::PolicyChange, &node(&[0])), 0.5);
        // No evaluated node has no task: the root is never estimated.
        assert_eq!(
            history.estimate(Measure::Regret, &Curriculum::root()),
            f64::INFINITY
        );
        // U(0) = mean of [0] and [1,0]; U(1) = mean of [1] and [1,0].
        assert_eq!(history.task_utility(0), Some(6.0));
        assert_eq!(history.task_utility(1), Some(3.0));
        assert_eq!(HistoryStatistics::new(2, 2).task_utility(0), None);
    }
}
