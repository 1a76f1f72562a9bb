//! Gradient-descent SARSA(λ), linear in tile features: the Block Dude learner (design.md §9.1).
//!
//! Semantics follow BURLAP 3's `GradientDescentSarsaLam` with accumulating traces. One step from
//! state `s` with action `a` (chosen ε-greedily when `s` was entered):
//!
//! 1. `Q(s, a)` is evaluated with the current weights;
//! 2. the environment steps to `s'` with reward `r`; unless `s'` is terminal, the next action `a'` is
//!    chosen ε-greedily and `Q(s', a')` evaluated (a truncated step bootstraps from it; a terminal
//!    step uses 0);
//! 3. `δ = r + γ·Q(s', a') − Q(s, a)`;
//! 4. each of the 6 weights (active tile of `s`, `a`) gets a trace (eligibility 0 if it had none)
//!    and its eligibility grows by 1 (the gradient of a binary feature);
//! 5. for every trace: `w += α·δ·e`, then `e *= λ·γ`, and the trace is dropped if `e` < the
//!    threshold (0.01).
//!
//! Weights are stored as `f32`; δ, eligibilities and each weight update are computed in `f64` and
//! rounded once when stored. The traced weights are a list reused across episodes, in creation
//! order, and their eligibilities a dense array by weight: a weight has a live trace exactly when
//! its entry is ≥ the threshold, since the sweep keeps a trace only then and stores the decayed
//! eligibility of a dropped one (below the threshold), and weights never traced, or cleared at the
//! end of an episode, hold NaN, which no comparison finds ≥. So a step costs O(live traces),
//! touches each traced weight's eligibility in place, and allocates nothing once the buffers have
//! grown. Tiles are stored when the agent acts from a state containing them (the policy's memo
//! gives a state's tiles without coding it again, and the next state's, when it is the one that
//! followed the same state and action before, without hashing it: [`TileWeights`]).

pub use super::tile_weights::TileWeights;

use super::env::ACTION_COUNT;
use super::tile_coding::{FEATURE_COUNT, TILING_COUNT};
use crate::agent::action_selection::epsilon_greedy;
use crate::agent::episode::EpisodeOutcome;
use crate::agent::sarsa_lambda_config::SarsaLambdaConfig;
use crate::env::Environment;
use crate::rng::Rng;
use rustc_hash::FxHashSet;

/// The eligibility of a weight never traced, or not since the last episode, in
/// [`SarsaLambda::eligibility_of_weight`].
const NO_TRACE: f64 = f64::NAN;

/// The SARSA(λ) learner: its configuration and its reusable trace buffers (no policy; the
/// [`TileWeights`] are passed in, so one learner can train many policies).
#[derive(Debug, Clone)]
pub struct SarsaLambda {
    config: SarsaLambdaConfig,
    /// The weight ids (`tile_index · 5 + action`) with a live trace, oldest trace first.
    traced: Vec<u32>,
    /// Weight id → its trace's eligibility (≥ the threshold exactly when the trace is live), or
    /// [`NO_TRACE`] (NaN). None is live between episodes.
    eligibility_of_weight: Vec<f64>,
}

impl SarsaLambda {
    /// A learner with empty trace buffers.
    pub fn new(config: SarsaLambdaConfig) -> Self {
        Self {
            config,
            traced: Vec::new(),
            eligibility_of_weight: Vec::new(),
        }
    }

    /// The learner's hyperparameters.
    pub fn config(&self) -> &SarsaLambdaConfig {
        &self.config
    }

    /// Runs one learning episode from `env.reset(reset_seed)` until the environment terminates or
    /// truncates, updating `weights` online. If `visited` is given, the `f32` bit patterns of every
    /// observation the agent acted from are added to it (for the PolicyChange heuristic).
    pub fn run_episode<E: Environment<Observation = [f32; FEATURE_COUNT]>>(
        &mut self,
        env: &mut E,
        reset_seed: u64,
        weights: &mut TileWeights,
        rng: &mut Rng,
        mut visited: Option<&mut FxHashSet<[u32; FEATURE_COUNT]>>,
    ) -> EpisodeOutcome {
        assert_eq!(
            env.action_count(),
            ACTION_COUNT,
            "SARSA(λ) expects 5 actions"
        );
        let SarsaLambdaConfig { gamma, epsilon, .. } = self.config;
        let mut outcome = EpisodeOutcome {
            total_return: 0.0,
            steps: 0,
            terminated: false,
        };
        let mut features = env.reset(reset_seed);
        let mut tiles = weights.stored_tiles(&features);
        let mut action = epsilon_greedy(&weights.values_at(&tiles.indices), epsilon, rng);
        loop {
            let current_value = f64::from(weights.value_at(&tiles.indices, action));
            if let Some(visited) = visited.as_deref_mut() {
                visited.insert(features.map(f32::to_bits));
            }
            let step = env.step(action);
            outcome.steps += 1;
            outcome.total_return += step.reward;

            let mut next = None;
            let next_value = if step.terminated {
                0.0
            } else if step.truncated {
                let values = weights.action_values(&step.observation);
                values[epsilon_greedy(&values, epsilon, rng)]
            } else {
                let next_tiles = weights.stored_successor(&tiles, action, &step.observation);
                let values = weights.values_at(&next_tiles.indices);
                let next_action = epsilon_greedy(&values, epsilon, rng);
                next = Some((next_tiles, next_action));
                values[next_action]
            };
            let delta = step.reward + gamma * f64::from(next_value) - current_value;
            self.update_traces_and_weights(weights, &tiles.indices, action, delta);

            // `next` is set exactly when the episode goes on.
            let Some((next_tiles, next_action)) = next else {
                outcome.terminated = step.terminated;
                break;
            };
            tiles = next_tiles;
            action = next_action;
            features = step.observation;
        }
        self.clear_traces();
        outcome
    }

    /// Steps 4 and 5 of the update (see the module header).
    fn update_traces_and_weights(
        &mut self,
        weights: &mut TileWeights,
        tiles: &[u32; TILING_COUNT],
        action: usize,
        delta: f64,
    ) {
        let weight_count = weights.tile_count() * ACTION_COUNT;
        if self.eligibility_of_weight.len() < weight_count {
            self.eligibility_of_weight.resize(weight_count, NO_TRACE);
        }
        let threshold = self.config.trace_threshold;
        let flat_weights = weights.flat_weights_mut();
        // As long as the weights, so that one bounds check covers a weight and its eligibility.
        let eligibilities = &mut self.eligibility_of_weight[..flat_weights.len()];
        for &tile_index in tiles {
            let weight_id = tile_index as usize * ACTION_COUNT + action;
            let eligibility = &mut eligibilities[weight_id];
            if !is_live(*eligibility, threshold) {
                self.traced.push(weight_id as u32);
                *eligibility = 0.0;
            }
            *eligibility += 1.0;
        }

        // Update every traced weight, decay its trace and compact the kept ones in place (creation
        // order is preserved, so the oldest, smallest traces stay at the front).
        let step_size = self.config.alpha * delta;
        let decay = self.config.lambda * self.config.gamma;
        let mut kept = 0;
        for position in 0..self.traced.len() {
            let weight_id = self.traced[position];
            let eligibility = eligibilities[weight_id as usize];
            let weight = &mut flat_weights[weight_id as usize];
            *weight = (f64::from(*weight) + step_size * eligibility) as f32;
            let decayed = eligibility * decay;
            eligibilities[weight_id as usize] = decayed;
            self.traced[kept] = weight_id;
            kept += usize::from(is_live(decayed, threshold));
        }
        self.traced.truncate(kept);
    }

    /// Drops every trace (end of episode): no weight has a live trace any more.
    fn clear_traces(&mut self) {
        for weight_id in self.traced.drain(..) {
            self.eligibility_of_weight[weight_id as usize] = NO_TRACE;
        }
    }
}

/// True if a weight whose entry in [`SarsaLambda::eligibility_of_weight`] is `eligibility` has a
/// live trace (BURLAP keeps a trace while its eligibility is ≥ the threshold; NaN never is).
#[inline]
fn is_live(eligibility: f64, threshold: f64) -> bool {
    eligibility >= threshold
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::test_environments::{
        assert_learned_the_corridor, assert_training_follows_the_seed, train, Corridor, Scripted,
    };

    const STATE_A: [f32; 8] = [0.0; 8];
    const STATE_B: [f32; 8] = [0.5; 8];
    const END: [f32; 8] = [1.0; 8];

    fn exact_config() -> SarsaLambdaConfig {
        SarsaLambdaConfig {
            lambda: 0.5,
            alpha: 0.5,
            gamma: 1.0,
            epsilon: 0.0,
            trace_threshold: 0.01,
        }
    }

    /// The only non-zero action value of a state, as (action, value).
    fn only_nonzero(values: [f32; 5]) -> (usize, f32) {
        let nonzero: Vec<(usize, f32)> = values
            .into_iter()
            .enumerate()
            .filter(|&(_, value)| value != 0.0)
            .collect();
        assert_eq!(nonzero.len(), 1, "{values:?}");
        nonzero[0]
    }

    #[test]
    fn two_step_episode_matches_hand_computation() {
        // A →(−1) B →(+10) terminal, α = 0.5, λ = 0.5, γ = 1, 6 tiles per state, all weights 0.
        // Step 1: δ = −1; the 6 (A, a0) weights become −0.5 (Q = −3); their traces decay to 0.5.
        // Step 2: δ = 10; (A, a0) weights += 0.5·10·0.5 → 2 (Q = 12); (B, a1) weights = 5 (Q = 30).
        let mut env = Scripted::new(vec![STATE_A, STATE_B, END], vec![-1.0, 10.0], true);
        let mut weights = TileWeights::new();
        let mut learner = SarsaLambda::new(exact_config());
        let outcome = learner.run_episode(&mut env, 0, &mut weights, &mut Rng::new(1), None);
        assert_eq!(
            outcome,
            EpisodeOutcome {
                total_return: 9.0,
                steps: 2,
                terminated: true
            }
        );
        assert_eq!(only_nonzero(weights.action_values(&STATE_A)).1, 12.0);
        assert_eq!(only_nonzero(weights.action_values(&STATE_B)).1, 30.0);
        assert_eq!(
            weights.tile_count(),
            12,
            "terminal states' tiles are not stored"
        );
    }

    #[test]
    fn traces_below_the_threshold_are_dropped() {
        // Same episode with threshold 0.6: A's traces (0.5 after step 1) are dropped, so step 2
        // no longer reaches (A, a0): Q(A, a0) stays −3.
        let mut env = Scripted::new(vec![STATE_A, STATE_B, END], vec![-1.0, 10.0], true);
        let mut weights = TileWeights::new();
        let config = SarsaLambdaConfig {
            trace_threshold: 0.6,
            ..exact_config()
        };
        SarsaLambda::new(config).run_episode(&mut env, 0, &mut weights, &mut Rng::new(1), None);
        assert_eq!(only_nonzero(weights.action_values(&STATE_A)).1, -3.0);
        assert_eq!(only_nonzero(weights.action_values(&STATE_B)).1, 30.0);
    }

    #[test]
    fn revisits_accumulate_traces_and_use_current_values() {
        // A →(−1) A →(+4) terminal; every tile of A starts with weight 1 for action 2 (Q(A,2) = 6).
        // Step 1: δ = −1 + 6 − 6 = −1 → weights 0.5 (Q = 3), e = 0.5.
        // Step 2: Q(A,2) re-evaluated = 3; δ = 4 − 3 = 1; e = 0.5 + 1 = 1.5 → weights 1.25 (Q = 7.5).
        let mut env = Scripted::new(vec![STATE_A, STATE_A, END], vec![-1.0, 4.0], true);
        let mut weights = TileWeights::new();
        for key in crate::domain::blockdude::TileCoding::new().active_tiles(&STATE_A) {
            weights.tile_values_mut(key)[2] = 1.0;
        }
        SarsaLambda::new(exact_config()).run_episode(
            &mut env,
            0,
            &mut weights,
            &mut Rng::new(1),
            None,
        );
        assert_eq!(weights.action_values(&STATE_A), [0.0, 0.0, 7.5, 0.0, 0.0]);
    }

    #[test]
    fn truncation_bootstraps_and_termination_does_not() {
        // A →(−1) B, B's tiles hold weight 1 for action 4 (Q(B,4) = 6).
        // Truncated: δ = −1 + 6 = 5 → Q(A, a0) = 6 · 0.5 · 5 = 15. Terminated: δ = −1 → −3.
        for (terminal, expected) in [(false, 15.0), (true, -3.0)] {
            let mut env = Scripted::new(vec![STATE_A, STATE_B], vec![-1.0], terminal);
            let mut weights = TileWeights::new();
            for key in crate::domain::blockdude::TileCoding::new().active_tiles(&STATE_B) {
                weights.tile_values_mut(key)[4] = 1.0;
            }
            let outcome = SarsaLambda::new(exact_config()).run_episode(
                &mut env,
                0,
                &mut weights,
                &mut Rng::new(1),
                None,
            );
            assert_eq!(outcome.terminated, terminal);
            assert_eq!(only_nonzero(weights.action_values(&STATE_A)).1, expected);
            assert_eq!(weights.action_values(&STATE_B), [0.0, 0.0, 0.0, 0.0, 6.0]);
        }
    }

    fn train_corridor(seed: u64, episodes: usize) -> (TileWeights, Vec<EpisodeOutcome>) {
        let mut learner = SarsaLambda::new(SarsaLambdaConfig::default());
        train(
            &mut Corridor::new(10, 100),
            seed,
            episodes,
            |env, reset_seed, weights, rng| {
                learner.run_episode(env, reset_seed, weights, rng, None)
            },
        )
    }

    #[test]
    fn learns_the_shortest_path_of_a_corridor() {
        let (weights, outcomes) = train_corridor(7, 400);
        for cell in 0..9 {
            let features = Corridor::features(cell, 10);
            assert_eq!(
                weights.greedy_action(&features),
                Corridor::RIGHT,
                "cell {cell}: {:?}",
                weights.action_values(&features)
            );
        }
        assert_learned_the_corridor(&outcomes);
    }

    #[test]
    fn same_seed_gives_identical_weights() {
        assert_training_follows_the_seed(|seed| train_corridor(seed, 60), 3);
    }

    #[test]
    fn visited_holds_the_observations_acted_from_and_traces_are_cleared() {
        let mut env = Scripted::new(vec![STATE_A, STATE_B, END], vec![-1.0, 10.0], true);
        let mut visited = FxHashSet::default();
        let mut learner = SarsaLambda::new(exact_config());
        learner.run_episode(
            &mut env,
            0,
            &mut TileWeights::new(),
            &mut Rng::new(1),
            Some(&mut visited),
        );
        let expected: FxHashSet<[u32; 8]> = [STATE_A, STATE_B]
            .iter()
            .map(|features| features.map(f32::to_bits))
            .collect();
        assert_eq!(visited, expected);
        assert!(learner.traced.is_empty());
        let threshold = learner.config.trace_threshold;
        assert!(learner
            .eligibility_of_weight
            .iter()
            .all(|&eligibility| !is_live(eligibility, threshold)));
    }
}
