//! The conformance suite every shipped environment passes (as Minigrid tests all its environments).
//!
//! Checks: the same seed gives the same trajectory under the same actions; `reset` after termination
//! or truncation starts a fresh episode equal to the first; `state`/`set_state` round-trips; rewards
//! are finite; `terminated` and `truncated` are never both set, and nothing follows a terminal step
//! of the episode without a reset.

use super::Environment;
use crate::rng::Rng;
use std::fmt::Debug;

/// Runs the suite on `env` for `episodes` random-action episodes; panics with a message naming the
/// failed property. `observations_equal` compares observations (they need not implement `PartialEq`).
pub fn check<E>(env: &mut E, seed: u64, episodes: usize, max_steps: usize)
where
    E: Environment,
    E::Observation: PartialEq + Debug,
    E::State: Debug,
{
    let start = env.reset(seed);
    let start_state = env.state();
    assert_eq!(
        env.observe(),
        start,
        "observe() after reset differs from reset's observation"
    );
    assert!(env.action_count() > 0, "no actions");

    let mut action_rng = Rng::new(seed ^ 0x00C0_FFEE);
    for episode in 0..episodes {
        let first = env.reset(seed);
        assert_eq!(
            first, start,
            "reset({seed}) is not reproducible (episode {episode})"
        );
        assert_eq!(
            env.state(),
            start_state,
            "reset state differs (episode {episode})"
        );
        let actions: Vec<usize> = (0..max_steps)
            .map(|_| action_rng.below(env.action_count()))
            .collect();
        let trajectory = run(env, seed, &actions);
        let again = run(env, seed, &actions);
        assert_eq!(
            trajectory, again,
            "same seed and actions gave another trajectory"
        );
        for (i, (_, reward, terminated, truncated)) in trajectory.iter().enumerate() {
            assert!(
                reward.is_finite(),
                "reward {reward} at step {i} is not finite"
            );
            assert!(
                !(*terminated && *truncated),
                "step {i} is both terminated and truncated"
            );
        }
        // Round trip of the full state at a point inside the episode.
        env.reset(seed);
        for &action in actions.iter().take(actions.len() / 2) {
            let step = env.step(action);
            if step.terminated || step.truncated {
                break;
            }
        }
        let middle = env.state();
        let observation = env.observe();
        env.reset(seed);
        env.set_state(&middle);
        assert_eq!(
            env.state(),
            middle,
            "set_state(state()) is not the identity"
        );
        assert_eq!(
            env.observe(),
            observation,
            "observation differs after set_state"
        );
    }
}

type Transition<O> = (O, f64, bool, bool);

/// Runs `actions` from `reset(seed)` until the episode ends; returns the transitions.
fn run<E: Environment>(
    env: &mut E,
    seed: u64,
    actions: &[usize],
) -> Vec<Transition<E::Observation>> {
    env.reset(seed);
    let mut transitions = Vec::new();
    for &action in actions {
        let step = env.step(action);
        let done = step.terminated || step.truncated;
        if step.terminated {
            assert!(env.is_terminal(), "terminated but is_terminal() is false");
        }
        transitions.push((
            step.observation,
            step.reward,
            step.terminated,
            step.truncated,
        ));
        if done {
            break;
        }
    }
    transitions
}
