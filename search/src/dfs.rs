//! DFS, the dissertation's Algorithm 3 — design.md §5:
//!
//! > **DFS**: keep a stack, starting with the root. If the top node has unevaluated children (and
//! > depth < L), evaluate the best-ranked one and push it; otherwise pop.
//!
//! DFS never expands: each batch is the single best-ranked unevaluated child of the top node, ranked
//! from the current history when it is chosen. The child is pushed once it has been committed, at the
//! next call. A node at depth L is pushed and then popped, as in Algorithm 3.

use cursus_common::curriculum::Curriculum;

use super::expansion::Batch;
use super::heuristic::HeuristicKind;
use super::tree::SearchTree;

#[derive(Debug, Clone)]
pub struct DepthFirstSearch {
    stack: Vec<Curriculum>,
    /// The child handed out by the last batch, to push once it is evaluated.
    requested: Option<Curriculum>,
}

impl DepthFirstSearch {
    pub fn new() -> Self {
        DepthFirstSearch {
            stack: vec![Curriculum::root()],
            requested: None,
        }
    }

    pub fn next_batch(&mut self, tree: &SearchTree, heuristic: HeuristicKind) -> Option<Batch> {
        if let Some(child) = self.requested.take() {
            assert!(
                tree.is_evaluated(&child),
                "DFS resumed before {child} was committed"
            );
            self.stack.push(child);
        }
        loop {
            let top = self.stack.last()?;
            let unevaluated: Vec<Curriculum> = tree.unevaluated_children(top).collect();
            match heuristic.best(tree, &unevaluated) {
                Some(best) => {
                    self.requested = Some(best.clone());
                    return Some(vec![best.clone()]);
                }
                None => {
                    self.stack.pop();
                }
            }
        }
    }
}

#[cfg(test)]
super::test_table::order_tests! {
    /// Regret on the table (test_table.rs). Estimates: mean over the shallowest evaluated nodes with
    /// the same last task, +∞ if none.
    /// - root; its children are all +∞ → by index, [0] (5).
    /// - [0]: [0,1], [0,2] both +∞ (no node ends in 1 or 2) → [0,1] (9); then its only child [0,1,2];
    ///   [0,1,2] is at depth L → pop; [0,1] has nothing left → pop; [0,2] (4), [0,2,1].
    /// - root: [1] ~ shallowest ending in 1 = [0,1] (depth 2) = 9; [2] ~ [0,2] = 4 → [1] (8).
    /// - [1]: [1,0] ~ [0] = 5; [1,2] ~ [0,2] = 4 → [1,0], [1,0,2], then [1,2], [1,2,0].
    /// - root: [2]; [2,0] ~ [0] = 5, [2,1] ~ [1] = 8 → [2,1], [2,1,0], [2,0], [2,0,1].
    regret_dfs_follows_algorithm_3: "RegretDFS" =>
        "[] [0] [0,1] [0,1,2] [0,2] [0,2,1] [1] [1,0] \
         [1,0,2] [1,2] [1,2,0] [2] [2,1] [2,1,0] [2,0] [2,0,1]";

    /// SourceTaskUtility on the table: value U(last task), U(t) = mean score of evaluated nodes
    /// containing t, +∞ if none.
    /// - root; [0],[1],[2] all +∞ → [0] (5). [0,1] and [0,2]: U1 = U2 = +∞ → [0,1] (9), [0,1,2],
    ///   [0,2], [0,2,1] (20).
    /// - root: U1 = mean(9, 3, 20) = 10.67 > U2 = mean(3, 4, 20) = 9 → [1] (8).
    /// - [1]: U0 = mean(5, 9, 3, 4, 20) = 8.2 < U2 = 9 → [1,2] first (Regret took [1,0] here), [1,2,0],
    ///   then [1,0], [1,0,2].
    /// - root: [2]; U0 = 67/8 = 8.375 < U1 = 70/8 = 8.75 → [2,1], [2,1,0], [2,0], [2,0,1].
    source_task_utility_dfs: "SourceTaskUtilityDFS" =>
        "[] [0] [0,1] [0,1,2] [0,2] [0,2,1] [1] [1,2] \
         [1,2,0] [1,0] [1,0,2] [2] [2,1] [2,1,0] [2,0] [2,0,1]";
}
