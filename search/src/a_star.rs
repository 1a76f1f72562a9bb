//! A* — design.md §5:
//!
//! > **A\***: repeatedly expand the best-ranked of all evaluated, unexpanded nodes with depth < L.
//!
//! The candidates are ranked from the current history before every expansion; nodes of every depth
//! compete, which is where SourceTaskUtility and CurriculumUtility differ.

use super::expansion::{expansion, Batch};
use super::heuristic::HeuristicKind;
use super::tree::SearchTree;

#[derive(Debug, Clone)]
pub struct AStar;

impl AStar {
    pub fn new() -> Self {
        AStar
    }

    pub fn next_batch(&mut self, tree: &mut SearchTree, heuristic: HeuristicKind) -> Option<Batch> {
        loop {
            let best = heuristic.best(tree, tree.expandable())?.clone();
            if let Some(batch) = expansion(tree, heuristic, &best) {
                return Some(batch);
            }
        }
    }
}

#[cfg(test)]
super::test_table::order_tests! {
    /// Regret on the table (test_table.rs). root → [0] 5, [1] 8, [2] 2. Frontier {[0] 5, [1] 8, [2] 2}
    /// → expand [1]: [1,0] 3, [1,2] 4. Frontier {[0] 5, [2] 2, [1,0] 3, [1,2] 4} → [0] (a depth-1 node
    /// beats the depth-2 ones): [0,1] 9, [0,2] 4. → [0,1] → [0,1,2]; then the tie at 4 of [0,2] and
    /// [1,2] → [0,2] → [0,2,1]; [1,2] → [1,2,0]; [1,0] 3 > [2] 2 → [1,0,2]; [2] → [2,1] (~8), [2,0]
    /// (~5); [2,0] 6 → [2,0,1]; [2,1] → [2,1,0].
    regret_a_star: "RegretAStar" =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [0,1,2] [0,2,1] [1,2,0] [1,0,2] [2,1] [2,0] [2,0,1] [2,1,0]";

    /// SourceTaskUtility. root → [0], [1], [2]: U = (5, 8, 2) → expand [1]: [1,0] 3, [1,2] 4 → U0 =
    /// 4, U1 = 5, U2 = 3. [0] and [1,0] tie at U0 = 4 → [0] (smaller prefix): [0,1] (U1 = 5), [0,2] →
    /// U0 = 5.25, U1 = 6, U2 = 10/3. → [0,1] (U1) → [0,1,2]: U0 = 4.8, U1 = 5.4, U2 = 3.25. → [1,0]
    /// (U0 beats the three nodes ending in 2) → [1,0,2]. Then [0,2], [1,2], [2] all end in 2: by prefix
    /// → [0,2,1], [1,2,0]; [2]: U0 = 8.375 < U1 = 8.75 → [2,1] 1, [2,0] 6; U0 = 8.11 > U1 = 7.89 →
    /// [2,0,1], [2,1,0].
    source_task_utility_a_star: "SourceTaskUtilityAStar" =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [0,1,2] [1,0,2] [0,2,1] [1,2,0] [2,1] [2,0] [2,0,1] [2,1,0]";

    /// CurriculumUtility, value = mean of U over the node's tasks; differs from SourceTaskUtility once
    /// nodes of different parents compete. root → [0], [1], [2]; expand [1]: [1,0] (U1+U0)/2 = 6.5,
    /// [1,2] 5 → 3, 4 → U = (4, 5, 3). Frontier: [0] 4, [2] 3, [1,0] 4.5, [1,2] 4 → [1,0] (where
    /// SourceTaskUtility took [0]) → [1,0,2]: U = (6, 6.25, 16/3). → [0] 6 > [1,2] 5.79 > [2] 5.33:
    /// [0,1] 6.125, [0,2] 5.67 → 9, 4: U = (6.2, 6.8, 5). → [0,1] 6.5 → [0,1,2]: U = (5.67, 6.17,
    /// 4.6). → [1,2] 5.38 > [0,2] 5.13 > [2] 4.6 → [1,2,0]: U = (6.71, 7.14, 6). → [0,2] 6.36 > [2] 6 →
    /// [0,2,1]: U = (8.375, 8.75, 8). → [2]: [2,1] 8.375, [2,0] 8.19 → 1, 6: U = (8.11, 7.89, 7) →
    /// [2,0] 7.56 > [2,1] 7.44 → [2,0,1], [2,1,0].
    curriculum_utility_a_star: "CurriculumUtilityAStar" =>
        "[] [0] [1] [2] [1,0] [1,2] [1,0,2] [0,1] \
         [0,2] [0,1,2] [1,2,0] [0,2,1] [2,1] [2,0] [2,0,1] [2,1,0]";

    /// RegretChange, (score(n) − score(p)) / max(|score(p)|, 1). root 0 → [0] 5, [1] 8, [2] 2 (their
    /// changes equal their scores: max(|0|, 1) = 1). Expand [1]: [1,0] (3 − 8)/8 = −0.625, [1,2] −0.5.
    /// → [0] 5: [0,1] (~[1] = 8) 0.8, [0,2] −0.2. → [2] 2 now beats [0,1] 0.8 (Regret took [0,1]):
    /// [2,1] (~8) (1 − 2)/2 = −0.5, [2,0] 2. → [2,0] → [2,0,1]; [0,1] → [0,1,2]; [0,2] → [0,2,1];
    /// [2,1] and [1,2] tie at exactly −0.5 → lower last task: [2,1] → [2,1,0]; [1,2] → [1,2,0];
    /// [1,0] → [1,0,2].
    regret_change_a_star: "RegretChangeAStar" =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [2,1] [2,0] [2,0,1] [0,1,2] [0,2,1] [2,1,0] [1,2,0] [1,0,2]";
}
