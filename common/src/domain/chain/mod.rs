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

pub mod env;
pub mod learner;
pub mod task_file;

use std::path::Path;
use std::sync::Arc;

use self::env::{Chain, ACTION_COUNT};
use self::learner::{payload_rows, table_bytes, ChainConfiguration, ChainLearner, ChainTable};
use self::task_file::{opens_as_chain_file, parse_chain_file, ChainTask, ChainTaskSet};
use super::learning::LearningTasks;
use super::policy_check::{opaque_payload, ChildPolicyError};
use super::{pick, Domain, ParsedTasks, Tasks};
use crate::agent::codec::Policy;
use crate::agent::q_learning::QLearningConfig;
use crate::curriculum::TaskIndex;
use crate::env::Environment;
use crate::settings::{AgentSettings, ConvergenceSettings, EvaluationSettings};
use crate::task_set::TaskSetError;
use crate::tasks::check::CheckedTask;
use crate::tasks::error::TaskFileErrors;
use crate::tasks::file_budget::FileBudget;

/// The chain domain.
#[derive(Debug, Clone, Copy)]
pub struct ChainDomain;

impl Domain for ChainDomain {
    fn name(&self) -> &'static str {
        "chain"
    }

    fn action_count(&self) -> usize {
        ACTION_COUNT
    }

    fn default_budget(&self) -> u64 {
        20_000
    }

    fn default_settings(&self) -> EvaluationSettings {
        EvaluationSettings {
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
        }
    }

    fn shipped_tasks(&self) -> &'static str {
        task_file::SHIPPED_CHAIN_TASKS
    }

    fn recognises(&self, text: &str) -> bool {
        opens_as_chain_file(text)
    }

    fn task_file_opening(&self) -> &'static str {
        "a `chain-source` or `chain-target` statement"
    }

    fn parse_tasks(&self, text: &str, file: &Path) -> Result<ParsedTasks, TaskSetError> {
        let set = parse_chain_file(text, file).map_err(TaskSetError::File)?;
        Ok(ParsedTasks {
            source_names: set.sources.iter().map(|task| task.name.clone()).collect(),
            target_name: set.target.name.clone(),
            tasks: Arc::new(set),
        })
    }

    fn check_tasks(
        &self,
        text: &str,
        file: &Path,
        budget: &FileBudget,
    ) -> Result<Vec<CheckedTask>, TaskFileErrors> {
        let set = parse_chain_file(text, file)?;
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

/// A chain as a learner configuration with the settings' step cap (each task is one).
fn configuration(task: &ChainTask, settings: &EvaluationSettings) -> Vec<ChainConfiguration> {
    vec![ChainConfiguration {
        length: task.length,
        step_cap: settings.episode_step_cap,
    }]
}

/// The target chain is the target training and the test set.
impl LearningTasks for ChainTaskSet {
    type Learner = ChainLearner;

    fn source(&self, task: TaskIndex, settings: &EvaluationSettings) -> Vec<ChainConfiguration> {
        configuration(&self.sources[task as usize], settings)
    }

    fn target_training(&self, settings: &EvaluationSettings) -> Vec<ChainConfiguration> {
        configuration(&self.target, settings)
    }
}

impl Tasks for ChainTaskSet {
    fn restricted_to(&self, indices: &[usize]) -> Arc<dyn Tasks> {
        Arc::new(ChainTaskSet {
            sources: pick(&self.sources, indices),
            target: self.target.clone(),
        })
    }

    fn fresh_policy(&self) -> Policy {
        Policy::Opaque(table_bytes(&ChainTable::new()))
    }

    /// An opaque chain table with at most one row per position of the longest chain.
    fn check_policy(&self, policy: &Policy) -> Result<(), ChildPolicyError> {
        let payload = opaque_payload("chain", policy)?;
        let Some(rows) = payload_rows(payload) else {
            return Err(ChildPolicyError::Shape {
                domain: "chain",
                detail: format!(
                    "an opaque payload of {} bytes is not a whole number of rows",
                    payload.len()
                ),
            });
        };
        let longest = self
            .sources
            .iter()
            .chain([&self.target])
            .map(|task| task.length)
            .max()
            .unwrap_or(0);
        if rows > longest {
            return Err(ChildPolicyError::Shape {
                domain: "chain",
                detail: format!("{rows} rows, but the longest chain has {longest} positions"),
            });
        }
        Ok(())
    }

    fn check_environments(&self) -> Vec<usize> {
        self.sources
            .iter()
            .chain([&self.target])
            .map(|task| {
                let mut env = Chain::new(task.length, task.length * 4);
                crate::env::conformance::check(&mut env, 0, 3, task.length * 4);
                env.action_count()
            })
            .collect()
    }
}
