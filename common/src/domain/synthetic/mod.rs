//! The synthetic domain (design.md §9.3): node scores, step costs and policy-change values come
//! from a formula or a table ([`task_file`] documents the format), with no environment and no
//! learner. It tests the search and the distributed layer fast and replays recorded trees.

pub mod task_file;

use std::sync::Arc;

use self::task_file::{opens_as_synthetic_file, parse_synthetic_file, SyntheticTaskSet};
use super::policy_check::ChildPolicyError;
use super::{Domain, DomainFacts, ParsedTasks, TaskEvaluation, TaskFile, Tasks};
use crate::agent::codec::{Policy, PolicyKind, WrongKind};
use crate::curriculum::Curriculum;
use crate::evaluation::{EvaluationError, NodeEvaluation, TestOutcome};
use crate::node_result::NodeResult;
use crate::settings::{AgentSettings, ConvergenceSettings, EvaluationSettings};
use crate::task_set_error::TaskSetError;
use crate::tasks::checked_task::CheckedTask;
use crate::tasks::error::TaskFileErrors;
use crate::tasks::file_budget::FileBudget;

/// The synthetic task set shipped as the example of its format.
pub const SHIPPED_SYNTHETIC_TASKS: &str = include_str!("../../../tasks/synthetic-example.txt");

/// The synthetic domain.
#[derive(Debug, Clone, Copy)]
pub struct SyntheticDomain;

impl Domain for SyntheticDomain {
    /// No environments, no learner: the smallest valid protocol numbers (none of them is used).
    fn facts(&self) -> DomainFacts {
        DomainFacts {
            name: "synthetic",
            action_count: 0,
            default_budget: 100_000,
            default_settings: EvaluationSettings {
                target_episodes: 1,
                test_episodes: 1,
                episode_step_cap: 1,
                convergence: ConvergenceSettings {
                    window: 1,
                    tolerance: 0.0,
                    patience: 1,
                    max_episodes: 1,
                },
                agent: AgentSettings::None,
                score_seeds: 1,
            },
            shipped_tasks: SHIPPED_SYNTHETIC_TASKS,
            task_file_opening: "a `sources` line",
            recognises: opens_as_synthetic_file,
        }
    }

    /// A row or formula of the task file: nothing to measure again (design.md §5.1.5).
    fn repeats_scoring(&self) -> bool {
        false
    }

    fn parse_tasks(&self, file: TaskFile<'_>) -> Result<ParsedTasks, TaskSetError> {
        let set = parse_synthetic_file(file.text, file.path)?;
        Ok(ParsedTasks::new(
            set.sources.clone(),
            "synthetic-target",
            set,
        ))
    }

    fn check_tasks(
        &self,
        file: TaskFile<'_>,
        _budget: &FileBudget,
    ) -> Result<Vec<CheckedTask>, TaskFileErrors> {
        Ok(parse_synthetic_file(file.text, file.path)?
            .sources
            .into_iter()
            .enumerate()
            .map(|(index, name)| CheckedTask {
                name,
                role: format!("source {index}"),
                size: "-".into(),
                solution: None,
            })
            .collect())
    }
}

impl Tasks for SyntheticTaskSet {
    fn restricted_to(&self, indices: &[usize]) -> Arc<dyn Tasks> {
        Arc::new(SyntheticTaskSet::restricted_to(self, indices))
    }

    fn fresh_policy(&self) -> Policy {
        Policy::opaque(Vec::new())
    }

    /// An opaque policy of the file's `policy-bytes`, the size of every node's child policy.
    fn check_policy(&self, policy: &Policy) -> Result<(), ChildPolicyError> {
        let payload = policy.payload_for("synthetic", PolicyKind::OPAQUE)?;
        if payload.len() != self.policy_bytes {
            return Err(ChildPolicyError::Shape {
                domain: "synthetic",
                detail: format!(
                    "{} bytes, but every child policy of this task set has {} (policy-bytes)",
                    payload.len(),
                    self.policy_bytes
                ),
            });
        }
        Ok(())
    }
}

impl TaskEvaluation for SyntheticTaskSet {
    fn evaluate(
        &self,
        _settings: &EvaluationSettings,
        node: &Curriculum,
        _parent: &Policy,
        seed: u64,
    ) -> Result<NodeEvaluation, EvaluationError> {
        let row = self.row(node, seed)?;
        Ok(NodeEvaluation {
            result: NodeResult {
                score: row.score,
                score_stderr: None,
                policy_change: row.policy_change,
                source_steps: row.source_steps,
                source_episodes: u64::from(!node.is_empty()),
                target_steps: row.target_steps,
                target_episodes: 1,
                capped_configurations: 0,
            },
            child_policy: Policy::opaque(self.policy(seed)),
        })
    }

    fn test(
        &self,
        _settings: &EvaluationSettings,
        _policy: &Policy,
        _seed: u64,
    ) -> Result<TestOutcome, EvaluationError> {
        Err(EvaluationError::PolicyKind(WrongKind {
            domain: "synthetic",
            expected: "learned",
            found: "opaque",
        }))
    }
}
