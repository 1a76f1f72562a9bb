//! What the coordinator keeps of one evaluated node: its numbers ([`NodeResult`], shared with the
//! evaluation, the wire and the results file; validated wherever they come from outside the
//! process) and its child policy's bytes.

use std::sync::Arc;

pub use cursus_common::node_result::{BudgetUnit, CostOverflow, NodeResult};

/// A node's result with its encoded child policy (the codec's bytes, shared without copying).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeRecord {
    /// The numbers.
    pub result: NodeResult,
    /// The child policy, encoded by `cursus_common::agent::codec`.
    pub policy: Arc<Vec<u8>>,
}
