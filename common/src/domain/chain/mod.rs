//! The chain: the smallest learning domain, and the worked example of `docs/adding-a-domain.md`.
//! Walk right along a line to its exit; sources are shorter lines, the target a longer one; the
//! built-in tabular Q-learning ([`crate::agent::q_learning`]) over positions, with the domain's
//! own two actions. It runs a whole search in milliseconds, which makes it the fast
//! real-learning domain of the tests.
//!
//! - [`env`](mod@env): the environment.
//! - [`task_file`]: the task-file format (`tasks/chain.txt`) and its parser.
//! - [`learner`]: the learner (the built-in one with the chain's rule), its table and its policy
//!   payload.
//!
//! A task set is source chains and one target chain
//! ([`SourcesAndTarget`](super::sources_and_target::SourcesAndTarget)); each chain is one
//! configuration.

pub mod env;
pub mod learner;
pub mod task_file;

use self::env::{Chain, ACTION_COUNT};
use self::learner::{payload_rows, table_bytes, ChainConfiguration, ChainLearner, ChainTable};
use self::task_file::{opens_as_chain_file, parse_chain_file, ChainTask, ChainTaskSet};
use super::policy_check::ChildPolicyError;
use super::sources_and_target::OneConfiguration;
use super::{Domain, DomainFacts, ParsedTasks, TaskFile};
use crate::agent::codec::{Policy, PolicyKind};
use crate::agent::q_learning::QLearningConfig;
use crate::env::Environment;
use crate::settings::{AgentSettings, ConvergenceSettings, EvaluationSettings};
use crate::task_set_error::TaskSetError;
use crate::tasks::checked_task::CheckedTask;
use crate::tasks::error::TaskFileErrors;
use crate::tasks::file_budget::FileBudget;

/// The chain domain.
#[derive(Debug, Clone, Copy)]
pub struct ChainDomain;

impl Domain for ChainDomain {
    fn facts(&self) -> DomainFacts {
        DomainFacts {
            name: "chain",
            action_count: ACTION_COUNT,
            default_budget: 20_000,
            default_settings: EvaluationSettings {
                target_episodes: 20,
                test_episodes: 50,
                episode_step_cap: 60,
                convergence: ConvergenceSettings {
                    window: 5,
                    tolerance: 1.0,
                    patience: 2,
                    max_episodes: 200,
                },
                agent: AgentSettings::QLearning(QLearningConfig {
                    alpha: 0.5,
                    gamma: 0.95,
                    epsilon: 0.1,
                }),
                score_seeds: 1,
            },
            shipped_tasks: task_file::SHIPPED_CHAIN_TASKS,
            task_file_opening: "a `chain-source` or `chain-target` statement",
            recognises: opens_as_chain_file,
        }
    }

    fn parse_tasks(&self, file: TaskFile<'_>) -> Result<ParsedTasks, TaskSetError> {
        let set = parse_chain_file(file.text, file.path)?;
        Ok(set.into_parsed())
    }

    fn check_tasks(
        &self,
        file: TaskFile<'_>,
        budget: &FileBudget,
    ) -> Result<Vec<CheckedTask>, TaskFileErrors> {
        let set = parse_chain_file(file.text, file.path)?;
        let sources = set.sources.iter().enumerate();
        let roles = sources.map(|(index, task)| (format!("source {index}"), task));
        Ok(roles
            .chain([("target".to_string(), &set.target)])
            .map(|(role, task)| CheckedTask {
                name: task.name.clone(),
                role,
                size: format!("{}x1", task.length),
                solution: Some(budget.solve(&mut Chain::new(task.length, task.length * 4), 0)),
            })
            .collect())
    }
}

/// A chain is one configuration.
impl OneConfiguration for ChainTask {
    type Learner = ChainLearner;

    fn name(&self) -> &str {
        &self.name
    }

    fn configuration(&self, settings: &EvaluationSettings) -> ChainConfiguration {
        ChainConfiguration {
            length: self.length,
            step_cap: settings.episode_step_cap,
        }
    }

    fn fresh_policy() -> Policy {
        Policy::opaque(table_bytes(&ChainTable::new()))
    }

    /// An opaque chain table with at most one row per position of the longest chain.
    fn check_policy(set: &ChainTaskSet, policy: &Policy) -> Result<(), ChildPolicyError> {
        let payload = policy.payload_for("chain", PolicyKind::OPAQUE)?;
        let Some(rows) = payload_rows(payload) else {
            return Err(ChildPolicyError::Shape {
                domain: "chain",
                detail: format!(
                    "an opaque payload of {} bytes is not a whole number of rows",
                    payload.len()
                ),
            });
        };
        let longest = set.tasks().map(|task| task.length).max().unwrap_or(0);
        if rows > longest {
            return Err(ChildPolicyError::Shape {
                domain: "chain",
                detail: format!("{rows} rows, but the longest chain has {longest} positions"),
            });
        }
        Ok(())
    }

    fn check_environment(&self) -> usize {
        let mut env = Chain::new(self.length, self.length * 4);
        crate::env::conformance::check(&mut env, 0, 3, self.length * 4);
        env.action_count()
    }
}
