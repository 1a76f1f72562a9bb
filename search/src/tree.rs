//! The search tree of design.md §2 as the traversals see it: which nodes are evaluated (the history H,
//! with their values) and which are expanded.
//!
//! - Node = curriculum; root = the empty curriculum; a child appends one source task not already in
//!   the node. Nodes at depth L have no children here (they are never expanded).
//! - "Expand n" = evaluate all of n's unevaluated children, in the ranking made once at the start of
//!   the expansion: [`SearchTree::expand`] marks n expanded and returns those children; the
//!   traversal ranks them (`HeuristicKind::rank`, in `expansion::expansion`) before they are
//!   evaluated.
//!
//! Invariants (checked with `assert!`): a node is evaluated at most once, only after its parent, at
//! depth ≤ L, over tasks < the source count, with no repeated task; a node is expanded at most once,
//! only once evaluated and only at depth < L.

use std::collections::BTreeSet;

use cursus_common::curriculum::Curriculum;
use rustc_hash::FxHashMap;

use super::history::{HistoryStatistics, MeasuredValues, NodeValue};

/// What is known about one evaluated node.
#[derive(Debug, Clone)]
struct EvaluatedNode {
    value: NodeValue,
    measured: MeasuredValues,
    expanded: bool,
}

/// The evaluated and expanded state of the tree over `source_count` sources and depth ≤ `max_length`.
#[derive(Debug, Clone)]
pub struct SearchTree {
    source_count: usize,
    max_length: usize,
    evaluated: FxHashMap<Curriculum, EvaluatedNode>,
    /// Indexed by depth d < L: the evaluated nodes of depth d not yet expanded.
    unexpanded_by_depth: Vec<BTreeSet<Curriculum>>,
    statistics: HistoryStatistics,
}

impl SearchTree {
    pub fn new(source_count: usize, max_length: usize) -> Self {
        SearchTree {
            source_count,
            max_length,
            evaluated: FxHashMap::default(),
            unexpanded_by_depth: vec![BTreeSet::new(); max_length],
            statistics: HistoryStatistics::new(source_count, max_length),
        }
    }

    /// L: the maximum curriculum length.
    pub fn max_length(&self) -> usize {
        self.max_length
    }

    /// Adds `node`'s evaluation to H.
    pub fn record_evaluation(&mut self, node: Curriculum, value: NodeValue) {
        assert!(
            node.len() <= self.max_length,
            "node {node} is deeper than L = {}",
            self.max_length
        );
        assert!(
            node.tasks()
                .iter()
                .all(|&task| (task as usize) < self.source_count),
            "node {node} names a task outside the {} sources",
            self.source_count
        );
        assert!(
            Curriculum::from_tasks(node.tasks().to_vec()).is_some(),
            "node {node} repeats a task"
        );
        assert!(
            !self.evaluated.contains_key(&node),
            "node {node} is evaluated twice"
        );
        assert!(
            value.score.is_finite() && value.policy_change.is_finite(),
            "node {node} has a non-finite value {value:?}"
        );
        let parent_score = node
            .parent()
            .map(|parent| match self.evaluated.get(&parent) {
                Some(parent) => parent.value.score,
                None => panic!("node {node} is evaluated before its parent"),
            });
        let measured = MeasuredValues::of_evaluation(value, parent_score);
        self.statistics.record(&node, value.score, measured);
        if node.len() < self.max_length {
            self.unexpanded_by_depth[node.len()].insert(node.clone());
        }
        let evaluated = EvaluatedNode {
            value,
            measured,
            expanded: false,
        };
        self.evaluated.insert(node, evaluated);
    }

    /// Marks the evaluated `node` expanded and returns its unevaluated children, in task-index
    /// order (the traversal ranks them).
    pub fn expand(&mut self, node: &Curriculum) -> Vec<Curriculum> {
        assert!(
            node.len() < self.max_length,
            "node {node} at depth L is never expanded"
        );
        let Some(evaluated) = self.evaluated.get_mut(node) else {
            panic!("node {node} is expanded before it is evaluated");
        };
        assert!(!evaluated.expanded, "node {node} is expanded twice");
        evaluated.expanded = true;
        self.unexpanded_by_depth[node.len()].remove(node);
        self.unevaluated_children(node).collect()
    }

    /// The children of `node` in task-index order; none at depth ≥ L.
    pub fn children<'a>(&self, node: &'a Curriculum) -> impl Iterator<Item = Curriculum> + 'a {
        let source_count = if node.len() < self.max_length {
            self.source_count
        } else {
            0
        };
        node.children(source_count)
    }

    /// The children of `node` not yet evaluated, in task-index order.
    pub fn unevaluated_children<'a>(
        &'a self,
        node: &'a Curriculum,
    ) -> impl Iterator<Item = Curriculum> + 'a {
        self.children(node)
            .filter(|child| !self.evaluated.contains_key(child))
    }

    /// True if `node` is evaluated, not expanded and at depth < L: a node a traversal may expand.
    pub fn is_expandable(&self, node: &Curriculum) -> bool {
        node.len() < self.max_length
            && self
                .evaluated
                .get(node)
                .is_some_and(|evaluated| !evaluated.expanded)
    }

    /// The expandable nodes of one depth (none at depth ≥ L), in curriculum order.
    pub fn expandable_at_depth(&self, depth: usize) -> impl Iterator<Item = &Curriculum> + '_ {
        self.unexpanded_by_depth
            .get(depth)
            .into_iter()
            .flat_map(|nodes| nodes.iter())
    }

    /// Every expandable node (evaluated, not expanded, depth < L).
    pub fn expandable(&self) -> impl Iterator<Item = &Curriculum> + '_ {
        self.unexpanded_by_depth
            .iter()
            .flat_map(|nodes| nodes.iter())
    }

    pub fn is_evaluated(&self, node: &Curriculum) -> bool {
        self.evaluated.contains_key(node)
    }

    /// The recorded evaluation of `node`, if it is evaluated.
    pub fn value(&self, node: &Curriculum) -> Option<NodeValue> {
        self.evaluated.get(node).map(|evaluated| evaluated.value)
    }

    /// The measured heuristic values of `node`, if it is evaluated.
    pub fn measured(&self, node: &Curriculum) -> Option<MeasuredValues> {
        self.evaluated.get(node).map(|evaluated| evaluated.measured)
    }

    /// |H|: the number of evaluated nodes.
    pub fn evaluated_count(&self) -> usize {
        self.evaluated.len()
    }

    pub fn statistics(&self) -> &HistoryStatistics {
        &self.statistics
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(tasks: &[u16]) -> Curriculum {
        Curriculum::from_tasks(tasks.to_vec()).unwrap()
    }

    const VALUE: NodeValue = NodeValue {
        score: 1.0,
        policy_change: 0.5,
    };

    /// A tree over 3 sources and depth ≤ `max_length` with its root evaluated.
    fn tree_with_root(max_length: usize) -> SearchTree {
        let mut tree = SearchTree::new(3, max_length);
        tree.record_evaluation(Curriculum::root(), VALUE);
        tree
    }

    #[test]
    fn expansion_returns_unevaluated_children_and_updates_the_frontier() {
        let mut tree = tree_with_root(2);
        assert!(tree.is_expandable(&Curriculum::root()));
        let children = tree.expand(&Curriculum::root());
        assert_eq!(children, vec![node(&[0]), node(&[1]), node(&[2])]);
        assert!(!tree.is_expandable(&Curriculum::root()));
        tree.record_evaluation(node(&[1]), VALUE);
        tree.record_evaluation(node(&[1, 2]), VALUE);
        assert_eq!(tree.expandable().collect::<Vec<_>>(), vec![&node(&[1])]);
        assert_eq!(
            tree.unevaluated_children(&node(&[1])).collect::<Vec<_>>(),
            vec![node(&[1, 0])]
        );
        // Depth L = 2: no children, never expandable.
        assert_eq!(tree.children(&node(&[1, 2])).count(), 0);
        assert!(!tree.is_expandable(&node(&[1, 2])));
        assert_eq!(tree.expandable_at_depth(2).count(), 0);
        assert_eq!(tree.evaluated_count(), 3);
        assert_eq!(tree.value(&node(&[1, 2])), Some(VALUE));
        assert_eq!(tree.value(&node(&[0])), None);
    }

    #[test]
    #[should_panic(expected = "evaluated twice")]
    fn a_node_is_evaluated_once() {
        let mut tree = tree_with_root(2);
        tree.record_evaluation(Curriculum::root(), VALUE);
    }

    #[test]
    #[should_panic(expected = "before its parent")]
    fn a_node_needs_its_parent() {
        let mut tree = tree_with_root(2);
        tree.record_evaluation(node(&[0, 1]), VALUE);
    }

    #[test]
    #[should_panic(expected = "deeper than L")]
    fn depth_is_at_most_l() {
        let mut tree = tree_with_root(1);
        tree.record_evaluation(node(&[0]), VALUE);
        tree.record_evaluation(node(&[0, 1]), VALUE);
    }

    #[test]
    #[should_panic(expected = "outside the 3 sources")]
    fn tasks_are_sources() {
        let mut tree = tree_with_root(1);
        tree.record_evaluation(node(&[3]), VALUE);
    }

    #[test]
    #[should_panic(expected = "expanded twice")]
    fn a_node_is_expanded_once() {
        let mut tree = tree_with_root(2);
        tree.expand(&Curriculum::root());
        tree.expand(&Curriculum::root());
    }
}
