//! The five traversals of design.md §5 behind one interface: a state machine that yields the next batch
//! of nodes to evaluate (one node for DFS, one expansion for the others), or `None` when done.
//! Every traversal first evaluates the root; [`super::Search`] hands out that first batch, so a
//! traversal starts with the root evaluated.

use super::a_star::AStar;
use super::beam_search::BeamSearch;
use super::bfs::BreadthFirstSearch;
use super::dfs::DepthFirstSearch;
use super::expansion::Batch;
use super::generator::TraversalKind;
use super::heuristic::HeuristicKind;
use super::lazy_dfs::LazyDepthFirstSearch;
use super::tree::SearchTree;

#[derive(Debug, Clone)]
pub enum Traversal {
    Dfs(DepthFirstSearch),
    LazyDfs(LazyDepthFirstSearch),
    Bfs(BreadthFirstSearch),
    BeamSearch(BeamSearch),
    AStar(AStar),
}

impl Traversal {
    /// A fresh traversal of `kind`; `beam_width` is used by BeamSearch only.
    pub fn new(kind: TraversalKind, beam_width: usize) -> Self {
        match kind {
            TraversalKind::Dfs => Traversal::Dfs(DepthFirstSearch::new()),
            TraversalKind::LazyDfs => Traversal::LazyDfs(LazyDepthFirstSearch::new()),
            TraversalKind::Bfs => Traversal::Bfs(BreadthFirstSearch::new()),
            TraversalKind::BeamSearch => Traversal::BeamSearch(BeamSearch::new(beam_width)),
            TraversalKind::AStar => Traversal::AStar(AStar::new()),
        }
    }

    /// The next non-empty batch, in commit order, or `None` when the traversal has finished.
    pub fn next_batch(&mut self, tree: &mut SearchTree, heuristic: HeuristicKind) -> Option<Batch> {
        match self {
            Traversal::Dfs(dfs) => dfs.next_batch(tree, heuristic),
            Traversal::LazyDfs(lazy_dfs) => lazy_dfs.next_batch(tree, heuristic),
            Traversal::Bfs(bfs) => bfs.next_batch(tree, heuristic),
            Traversal::BeamSearch(beam_search) => beam_search.next_batch(tree, heuristic),
            Traversal::AStar(a_star) => a_star.next_batch(tree, heuristic),
        }
    }
}
