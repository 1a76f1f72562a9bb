//! Tabular Q-learning on KeyCorridor layouts as design.md §3's protocol sees it: a layout (size
//! and seed) is one configuration, the policy is a [`QTable`], and the policy change counts the
//! visited observations whose greedy action differs.

use rustc_hash::FxHashSet;

use super::env::{KeyCorridor, KeyCorridorConfig};
use super::QTable;
use crate::agent::codec::{Policy, PolicyKind};
use crate::agent::q_learning::QLearning;
use crate::agent::EpisodeOutcome;
use crate::evaluation::{changed_fraction, Configuration, EvaluationError, Learner};
use crate::rng::Rng;
use crate::settings::EvaluationSettings;

/// A KeyCorridor layout: size and seed.
pub struct KeyCorridorLayout {
    config: KeyCorridorConfig,
    seed: u64,
}

impl Configuration for KeyCorridorLayout {
    type Env = KeyCorridor;
    fn environment(&self) -> (KeyCorridor, u64) {
        (KeyCorridor::new(self.config), self.seed)
    }
}

/// The layouts of one size, one per seed.
pub fn layouts(
    room_size: usize,
    num_rows: usize,
    seeds: &[u64],
    max_steps: usize,
) -> Vec<KeyCorridorLayout> {
    seeds
        .iter()
        .map(|&seed| KeyCorridorLayout {
            config: KeyCorridorConfig {
                room_size,
                num_rows,
                max_steps,
            },
            seed,
        })
        .collect()
}

/// The Q-learner of the settings.
pub struct KeyCorridorLearner {
    q_learning: QLearning,
}

impl Learner for KeyCorridorLearner {
    type Table = QTable;
    type Config = KeyCorridorLayout;
    type Visited = FxHashSet<u128>;
    fn episode(
        &mut self,
        env: &mut KeyCorridor,
        reset_seed: u64,
        table: &mut QTable,
        rng: &mut Rng,
        visited: Option<&mut Self::Visited>,
    ) -> EpisodeOutcome {
        self.q_learning
            .run_episode(env, reset_seed, table, rng, visited)
    }
    fn policy_change(parent: &QTable, child: &QTable, visited: &Self::Visited) -> f64 {
        changed_fraction(visited.iter().copied(), |&observation| {
            parent.greedy_action(observation) != child.greedy_action(observation)
        })
    }
    fn into_policy(table: QTable) -> Policy {
        Policy::new(PolicyKind::Q_TABLE, table.to_payload())
    }
    fn table(policy: &Policy) -> Result<QTable, EvaluationError> {
        let payload = policy.payload_for("keycorridor", PolicyKind::Q_TABLE)?;
        Ok(QTable::from_payload(payload)?)
    }
    fn new(settings: &EvaluationSettings) -> Self {
        Self {
            q_learning: QLearning::new(settings.agent.q_learning().expect("validated")),
        }
    }
}
