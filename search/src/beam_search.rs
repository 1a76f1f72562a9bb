//! BeamSearch(w) — design.md §5:
//!
//! > **BeamSearch(w)**, w = number of sources: start at d = 0. While d ≥ 0: if d < L and some
//! > evaluated node of depth d is not expanded, expand the w best-ranked of them and set d = d + 1;
//! > otherwise d = d − 1.
//!
//! The w nodes are chosen by one ranking, then expanded one per batch in that order (each expansion
//! ranks its own children when it starts). With w = the number of sources and L = 3, depths 0 and 1
//! are expanded whole and depth 2 in groups of w, so the order differs from BFS only in when rankings
//! are made (once per group here, before every expansion in BFS). That matters only for
//! SourceTaskUtility and CurriculumUtility, whose values move as the history grows.

use std::collections::VecDeque;

use cursus_common::curriculum::Curriculum;

use super::expansion::{expansion, Batch};
use super::heuristic::HeuristicKind;
use super::tree::SearchTree;

#[derive(Debug, Clone)]
pub struct BeamSearch {
    width: usize,
    /// d; −1 ends the search.
    depth: isize,
    /// The chosen nodes of the current beam still to expand, best-ranked first.
    beam: VecDeque<Curriculum>,
}

impl BeamSearch {
    pub fn new(width: usize) -> Self {
        assert!(width >= 1, "a beam is at least one node wide");
        BeamSearch {
            width,
            depth: 0,
            beam: VecDeque::new(),
        }
    }

    pub fn next_batch(&mut self, tree: &mut SearchTree, heuristic: HeuristicKind) -> Option<Batch> {
        loop {
            if let Some(node) = self.beam.pop_front() {
                if let Some(batch) = expansion(tree, heuristic, &node) {
                    return Some(batch);
                }
                continue;
            }
            if self.depth < 0 {
                return None;
            }
            let depth = self.depth as usize;
            let candidates: Vec<Curriculum> = tree.expandable_at_depth(depth).cloned().collect();
            if depth < tree.max_length() && !candidates.is_empty() {
                self.beam = heuristic
                    .rank(tree, candidates)
                    .into_iter()
                    .take(self.width)
                    .collect();
                self.depth += 1;
            } else {
                self.depth -= 1;
            }
        }
    }
}

#[cfg(test)]
super::test_table::order_tests! {
    /// Regret on the table (test_table.rs), w = 3 sources. d = 0: expand root → [0] 5, [1] 8, [2] 2.
    /// d = 1: the 3 best are all of depth 1: [1], [0], [2], expanded as in BFS. d = 2: the 3 best of
    /// depth 2 are [0,1] 9, [2,0] 6, [0,2] 4 (ties [1,2] at 4, smaller prefix); d = 3 = L → d = 2: the
    /// rest, [1,2], [1,0], [2,1]. Then d falls to −1. With 3 sources this equals BFS.
    regret_beam_search: "RegretBeamSearch" =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [2,1] [2,0] [0,1,2] [2,0,1] [0,2,1] [1,2,0] [1,0,2] [2,1,0]";

    /// SourceTaskUtility, w = 3. Depth 1 is ranked once: U = (5, 8, 2) → [1], [0], [2], expanded as in
    /// BFS (each expansion ranks its children when it starts). Depth 2 ranked once: U0 = 5.4 for [1,0]
    /// and [2,0], U1 = 5 for [0,1] and [2,1], U2 = 3.4 for [0,2] and [1,2] → the beam [1,0], [2,0],
    /// [0,1]; back at d = 2 (U0 = 4.875, U1 = 4.625, U2 = 3.625): [2,1], [0,2], [1,2].
    source_task_utility_beam_search: "SourceTaskUtilityBeamSearch" =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [2,1] [2,0] [1,0,2] [2,0,1] [0,1,2] [2,1,0] [0,2,1] [1,2,0]";

    /// Regret with a beam of 2, to exercise the climb and descent. d = 0: root → [0], [1], [2].
    /// d = 1: beam [1] 8, [0] 5 → [1,0], [1,2]; [0,1], [0,2]. d = 2: beam [0,1] 9, [0,2] 4 (ties [1,2],
    /// smaller prefix) → [0,1,2], [0,2,1]; d = 3 → 2: beam [1,2], [1,0] → [1,2,0], [1,0,2]; d = 3 → 2:
    /// none → d = 1: beam [2] → [2,1] (~[1] = 8), [2,0] (~[0] = 5); d = 2: [2,0] 6, [2,1] 1 →
    /// [2,0,1], [2,1,0]; then d falls to −1.
    regret_beam_of_two: "RegretBeamSearch", beam width 2 =>
        "[] [0] [1] [2] [1,0] [1,2] [0,1] [0,2] \
         [0,1,2] [0,2,1] [1,2,0] [1,0,2] [2,1] [2,0] [2,0,1] [2,1,0]";
}
