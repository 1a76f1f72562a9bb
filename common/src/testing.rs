//! Fixtures the tests of every crate share (feature `testing`, enabled only by the crates'
//! dev-dependencies): the configuration of the property tests, a sample node result, and a
//! strategy of node results valid or not.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

use crate::node_result::{NodeResult, MAX_COUNT};

/// A proptest configuration of `cases` cases from the fixed `seed`, without regression files: CI
/// runs the same cases every time, in a fixed time.
pub fn proptest_config(cases: u32, seed: u64) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}

/// A plausible result scoring `score`: policy change 0.25, 10 steps in 2 source episodes (1
/// configuration capped), 30 steps in 4 target episodes, so it costs 40 steps or 6 episodes.
pub fn sample_result(score: f64) -> NodeResult {
    NodeResult {
        score,
        score_stderr: None,
        policy_change: 0.25,
        source_steps: 10,
        source_episodes: 2,
        target_steps: 30,
        target_episodes: 4,
        capped_configurations: 1,
    }
}

/// A count of steps or episodes, valid or not: mostly small ones, then any `u64`, the bound
/// [`MAX_COUNT`] and one past it.
pub fn any_count() -> impl Strategy<Value = u64> {
    prop_oneof![
        3 => 0..2000u64,
        1 => any::<u64>(),
        1 => Just(MAX_COUNT),
        1 => Just(MAX_COUNT + 1)
    ]
}

/// A score or rate, valid or not: mostly rates in 0..=1, then any `f64` (NaN and the infinities
/// among them) and large finite values on both sides of the score bound.
pub fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![2 => 0.0..=1.0f64, 1 => any::<f64>(), 1 => -1e17..1e17f64]
}

prop_compose! {
    /// Node numbers as a worker or a damaged file could give them, valid or not
    /// ([`NodeResult::validate`] tells which).
    pub fn any_result()(
        score in any_number(),
        score_stderr in proptest::option::of(any_number()),
        policy_change in any_number(),
        counts in [any_count(), any_count(), any_count(), any_count()],
        capped_configurations in prop_oneof![any::<u32>(), 0..4u32],
    ) -> NodeResult {
        NodeResult {
            score,
            score_stderr,
            policy_change,
            source_steps: counts[0],
            source_episodes: counts[1],
            target_steps: counts[2],
            target_episodes: counts[3],
            capped_configurations,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;

    /// The property tests built on [`any_result`] see both kinds: valid results and invalid ones
    /// (between 1 in 50 and half of the draws).
    #[test]
    fn any_result_gives_valid_and_invalid_results() {
        let mut runner = TestRunner::new(proptest_config(1, 7));
        let draws = 2000;
        let valid = (0..draws)
            .filter(|_| {
                let result = any_result().new_tree(&mut runner).unwrap().current();
                result.validate().is_ok()
            })
            .count();
        assert!(
            (draws / 50..draws / 2).contains(&valid),
            "{valid} of {draws} valid"
        );
    }
}
