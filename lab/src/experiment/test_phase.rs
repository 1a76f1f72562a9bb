//! The test phase of every node of one seed's tree (design.md §8): decode the node's cached child
//! policy, then `test_policy` — for each target *test* task, from a fresh copy, E_test learning
//! episodes. Computed once per (run seed, node) and shared by every generator, on a bounded number
//! of threads pulling nodes from a shared counter.
//!
//! Seed: `mix_seed(node.node_seed(run_seed), TEST_SEED_SALT)` — a pure function of (run seed,
//! prefix) like the training seed, and different from it, so a test never replays the episodes
//! that scored the node.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use cursus_common::agent::codec::decode_policy;
use cursus_common::curriculum::Curriculum;
use cursus_common::domain::DomainKind;
use cursus_common::evaluation::test_policy;
use cursus_common::rng::mix_seed;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;

use super::error::ExperimentError;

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

/// The test phase of one node.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeTest {
    /// Mean over test tasks of the summed returns of E_test learning episodes.
    pub score: f64,
    /// Mean return of each learning episode over the test tasks.
    pub curve: Vec<f64>,
    /// Steps spent.
    pub steps: u64,
}

/// Tests every `(node, encoded child policy)` on up to `threads` threads; results in input order.
pub fn test_nodes(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    run_seed: u64,
    nodes: &[(Curriculum, std::sync::Arc<Vec<u8>>)],
    threads: usize,
) -> Result<Vec<NodeTest>, ExperimentError> {
    let test_one = |node: &Curriculum, bytes: &[u8]| -> Result<NodeTest, ExperimentError> {
        let policy = decode_policy(bytes).map_err(|source| ExperimentError::PolicyDecode {
            seed: run_seed,
            node: node.clone(),
            source,
        })?;
        let outcome = test_policy(task_set, settings, &policy, test_seed(node, run_seed)).map_err(
            |source| ExperimentError::TestPhase {
                seed: run_seed,
                node: node.clone(),
                source,
            },
        )?;
        Ok(NodeTest {
            score: outcome.score,
            curve: outcome.curve,
            steps: outcome.steps,
        })
    };
    map_on_threads(nodes, threads, run_seed, |(node, bytes)| {
        test_one(node, bytes)
    })
}

/// `one` applied to every item on up to `threads` scoped threads (items taken in order by whichever
/// thread is free), the results in the items' order. The first error stops the threads from taking
/// more items and is returned; a panicking thread gives [`ExperimentError::TestThreadPanicked`]
/// for `run_seed`. Every thread is joined before the results are looked at.
pub(crate) fn map_on_threads<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    run_seed: u64,
    one: impl Fn(&T) -> Result<R, ExperimentError> + Sync,
) -> Result<Vec<R>, ExperimentError> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    let failure: Mutex<Option<ExperimentError>> = Mutex::new(None);
    let worker = || loop {
        if failure.lock().expect("not poisoned").is_some() {
            return;
        }
        let index = next.fetch_add(1, Ordering::Relaxed);
        let Some(item) = items.get(index) else {
            return;
        };
        match one(item) {
            Ok(result) => results.lock().expect("not poisoned")[index] = Some(result),
            Err(error) => {
                failure.lock().expect("not poisoned").get_or_insert(error);
            }
        }
    };
    let panicked = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads.clamp(1, items.len().max(1)))
            .map(|_| scope.spawn(worker))
            .collect();
        handles
            .into_iter()
            // Join every thread before looking at the results (no short-circuit).
            .map(|handle| handle.join().is_err())
            .collect::<Vec<bool>>()
            .contains(&true)
    });
    if panicked {
        return Err(ExperimentError::TestThreadPanicked { seed: run_seed });
    }
    if let Some(error) = failure.into_inner().expect("not poisoned") {
        return Err(error);
    }
    Ok(results
        .into_inner()
        .expect("not poisoned")
        .into_iter()
        .map(|result| result.expect("every item ran"))
        .collect())
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use cursus_common::agent::codec::encode_policy;
    use cursus_common::evaluation::fresh_policy;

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

    #[test]
    fn results_are_in_input_order_and_independent_of_thread_count() {
        let task_set = TaskSet::shipped(DomainKind::BlockDude);
        let mut settings = EvaluationSettings::default_for(DomainKind::BlockDude);
        settings.test_episodes = 20;
        let fresh = Arc::new(encode_policy(&fresh_policy(&task_set)));
        let nodes: Vec<_> = (0..3u16)
            .map(|task| (Curriculum::from_tasks(vec![task]).unwrap(), fresh.clone()))
            .collect();
        let one = test_nodes(&task_set, &settings, 5, &nodes, 1).unwrap();
        let three = test_nodes(&task_set, &settings, 5, &nodes, 3).unwrap();
        assert_eq!(one, three);
        assert!(one.iter().all(|test| test.curve.len() == 20));
        let synthetic = TaskSet::shipped(DomainKind::Synthetic);
        let error = test_nodes(
            &synthetic,
            &EvaluationSettings::default_for(DomainKind::Synthetic),
            5,
            &[(
                Curriculum::root(),
                Arc::new(encode_policy(&fresh_policy(&synthetic))),
            )],
            2,
        )
        .unwrap_err();
        assert!(
            matches!(error, ExperimentError::TestPhase { .. }),
            "{error}"
        );
    }
}
