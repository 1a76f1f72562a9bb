//! The curriculum search of design.md §2, §4 and §5 as pure, synchronous code: no IO, no async, no
//! threads. The driver owns a [`Search`], evaluates the batches it hands out, and commits the results
//! back in batch order; the anytime trace turns the evaluations into a result for every budget.
//!
//! Layout:
//! - [`tree`]: which nodes are evaluated (the history H) and expanded; the invariant checks.
//! - [`history`]: the history H — each evaluated node's measured values, and the aggregates the
//!   estimates and utilities are read from.
//! - [`heuristic`]: the five heuristics, the estimate for unevaluated nodes, the ranking.
//! - [`generator`]: generator = heuristic × traversal, and the 25 names.
//! - [`SearchSpec`] (`spec`): what one search is asked to do — generator, L, budget, seed.
//! - `traversal`: the five traversals behind one interface, one file each — `dfs` (Algorithm 3),
//!   `lazy_dfs`, `bfs`, `beam_search`, `a_star` — sharing `expansion` (a batch, one expansion).
//! - [`trace`]: the anytime trace and the result rule (design.md §5 "Result").
//! - [`lookahead`]: the order a copy of the search, played forward on known and guessed values,
//!   predicts it will ask for nodes (for the driver's speculation, design.md §6).
//!
//! The driver's loop:
//! ```text
//! while let Some(batch) = search.next_batch() {
//!     for node in batch {
//!         evaluate node; charge its cost; stop if the cumulative cost exceeds the budget;
//!         search.commit(&node, value); trace.record(node, score, cost);
//!     }
//! }
//! ```

mod a_star;
mod beam_search;
mod bfs;
mod dfs;
mod expansion;
pub mod generator;
pub mod heuristic;
pub mod history;
mod lazy_dfs;
pub mod lookahead;
mod spec;
pub mod trace;
mod traversal;
pub mod tree;

#[cfg(test)]
mod properties;
#[cfg(test)]
mod test_table;

use cursus_common::curriculum::Curriculum;

pub use generator::{Generator, GeneratorNameError, TraversalKind};
pub use heuristic::HeuristicKind;
pub use history::NodeValue;
pub use spec::SearchSpec;
pub use trace::{AnytimeTrace, TracePoint};

use traversal::Traversal;
use tree::SearchTree;

/// One generator's search over one tree: hands out batches of nodes to evaluate and takes their
/// results back, in commit order.
#[derive(Debug, Clone)]
pub struct Search {
    generator: Generator,
    tree: SearchTree,
    traversal: Traversal,
    /// The batch handed out last, and how many of its nodes are committed.
    batch: Vec<Curriculum>,
    committed_in_batch: usize,
    finished: bool,
}

impl Search {
    /// A search over `source_count` sources and curricula of length ≤ `max_length` (L). BeamSearch's
    /// width is w = `source_count` (at least 1).
    pub fn new(generator: Generator, source_count: usize, max_length: usize) -> Self {
        Self::with_beam_width(generator, source_count, max_length, source_count.max(1))
    }

    fn with_beam_width(
        generator: Generator,
        source_count: usize,
        max_length: usize,
        beam_width: usize,
    ) -> Self {
        Search {
            generator,
            tree: SearchTree::new(source_count, max_length),
            traversal: Traversal::new(generator.traversal, beam_width),
            batch: Vec::new(),
            committed_in_batch: 0,
            finished: false,
        }
    }

    pub fn generator(&self) -> Generator {
        self.generator
    }

    /// The next nodes to evaluate, in commit order. The first batch is `[root]`. An expansion returns
    /// all unevaluated children of the expanded node in the ranking made once at the start of the
    /// expansion; DFS returns one node. `None` when the traversal has finished (and from then on).
    /// Must only be called once every node of the previous batch is committed.
    pub fn next_batch(&mut self) -> Option<Vec<Curriculum>> {
        assert_eq!(
            self.committed_in_batch,
            self.batch.len(),
            "next_batch called before every node of the previous batch was committed"
        );
        if self.finished {
            return None;
        }
        let root = Curriculum::root();
        let batch = if self.tree.is_evaluated(&root) {
            self.traversal
                .next_batch(&mut self.tree, self.generator.heuristic)
        } else {
            Some(vec![root])
        };
        let Some(batch) = batch else {
            self.finished = true;
            self.batch.clear();
            self.committed_in_batch = 0;
            return None;
        };
        assert!(!batch.is_empty(), "a traversal yielded an empty batch");
        for (index, node) in batch.iter().enumerate() {
            assert!(!self.tree.is_evaluated(node), "{node} was handed out again");
            assert!(
                !batch[..index].contains(node),
                "{node} appears twice in one batch"
            );
        }
        self.batch = batch.clone();
        self.committed_in_batch = 0;
        Some(batch)
    }

    /// Records the evaluation of the next uncommitted node of the current batch (batches are
    /// committed in order, each node once).
    pub fn commit(&mut self, node: &Curriculum, value: NodeValue) {
        let Some(expected) = self.batch.get(self.committed_in_batch) else {
            panic!("commit of {node}, which was not requested (the batch is fully committed)");
        };
        assert_eq!(
            expected, node,
            "commit out of batch order: expected {expected}, got {node}"
        );
        self.tree.record_evaluation(node.clone(), value);
        self.committed_in_batch += 1;
    }

    /// The nodes of the current batch not yet committed, in commit order (empty before the first
    /// batch and once a batch is fully committed).
    pub fn pending(&self) -> &[Curriculum] {
        &self.batch[self.committed_in_batch..]
    }

    /// |H|: how many nodes are committed.
    pub fn evaluated_count(&self) -> usize {
        self.tree.evaluated_count()
    }

    /// The committed value of `node`, if it is evaluated.
    pub fn value(&self, node: &Curriculum) -> Option<NodeValue> {
        self.tree.value(node)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const VALUE: NodeValue = NodeValue {
        score: 1.0,
        policy_change: 0.5,
    };

    fn regret_dfs() -> Search {
        Search::new("RegretDFS".parse().unwrap(), 3, 2)
    }

    #[test]
    fn the_first_batch_is_the_root() {
        for generator in Generator::all() {
            let mut search = Search::new(generator, 3, 2);
            assert_eq!(search.next_batch(), Some(vec![Curriculum::root()]));
            assert_eq!(search.evaluated_count(), 0);
            search.commit(&Curriculum::root(), VALUE);
            assert_eq!(search.evaluated_count(), 1);
            assert_eq!(search.value(&Curriculum::root()), Some(VALUE));
            assert_eq!(search.generator(), generator);
        }
    }

    #[test]
    fn a_tree_of_the_root_alone_ends_after_it() {
        for generator in Generator::all() {
            for (source_count, max_length) in [(3, 0), (0, 3)] {
                let mut search = Search::new(generator, source_count, max_length);
                let batch = search.next_batch().unwrap();
                search.commit(&batch[0], VALUE);
                assert_eq!(search.next_batch(), None, "{generator}");
                assert_eq!(search.next_batch(), None, "{generator}");
            }
        }
    }

    #[test]
    #[should_panic(expected = "before every node of the previous batch was committed")]
    fn batches_must_be_committed_before_the_next() {
        let mut search = regret_dfs();
        search.next_batch();
        search.next_batch();
    }

    #[test]
    #[should_panic(expected = "not requested")]
    fn only_requested_nodes_are_committed() {
        let mut search = regret_dfs();
        search.commit(&Curriculum::root(), VALUE);
    }

    #[test]
    #[should_panic(expected = "not requested")]
    fn a_node_is_committed_once() {
        let mut search = regret_dfs();
        search.next_batch();
        search.commit(&Curriculum::root(), VALUE);
        search.commit(&Curriculum::root(), VALUE);
    }

    #[test]
    #[should_panic(expected = "commit out of batch order")]
    fn commits_follow_batch_order() {
        let mut search = Search::new("RegretLazyDFS".parse().unwrap(), 3, 2);
        search.next_batch();
        search.commit(&Curriculum::root(), VALUE);
        let batch = search.next_batch().unwrap();
        search.commit(&batch[1], VALUE);
    }
}
