//! The test phase of every node of one seed's tree (design.md §8): the node's cached child policy
//! tested by the evaluator's `test` (`cursus_common::task_set_evaluation::test_policy` — for each target
//! *test* task, from a fresh copy, E_test learning episodes — on local threads or on the workers
//! of `cursus experiment --listen`). Computed once per (run seed, node) and shared by every
//! generator. This module holds its seed and its jumpstart metric.
//!
//! Seed: `mix_seed(node.node_seed(run_seed), TEST_SEED_SALT)` — a pure function of (run seed,
//! prefix) like the training seed, and different from it, so a test never replays the episodes
//! that scored the node.

use cursus_common::curriculum::Curriculum;
use cursus_common::registry::DomainKind;
use cursus_common::rng::mix_seed;

/// Mixed into a node's seed to give its test-phase seed ("test-pha").
pub const TEST_SEED_SALT: u64 = 0x7465_7374_2d70_6861;

/// The test-phase seed of `node` in run `run_seed`.
pub fn test_seed(node: &Curriculum, run_seed: u64) -> u64 {
    mix_seed(node.node_seed(run_seed), TEST_SEED_SALT)
}

/// The jumpstart metric (dissertation Eq. 3.2) of a learning curve: the mean return of its first
/// `episodes` episodes (all of them if the curve is shorter; NaN for an empty curve).
pub fn jumpstart(curve: &[f64], episodes: usize) -> f64 {
    let first = &curve[..episodes.min(curve.len())];
    first.iter().sum::<f64>() / first.len() as f64
}

/// Whether the domain has target test tasks (the synthetic domain has none).
pub fn has_test_phase(domain: DomainKind) -> bool {
    domain != DomainKind::Synthetic
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn test_seeds_depend_on_seed_and_prefix_and_differ_from_training_seeds() {
        let node = Curriculum::from_tasks(vec![1, 2]).unwrap();
        assert_ne!(test_seed(&node, 1), test_seed(&node, 2));
        assert_ne!(test_seed(&node, 1), test_seed(&Curriculum::root(), 1));
        assert_ne!(test_seed(&node, 1), node.node_seed(1));
        assert!(!has_test_phase(DomainKind::Synthetic));
    }

    #[test]
    fn jumpstart_is_the_mean_of_the_first_episodes() {
        assert_eq!(jumpstart(&[1.0, 3.0, 100.0], 2), 2.0);
        assert_eq!(jumpstart(&[1.0, 3.0], 10), 2.0);
        assert!(jumpstart(&[], 10).is_nan());
    }
}
