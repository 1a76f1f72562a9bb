//! The anytime trace and the result rule — design.md §5:
//!
//! > **Result**: the evaluated node with the highest score among those whose evaluation finished
//! > within the budget (cumulative cost ≤ δ); ties go to the earlier evaluation. Because the order of
//! > evaluations never depends on δ, one unbounded run gives the answer for every budget: record
//! > (cumulative cost, best so far) after each evaluation — the *anytime trace*.
//!
//! Costs are non-negative, so the evaluations within a budget are a prefix of the trace; the answer
//! for δ is read off the last point of that prefix by binary search.

use cursus_common::curriculum::Curriculum;

/// One evaluation in commit order, with the best result so far (this evaluation included).
#[derive(Debug, Clone, PartialEq)]
pub struct TracePoint {
    pub node: Curriculum,
    pub score: f64,
    /// The cost of this evaluation (budget units: steps or episodes).
    pub cost: u64,
    /// The cost of every evaluation up to and including this one.
    pub cumulative_cost: u64,
    pub best_node: Curriculum,
    pub best_score: f64,
}

/// The evaluations of one search in commit order.
#[derive(Debug, Clone, Default)]
pub struct AnytimeTrace {
    points: Vec<TracePoint>,
    /// Indexed like `points`: the index of the point holding the best evaluation so far.
    best_index: Vec<usize>,
}

impl AnytimeTrace {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends the next evaluation. A score only replaces the best so far when strictly higher.
    pub fn record(&mut self, node: Curriculum, score: f64, cost: u64) -> &TracePoint {
        assert!(!score.is_nan(), "node {node} has a NaN score");
        let previous = self.points.last();
        let cumulative_cost = previous
            .map_or(0, |point| point.cumulative_cost)
            .checked_add(cost)
            .expect("the cumulative cost fits in u64");
        let best_index = match (previous, self.best_index.last()) {
            (Some(previous), Some(&best_index)) if previous.best_score >= score => best_index,
            _ => self.points.len(),
        };
        let (best_node, best_score) = match self.points.get(best_index) {
            Some(best) => (best.node.clone(), best.score),
            None => (node.clone(), score),
        };
        self.points.push(TracePoint {
            node,
            score,
            cost,
            cumulative_cost,
            best_node,
            best_score,
        });
        self.best_index.push(best_index);
        self.points.last().expect("just pushed")
    }

    /// Every evaluation, in commit order.
    pub fn points(&self) -> &[TracePoint] {
        &self.points
    }

    /// How many evaluations finished within `budget` (cumulative cost ≤ δ).
    pub fn evaluations_within(&self, budget: u64) -> usize {
        self.points
            .partition_point(|point| point.cumulative_cost <= budget)
    }

    /// The result for budget δ: the point of the best evaluation among those whose cumulative cost
    /// is ≤ δ (ties to the earlier evaluation). `None` if not even the first evaluation (the root)
    /// fits.
    pub fn best_within(&self, budget: u64) -> Option<&TracePoint> {
        let last_within = self.evaluations_within(budget).checked_sub(1)?;
        Some(&self.points[self.best_index[last_within]])
    }

    /// How many evaluations the search made until it found the result for δ (the best's position
    /// in commit order, 1-based; design.md §8's "evaluations until the estimated best was found").
    pub fn evaluations_until_best(&self, budget: u64) -> Option<usize> {
        let last_within = self.evaluations_within(budget).checked_sub(1)?;
        Some(self.best_index[last_within] + 1)
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn node(tasks: &[u16]) -> Curriculum {
        Curriculum::from_tasks(tasks.to_vec()).unwrap()
    }

    /// root 3 (cost 10), [0] 5 (cost 20), [1] 5 (cost 0), [2] 9 (cost 15), [0,1] 1 (cost 5).
    fn example() -> AnytimeTrace {
        let mut trace = AnytimeTrace::new();
        trace.record(Curriculum::root(), 3.0, 10);
        trace.record(node(&[0]), 5.0, 20);
        trace.record(node(&[1]), 5.0, 0);
        trace.record(node(&[2]), 9.0, 15);
        let last = trace.record(node(&[0, 1]), 1.0, 5);
        assert_eq!(last.cumulative_cost, 50);
        assert_eq!(last.best_node, node(&[2]));
        assert_eq!(last.best_score, 9.0);
        trace
    }

    #[test]
    fn points_accumulate_cost_and_the_best_so_far() {
        let trace = example();
        let cumulative: Vec<u64> = trace.points().iter().map(|p| p.cumulative_cost).collect();
        assert_eq!(cumulative, vec![10, 30, 30, 45, 50]);
        let best: Vec<Curriculum> = trace.points().iter().map(|p| p.best_node.clone()).collect();
        // [1] ties [0] at 5: the earlier evaluation stays best.
        assert_eq!(
            best,
            vec![node(&[]), node(&[0]), node(&[0]), node(&[2]), node(&[2])]
        );
        assert_eq!(trace.points()[2].node, node(&[1]));
        assert_eq!(trace.points()[2].cost, 0);
    }

    #[test]
    fn only_evaluations_finished_within_the_budget_count() {
        let trace = example();
        assert_eq!(trace.best_within(9), None);
        assert_eq!(trace.evaluations_until_best(9), None);
        assert_eq!(trace.best_within(10).unwrap().node, node(&[]));
        // [0] finishes at 30: with δ = 29 it does not count, even though it started within budget.
        assert_eq!(trace.best_within(29).unwrap().node, node(&[]));
        assert_eq!(trace.best_within(30).unwrap().node, node(&[0]));
        assert_eq!(trace.evaluations_until_best(30), Some(2));
        assert_eq!(trace.evaluations_within(30), 3);
        assert_eq!(trace.best_within(44).unwrap().node, node(&[0]));
        let at_45 = trace.best_within(45).unwrap();
        assert_eq!(
            (at_45.node.clone(), at_45.score, at_45.cumulative_cost),
            (node(&[2]), 9.0, 45)
        );
        assert_eq!(trace.evaluations_until_best(u64::MAX), Some(4));
        assert_eq!(AnytimeTrace::new().best_within(u64::MAX), None);
    }

    proptest! {
        /// For random traces: best_within(δ) is the earliest maximum over the prefix that fits in δ,
        /// and its score never decreases as δ grows.
        #[test]
        fn best_within_is_the_earliest_maximum_and_monotone(
            evaluations in prop::collection::vec((0u8..6, 0u64..40), 1..40),
            budgets in prop::collection::vec(0u64..1000, 1..20),
        ) {
            let mut trace = AnytimeTrace::new();
            for (index, &(score, cost)) in evaluations.iter().enumerate() {
                let tasks = [index as u16];
                trace.record(node(&tasks), score as f64, cost);
            }
            let mut budgets = budgets;
            budgets.sort_unstable();
            let mut previous_best = f64::NEG_INFINITY;
            for budget in budgets {
                let mut cumulative = 0;
                let mut expected: Option<(usize, f64)> = None;
                for (index, &(score, cost)) in evaluations.iter().enumerate() {
                    cumulative += cost;
                    if cumulative > budget {
                        break;
                    }
                    if expected.is_none_or(|(_, best)| score as f64 > best) {
                        expected = Some((index, score as f64));
                    }
                }
                let actual = trace.best_within(budget);
                prop_assert_eq!(actual.map(|p| p.node.clone()), expected.map(|(i, _)| node(&[i as u16])));
                prop_assert_eq!(trace.evaluations_until_best(budget), expected.map(|(i, _)| i + 1));
                if let Some(point) = actual {
                    prop_assert!(point.cumulative_cost <= budget);
                    prop_assert!(point.score >= previous_best);
                    previous_best = point.score;
                }
            }
        }
    }
}
