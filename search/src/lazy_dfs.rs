//! LazyDFS — design.md §5:
//!
//! > **LazyDFS**: keep a stack, starting with the root. If the top node is not expanded, expand it.
//! > Then, among its children that are not expanded and have depth < L, push the best-ranked; if
//! > there is none, pop.
//!
//! An expansion is one batch; the "then" step runs at the next call, once the batch is committed, so
//! the push is ranked from a history that includes the expansion's results.

use cursus_common::curriculum::Curriculum;

use super::expansion::{expansion, Batch};
use super::heuristic::HeuristicKind;
use super::tree::SearchTree;

#[derive(Debug, Clone)]
pub struct LazyDepthFirstSearch {
    stack: Vec<Curriculum>,
}

impl LazyDepthFirstSearch {
    pub fn new() -> Self {
        LazyDepthFirstSearch {
            stack: vec![Curriculum::root()],
        }
    }

    pub fn next_batch(&mut self, tree: &mut SearchTree, heuristic: HeuristicKind) -> Option<Batch> {
        loop {
            let top = self.stack.last()?.clone();
            if tree.is_expandable(&top) {
                if let Some(batch) = expansion(tree, heuristic, &top) {
                    return Some(batch);
                }
            }
            let children: Vec<Curriculum> = tree
                .children(&top)
                .filter(|child| tree.is_expandable(child))
                .collect();
            match heuristic.best(tree, &children) {
                Some(best) => self.stack.push(best.clone()),
                None => {
                    self.stack.pop();
                }
            }
        }
    }
}

#[cfg(test)]
super::test_table::order_tests! {
    /// Regret on the table (test_table.rs).
    /// - root; expand root: all +∞ → [0] 5, [1] 8, [2] 2. Push [1] (8).
    /// - expand [1]: [1,0] ~ [0] = 5, [1,2] ~ [2] = 2 → [1,0] 3, [1,2] 4. Push [1,2] (4 > 3), expand:
    ///   [1,2,0]; its children are at depth L → pop. Push [1,0], expand: [1,0,2]; pop; pop [1].
    /// - root: push [0] (5 > 2); expand: [0,1] ~ [1] = 8, [0,2] ~ [2] = 2 → [0,1] 9, [0,2] 4; push
    ///   [0,1] → [0,1,2]; push [0,2] → [0,2,1].
    /// - push [2]; expand: [2,0] ~ 5, [2,1] ~ 8 → [2,1] 1, [2,0] 6; push [2,0] → [2,0,1]; [2,1] → [2,1,0].
    regret_lazy_dfs: "RegretLazyDFS" =>
        "[] [0] [1] [2] [1,0] [1,2] [1,2,0] [1,0,2] \
         [0,1] [0,2] [0,1,2] [0,2,1] [2,1] [2,0] [2,0,1] [2,1,0]";

    /// SourceTaskUtility on the table.
    /// - root; expand root (all +∞): [0] 5, [1] 8, [2] 2 → U = (5, 8, 2); push [1].
    /// - expand [1]: [1,0] U0 = 5, [1,2] U2 = 2 → [1,0] 3, [1,2] 4 → U0 = 4, U2 = 3. Push [1,0]
    ///   (4 > 3; Regret pushed [1,2]) → [1,0,2] 10; pop; push [1,2] → [1,2,0] 13; pop; pop.
    /// - U0 = mean(5, 3, 10, 13) = 7.75 > U2 = 7.25 → push [0]; expand: [0,1] U1 = 7.6, [0,2] U2 =
    ///   7.25 → [0,1] 9, [0,2] 4. Push [0,1] (U1 = 47/6 > U2 = 6.6) → [0,1,2]; then [0,2] → [0,2,1].
    /// - push [2]; expand: U0 = 8.375 < U1 = 8.75 → [2,1] 1, [2,0] 6; then U0 = 73/9 = 8.11 > U1 =
    ///   71/9 = 7.89 → push [2,0] → [2,0,1]; [2,1] → [2,1,0].
    source_task_utility_lazy_dfs: "SourceTaskUtilityLazyDFS" =>
        "[] [0] [1] [2] [1,0] [1,2] [1,0,2] [1,2,0] \
         [0,1] [0,2] [0,1,2] [0,2,1] [2,1] [2,0] [2,0,1] [2,1,0]";

    /// PolicyChange on the table (the root's own value is never compared).
    /// - root; expand root (all +∞): [0] 0.2, [1] 0.6, [2] 0.9 → push [2].
    /// - expand [2]: [2,0] ~ [0] = 0.2, [2,1] ~ [1] = 0.6 → [2,1] 0.8, [2,0] 0.7; push [2,1] →
    ///   [2,1,0]; push [2,0] → [2,0,1].
    /// - push [1] (0.6 > 0.2); expand: [1,0] ~ 0.2, [1,2] ~ [2] = 0.9 → [1,2] 0.4, [1,0] 0.3; push
    ///   [1,2] → [1,2,0]; [1,0] → [1,0,2].
    /// - push [0]; expand: [0,1] ~ 0.6, [0,2] ~ 0.9 → [0,2] 0.1, [0,1] 0.5; push [0,1] → [0,1,2];
    ///   [0,2] → [0,2,1].
    policy_change_lazy_dfs: "PolicyChangeLazyDFS" =>
        "[] [0] [1] [2] [2,1] [2,0] [2,1,0] [2,0,1] \
         [1,2] [1,0] [1,2,0] [1,0,2] [0,2] [0,1] [0,1,2] [0,2,1]";
}
