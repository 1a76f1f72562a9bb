//! The chain's learner: the built-in tabular Q-learning ([`QLearning`]) over positions with the
//! chain's two actions, as design.md §3's protocol sees it. The policy is a [`ChainTable`], the
//! built-in Q-table keyed by position, carried in the policy codec's opaque envelope (its own
//! payload: two little-endian `f32` per position), so the domain needs no change to the codec.

use rustc_hash::FxHashSet;

use super::env::{Chain, ACTION_COUNT};
use crate::agent::action_selection::Greedy;
use crate::agent::codec::{Policy, PolicyKind, WrongKind};
use crate::agent::q_learning::{QLearning, QRule, QTable};
use crate::agent::row_memo::RowMemo;
use crate::agent::table_payload::{extend_with_values, read_values};
use crate::agent::EpisodeOutcome;
use crate::evaluation::{changed_fraction, Configuration, EvaluationError, Learner};
use crate::rng::Rng;
use crate::settings::EvaluationSettings;

/// The chain's policy: action values by position, the built-in Q-table with the chain's actions.
pub type ChainTable = QTable<u64, ACTION_COUNT>;

/// Bytes of one position's row in the payload.
const ROW_LENGTH: usize = 4 * ACTION_COUNT;

/// Rows of the table's payload: one past the farthest position stored.
fn row_count(table: &ChainTable) -> usize {
    table
        .observations()
        .max()
        .map_or(0, |farthest| farthest as usize + 1)
}

/// The opaque policy payload: two little-endian `f32` per position, from 0 to the farthest
/// stored (a position between them that is not stored is written as zeros).
pub fn table_bytes(table: &ChainTable) -> Vec<u8> {
    let rows = row_count(table);
    let mut bytes = Vec::with_capacity(rows * ROW_LENGTH);
    for position in 0..rows as u64 {
        extend_with_values(&mut bytes, &table.action_values(position));
    }
    bytes
}

/// The rows of a payload, `None` if its length is not a whole number of rows.
pub fn payload_rows(bytes: &[u8]) -> Option<usize> {
    bytes
        .len()
        .is_multiple_of(ROW_LENGTH)
        .then_some(bytes.len() / ROW_LENGTH)
}

/// Reads [`table_bytes`] (every row stored); `None` if the length is not a whole number of rows.
pub fn table_from_bytes(bytes: &[u8]) -> Option<ChainTable> {
    payload_rows(bytes)?;
    let mut table = ChainTable::new();
    for (position, row) in bytes.chunks_exact(ROW_LENGTH).enumerate() {
        table.set_action_values(position as u64, read_values(row));
    }
    Some(table)
}

/// The chain's details of a Q-learning step: ties go to the lower action, with no draw, and the
/// update's increment is rounded to `f32` before it is added. This is the chain's own Q-learning
/// as it was first written, kept when the chain moved onto the built-in learner so that none of
/// its results changed; a new domain takes the built-in
/// [`DefaultRule`](crate::agent::q_learning::DefaultRule).
#[derive(Debug, Clone, Copy)]
pub struct ChainRule;

impl QRule for ChainRule {
    fn choose<const A: usize>(greedy: Greedy, epsilon: f64, rng: &mut Rng) -> usize {
        if rng.next_f64() < epsilon {
            rng.below(A)
        } else {
            greedy.action()
        }
    }

    fn update(value: &mut f32, alpha: f64, target: f64) {
        *value += (alpha * (target - f64::from(*value))) as f32;
    }
}

/// The chain remembers no table rows: the learner looks every position up.
impl RowMemo for Chain {}

/// One chain as a learner configuration.
pub struct ChainConfiguration {
    /// Positions on the line.
    pub length: usize,
    /// The episode step cap.
    pub step_cap: usize,
}

impl Configuration for ChainConfiguration {
    type Env = Chain;
    fn environment(&self) -> (Chain, u64) {
        (Chain::new(self.length, self.step_cap), 0)
    }
}

/// The Q-learner of the settings, with the chain's rule.
pub struct ChainLearner {
    q_learning: QLearning<ChainRule>,
}

impl Learner for ChainLearner {
    type Table = ChainTable;
    type Config = ChainConfiguration;
    type Visited = FxHashSet<u64>;

    fn episode(
        &mut self,
        env: &mut Chain,
        reset_seed: u64,
        table: &mut ChainTable,
        rng: &mut Rng,
        visited: Option<&mut Self::Visited>,
    ) -> EpisodeOutcome {
        self.q_learning
            .run_episode(env, reset_seed, table, rng, visited)
    }

    fn policy_change(parent: &ChainTable, child: &ChainTable, visited: &Self::Visited) -> f64 {
        changed_fraction(visited.iter().copied(), |&position| {
            parent.greedy_action(position) != child.greedy_action(position)
        })
    }

    fn into_policy(table: ChainTable) -> Policy {
        Policy::opaque(table_bytes(&table))
    }

    /// The chain table decoded from the opaque payload, or the error naming what came instead.
    fn table(policy: &Policy) -> Result<ChainTable, EvaluationError> {
        let payload = policy.payload_for("chain", PolicyKind::OPAQUE)?;
        table_from_bytes(payload).ok_or(EvaluationError::PolicyKind(WrongKind {
            domain: "chain",
            expected: "chain-table (opaque)",
            found: "opaque policy whose length is not a whole number of rows",
        }))
    }

    /// The learner of validated chain settings (a Q-learning agent).
    fn new(settings: &EvaluationSettings) -> Self {
        Self {
            q_learning: QLearning::with_rule(settings.agent.q_learning().expect("validated")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;

    #[test]
    fn the_table_round_trips_through_its_bytes() {
        // Positions 0 and 3 stored: four rows, 1 and 2 written as zeros.
        let mut table = ChainTable::new();
        table.set_action_value(3, 1, 2.5);
        table.set_action_value(0, 0, -1.0);
        let bytes = table_bytes(&table);
        assert_eq!(bytes.len(), 4 * ROW_LENGTH);
        assert_eq!(
            bytes[..ROW_LENGTH],
            [(-1.0f32).to_le_bytes(), [0; 4]].concat()
        );
        let read = table_from_bytes(&bytes).expect("whole rows");
        assert_eq!((payload_rows(&bytes), row_count(&read)), (Some(4), 4));
        assert_eq!(read.action_values(3), [0.0, 2.5]);
        assert_eq!(read.action_values(2), [0.0, 0.0]);
        assert_eq!(table_bytes(&read), bytes);
        assert_eq!(
            (payload_rows(&[0; 7]), table_from_bytes(&[0; 7])),
            (None, None)
        );
        assert_eq!(table_bytes(&ChainTable::new()), Vec::<u8>::new());
    }

    #[test]
    fn q_learning_learns_to_walk_right() {
        let settings = super::super::ChainDomain.default_settings();
        let mut learner = ChainLearner::new(&settings);
        let mut env = Chain::new(8, 50);
        let mut table = ChainTable::default();
        let mut rng = Rng::new(3);
        for _ in 0..200 {
            learner.episode(&mut env, 0, &mut table, &mut rng, None);
        }
        assert!((0..7).all(|position| table.greedy_action(position) == 1));
    }

    /// The chain's Q-learning as it was written before it used the built-in learner (its own
    /// loop over a dense table), step for step.
    fn episode_as_first_written(
        env: &mut Chain,
        rows: &mut Vec<[f32; 2]>,
        rng: &mut Rng,
        (alpha, gamma, epsilon): (f64, f64, f64),
    ) -> EpisodeOutcome {
        use crate::env::Environment;
        let values = |rows: &Vec<[f32; 2]>, position: u64| {
            rows.get(position as usize).copied().unwrap_or_default()
        };
        let mut position = env.reset(0);
        let (mut total_return, mut steps) = (0.0, 0u64);
        loop {
            let action = if rng.next_f64() < epsilon {
                rng.below(2)
            } else {
                let row = values(rows, position);
                usize::from(row[1] > row[0])
            };
            let step = env.step(action);
            steps += 1;
            total_return += step.reward;
            let next = values(rows, step.observation);
            let bootstrap = if step.terminated {
                0.0
            } else {
                gamma * f64::from(next[0].max(next[1]))
            };
            if position as usize >= rows.len() {
                rows.resize(position as usize + 1, [0.0; 2]);
            }
            let value = &mut rows[position as usize][action];
            *value += (alpha * (step.reward + bootstrap - f64::from(*value))) as f32;
            position = step.observation;
            if step.terminated || step.truncated {
                return EpisodeOutcome {
                    total_return,
                    steps,
                    terminated: step.terminated,
                };
            }
        }
    }

    #[test]
    fn the_built_in_learner_with_the_chain_rule_learns_as_the_chain_first_did() {
        // Chains long and short, caps that truncate and caps that do not, several rates: every
        // episode's outcome, every draw and every bit of the table agree.
        let mut settings = super::super::ChainDomain.default_settings();
        for (length, cap, alpha, gamma, epsilon) in [
            (8, 50, 0.5, 0.95, 0.1),
            (20, 30, 0.1, 0.99, 0.3),
            (5, 4, 0.9, 1.0, 0.0),
        ] {
            settings.agent = crate::settings::AgentSettings::QLearning(
                crate::agent::q_learning::QLearningConfig {
                    alpha,
                    gamma,
                    epsilon,
                },
            );
            let mut learner = ChainLearner::new(&settings);
            let (mut env, mut first_env) = (Chain::new(length, cap), Chain::new(length, cap));
            let (mut table, mut rows) = (ChainTable::new(), Vec::new());
            let (mut rng, mut first_rng) = (Rng::new(5), Rng::new(5));
            for _ in 0..300 {
                let outcome = learner.episode(&mut env, 0, &mut table, &mut rng, None);
                let first = episode_as_first_written(
                    &mut first_env,
                    &mut rows,
                    &mut first_rng,
                    (alpha, gamma, epsilon),
                );
                assert_eq!(outcome, first);
                assert_eq!(rng, first_rng);
            }
            let first_bytes: Vec<u8> = rows
                .iter()
                .flatten()
                .flat_map(|v| v.to_le_bytes())
                .collect();
            assert_eq!(
                table_bytes(&table),
                first_bytes,
                "length {length}, cap {cap}"
            );
        }
    }
}
