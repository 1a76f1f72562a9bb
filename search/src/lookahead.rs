//! Lookahead: which nodes the one-worker search will most likely ask for next, for speculation
//! (design.md §6: "nodes the traversal is likely to want next").
//!
//! A copy of the search is played forward. Each node it asks for is committed to the copy with its
//! value if that is known (evaluated, perhaps speculatively, but not yet committed to the real
//! search), or else with a guess: the value of its parent (a child scores like its parent). The
//! nodes met on the way that are not known yet are the prediction, in the order the copy asked for
//! them, which is the order the real search will ask for them as long as the guesses do not change
//! a ranking. The guesses are never committed to the real search: they only decide what idle
//! workers do, so a wrong guess costs compute, never a different result.
//!
//! The copy stops once its cumulative cost (known costs, and `guessed_cost` for the others) passes
//! the budget left, since nodes past the budget are never committed, and after `horizon` nodes:
//! the further ahead, the less a guess is worth, and each node played costs the driver's thread
//! about a microsecond.

use cursus_common::curriculum::Curriculum;

use super::history::NodeValue;
use super::Search;

/// A node's value and cost, once evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownNode {
    /// What the search commits.
    pub value: NodeValue,
    /// Its cost in the budget unit.
    pub cost: u64,
}

/// What the lookahead is asked for.
#[derive(Debug, Clone, Copy)]
pub struct LookaheadLimits {
    /// How many nodes to predict at most.
    pub wanted: usize,
    /// The budget not yet spent by the real search's commits.
    pub budget_left: u64,
    /// The cost assumed for a node that is not known.
    pub guessed_cost: u64,
    /// How many nodes to play forward at most.
    pub horizon: usize,
}

/// Up to `limits.wanted` nodes that are not known and pass `eligible` (e.g. "not running yet and
/// its parent is evaluated"), in the order a copy of `search` asks for them when played forward
/// with the values `known` returns and guesses for the others.
pub fn predicted_nodes(
    search: &Search,
    known: impl Fn(&Curriculum) -> Option<KnownNode>,
    mut eligible: impl FnMut(&Curriculum) -> bool,
    limits: LookaheadLimits,
) -> Vec<Curriculum> {
    let mut predicted = Vec::new();
    if limits.wanted == 0 {
        return predicted;
    }
    let mut copy = search.clone();
    let mut spent: u64 = 0;
    for _ in 0..limits.horizon {
        let node = match copy.pending().first() {
            Some(node) => node.clone(),
            None => match copy.next_batch() {
                Some(batch) => batch[0].clone(),
                None => return predicted,
            },
        };
        let (value, cost) = match known(&node) {
            Some(known) => (known.value, known.cost),
            None => (guess(&copy, &node), limits.guessed_cost),
        };
        spent = spent.saturating_add(cost);
        if spent > limits.budget_left {
            return predicted;
        }
        if known(&node).is_none() && eligible(&node) {
            predicted.push(node.clone());
            if predicted.len() == limits.wanted {
                return predicted;
            }
        }
        copy.commit(&node, value);
    }
    predicted
}

/// The guessed value of a node not yet evaluated: its parent's value in the copy (the root, which
/// has none, is guessed 0).
fn guess(copy: &Search, node: &Curriculum) -> NodeValue {
    node.parent()
        .and_then(|parent| copy.value(&parent))
        .unwrap_or(NodeValue {
            score: 0.0,
            policy_change: 0.0,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Generator;

    fn value(score: f64) -> NodeValue {
        NodeValue {
            score,
            policy_change: 0.5,
        }
    }

    fn node(tasks: &[u16]) -> Curriculum {
        Curriculum::from_tasks(tasks.to_vec()).unwrap()
    }

    const LIMITS: LookaheadLimits = LookaheadLimits {
        wanted: 100,
        budget_left: u64::MAX,
        guessed_cost: 1,
        horizon: 1000,
    };

    #[test]
    fn with_nothing_known_the_prediction_is_the_search_order_under_parent_guesses() {
        // RegretDFS over 2 sources, L = 2, every node guessed as its parent (all 0): ties go to the
        // lower task index, so DFS goes [] [0] [0,1] [1] [1,0].
        let search = Search::new("RegretDFS".parse::<Generator>().unwrap(), 2, 2);
        let predicted = predicted_nodes(&search, |_| None, |_| true, LIMITS);
        assert_eq!(
            predicted,
            [
                node(&[]),
                node(&[0]),
                node(&[0, 1]),
                node(&[1]),
                node(&[1, 0])
            ]
        );
    }

    #[test]
    fn known_values_steer_the_prediction_and_are_not_predicted() {
        // RegretLazyDFS over 2 sources, L = 2, root and both children known: [1] scores higher,
        // so LazyDFS expands [1] first: [1,0], then [0,1].
        let mut search = Search::new("RegretLazyDFS".parse::<Generator>().unwrap(), 2, 2);
        search.next_batch();
        search.commit(&node(&[]), value(0.0));
        let known = |n: &Curriculum| {
            let score = match n.tasks() {
                [0] => 1.0,
                [1] => 5.0,
                _ => return None,
            };
            Some(KnownNode {
                value: value(score),
                cost: 1,
            })
        };
        let predicted = predicted_nodes(&search, known, |_| true, LIMITS);
        assert_eq!(predicted, [node(&[1, 0]), node(&[0, 1])]);
        // The real search is untouched by the lookahead.
        assert_eq!(search.evaluated_count(), 1);
        let only_first = LookaheadLimits {
            wanted: 1,
            ..LIMITS
        };
        assert_eq!(
            predicted_nodes(&search, known, |_| true, only_first),
            [node(&[1, 0])]
        );
        let not_10 = predicted_nodes(&search, known, |n| n != &node(&[1, 0]), LIMITS);
        assert_eq!(not_10, [node(&[0, 1])]);
    }

    #[test]
    fn the_prediction_stops_at_the_budget() {
        // Budget left 3, each node costing 1: the root and [0] fit, [0,1] is the third, [1] would
        // be the fourth.
        let search = Search::new("RegretDFS".parse::<Generator>().unwrap(), 2, 2);
        let limits = LookaheadLimits {
            budget_left: 3,
            ..LIMITS
        };
        let predicted = predicted_nodes(&search, |_| None, |_| true, limits);
        assert_eq!(predicted, [node(&[]), node(&[0]), node(&[0, 1])]);
        let near = LookaheadLimits {
            horizon: 2,
            ..LIMITS
        };
        let predicted = predicted_nodes(&search, |_| None, |_| true, near);
        assert_eq!(predicted, [node(&[]), node(&[0])], "two nodes played");
    }
}
