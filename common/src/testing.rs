//! Fixtures the tests of every crate share (feature `testing`, enabled only by the crates'
//! dev-dependencies): the configuration of the property tests, and a sample node result.

use proptest::test_runner::{Config, RngSeed};

use crate::node_result::NodeResult;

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
        policy_change: 0.25,
        source_steps: 10,
        source_episodes: 2,
        target_steps: 30,
        target_episodes: 4,
        capped_configurations: 1,
    }
}
