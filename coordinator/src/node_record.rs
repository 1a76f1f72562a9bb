//! What the coordinator keeps of one evaluated node: its result and its child policy's bytes.

use std::sync::Arc;

use cursus_common::evaluation::NodeEvaluation;
use serde::{Deserialize, Serialize};

/// The unit budgets and costs are counted in (DESIGN §1: steps by default; episodes allowed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BudgetUnit {
    /// Environment steps (the default: independent of the machine).
    #[default]
    Steps,
    /// Episodes (what the dissertation's Block Dude numbers add up in).
    Episodes,
}

impl BudgetUnit {
    /// The name used in flags and files.
    pub fn name(self) -> &'static str {
        match self {
            BudgetUnit::Steps => "steps",
            BudgetUnit::Episodes => "episodes",
        }
    }
}

/// The numbers of one node evaluation (everything but the policy).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NodeResult {
    /// The node score (DESIGN §3.2).
    pub score: f64,
    /// PolicyChange heuristic value.
    pub policy_change: f64,
    /// Steps training on the appended task.
    pub source_steps: u64,
    /// Episodes training on the appended task.
    pub source_episodes: u64,
    /// Steps scoring on the target training set.
    pub target_steps: u64,
    /// Episodes scoring on the target training set.
    pub target_episodes: u64,
    /// Configurations whose training hit the episode cap.
    pub capped_configurations: u32,
}

impl NodeResult {
    /// The node's cost κ in `unit`.
    pub fn cost(&self, unit: BudgetUnit) -> u64 {
        match unit {
            BudgetUnit::Steps => self.source_steps + self.target_steps,
            BudgetUnit::Episodes => self.source_episodes + self.target_episodes,
        }
    }

    /// The numbers of an evaluation.
    pub fn of(evaluation: &NodeEvaluation) -> Self {
        NodeResult {
            score: evaluation.score,
            policy_change: evaluation.policy_change,
            source_steps: evaluation.source_steps,
            source_episodes: evaluation.source_episodes,
            target_steps: evaluation.target_steps,
            target_episodes: evaluation.target_episodes,
            capped_configurations: evaluation.capped_configurations,
        }
    }
}

/// A node's result with its encoded child policy (the codec's bytes, shared without copying).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeRecord {
    /// The numbers.
    pub result: NodeResult,
    /// The child policy, encoded by `cursus_common::agent::codec`.
    pub policy: Arc<Vec<u8>>,
}
