//! What one search is asked to do: generator, L, budget and its unit, run seed (design.md §5,
//! §6). The driver runs it; the results file records it as it is.

use cursus_common::node_result::BudgetUnit;
use serde::Serialize;

use crate::Generator;

/// What one search is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SearchSpec {
    /// Heuristic × traversal.
    pub generator: Generator,
    /// L: the longest curriculum.
    pub max_length: usize,
    /// δ, in `unit`; `None` runs until every reachable node is evaluated.
    pub budget: Option<u64>,
    /// What the budget counts.
    pub unit: BudgetUnit,
    /// The run seed every node seed derives from.
    pub run_seed: u64,
}
