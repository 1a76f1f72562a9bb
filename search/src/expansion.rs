//! What every traversal shares: the batch it yields and one expansion of a node (design.md §5).

use cursus_common::curriculum::Curriculum;

use super::heuristic::HeuristicKind;
use super::tree::SearchTree;

/// Nodes to evaluate, in commit order: one node (DFS) or one expansion's children.
pub type Batch = Vec<Curriculum>;

/// Expands `node` (design.md §5): marks it expanded and returns its unevaluated children in the one
/// ranking made at the start of the expansion — the next batch, or `None` if it has no unevaluated
/// children.
pub fn expansion(
    tree: &mut SearchTree,
    heuristic: HeuristicKind,
    node: &Curriculum,
) -> Option<Batch> {
    let children = tree.expand(node);
    let batch = heuristic.rank(tree, children);
    (!batch.is_empty()).then_some(batch)
}
