//! What the coordinator keeps of one evaluated node: its numbers ([`NodeResult`], shared with the
//! evaluation, the wire and the results file; validated wherever they come from outside the
//! process) and its child policy's bytes ([`NodeRecord`], also the policy cache's entry). Both
//! live in `cursus_common::node_result`; this module names them for the coordinator.

pub use cursus_common::node_result::{BudgetUnit, CostOverflow, NodeRecord, NodeResult};
