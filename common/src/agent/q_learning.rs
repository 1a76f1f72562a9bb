//! Tabular Q-learning, the built-in learner of the domains whose observations are integer keys:
//! KeyCorridor's (design.md §9.2) and the chain's. It is generic over the observation key `K` and
//! the action count `A` of the [`QTable`] it updates, so a domain reuses it by naming its own
//! table type (`QTable<u128, 5>` for KeyCorridor, `QTable<u64, 2>` for the chain).
//!
//! One step from observation `s`: choose `a` ε-greedily from `Q(s, ·)`, step to `s'` with reward `r`,
//! then `Q(s, a) += α·(r + γ·max Q(s', ·) − Q(s, a))` where the bootstrap term is dropped when the
//! step is **terminated** (the goal was reached) and kept when it is only **truncated** (a timeout
//! is not a terminal state of the MDP). An observation is stored when the agent first acts from
//! it; a bootstrap from an unseen observation reads 0 without storing it.
//!
//! Two details the definition leaves open are the learner's [`QRule`], fixed at compile time (so
//! it costs nothing per step): how the greedy action is chosen among equal values, and how the
//! update is rounded to `f32`. The [`DefaultRule`] breaks ties uniformly at random
//! ([`epsilon_greedy`]) and computes the target and the update in `f64`, rounded once when stored.
//!
//! Speed: the row of each observation is asked of the environment first ([`RowMemo`]: KeyCorridor
//! remembers it beside its cached observation), and only looked up by key (and remembered) when
//! the environment does not know it, which changes no row and no value. The table keeps each
//! row's maximum and the mask of its maximal actions ([`Greedy`]) up to date with every change, so
//! a step reads the next row's summary for both the bootstrap and the next choice instead of
//! comparing the row's values twice.

use std::marker::PhantomData;

pub use super::q_table::QTable;

#[cfg(doc)]
use super::action_selection::epsilon_greedy;
use super::action_selection::{epsilon_greedy_given, Greedy};
use super::episode::EpisodeOutcome;
use super::keyed_rows::RowKey;
use super::row_memo::RowMemo;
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

/// What one step of Q-learning leaves open: the action chosen from a row of values, and how the
/// chosen action's value moves towards its target. A rule is a type, so each domain's learner is
/// compiled for its own.
pub trait QRule {
    /// The action taken from a row of `A` values whose summary is `greedy` ([`Greedy::of`] of
    /// it): with probability `epsilon` any action, uniformly; else a greedy one. Every draw comes
    /// from `rng`, in an order that is part of the results.
    fn choose<const A: usize>(greedy: Greedy, epsilon: f64, rng: &mut Rng) -> usize;
    /// `value` moved by the step `alpha` towards `target` (the reward plus the discounted
    /// bootstrap, in `f64`).
    fn update(value: &mut f32, alpha: f64, target: f64);
}

/// The rule of the built-in Q-learning (KeyCorridor's, and any new domain's): ε-greedy with ties
/// broken uniformly at random ([`epsilon_greedy`]); the update computed in `f64` and rounded once
/// when stored.
#[derive(Debug, Clone, Copy, Default)]
pub struct DefaultRule;

impl QRule for DefaultRule {
    #[inline]
    fn choose<const A: usize>(greedy: Greedy, epsilon: f64, rng: &mut Rng) -> usize {
        epsilon_greedy_given::<A>(greedy, epsilon, rng)
    }

    #[inline]
    fn update(value: &mut f32, alpha: f64, target: f64) {
        *value = (f64::from(*value) + alpha * (target - f64::from(*value))) as f32;
    }
}

/// The Q-learning learner (stateless apart from its configuration; the [`QTable`] is passed in, of
/// any key and action count).
#[derive(Debug, Clone)]
pub struct QLearning<R = DefaultRule> {
    config: QLearningConfig,
    rule: PhantomData<R>,
}

impl QLearning {
    /// A learner with these hyperparameters and the [`DefaultRule`].
    pub fn new(config: QLearningConfig) -> Self {
        Self::with_rule(config)
    }
}

impl<R: QRule> QLearning<R> {
    /// A learner with these hyperparameters and the rule `R`.
    pub fn with_rule(config: QLearningConfig) -> Self {
        Self {
            config,
            rule: PhantomData,
        }
    }

    /// The learner's hyperparameters.
    pub fn config(&self) -> &QLearningConfig {
        &self.config
    }

    /// Runs one learning episode from `env.reset(reset_seed)` until the environment terminates or
    /// truncates, updating `table` online. If `visited` is given, every observation the agent acted
    /// from is added to it (for the PolicyChange heuristic). The environment must have `A` actions.
    pub fn run_episode<K: RowKey, const A: usize, E: Environment<Observation = K> + RowMemo>(
        &mut self,
        env: &mut E,
        reset_seed: u64,
        table: &mut QTable<K, A>,
        rng: &mut Rng,
        mut visited: Option<&mut FxHashSet<K>>,
    ) -> EpisodeOutcome {
        assert_eq!(
            env.action_count(),
            A,
            "the Q-table has one value per action of the environment"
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
            let action = R::choose::<A>(table.greedy(index), epsilon, rng);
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
                table.greedy(stored).value
            };
            let target = step.reward + gamma * f64::from(bootstrap);
            let mut value = table.row(index)[action];
            R::update(&mut value, alpha, target);
            table.set(index, action, value);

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
fn row_of<K: RowKey, const A: usize, E: RowMemo>(
    env: &mut E,
    table: &mut QTable<K, A>,
    observation: K,
) -> u32 {
    let tag = table.tag();
    if let Some(row) = env.remembered_row(tag) {
        return row;
    }
    let row = table.index_or_insert(observation);
    env.remember_row(tag, row);
    row
}

/// The largest of the values.
#[inline]
fn max_value<const A: usize>(values: &[f32; A]) -> f32 {
    values.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::test_environments::{
        assert_learned_the_corridor, assert_training_follows_the_seed, train, CodedCorridor,
        Corridor, Scripted,
    };

    /// KeyCorridor's table: `u128` observations, 5 actions.
    type QTable = super::QTable<u128, 5>;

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
        table.set_action_value(0, 3, 5.0);
        table.set_action_values(1, [1.0, 10.0, 0.0, 0.0, 0.0]);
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
