//! BFS — design.md §5:
//!
//! > **BFS**: for each depth d = 0 .. L−1, expand every node of depth d, taking them in ranking order.
//!
//! "In ranking order" is read as: the next node to expand is the best-ranked unexpanded node of depth
//! d, ranked from the current history each time (design.md §4: values are recomputed each time a ranking
//! is made). For Regret, RegretChange and PolicyChange the values of evaluated nodes never change, so
//! this equals one ranking per depth; SourceTaskUtility and CurriculumUtility can reorder.

use super::expansion::{expansion, Batch};
use super::heuristic::HeuristicKind;
use super::tree::SearchTree;

#[derive(Debug, Clone)]
pub struct BreadthFirstSearch {
    depth: usize,
}

impl BreadthFirstSearch {
    pub fn new() -> Self {
        BreadthFirstSearch { depth: 0 }
    }

    pub fn next_batch(&mut self, tree: &mut SearchTree, heuristic: HeuristicKind) -> Option<Batch> {
        while self.depth < tree.max_length() {
            let Some(best) = heuristic.best(tree, tree.expandable_at_depth(self.depth)) else {
                self.depth += 1;
                continue;
            };
            let best = best.clone();
            if let Some(batch) = expansion(tree, heuristic, &best) {
                return Some(batch);
            }
        }
        None
    }
}

#[cfg(test)]
super::test_table::order_tests! {
    /// Regret on the table (test_table.rs).
    /// - root; expand root (all +∞, by index): [0] 5, [1] 8, [2] 2.
    /// - depth 1 by rank: [1] → [1,0] (~[0] = 5), [1,2] (~[2] = 2); [0] → [0,1] (~[1] = 8), [0,2];
    ///   [2] → [2,1] (~8), [2,0] (~5).
    /// - depth 2: [0,1] 9, [2,0] 6, then the tie at 4 of [0,2] and [1,2] (same last task) goes to
    ///   the smaller prefix [0,2], then [1,2], [1,0] 3, [2,1] 1; each has one child.
    regret_bfs: "RegretBFS" =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [2,1] [2,0] [0,1,2] [2,0,1] [0,2,1] [1,2,0] [1,0,2] [2,1,0]";

    /// SourceTaskUtility on the table, re-ranked before every expansion.
    /// - root; [0] 5, [1] 8, [2] 2. Expand [1] (U1 = 8): [1,0] (U0 = 5), [1,2] (U2 = 2) → 3, 4.
    /// - U0 = 4 > U2 = 3 → expand [0]: [0,1] (U1 = 5), [0,2] (U2 = 3) → 9, 4. Expand [2]: U0 = 5.25
    ///   < U1 = 6 → [2,1] 1, [2,0] 6. Now U0 = 5.4, U1 = 5, U2 = 3.4.
    /// - depth 2: [1,0] and [2,0] tie at U0 → [1,0] (smaller prefix) → [1,0,2] 10; U0 = 37/6 is still
    ///   best → [2,0] → [2,0,1] −1; [0,1] and [2,1] tie at U1 = 34/7 → [0,1] → [0,1,2]; U1 = 4.625 >
    ///   U2 = 3.625 → [2,1] → [2,1,0]; [0,2] and [1,2] tie at U2 → [0,2] → [0,2,1], [1,2] → [1,2,0].
    source_task_utility_bfs: "SourceTaskUtilityBFS" =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [2,1] [2,0] [1,0,2] [2,0,1] [0,1,2] [2,1,0] [0,2,1] [1,2,0]";
}
