//! The chain's learner: tabular Q-learning over positions with the chain's two actions, as
//! design.md §3's protocol sees it. The policy is a [`ChainTable`], carried in the policy codec's
//! opaque envelope (its own payload: two little-endian `f32` per position), so the domain needs
//! no change to the codec.

use std::borrow::Cow;

use rustc_hash::FxHashSet;

use super::env::{Chain, ACTION_COUNT};
use crate::agent::codec::Policy;
use crate::agent::q_learning::QLearningConfig;
use crate::agent::EpisodeOutcome;
use crate::env::Environment;
use crate::evaluation::{changed_fraction, wrong_policy, Configuration, EvaluationError, Learner};
use crate::rng::Rng;
use crate::settings::EvaluationSettings;

/// Action values, one row per position (rows are added, as zeros, when a longer chain reaches them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChainTable {
    rows: Vec<[f32; ACTION_COUNT]>,
}

impl ChainTable {
    /// The row of `position`, zeros if never updated.
    fn values(&self, position: usize) -> [f32; ACTION_COUNT] {
        self.rows.get(position).copied().unwrap_or_default()
    }

    /// The row of `position`, grown into the table.
    fn values_mut(&mut self, position: usize) -> &mut [f32; ACTION_COUNT] {
        if position >= self.rows.len() {
            self.rows.resize(position + 1, [0.0; ACTION_COUNT]);
        }
        &mut self.rows[position]
    }

    /// Rows stored: one past the farthest position ever updated.
    pub fn row_count(&self) -> usize {
        self.rows.len()
    }

    /// The greedy action at `position` (ties to the lower index).
    pub fn greedy_action(&self, position: usize) -> usize {
        let values = self.values(position);
        usize::from(values[1] > values[0])
    }

    /// The opaque policy payload: two little-endian `f32` per position.
    pub fn to_bytes(&self) -> Vec<u8> {
        self.rows
            .iter()
            .flat_map(|row| row.iter().flat_map(|value| value.to_le_bytes()))
            .collect()
    }

    /// Reads [`ChainTable::to_bytes`]; `None` if the length is not a whole number of rows.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if !bytes.len().is_multiple_of(4 * ACTION_COUNT) {
            return None;
        }
        let value = |chunk: &[u8]| f32::from_le_bytes(chunk.try_into().expect("4 bytes"));
        let rows = bytes
            .chunks_exact(4 * ACTION_COUNT)
            .map(|row| [value(&row[..4]), value(&row[4..])])
            .collect();
        Some(Self { rows })
    }
}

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

/// Tabular Q-learning with ε-greedy exploration (ties broken by the lower action).
pub struct ChainLearner {
    config: QLearningConfig,
}

impl Learner for ChainLearner {
    type Table = ChainTable;
    type Config = ChainConfiguration;
    type Visited = FxHashSet<usize>;

    fn episode(
        &mut self,
        env: &mut Chain,
        reset_seed: u64,
        table: &mut ChainTable,
        rng: &mut Rng,
        mut visited: Option<&mut Self::Visited>,
    ) -> EpisodeOutcome {
        let QLearningConfig {
            alpha,
            gamma,
            epsilon,
        } = self.config;
        let mut position = env.reset(reset_seed);
        let (mut total_return, mut steps) = (0.0, 0u64);
        loop {
            if let Some(visited) = visited.as_deref_mut() {
                visited.insert(position);
            }
            let action = if rng.next_f64() < epsilon {
                rng.below(ACTION_COUNT)
            } else {
                table.greedy_action(position)
            };
            let step = env.step(action);
            steps += 1;
            total_return += step.reward;
            let next = table.values(step.observation);
            let bootstrap = if step.terminated {
                0.0
            } else {
                gamma * f64::from(next[0].max(next[1]))
            };
            let value = &mut table.values_mut(position)[action];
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

    fn policy_change(parent: &ChainTable, child: &ChainTable, visited: &Self::Visited) -> f64 {
        changed_fraction(visited.iter().copied(), |&position| {
            parent.greedy_action(position) != child.greedy_action(position)
        })
    }

    fn into_policy(table: ChainTable) -> Policy {
        Policy::Opaque(table.to_bytes())
    }

    /// The chain table decoded from the opaque payload, or the error naming what came instead.
    fn table(policy: &Policy) -> Result<Cow<'_, ChainTable>, EvaluationError> {
        const EXPECTED: &str = "chain-table (opaque)";
        match policy {
            Policy::Opaque(bytes) => {
                ChainTable::from_bytes(bytes)
                    .map(Cow::Owned)
                    .ok_or(EvaluationError::PolicyKind {
                        domain: "chain",
                        expected: EXPECTED,
                        found: "opaque policy whose length is not a whole number of rows",
                    })
            }
            other => Err(wrong_policy("chain", EXPECTED, other)),
        }
    }

    /// The learner of validated chain settings (a Q-learning agent).
    fn new(settings: &EvaluationSettings) -> Self {
        Self {
            config: settings.agent.q_learning().expect("validated"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;

    #[test]
    fn the_table_round_trips_through_its_bytes() {
        let mut table = ChainTable::default();
        table.values_mut(3)[1] = 2.5;
        table.values_mut(0)[0] = -1.0;
        assert_eq!(ChainTable::from_bytes(&table.to_bytes()), Some(table));
        assert_eq!(ChainTable::from_bytes(&[0; 7]), None);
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
}
