//! SARSA(λ) on Block Dude maps as design.md §3's protocol sees it: a map is one configuration,
//! the policy is [`TileWeights`], and the policy change counts the visited feature vectors whose
//! greedy action differs.

use std::sync::Arc;

use rustc_hash::FxHashSet;

use super::env::{BlockDude, BlockDudeMap};
use super::{SarsaLambda, TileWeights};
use crate::agent::codec::{Policy, PolicyKind};
use crate::agent::EpisodeOutcome;
use crate::evaluation::{changed_fraction, Configuration, EvaluationError, Learner};
use crate::rng::Rng;
use crate::settings::EvaluationSettings;

/// A Block Dude map with the episode step cap (Block Dude has one configuration per task).
pub struct BlockDudeTask {
    /// The map.
    pub map: Arc<BlockDudeMap>,
    /// The episode step cap.
    pub step_cap: usize,
}

impl Configuration for BlockDudeTask {
    type Env = BlockDude;
    fn environment(&self) -> (BlockDude, u64) {
        (BlockDude::new(self.map.clone(), self.step_cap), 0)
    }
}

/// The SARSA(λ) learner of the settings.
pub struct BlockDudeLearner {
    sarsa: SarsaLambda,
}

impl Learner for BlockDudeLearner {
    type Table = TileWeights;
    type Config = BlockDudeTask;
    type Visited = FxHashSet<[u32; 8]>;
    fn episode(
        &mut self,
        env: &mut BlockDude,
        reset_seed: u64,
        table: &mut TileWeights,
        rng: &mut Rng,
        visited: Option<&mut Self::Visited>,
    ) -> EpisodeOutcome {
        self.sarsa.run_episode(env, reset_seed, table, rng, visited)
    }
    fn policy_change(parent: &TileWeights, child: &TileWeights, visited: &Self::Visited) -> f64 {
        changed_fraction(
            visited.iter().map(|bits| bits.map(f32::from_bits)),
            |features| parent.greedy_action(features) != child.greedy_action(features),
        )
    }
    fn into_policy(table: TileWeights) -> Policy {
        Policy::new(PolicyKind::TILE_WEIGHTS, table.to_payload())
    }
    fn table(policy: &Policy) -> Result<TileWeights, EvaluationError> {
        let payload = policy.payload_for("blockdude", PolicyKind::TILE_WEIGHTS)?;
        Ok(TileWeights::from_payload(payload)?)
    }
    fn new(settings: &EvaluationSettings) -> Self {
        Self {
            sarsa: SarsaLambda::new(settings.agent.sarsa_lambda().expect("validated")),
        }
    }
}
