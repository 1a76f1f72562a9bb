//! Full-tree evaluation, depth by depth: every node of the tree (curricula of length ≤ L) is
//! evaluated at most once, all nodes of one depth in ONE batch through the evaluator, cached and
//! flushed exactly as the driver does. This is how the experiments fill the cache before replaying
//! every generator against it (design.md §8: "evaluate each node at most once per seed and replay every
//! generator against the cache"); unlike a traversal's one-batch-per-expansion, a whole level keeps
//! every worker busy.
//!
//! Depth d+1 is dispatched only once depth d is stored, so each node's parent policy is in the
//! cache when it is needed. Nodes already in the cache are taken from it, not retrained.

use cursus_common::curriculum::Curriculum;

use cursus_cache::Namespace;
use cursus_common::node_result::NodeResult;
use cursus_coordinator::driver::{resolve_batch, DriverError, SearchContext, SearchOutcome};
use cursus_coordinator::evaluator::Evaluator;
use cursus_search::AnytimeTrace;

/// What a full-tree evaluation did.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeEvaluation {
    /// Every node with its result, depth by depth, each depth in task-index (lexicographic) order.
    pub nodes: Vec<(Curriculum, NodeResult)>,
    /// Nodes trained by this call (cache misses).
    pub trained: usize,
    /// Nodes taken from the cache.
    pub cache_hits: usize,
    /// Size of the largest batch sent to the evaluator (the widest depth).
    pub largest_batch: usize,
}

/// Every node of depth `depth` over `source_count` sources (curricula of distinct tasks), in
/// lexicographic order of their task lists.
pub fn nodes_at_depth(source_count: usize, depth: usize) -> Vec<Curriculum> {
    let mut level = vec![Curriculum::root()];
    for _ in 0..depth {
        level = level
            .iter()
            .flat_map(|node| node.children(source_count).collect::<Vec<_>>())
            .collect();
    }
    level
}

/// Evaluates every node of the tree of curricula of length ≤ `max_length` with run seed
/// `run_seed`, one depth per batch.
pub async fn evaluate_tree_by_depth<E: Evaluator>(
    context: &SearchContext<'_, E>,
    max_length: usize,
    run_seed: u64,
) -> Result<TreeEvaluation, DriverError> {
    let namespace = Namespace::of(context.task_set, context.settings, run_seed);
    let source_count = context.task_set.source_count();
    let mut counts = SearchOutcome {
        committed: Vec::new(),
        trace: AnytimeTrace::new(),
        budget_exhausted: false,
        trained: 0,
        cache_hits: 0,
    };
    let mut nodes = Vec::new();
    let mut largest_batch = 0;
    for depth in 0..=max_length.min(source_count) {
        let level = nodes_at_depth(source_count, depth);
        largest_batch = largest_batch.max(level.len());
        let records = resolve_batch(context, namespace, run_seed, &level, &mut counts).await?;
        nodes.extend(
            level
                .into_iter()
                .zip(records)
                .map(|(node, (record, _))| (node, record.result)),
        );
    }
    Ok(TreeEvaluation {
        nodes,
        trained: counts.trained,
        cache_hits: counts.cache_hits,
        largest_batch,
    })
}

#[cfg(test)]
mod tests {
    use cursus_common::curriculum::tree_size;
    use cursus_common::registry::DomainKind;
    use cursus_common::settings::EvaluationSettings;
    use cursus_common::task_set::TaskSet;
    use rustc_hash::FxHashMap;

    use super::*;
    use crate::local_search::LocalSearch;
    use cursus_cache::MemoryPolicyStore;
    use cursus_common::node_result::BudgetUnit;
    use cursus_coordinator::driver::{run_search, SpeculationPolicy};
    use cursus_search::SearchSpec;

    #[test]
    fn depth_levels_are_the_permutations_of_distinct_tasks() {
        assert_eq!(nodes_at_depth(3, 0), vec![Curriculum::root()]);
        let level: Vec<Vec<u16>> = nodes_at_depth(3, 2)
            .iter()
            .map(|node| node.tasks().to_vec())
            .collect();
        assert_eq!(
            level,
            vec![
                vec![0, 1],
                vec![0, 2],
                vec![1, 0],
                vec![1, 2],
                vec![2, 0],
                vec![2, 1]
            ]
        );
        assert_eq!(nodes_at_depth(9, 3).len(), 504);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn matches_a_full_search_and_a_second_pass_is_all_cache_hits() {
        let task_set = TaskSet::shipped(DomainKind::Synthetic);
        let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
        let local = LocalSearch::new(&task_set, &settings, 2);
        let max_length = 3;
        let run_seed = 7;

        let cache = MemoryPolicyStore::new();
        let context = local.context(&cache, "test");
        let first = evaluate_tree_by_depth(&context, max_length, run_seed)
            .await
            .unwrap();
        let size = tree_size(task_set.source_count(), max_length);
        assert_eq!(first.nodes.len(), size);
        assert_eq!((first.trained, first.cache_hits), (size, 0));
        assert_eq!(first.largest_batch, 60);
        let second = evaluate_tree_by_depth(&context, max_length, run_seed)
            .await
            .unwrap();
        assert_eq!((second.trained, second.cache_hits), (0, size));
        assert_eq!(second.nodes, first.nodes);

        // The same results as the driver's unlimited search, which visits every node too.
        let search_cache = MemoryPolicyStore::new();
        let search_context = local.context(&search_cache, "test");
        let spec = SearchSpec {
            generator: "RegretBFS".parse().unwrap(),
            max_length,
            budget: None,
            unit: BudgetUnit::Steps,
            run_seed,
        };
        let outcome = run_search(&search_context, &spec, SpeculationPolicy::OFF, |_| {})
            .await
            .unwrap()
            .outcome;
        let searched: FxHashMap<Curriculum, NodeResult> = outcome
            .committed
            .into_iter()
            .map(|node| (node.node, node.result))
            .collect();
        assert_eq!(searched.len(), size);
        for (node, result) in &first.nodes {
            assert_eq!(searched.get(node), Some(result), "{node}");
        }
    }
}
