//! What the coordinator keeps of one evaluated node: its result and its child policy's bytes.
//!
//! A result is validated ([`NodeResult::validate`], the wire's rule in
//! `cursus_proto::convert::EvaluationNumbers::validate`: finite scores with |score| ≤ 2^53, policy
//! change in [0, 1], counts ≤ 2^53) wherever it comes from outside the process: a worker's
//! reply and a record read back from the cache. Costs are summed with checked arithmetic
//! ([`CostOverflow`]).

use std::sync::Arc;

use cursus_common::evaluation::NodeEvaluation;
use cursus_proto::convert::{ConvertError, EvaluationNumbers};
use serde::{Deserialize, Serialize};

/// The unit budgets and costs are counted in (design.md §1: steps by default; episodes allowed).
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
    /// The node score (design.md §3.2).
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

/// A sum of costs that does not fit in u64 (only possible for results that were not validated, or
/// for the sum of very many nodes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a cost sum overflows: {left} + {right} {unit} does not fit in 64 bits", unit = .unit.name())]
pub struct CostOverflow {
    /// The sum so far.
    pub left: u64,
    /// What was added to it.
    pub right: u64,
    /// The unit.
    pub unit: BudgetUnit,
}

impl BudgetUnit {
    /// `left + right`, or the typed error instead of wrapping.
    pub fn add(self, left: u64, right: u64) -> Result<u64, CostOverflow> {
        left.checked_add(right).ok_or(CostOverflow {
            left,
            right,
            unit: self,
        })
    }
}

impl NodeResult {
    /// The node's cost κ in `unit` (checked: a result with counts beyond the validated bounds
    /// could overflow).
    pub fn cost(&self, unit: BudgetUnit) -> Result<u64, CostOverflow> {
        match unit {
            BudgetUnit::Steps => unit.add(self.source_steps, self.target_steps),
            BudgetUnit::Episodes => unit.add(self.source_episodes, self.target_episodes),
        }
    }

    /// Checks the numbers against the bounds every result must meet (the error names the field).
    pub fn validate(&self) -> Result<(), ConvertError> {
        self.numbers().validate()
    }

    /// The same numbers in their wire form.
    pub fn numbers(&self) -> EvaluationNumbers {
        EvaluationNumbers {
            score: self.score,
            policy_change: self.policy_change,
            source_steps: self.source_steps,
            source_episodes: self.source_episodes,
            target_steps: self.target_steps,
            target_episodes: self.target_episodes,
            capped_configurations: self.capped_configurations,
        }
    }

    /// The numbers of a wire result (validate them first: [`EvaluationNumbers::from_header`]).
    pub fn from_numbers(numbers: EvaluationNumbers) -> Self {
        NodeResult {
            score: numbers.score,
            policy_change: numbers.policy_change,
            source_steps: numbers.source_steps,
            source_episodes: numbers.source_episodes,
            target_steps: numbers.target_steps,
            target_episodes: numbers.target_episodes,
            capped_configurations: numbers.capped_configurations,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn result() -> NodeResult {
        NodeResult {
            score: -12.5,
            policy_change: 0.25,
            source_steps: 10,
            source_episodes: 2,
            target_steps: 30,
            target_episodes: 4,
            capped_configurations: 1,
        }
    }

    #[test]
    fn costs_are_checked_sums() {
        assert_eq!(result().cost(BudgetUnit::Steps), Ok(40));
        assert_eq!(result().cost(BudgetUnit::Episodes), Ok(6));
        let huge = NodeResult {
            source_steps: u64::MAX,
            ..result()
        };
        let error = huge.cost(BudgetUnit::Steps).unwrap_err();
        assert_eq!((error.left, error.right), (u64::MAX, 30));
        assert!(error.to_string().contains("steps"), "{error}");
    }

    #[test]
    fn invalid_numbers_are_refused_naming_the_field() {
        assert_eq!(result().validate(), Ok(()));
        let cases = [
            (
                NodeResult {
                    score: f64::NAN,
                    ..result()
                },
                "score",
            ),
            (
                NodeResult {
                    score: f64::INFINITY,
                    ..result()
                },
                "score",
            ),
            (
                NodeResult {
                    score: -1e300,
                    ..result()
                },
                "score",
            ),
            (
                NodeResult {
                    policy_change: 1.5,
                    ..result()
                },
                "policy_change",
            ),
            (
                NodeResult {
                    policy_change: f64::NAN,
                    ..result()
                },
                "policy_change",
            ),
            (
                NodeResult {
                    target_steps: (1 << 53) + 1,
                    ..result()
                },
                "target_steps",
            ),
            (
                NodeResult {
                    source_episodes: u64::MAX,
                    ..result()
                },
                "source_episodes",
            ),
            (
                NodeResult {
                    capped_configurations: 3,
                    ..result()
                },
                "capped_configurations",
            ),
        ];
        for (result, field) in cases {
            let error = result.validate().unwrap_err();
            assert!(
                matches!(&error, ConvertError::Invalid { field: named, .. } if *named == field),
                "{result:?}: {error}"
            );
        }
    }
}
