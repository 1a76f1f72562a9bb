//! Property tests of every one of the 25 generators over random synthetic domains (design.md §9.3):
//! scores and policy changes are pseudo-random functions of the node (often quantised, so that ties
//! are common). With unlimited budget each search must evaluate exactly the whole tree, each node
//! once, parents before children, the root first, and hand out only valid batches.

use cursus_common::curriculum::{tree_size, Curriculum};
use cursus_common::rng::Rng;
use proptest::prelude::*;
use rustc_hash::FxHashSet;

use super::test_table::evaluation_order;
use super::{Generator, NodeValue, Search, TraversalKind};

/// A random domain: node values from (seed, prefix); `levels` > 0 quantises scores to that many
/// integers, 0 leaves them continuous.
fn random_value(seed: u64, levels: usize, node: &Curriculum) -> NodeValue {
    let mut rng = Rng::new(node.node_seed(seed));
    let score = if levels > 0 {
        rng.below(levels) as f64 - (levels / 2) as f64
    } else {
        rng.next_f64() * 200.0 - 100.0
    };
    let policy_change = if levels > 0 {
        rng.below(levels) as f64 / levels as f64
    } else {
        rng.next_f64()
    };
    NodeValue {
        score,
        policy_change,
    }
}

/// Runs `generator` to the end and checks every batch and the whole order; returns the order.
fn check_full_search(
    generator: Generator,
    source_count: usize,
    max_length: usize,
    value_of: impl Fn(&Curriculum) -> NodeValue,
) -> Vec<Curriculum> {
    let mut search = Search::new(generator, source_count, max_length);
    let mut order: Vec<Curriculum> = Vec::new();
    let mut seen = FxHashSet::default();
    while let Some(batch) = search.next_batch() {
        assert!(!batch.is_empty(), "{generator}: empty batch");
        if order.is_empty() {
            assert_eq!(
                batch,
                vec![Curriculum::root()],
                "{generator}: the root comes first"
            );
        } else if generator.traversal == TraversalKind::Dfs {
            assert_eq!(
                batch.len(),
                1,
                "{generator}: DFS evaluates one node at a time"
            );
        } else {
            // An expansion: all unevaluated children of one node.
            let parent = batch[0]
                .parent()
                .expect("only the first batch holds the root");
            let mut expected: Vec<Curriculum> = parent
                .children(source_count)
                .filter(|child| search.value(child).is_none())
                .collect();
            let mut actual = batch.clone();
            expected.sort();
            actual.sort();
            assert_eq!(actual, expected, "{generator}: an expansion of {parent}");
        }
        for node in batch {
            assert!(
                node.len() <= max_length,
                "{generator}: {node} is deeper than L"
            );
            assert!(
                Curriculum::from_tasks(node.tasks().to_vec()).is_some(),
                "{generator}: {node} repeats a task"
            );
            assert!(
                node.tasks()
                    .iter()
                    .all(|&task| (task as usize) < source_count),
                "{generator}: {node} names a task that is not a source"
            );
            if let Some(parent) = node.parent() {
                assert!(
                    seen.contains(&parent),
                    "{generator}: {node} before its parent"
                );
            }
            assert!(
                seen.insert(node.clone()),
                "{generator}: {node} evaluated twice"
            );
            let value = value_of(&node);
            search.commit(&node, value);
            assert_eq!(search.value(&node), Some(value));
            order.push(node);
        }
        assert_eq!(search.evaluated_count(), order.len());
    }
    assert_eq!(
        search.next_batch(),
        None,
        "{generator}: finished stays finished"
    );
    assert_eq!(
        order.len(),
        tree_size(source_count, max_length),
        "{generator}: the whole tree over {source_count} sources, L = {max_length}"
    );
    order
}

#[test]
fn every_generator_evaluates_the_design_trees_exactly() {
    for generator in Generator::all() {
        for (source_count, expected_size) in [(9, 586), (5, 86)] {
            for levels in [0, 3] {
                let order = check_full_search(generator, source_count, 3, |node| {
                    random_value(17, levels, node)
                });
                assert_eq!(order.len(), expected_size);
            }
        }
    }
}

#[test]
fn the_generators_do_not_all_agree() {
    let orders: FxHashSet<Vec<Curriculum>> = Generator::all()
        .into_iter()
        .map(|generator| {
            evaluation_order(Search::new(generator, 5, 3), |node| {
                random_value(3, 0, node)
            })
        })
        .collect();
    // Regret, RegretChange and PolicyChange under DFS, LazyDFS, BFS and A*, at least, differ.
    assert!(orders.len() >= 12, "only {} distinct orders", orders.len());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn every_generator_covers_random_trees(
        seed in any::<u64>(),
        source_count in 1usize..6,
        max_length in 0usize..5,
        levels in prop::sample::select(vec![0usize, 2, 5]),
    ) {
        for generator in Generator::all() {
            let first = check_full_search(generator, source_count, max_length, |node| {
                random_value(seed, levels, node)
            });
            let again = evaluation_order(Search::new(generator, source_count, max_length), |node| {
                random_value(seed, levels, node)
            });
            prop_assert_eq!(first, again, "{} is deterministic", generator);
        }
    }
}
