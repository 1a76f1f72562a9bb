//! Tabular Q-learning: the KeyCorridor learner (design.md §9.2).
//!
//! One step from observation `s`: choose `a` ε-greedily from `Q(s, ·)`, step to `s'` with reward `r`,
//! then `Q(s, a) += α·(r + γ·max Q(s', ·) − Q(s, a))` where the bootstrap term is dropped when the
//! step is **terminated** (the goal was reached) and kept when it is only **truncated** (a timeout
//! is not a terminal state of the MDP). The target and the update are computed in `f64` and rounded
//! once when stored as `f32`. An observation is stored when the agent first acts from it; a
//! bootstrap from an unseen observation reads 0 without storing it.
//!
//! Speed: the row of each observation is asked of the environment first ([`RowMemo`]: KeyCorridor
//! remembers it beside its cached observation), and only looked up by key (and remembered) when
//! the environment does not know it, which changes no row and no value.

pub use super::q_table::QTable;

use super::env::ACTION_COUNT;

use crate::agent::action_selection::epsilon_greedy;
use crate::agent::episode::EpisodeOutcome;
use crate::agent::row_memo::RowMemo;
use crate::env::Environment;
use crate::rng::Rng;
use rustc_hash::FxHashSet;

/// Hyperparameters of Q-learning; the defaults are the dissertation's KeyCorridor settings. Written
/// in files and the cache namespace as `agent.*` (`crate::settings::AgentSettings`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QLearningConfig {
    /// Learning rate α. Default 0.1.
    pub alpha: f64,
    /// Discount γ. Default 0.99.
    pub gamma: f64,
    /// Exploration rate ε of the fixed ε-greedy policy. Default 0.1.
    pub epsilon: f64,
}

impl Default for QLearningConfig {
    fn default() -> Self {
        Self {
            alpha: 0.1,
            gamma: 0.99,
            epsilon: 0.1,
        }
    }
}

/// The Q-learning learner (stateless apart from its configuration; the [`QTable`] is passed in).
#[derive(Debug, Clone)]
pub struct QLearning {
    config: QLearningConfig,
}

impl QLearning {
    /// A learner with these hyperparameters.
    pub fn new(config: QLearningConfig) -> Self {
        Self { config }
    }

    /// The learner's hyperparameters.
    pub fn config(&self) -> &QLearningConfig {
        &self.config
    }

    /// Runs one learning episode from `env.reset(reset_seed)` until the environment terminates or
    /// truncates, updating `table` online. If `visited` is given, every observation the agent acted
    /// from is added to it (for the PolicyChange heuristic).
    pub fn run_episode<E: Environment<Observation = u128> + RowMemo>(
        &mut self,
        env: &mut E,
        reset_seed: u64,
        table: &mut QTable,
        rng: &mut Rng,
        mut visited: Option<&mut FxHashSet<u128>>,
    ) -> EpisodeOutcome {
        assert_eq!(
            env.action_count(),
            ACTION_COUNT,
            "Q-learning expects 5 actions"
        );
        let QLearningConfig {
            alpha,
            gamma,
            epsilon,
        } = self.config;
        let mut outcome = EpisodeOutcome {
            total_return: 0.0,
            steps: 0,
            terminated: false,
        };
        let mut observation = env.reset(reset_seed);
        let mut index = row_of(env, table, observation);
        loop {
            let action = epsilon_greedy(table.row(index), epsilon, rng);
            if let Some(visited) = visited.as_deref_mut() {
                visited.insert(observation);
            }
            let step = env.step(action);
            outcome.steps += 1;
            outcome.total_return += step.reward;

            let mut next_index = None;
            let bootstrap = if step.terminated {
                0.0
            } else if step.truncated {
                max_value(&table.action_values(step.observation))
            } else {
                let stored = row_of(env, table, step.observation);
                next_index = Some(stored);
                max_value(table.row(stored))
            };
            let value = &mut table.row_mut(index)[action];
            let target = step.reward + gamma * f64::from(bootstrap);
            *value = (f64::from(*value) + alpha * (target - f64::from(*value))) as f32;

            match next_index {
                Some(stored) => {
                    index = stored;
                    observation = step.observation;
                }
                None => {
                    outcome.terminated = step.terminated;
                    return outcome;
                }
            }
        }
    }
}

/// The row of `observation`, the environment's current one: remembered by the environment, or
/// looked up (inserted if new) and remembered.
#[inline]
fn row_of<E: RowMemo>(env: &mut E, table: &mut QTable, observation: u128) -> u32 {
    let tag = table.tag();
    if let Some(row) = env.remembered_row(tag) {
        return row;
    }
    let row = table.index_or_insert(observation);
    env.remember_row(tag, row);
    row
}

/// The largest of the 5 values.
#[inline]
fn max_value(values: &[f32; ACTION_COUNT]) -> f32 {
    values.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::test_environments::{
        assert_learned_the_corridor, assert_training_follows_the_seed, train, CodedCorridor,
        Corridor, Scripted,
    };

    fn greedy_config() -> QLearningConfig {
        QLearningConfig {
            epsilon: 0.0,
            ..QLearningConfig::default()
        }
    }

    /// One step 0 → 1 with reward 2, from Q(0) = [0, 0, 0, 5, 0] (greedy action 3) and
    /// Q(1) = [1, 10, 0, 0, 0] (max 10).
    fn one_step_table(terminal: bool) -> QTable {
        let mut env = Scripted::new(vec![0u128, 1u128], vec![2.0], terminal);
        let mut table = QTable::new();
        table.action_values_mut(0)[3] = 5.0;
        table.action_values_mut(1)[..2].copy_from_slice(&[1.0, 10.0]);
        let outcome = QLearning::new(greedy_config()).run_episode(
            &mut env,
            0,
            &mut table,
            &mut Rng::new(1),
            None,
        );
        assert_eq!(outcome.terminated, terminal);
        assert_eq!(outcome.steps, 1);
        assert_eq!(outcome.total_return, 2.0);
        table
    }

    #[test]
    fn a_truncated_step_bootstraps() {
        // 5 + 0.1 · (2 + 0.99 · 10 − 5) = 5.69
        let table = one_step_table(false);
        assert_eq!(table.action_values(0), [0.0, 0.0, 0.0, 5.69, 0.0]);
        assert_eq!(table.action_values(1), [1.0, 10.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn a_terminated_step_does_not_bootstrap() {
        // 5 + 0.1 · (2 − 5) = 4.7
        let table = one_step_table(true);
        assert_eq!(table.action_values(0), [0.0, 0.0, 0.0, 4.7, 0.0]);
    }

    #[test]
    fn a_bootstrap_from_an_unseen_observation_reads_zero_without_storing_it() {
        let mut env = Scripted::new(vec![7u128, 8u128], vec![-1.0], false);
        let mut table = QTable::new();
        QLearning::new(greedy_config()).run_episode(
            &mut env,
            0,
            &mut table,
            &mut Rng::new(1),
            None,
        );
        assert_eq!(table.state_count(), 1);
        let values = table.action_values(7);
        assert_eq!(
            values.iter().filter(|&&value| value == -0.1).count(),
            1,
            "{values:?}"
        );
        assert_eq!(
            values.iter().filter(|&&value| value == 0.0).count(),
            4,
            "{values:?}"
        );
    }

    fn train_corridor(seed: u64, episodes: usize) -> (QTable, Vec<EpisodeOutcome>) {
        let mut learner = QLearning::new(QLearningConfig::default());
        train(
            &mut CodedCorridor(Corridor::new(10, 100)),
            seed,
            episodes,
            |env, reset_seed, table, rng| learner.run_episode(env, reset_seed, table, rng, None),
        )
    }

    #[test]
    fn learns_the_shortest_path_of_a_corridor() {
        let (table, outcomes) = train_corridor(5, 400);
        for cell in 0..9 {
            let observation = CodedCorridor::code(cell);
            assert_eq!(
                table.greedy_action(observation),
                Corridor::RIGHT,
                "cell {cell}: {:?}",
                table.action_values(observation)
            );
        }
        assert_learned_the_corridor(&outcomes);
    }

    #[test]
    fn same_seed_gives_identical_tables() {
        assert_training_follows_the_seed(|seed| train_corridor(seed, 50), 2);
    }

    /// KeyCorridor without its row memo: every observation is looked up by key.
    struct WithoutMemo(crate::domain::keycorridor::env::KeyCorridor);

    impl RowMemo for WithoutMemo {}

    impl Environment for WithoutMemo {
        type Observation = u128;
        type State = crate::domain::keycorridor::env::KeyCorridorState;
        fn reset(&mut self, seed: u64) -> u128 {
            self.0.reset(seed)
        }
        fn step(&mut self, action: usize) -> crate::env::Step<u128> {
            self.0.step(action)
        }
        fn action_count(&self) -> usize {
            self.0.action_count()
        }
        fn state(&self) -> Self::State {
            self.0.state()
        }
        fn set_state(&mut self, state: &Self::State) {
            self.0.set_state(state)
        }
        fn observe(&self) -> u128 {
            self.0.observe()
        }
        fn is_terminal(&self) -> bool {
            self.0.is_terminal()
        }
    }

    /// Two S3R1 layouts (seeds 1 and 2) trained in turn, 40 episodes each way, one table for both,
    /// then a clone trained on the first layout again; returns the tables and every outcome.
    fn train_two_layouts<E: Environment<Observation = u128> + RowMemo>(
        mut make: impl FnMut() -> E,
    ) -> (QTable, QTable, Vec<EpisodeOutcome>) {
        let mut learner = QLearning::new(QLearningConfig::default());
        let mut rng = Rng::new(17);
        let (mut first, mut second) = (make(), make());
        let mut table = QTable::new();
        let mut outcomes = Vec::new();
        for _ in 0..40 {
            outcomes.push(learner.run_episode(&mut first, 1, &mut table, &mut rng, None));
            outcomes.push(learner.run_episode(&mut second, 2, &mut table, &mut rng, None));
        }
        let mut clone = table.clone();
        for _ in 0..20 {
            outcomes.push(learner.run_episode(&mut first, 1, &mut clone, &mut rng, None));
            outcomes.push(learner.run_episode(&mut first, 1, &mut table, &mut rng, None));
        }
        (table, clone, outcomes)
    }

    #[test]
    fn the_row_memo_changes_no_value_no_row_and_no_outcome() {
        use crate::domain::keycorridor::env::{KeyCorridor, KeyCorridorConfig};
        let config = KeyCorridorConfig {
            room_size: 3,
            num_rows: 1,
            max_steps: 200,
        };
        let with_memo = train_two_layouts(|| KeyCorridor::new(config));
        let without_memo = train_two_layouts(|| WithoutMemo(KeyCorridor::new(config)));
        assert_eq!(with_memo.2, without_memo.2);
        for (memo, plain) in [
            (&with_memo.0, &without_memo.0),
            (&with_memo.1, &without_memo.1),
        ] {
            assert!(memo.state_count() > 10, "{}", memo.state_count());
            assert_eq!(memo.to_payload(), plain.to_payload());
            // The same observations at the same dense indices.
            for observation in plain.observations() {
                let index = |table: &QTable| {
                    let mut copy = table.clone();
                    copy.index_or_insert(observation)
                };
                assert_eq!(index(memo), index(plain));
            }
        }
        assert_ne!(with_memo.0, with_memo.1, "the clone learned on its own");
    }

    #[test]
    fn visited_holds_the_observations_acted_from() {
        let mut env = Scripted::new(vec![3u128, 4, 3, 9], vec![-1.0, -1.0, -1.0], true);
        let mut visited = FxHashSet::default();
        QLearning::new(QLearningConfig::default()).run_episode(
            &mut env,
            0,
            &mut QTable::new(),
            &mut Rng::new(1),
            Some(&mut visited),
        );
        assert_eq!(visited, [3u128, 4].into_iter().collect());
    }
}
