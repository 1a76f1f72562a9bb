//! KeyCorridor (design.md §9.2): the dissertation's variant of MiniGrid's `KeyCorridor`, its
//! task-set files, and its learner, the built-in tabular Q-learning
//! ([`crate::agent::q_learning`]) over the egocentric view.
//!
//! - [`env`](mod@env): the environment, exact to MiniGrid's rules.
//! - [`task_file`]: the task-set format (`tasks/keycorridor.txt`) and its parser.
//! - [`learner`]: the learner as design.md §3's protocol sees it; its policy is [`QTable`], the
//!   built-in Q-table over packed views with KeyCorridor's 5 actions.
//!
//! A source task is a room size and row count with fixed layout seeds, one configuration per
//! seed; the target class has its own training and test seeds.

pub mod env;
pub mod learner;
pub mod task_file;

use std::sync::Arc;

/// KeyCorridor's policy: the built-in Q-table from the packed 5×5×3 view (`u128`) to the values
/// of KeyCorridor's 5 actions. It is the policy codec's Q-table kind.
pub type QTable = crate::agent::q_table::QTable<u128, { env::ACTION_COUNT }>;

use self::env::observation::is_packed_view;
use self::env::{KeyCorridor, KeyCorridorConfig};
use self::learner::{layouts, KeyCorridorLayout, KeyCorridorLearner};
use self::task_file::{opens_as_keycorridor_file, parse_keycorridor_file, KeyCorridorTaskSet};
use super::learning::LearningTasks;
use super::policy_check::ChildPolicyError;
use super::{pick, Domain, DomainFacts, ParsedTasks, TaskFile, Tasks};
use crate::agent::codec::{Policy, PolicyKind};
use crate::agent::q_learning::QLearningConfig;
use crate::convergence::ConvergenceRule;
use crate::curriculum::TaskIndex;
use crate::env::Environment;
use crate::evaluation::Learner;
use crate::settings::{AgentSettings, ConvergenceSettings, EvaluationSettings};
use crate::task_set_error::TaskSetError;
use crate::tasks::checked_task::CheckedTask;
use crate::tasks::error::TaskFileErrors;
use crate::tasks::file_budget::FileBudget;

/// The episode step cap of the dissertation's KeyCorridor (MiniGrid's `max_steps`).
pub const DEFAULT_MAX_STEPS: usize = 400;

/// A KeyCorridor state owns nothing on the heap (what the solver's memory bound counts).
impl crate::tasks::solver::HeapSize for env::KeyCorridorState {
    fn heap_bytes(&self) -> usize {
        0
    }
}

/// The KeyCorridor domain.
#[derive(Debug, Clone, Copy)]
pub struct KeyCorridorDomain;

impl Domain for KeyCorridorDomain {
    fn facts(&self) -> DomainFacts {
        DomainFacts {
            name: "keycorridor",
            action_count: env::ACTION_COUNT,
            default_budget: 80_000_000,
            default_settings: EvaluationSettings {
                target_episodes: 5_000,
                test_episodes: 15_000,
                episode_step_cap: DEFAULT_MAX_STEPS,
                convergence: ConvergenceSettings::from(ConvergenceRule::key_corridor()),
                agent: AgentSettings::QLearning(QLearningConfig::default()),
                score_seeds: 1,
            },
            shipped_tasks: task_file::SHIPPED_KEYCORRIDOR_TASKS,
            task_file_opening:
                "a `source`, `target`, `target_training_seeds` or `target_test_seeds` statement",
            recognises: opens_as_keycorridor_file,
        }
    }

    fn parse_tasks(&self, file: TaskFile<'_>) -> Result<ParsedTasks, TaskSetError> {
        let set = parse_keycorridor_file(file.text, file.path)?;
        let source_names = set.sources.iter().map(|source| source.name.clone());
        Ok(ParsedTasks::new(
            source_names.collect(),
            set.target_name.clone(),
            set,
        ))
    }

    fn check_tasks(
        &self,
        file: TaskFile<'_>,
        budget: &FileBudget,
    ) -> Result<Vec<CheckedTask>, TaskFileErrors> {
        let set = parse_keycorridor_file(file.text, file.path)?;
        let mut tasks = Vec::new();
        let mut layout = |name: &str, role: &str, room_size: usize, num_rows: usize, seed: u64| {
            let config = KeyCorridorConfig {
                room_size,
                num_rows,
                max_steps: DEFAULT_MAX_STEPS,
            };
            let mut env = KeyCorridor::new(config);
            env.reset(seed);
            let (width, height) = ((room_size - 1) * 3 + 1, (room_size - 1) * num_rows + 1);
            tasks.push(CheckedTask {
                name: format!("{name} seed {seed}"),
                role: role.to_string(),
                size: format!("{width}x{height}"),
                solution: Some(budget.solve(&mut env, seed)),
            });
        };
        for (index, source) in set.sources.iter().enumerate() {
            for &seed in &source.layout_seeds {
                layout(
                    &source.name,
                    &format!("source {index}"),
                    source.room_size,
                    source.num_rows,
                    seed,
                );
            }
        }
        for (role, seeds) in [
            ("target training", &set.target_training_seeds),
            ("target test", &set.target_test_seeds),
        ] {
            for &seed in seeds {
                layout(
                    &set.target_name,
                    role,
                    set.target_room_size,
                    set.target_num_rows,
                    seed,
                );
            }
        }
        Ok(tasks)
    }
}

/// A source is one layout per seed of its room size and row count; the target class has its own
/// training and test seeds.
impl LearningTasks for KeyCorridorTaskSet {
    type Learner = KeyCorridorLearner;

    fn source(&self, task: TaskIndex, settings: &EvaluationSettings) -> Vec<KeyCorridorLayout> {
        let source = &self.sources[task as usize];
        layouts(
            source.room_size,
            source.num_rows,
            &source.layout_seeds,
            settings.episode_step_cap,
        )
    }

    fn target_training(&self, settings: &EvaluationSettings) -> Vec<KeyCorridorLayout> {
        self.target_layouts(&self.target_training_seeds, settings)
    }

    fn target_test(&self, settings: &EvaluationSettings) -> Vec<KeyCorridorLayout> {
        self.target_layouts(&self.target_test_seeds, settings)
    }
}

impl KeyCorridorTaskSet {
    /// The target class's layouts of `seeds`.
    fn target_layouts(
        &self,
        seeds: &[u64],
        settings: &EvaluationSettings,
    ) -> Vec<KeyCorridorLayout> {
        layouts(
            self.target_room_size,
            self.target_num_rows,
            seeds,
            settings.episode_step_cap,
        )
    }
}

impl Tasks for KeyCorridorTaskSet {
    fn restricted_to(&self, indices: &[usize]) -> Arc<dyn Tasks> {
        let mut set = self.clone();
        set.sources = pick(&self.sources, indices);
        Arc::new(set)
    }

    fn configuration_count(&self, task: TaskIndex) -> u64 {
        self.sources[task as usize].layout_seeds.len() as u64
    }

    fn fresh_policy(&self) -> Policy {
        KeyCorridorLearner::into_policy(QTable::new())
    }

    /// Fresh layouts of the target class: seed k of `mix_seed(seed, k)` for k = 0, 1, …, skipping
    /// every layout seed of the file, until there are as many as target training layouts.
    fn with_fresh_target_training(&self, seed: u64) -> Option<Arc<dyn Tasks>> {
        let taken: std::collections::HashSet<u64> = self
            .sources
            .iter()
            .flat_map(|source| source.layout_seeds.iter().copied())
            .chain(self.target_training_seeds.iter().copied())
            .chain(self.target_test_seeds.iter().copied())
            .collect();
        let fresh: Vec<u64> = (0u64..)
            .map(|k| crate::rng::mix_seed(seed, k))
            .filter(|layout| !taken.contains(layout))
            .take(self.target_training_seeds.len())
            .collect();
        let mut set = self.clone();
        set.target_training_seeds = fresh;
        Some(Arc::new(set))
    }

    /// A Q-table whose every observation is a packed 5×5 view.
    fn check_policy(&self, policy: &Policy) -> Result<(), ChildPolicyError> {
        let payload = policy.payload_for("keycorridor", PolicyKind::Q_TABLE)?;
        let table = QTable::from_payload(payload)?;
        let unpacked = table
            .observations()
            .find(|&observation| !is_packed_view(observation));
        match unpacked {
            None => Ok(()),
            Some(observation) => Err(ChildPolicyError::Shape {
                domain: "keycorridor",
                detail: format!("observation {observation:#x} is not a packed 5x5 view"),
            }),
        }
    }

    fn check_environments(&self) -> Vec<usize> {
        let mut classes: Vec<(usize, usize, u64)> = self
            .sources
            .iter()
            .map(|source| (source.room_size, source.num_rows, source.layout_seeds[0]))
            .collect();
        classes.push((
            self.target_room_size,
            self.target_num_rows,
            self.target_training_seeds[0],
        ));
        classes
            .into_iter()
            .map(|(room_size, num_rows, seed)| {
                let mut env = KeyCorridor::new(KeyCorridorConfig {
                    room_size,
                    num_rows,
                    max_steps: DEFAULT_MAX_STEPS,
                });
                crate::env::conformance::check(&mut env, seed, 2, DEFAULT_MAX_STEPS);
                env.action_count()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::task_file::STATEMENT_KEYWORDS;
    use super::*;

    #[test]
    fn the_task_file_opening_names_every_statement_keyword() {
        let opening = KeyCorridorDomain.task_file_opening();
        for keyword in STATEMENT_KEYWORDS {
            assert!(
                opening.contains(&format!("`{keyword}`")),
                "{keyword}: {opening}"
            );
        }
    }

    #[test]
    fn fresh_target_layouts_are_as_many_as_the_training_ones_and_none_of_the_files() {
        let task_set = crate::task_set::TaskSet::shipped(crate::registry::DomainKind::KeyCorridor);
        let file = task_set.tasks_as::<KeyCorridorTaskSet>().unwrap();
        let fresh = |seed| {
            let tasks = task_set.tasks.with_fresh_target_training(seed).unwrap();
            tasks
                .as_ref()
                .as_any()
                .downcast_ref::<KeyCorridorTaskSet>()
                .unwrap()
                .clone()
        };
        let one = fresh(7);
        assert_eq!(
            one.target_training_seeds.len(),
            file.target_training_seeds.len()
        );
        assert_eq!(one.target_test_seeds, file.target_test_seeds);
        assert_eq!(one.sources.len(), file.sources.len());
        for seed in &one.target_training_seeds {
            assert!(!file.target_training_seeds.contains(seed));
            assert!(!file.target_test_seeds.contains(seed));
            assert!(file
                .sources
                .iter()
                .all(|source| !source.layout_seeds.contains(seed)));
        }
        assert_eq!(fresh(7).target_training_seeds, one.target_training_seeds);
        assert_ne!(fresh(8).target_training_seeds, one.target_training_seeds);
        // Block Dude's target is one map: nothing fresh to draw.
        let block_dude = crate::task_set::TaskSet::shipped(crate::registry::DomainKind::BlockDude);
        assert!(block_dude.tasks.with_fresh_target_training(7).is_none());
    }
}
